"""simulate's compiled fast path (`fdd_ftc.kernels.closed_loop`): the same numbers as the block-by-block loop,
bit for bit, for every block set it covers, and taken only for those; and the kernel called on its own: the
divergence convention quantity by quantity, its split over threads, Eq. 20 at the threshold."""

import copy

import numpy as np
import pytest

import fdd_ftc.kernels.closed_loop as fused_kernel
import fdd_ftc.loop as loop
from fdd_ftc import simulate
from fdd_ftc.control import ComputedTorque, NTSCGains, SMCGains
from fdd_ftc.control.ftc import TrueFault, make_controller
from fdd_ftc.estimation import make_filter
from fdd_ftc.estimation.decision import ThresholdDecision
from fdd_ftc.experiments.e5_active_ftc import build_filter, scenario
from fdd_ftc.scenario import Fault
from fdd_ftc.sensor import SensorConfig

FAULTS = (Fault(actuator=1, magnitude=0.7, start=0.15), Fault(actuator=2, magnitude=0.4, start=0.1, end=0.3, kind="interval"))
SC = scenario(0.4, FAULTS, range(3))  # faults inside the horizon: the decision and the reconfiguration act


def _filter(name):
    """E5's filter, or a non-augmented one (no ρ̂: x̂ only) with the same assumed covariances."""
    if name in ("a_aekf", "aekf"):
        return build_filter(SC, name)
    return make_filter(name, Te=SC.Te, Q0=1e-20, R0=1e-20, params=SC.arm)


def _block_by_block(monkeypatch, *args, **kw):
    with monkeypatch.context() as m:
        m.setattr(loop, "_fused_blocks", lambda *a, **k: None)
        return simulate(*args, **kw)


def _calls(monkeypatch):
    calls = []
    real = fused_kernel.closed_loop_chunk
    monkeypatch.setattr(fused_kernel, "closed_loop_chunk", lambda *a: (calls.append(1), real(*a))[1])
    return calls


def assert_same(a, b):
    assert a.stored == b.stored and a.not_stored == b.not_stored
    for name in loop.OUTPUTS:
        if name in a.not_stored:
            continue
        x, y = a._arrays.get(name), b._arrays.get(name)
        assert (x is None) == (y is None), name
        if x is not None:
            assert x.dtype == y.dtype and x.shape == y.shape, name
            assert x.tobytes() == y.tobytes(), name  # bit for bit, NaN included
    assert list(a.extras) == list(b.extras) and a.extras.not_stored == b.extras.not_stored
    for key in a.extras:
        assert a.extras[key].tobytes() == b.extras[key].tobytes(), key
    assert a.diverged_at.tobytes() == b.diverged_at.tobytes()


@pytest.mark.parametrize("feedback", ["estimate", "true"])
@pytest.mark.parametrize("law", ["ntsc_ftc", "ntsc", "smc_ftc", "smc"])
@pytest.mark.parametrize("filt", ["a_aekf", "aekf", "a_ekf"])
def test_fused_loop_equals_block_by_block(monkeypatch, law, filt, feedback):
    kw = dict(estimator=_filter(filt), decision=ThresholdDecision(), feedback=feedback)
    calls = _calls(monkeypatch)
    fast = simulate(SC, make_controller(law, SC.arm), **kw)
    assert calls  # the fast path ran
    kw["estimator"] = _filter(filt)
    slow = _block_by_block(monkeypatch, SC, make_controller(law, SC.arm), **kw)
    assert_same(fast, slow)
    if filt == "a_aekf" and law == "ntsc_ftc":  # the case is not trivial: faults flagged, torque reconfigured
        assert fast.flags.any() and (fast.extras["control/rho_used"] > 0).any()


@pytest.mark.parametrize("outputs", ["default", "all", ("x",), ("u", "flags", "control/psi")])
def test_fused_loop_stores_what_is_asked(monkeypatch, outputs):
    kw = dict(estimator=build_filter(SC), decision=ThresholdDecision(), feedback="estimate", outputs=outputs)
    fast = simulate(SC, make_controller("ntsc_ftc", SC.arm), **kw)
    assert_same(fast, _block_by_block(monkeypatch, SC, make_controller("ntsc_ftc", SC.arm), **kw))


def test_fused_loop_without_estimator_or_decision_and_with_a_disturbance(monkeypatch):
    sc = SC.with_(disturbance=0.5)
    for kw in ({}, {"decision": ThresholdDecision()}, {"estimator": build_filter(sc), "feedback": "estimate"}):
        fast = simulate(sc, make_controller("ntsc_ftc", sc.arm), **kw)
        assert_same(fast, _block_by_block(monkeypatch, sc, make_controller("ntsc_ftc", sc.arm), **kw))


def test_fused_loop_stops_diverged_runs_as_the_loop_does(monkeypatch):
    sc = scenario(0.3, FAULTS, range(4))
    kw = dict(estimator=make_filter("a_aekf", Te=sc.Te, guard="off"), decision=ThresholdDecision(), feedback="estimate")
    fast = simulate(sc, make_controller("ntsc_ftc", sc.arm), **kw)
    assert fast.diverged.all()  # the unguarded filter diverges (ekf.py docstring), so the check below is not vacuous
    assert_same(fast, _block_by_block(monkeypatch, sc, make_controller("ntsc_ftc", sc.arm), **kw))


def test_fused_loop_batch_equals_runs_one_at_a_time():
    sc = scenario(0.3, FAULTS, range(40))
    kw = dict(decision=ThresholdDecision(), feedback="estimate")
    batch = simulate(sc, make_controller("ntsc_ftc", sc.arm), estimator=build_filter(sc), **kw)
    for i in (0, 17, 39):
        one = simulate(sc, make_controller("ntsc_ftc", sc.arm), estimator=build_filter(sc), seeds=[i], **kw)
        assert batch.x[i].tobytes() == one.x[0].tobytes() and batch.rho_hat[i].tobytes() == one.rho_hat[0].tobytes()


def test_fused_loop_leaves_the_filter_as_its_calls_do(monkeypatch):
    fast_f, slow_f = build_filter(SC), build_filter(SC)
    kw = dict(decision=ThresholdDecision(), feedback="estimate")
    simulate(SC, make_controller("ntsc_ftc", SC.arm), estimator=fast_f, **kw)
    _block_by_block(monkeypatch, SC, make_controller("ntsc_ftc", SC.arm), estimator=slow_f, **kw)
    assert fast_f.k == slow_f.k == SC.n_steps
    for name in ("x", "P", "Q", "R", "guard_r_count", "guard_q_count", "updates", "diverged_k"):
        assert getattr(fast_f, name).tobytes() == getattr(slow_f, name).tobytes(), name


@pytest.mark.parametrize("case", ["computed_torque", "true_fault", "sensor_dropouts", "estimator_extras", "own_sensor"])
def test_other_blocks_take_the_block_by_block_loop(monkeypatch, case):
    sc, ctrl, kw = SC, make_controller("ntsc_ftc", SC.arm), {}
    if case == "computed_torque":
        ctrl = ComputedTorque(SC.arm)
    elif case == "true_fault":
        ctrl = TrueFault(ctrl, SC.rho)
    elif case == "sensor_dropouts":
        sc = SC.with_(sensor=SensorConfig(dropout_probability=(0.1, 0.0)))
    elif case == "estimator_extras":
        kw = dict(estimator=build_filter(SC), outputs=("x", "estimator/p_diag"))
    else:
        from fdd_ftc.sensor import EncoderSensor
        kw = dict(sensor=EncoderSensor.from_scenario(SC))
    calls = _calls(monkeypatch)
    simulate(sc, ctrl, **kw)
    assert not calls


def test_the_kernels_max_and_min_are_numpys_on_ties_signed_zeros_and_nan():
    """_np_max/_np_min (the saturation and the ρ̂ clip in the compiled loop) against numpy.maximum/minimum, bit for
    bit: on a tie numpy returns its second argument, which shows as the sign of a zero."""
    from fdd_ftc.kernels import closed_loop as cl

    values = (-0.0, 0.0, -1.5, 2.0, np.inf, -np.inf, np.nan)
    for ours, theirs in ((cl._np_max, np.maximum), (cl._np_min, np.minimum)):
        ours = getattr(ours, "py_func", ours)
        for a in values:
            for b in values:
                got, want = np.float64(ours(a, b)), theirs(np.float64(a), np.float64(b))
                assert got.tobytes() == want.tobytes() or (np.isnan(got) and np.isnan(want)), (ours.__name__, a, b)


# --- the kernel called on its own: the divergence convention, the split, the thresholds, every gain ---------------

STOP, X, ESTIMATE, GAINS = -1, 11, 17, 24  # positions in closed_loop_chunk's arguments (its signature)
OUT_X, OUT_UA = 32, 35


EVERY_OUTPUT = ("x", "y", "u", "u_applied", "x_hat", "rho_hat", "flags", "control/psi", "control/rho_used")


def _first_chunk_args(monkeypatch, feedback):
    """Copies of the arguments of the compiled loop's first call (samples 0-255) in E5's NTSC-FTC + A-AEKF run of
    SC, as simulate passes them: the kernel works in place, so each test calls it on its own copy."""
    seen = []
    real = fused_kernel.closed_loop_chunk
    with monkeypatch.context() as m:
        m.setattr(fused_kernel, "closed_loop_chunk", lambda *a: (seen.append(copy.deepcopy(a)), real(*a))[1])
        simulate(SC, make_controller("ntsc_ftc", SC.arm), estimator=build_filter(SC), decision=ThresholdDecision(),
                 feedback=feedback, outputs=EVERY_OUTPUT)
    assert seen[0][0] == 0 and seen[0][1] > 10
    return list(seen[0])


@pytest.mark.parametrize("where, feedback", [
    ("x", "estimate"),  # the law sees x̂, so u, sat(u), x̂ and ρ̂ stay finite at k = 0: only x_0 is not
    ("u_applied", "estimate"),  # a NaN gain of run 1: its torque alone
    ("x_hat", "true"),  # the law sees x, so only x̂_0 is not finite
    ("rho_hat_1", "true"), ("rho_hat_2", "true"),  # not finite ρ̂: flagged, not used (ρ̃ = 0), so u stays finite
])
def test_the_compiled_loop_stops_a_run_at_the_first_sample_with_a_non_finite_quantity(monkeypatch, where, feedback):
    """The loop's divergence convention (module docstring): a run stops at the first k at which x_k, sat(u_k), x̂_k
    or ρ̂_k is not finite, each on its own, and a later non-finite sample does not move the stop."""
    args = _first_chunk_args(monkeypatch, feedback)
    ex = args[ESTIMATE][0]
    if where == "x":
        args[X][1, 0] = np.nan
    elif where == "u_applied":
        args[GAINS][0, 1, 0] = np.nan  # β of run 1: ψ and u are NaN, so is sat(u)
    elif where == "x_hat":
        ex[1, 0] = np.nan
    else:
        ex[1, 4 if where == "rho_hat_1" else 5] = np.nan
    fused_kernel.closed_loop_chunk(*args)
    stop = args[STOP]
    assert stop.tolist() == [-1, 0, -1]
    if where == "x":  # not finite to the chunk's end, and the stop stays at 0
        assert np.isnan(args[OUT_X][1, args[1] - 1]).any()
    elif where == "u_applied":
        assert np.isnan(args[OUT_UA][1, 0]).all() and np.isfinite(args[OUT_X][1, 0]).all()


def test_the_split_loop_stops_a_diverging_run_as_the_serial_one(monkeypatch):
    """closed_loop_split on 2 slices of 3 runs, one of them stopped at k = 0: every output and the stops are the
    serial kernel's."""
    serial = _first_chunk_args(monkeypatch, "estimate")
    serial[X][2, 0] = np.nan
    split = copy.deepcopy(serial)
    fused_kernel.closed_loop_chunk(*serial)
    fused_kernel.closed_loop_split(2, *split)
    assert serial[STOP].tolist() == split[STOP].tolist() == [-1, -1, 0]
    for i, (a, b) in enumerate(zip(serial, split)):
        if isinstance(a, np.ndarray):
            assert a.tobytes() == b.tobytes(), i


def test_fused_loop_flags_a_residual_equal_to_its_threshold_as_eq_20(monkeypatch):
    """Eq. 20 flags |ρ̂| > Th, so a residual equal to its threshold is not flagged. Without reconfiguration the
    flags do not act on the loop, so ρ̂ is the same for any thresholds and can be made to meet one exactly."""
    kw = dict(estimator=build_filter(SC), feedback="estimate")
    probe = simulate(SC, make_controller("ntsc", SC.arm), decision=ThresholdDecision(), **kw)
    r = np.abs(probe.rho_hat[0])
    k = [int(np.argsort(r[:, i])[len(r) // 2]) for i in range(2)]  # a median sample: residuals on both sides
    th = tuple(float(r[k[i], i]) for i in range(2))
    assert min(th) > 0
    kw = dict(kw, decision=ThresholdDecision(th))
    fast = simulate(SC, make_controller("ntsc", SC.arm), **kw)
    kw["estimator"] = build_filter(SC)
    assert_same(fast, _block_by_block(monkeypatch, SC, make_controller("ntsc", SC.arm), **kw))
    assert fast.rho_hat[0].tobytes() == probe.rho_hat[0].tobytes()
    for i in range(2):
        assert not fast.flags[0, k[i], i] and fast.flags[0, :, i].any() and not fast.flags[0, :, i].all()
        assert (fast.flags[0, :, i] == (r[:, i] > th[i])).all()


@pytest.mark.parametrize("law, gains", [
    ("smc", dict(smc=SMCGains(lam=3.0, k=7.0))),  # λ ≠ k: the defaults are equal (5, 5)
    ("smc_ftc", dict(smc=SMCGains(lam=3.0, k=7.0))),
    ("ntsc", dict(ntsc=NTSCGains(dm=0.4, phi=0.05))),  # the robustness term on (D15): every NTSC gain is read
    ("ntsc_ftc", dict(ntsc=NTSCGains(dm=0.4, phi=0.05))),
])
def test_fused_loop_equals_block_by_block_with_every_gain_of_the_law_in_use(monkeypatch, law, gains):
    kw = dict(estimator=build_filter(SC), decision=ThresholdDecision(), feedback="estimate")
    fast = simulate(SC, make_controller(law, SC.arm, **gains), **kw)
    kw["estimator"] = build_filter(SC)
    assert_same(fast, _block_by_block(monkeypatch, SC, make_controller(law, SC.arm, **gains), **kw))
