"""simulate's compiled fast path (`fdd_ftc.kernels.closed_loop`): the same numbers as the block-by-block loop,
bit for bit, for every block set it covers, and taken only for those."""

import numpy as np
import pytest

import fdd_ftc.kernels.closed_loop as fused_kernel
import fdd_ftc.loop as loop
from fdd_ftc import simulate
from fdd_ftc.control import ComputedTorque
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
