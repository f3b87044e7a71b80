"""The generic n-joint blocks (issue 13, stage B): controllers, filters, decision, faults, scenario and the
closed loop over any `ArmModel`.

- With the analytic 2-DoF arm as the ArmModel, the generic path gives the 2-DoF path's numbers to round-off
  (controllers, the whole closed loop with the A-AEKF, decision and NTSC-FTC in it).
- A batch of seeds gives each seed's numbers alone (UR5, with the filter in the loop).
- Scenarios of n joints from TOML (``[arm] robot`` or ``urdf``), clear errors for bad input.
- E8 runs (a shortened quick profile) and writes its tables, claims and recording.
"""

import math

import numpy as np
import pytest

from fdd_ftc.arm import AnalyticArm
from fdd_ftc.arm_scenario import ArmScenario, load_arm
from fdd_ftc.control.computed_torque import ComputedTorque
from fdd_ftc.control.ftc import FaultTolerant, TrueFault
from fdd_ftc.control.ntsc import NTSC
from fdd_ftc.control.smc import SMC
from fdd_ftc.errors import ConfigError
from fdd_ftc.estimation.decision import ThresholdDecision, threshold_flags
from fdd_ftc.estimation.ekf import FilterConfig
from fdd_ftc.loop import simulate
from fdd_ftc.params import ArmParams
from fdd_ftc.reference import Reference
from fdd_ftc.scenario import Fault, NoiseSchedule, NoiseSegment, Scenario

P = ArmParams()


@pytest.fixture(scope="module")
def ur5():
    return load_arm("ur5", None)


def _ur5_scenario(horizon=0.05, seeds=(0,), faults=()):
    ref = Reference(amplitude=(0.5,) * 6, omega=(0.5, 0.6, 0.7, 0.8, 0.9, 1.0), phase=(0.0,) * 6,
                    offset=(0.0, -math.pi / 2, 0.0, -math.pi / 2, 0.0, 0.0))
    return ArmScenario(robot="ur5", horizon=horizon, reference=ref, Q=1e-7, R=1e-3, seeds=seeds, faults=faults)


def test_generic_laws_on_the_analytic_arm_give_the_2dof_torques():
    rng = np.random.default_rng(3)
    x = rng.uniform(-2, 2, (50, 4))
    ref = Reference().sample(0.7)
    arm = AnalyticArm(P)
    for law, generic in ((NTSC(P), NTSC(P, arm=arm)), (SMC(P), SMC(P, arm=arm)), (ComputedTorque(P), ComputedTorque(P, arm=arm))):
        law.reset(50)
        generic.reset(50)
        a, b = law(0.7, x, ref), generic(0.7, x, ref)
        np.testing.assert_allclose(b.u, a.u, rtol=1e-12, atol=1e-10)
        for k in a.extras:
            np.testing.assert_allclose(b.extras[k], a.extras[k], rtol=1e-12, atol=1e-12)


def _paired_2dof(horizon=0.4, seeds=(0, 1)):
    """The same 2-DoF run as a `Scenario` and as an `ArmScenario` over the analytic arm."""
    faults = (Fault(1, 0.7, 0.2), Fault(2, 0.4, 0.1, 0.3, kind="interval"))
    sc = Scenario(horizon=horizon, faults=faults, noise=NoiseSchedule((NoiseSegment(0.0, Q=1e-7, R=1e-3),)), seeds=seeds)
    asc = ArmScenario(arm_model=AnalyticArm(P), horizon=horizon, reference=sc.reference, x0=sc.x0, x_hat0=sc.x_hat0,
                      faults=faults, Q=1e-7, R=1e-3, u_max=200.0, seeds=seeds)
    return sc, asc


def test_generic_closed_loop_on_the_analytic_arm_equals_the_2dof_loop():
    sc, asc = _paired_2dof()
    th = (0.05, 0.06)

    def blocks(arm):
        est = FilterConfig(name="a_aekf", arm=arm, Q0=1e-20, R0=1e-20).build()
        return FaultTolerant(NTSC(P, arm=arm)), est, ThresholdDecision(th)

    c, e, d = blocks(None)
    ref = simulate(sc, c, estimator=e, decision=d, feedback="estimate")
    c, e, d = blocks(asc.arm)
    gen = simulate(asc, c, estimator=e, decision=d, feedback="estimate")
    np.testing.assert_array_equal(gen.y[:, 0], ref.y[:, 0])  # the same noise streams
    np.testing.assert_allclose(gen.x, ref.x, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(gen.x_hat, ref.x_hat, rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(gen.rho_hat, ref.rho_hat, rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(gen.u_applied, ref.u_applied, rtol=1e-7, atol=1e-7)
    np.testing.assert_array_equal(gen.flags, ref.flags)
    np.testing.assert_array_equal(gen.rho, ref.rho)


def test_ideal_fault_knowledge_on_n_joints(ur5):
    sc = _ur5_scenario(faults=(Fault(2, 0.5, 0.0, n_actuators=6),))
    c = TrueFault(FaultTolerant(NTSC(arm=ur5)), sc.rho)
    c.reset(2)
    x = np.tile(np.array(sc.x0), (2, 1))
    out = c(0.0, x, sc.reference.sample(0.0))
    nominal = NTSC(arm=ur5)(0.0, x, sc.reference.sample(0.0)).u
    expect = nominal.copy()
    expect[:, 1] /= 0.5  # Eq. 29: u_i / (1 − ρ_i) on the faulty actuator only
    np.testing.assert_allclose(out.u, expect, rtol=1e-14)
    from fdd_ftc.control.ftc import make_controller

    built = make_controller("ntsc_ftc", arm=ur5)
    built.reset(2)
    np.testing.assert_array_equal(built(0.0, x, sc.reference.sample(0.0), np.full((2, 6), 0.5), np.ones((2, 6), bool)).u,
                                  nominal / 0.5)


def test_ur5_batch_equals_each_seed_alone(ur5):
    sc = _ur5_scenario(horizon=0.03, seeds=(0, 1, 2), faults=(Fault(2, 0.7, 0.01, n_actuators=6),))

    def run(seeds):
        est = FilterConfig(name="a_aekf", arm=ur5).build()
        return simulate(sc, FaultTolerant(NTSC(arm=ur5)), estimator=est,
                            decision=ThresholdDecision((0.1,) * 6, n_actuators=6), feedback="estimate", seeds=seeds)

    batch = run((0, 1, 2))
    for i, s in enumerate((0, 1, 2)):
        one = run((s,))
        for name in ("x", "y", "u_applied", "x_hat", "rho_hat", "flags"):
            np.testing.assert_allclose(getattr(batch, name)[i], getattr(one, name)[0], rtol=1e-12, atol=1e-12, err_msg=name)


def test_plant_saturates_per_joint_at_the_urdf_limits(ur5):
    sc = _ur5_scenario()
    np.testing.assert_array_equal(sc.tau_max, [150, 150, 150, 28, 28, 28])
    u = np.full((1, 6), 1e3)
    np.testing.assert_array_equal(sc.plant().saturate(u)[0], sc.tau_max)
    assert np.all(np.isinf(sc.with_(u_max=None).tau_max))


def test_divergence_is_reported_when_and_which_run(ur5):
    sc = _ur5_scenario(horizon=0.02, seeds=(0, 1))

    class Blowup:
        def reset(self, batch):
            pass

        def __call__(self, t, x, ref, rho_hat=None, flags=None):
            from fdd_ftc.blocks import ControlOutput

            u = np.zeros(x.shape[:-1] + (6,))
            if t >= 0.01:
                u[1] = np.nan  # run 1 from t = 0.01 s
            return ControlOutput(u=u)

    res = simulate(sc, Blowup())
    assert res.diverged_at[0] == np.inf and res.diverged_at[1] == pytest.approx(0.01)
    assert np.isnan(res.x[1, 12:]).all() and np.isfinite(res.x[0]).all()


def test_n_joint_toml_scenarios(tmp_path):
    from fdd_ftc.arm.pinocchio_arm import robot_urdf

    (tmp_path / "ur5.toml").write_text(
        'name = "u"\nhorizon = 0.01\nQ = 1e-7\nR = [1e-3, 1e-3, 1e-3, 1e-4, 1e-4, 1e-4]\nseeds = 2\n'
        '[arm]\nrobot = "ur5"\n[reference]\namplitude = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]\nomega = [1, 2, 3, 4, 5, 6]\n'
        '[[faults]]\nactuator = 6\nmagnitude = 0.5\nstart = 0.005\n')
    sc = ArmScenario.from_toml(tmp_path / "ur5.toml")
    assert sc.n == 6 and sc.seeds == (0, 1) and sc.reference.omega[5] == 6.0 and sc.R[3] == 1e-4
    np.testing.assert_array_equal(sc.rho([0.0, 0.005])[:, 5], [0.0, 0.5])
    (tmp_path / "dp.toml").write_text(f'horizon = 0.01\nu_max = false\n[arm]\nurdf = "{robot_urdf("double_pendulum")}"\n')
    dp = ArmScenario.from_toml(tmp_path / "dp.toml")
    assert dp.n == 2 and np.all(np.isinf(dp.tau_max))
    bad = {
        'horizon = 0.01\n[arm]\nrobot = "ur5"\n[[faults]]\nactuator = 7\nmagnitude = 0.5\n': "faults[0].actuator",
        'horizon = 0.01\n[arm]\nrobot = "ur5"\n[reference]\namplitude = [1, 2]\n': "reference.omega",
        'horizon = 0.01\n[arm]\nrobot = "ur5"\nurdf = "x.urdf"\n': "arm",
        'horizon = 0.01\n[arm]\nrobot = "nope"\n': "arm.robot",
        'horizon = 0.01\nQ = -1\n': "Q",
        'horizon = 0.01\nspeed = 1\n': "speed",
    }
    for text, field in bad.items():
        (tmp_path / "bad.toml").write_text(text)
        with pytest.raises(ConfigError) as err:
            ArmScenario.from_toml(tmp_path / "bad.toml")
        assert err.value.field == field, (text, err.value)


def test_n_actuator_faults_thresholds_and_references():
    assert Fault(5, 0.3, n_actuators=6).actuator == 5
    with pytest.raises(ConfigError, match="1 or 2"):
        Fault(3, 0.3)  # the paper's arm keeps its message
    with pytest.raises(ConfigError, match="faults\\[0\\].actuator"):
        Scenario(faults=(Fault(3, 0.3, n_actuators=6),))  # a 6-joint fault on the 2-DoF scenario
    np.testing.assert_array_equal(ThresholdDecision((0.1, 0.2, 0.3), n_actuators=3)(np.array([[0.2, 0.2, 0.2]])),
                                  [[True, False, False]])
    np.testing.assert_array_equal(threshold_flags(np.array([[0.2, np.nan, 0.0]]), (0.1, 0.1, 0.1)), [[True, True, False]])
    with pytest.raises(ConfigError, match="3 finite numbers"):
        ThresholdDecision((0.1, 0.2), n_actuators=3)
    r = Reference(amplitude=(1.0, 2.0, 3.0), omega=(1.0, 1.0, 2.0), phase=(0.0,) * 3, offset=(0.0, 0.0, 1.0))
    th, dth, ddth = r.sample(np.array([0.0, 0.5]))
    assert r.n == 3 and th.shape == (2, 3)
    np.testing.assert_allclose(ddth, -np.array([1.0, 1.0, 4.0]) * (th - np.array([0.0, 0.0, 1.0])), rtol=1e-14)


def test_e8_quick_runs_and_writes_its_tables_claims_and_recording(tmp_path, monkeypatch):
    from fdd_ftc.claims import VERDICTS
    from fdd_ftc.experiments import e8_ur5
    from fdd_ftc.experiments.registry import RunContext
    from fdd_ftc.experiments.runner import run_experiment
    from fdd_ftc.recording import recorded_entities

    monkeypatch.setitem(e8_ur5.PROFILES, "quick", dict(horizon=0.4, seeds=1, cal_seeds=1))  # the profile's shape, shorter
    result, written, _ = run_experiment("e8", RunContext(profile="quick", out_dir=tmp_path))
    names = {p.name for p in written}
    for stem in ("e8_setup", "e8_estimation", "e8_fdd", "e8_control", "e8_ftc"):
        assert f"{stem}.csv" in names and f"{stem}.md" in names
    assert "e8_ur5.png" in names  # the E8 figure (fdd_ftc.figures.arm_fdd_ftc)
    ids = {c.id for c in result.claims}
    assert {"e8-estimation", "e8-fdd", "e8-ntsc-vs-smc", "e8-close-to-ideal", "e8-generalises"} <= ids
    assert all(c.verdict in VERDICTS for c in result.claims)
    whole = next(c for c in result.claims if c.id == "e8-generalises")
    parts = [c for c in result.claims if c.id != "e8-generalises"]
    assert whole.reproduced == all(c.reproduced for c in parts)
    assert "e8" in (tmp_path / "claims.md").read_text()
    entities = recorded_entities(tmp_path / "rrd/e8.rrd")
    assert {"arm/ntsc_ftc", "arm/reference", "fdd/a_aekf/rho_hat2", "fault/true/rho3"} <= entities


def test_cli_simulates_an_n_joint_scenario_file(tmp_path, fdd_ftc_cli, rerun_cli):
    from fdd_ftc.recording import recorded_entities

    (tmp_path / "ur5.toml").write_text(
        'horizon = 0.05\nQ = 1e-7\nR = 1e-3\nseeds = 2\n[arm]\nrobot = "ur5"\n'
        '[reference]\namplitude = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5]\nomega = [0.5, 0.6, 0.7, 0.8, 0.9, 1.0]\n')
    out = tmp_path / "ur5.rrd"
    done = fdd_ftc_cli("simulate", tmp_path / "ur5.toml", "--out", out, "--seeds", "1")
    assert done.returncode == 0, done.stderr
    assert rerun_cli("rrd", "verify", out).returncode == 0
    assert {"arm/computed_torque", "arm/reference", "truth/theta6", "tracking/computed_torque/e6", "fault/true/rho6"} <= recorded_entities(out)
    (tmp_path / "bad.toml").write_text('horizon = 0.05\n[arm]\nrobot = "ur5"\n[[faults]]\nactuator = 9\nmagnitude = 0.5\n')
    bad = fdd_ftc_cli("simulate", tmp_path / "bad.toml", "--out", tmp_path / "bad.rrd")
    assert bad.returncode != 0 and "faults[0].actuator" in bad.stderr and "Traceback" not in bad.stderr


def test_compiled_positive_definite_test_gives_the_reference_pivots_verdicts():
    """`is_positive_definite` (compiled, what the generic filters call every sample) against its numpy
    definition: random PD, indefinite, NaN and numerically singular (the A-AEKF's R̂0 = 1e-20 case) batches."""
    from fdd_ftc.estimation.linalg import is_positive_definite, is_positive_definite_reference

    rng = np.random.default_rng(0)
    seen = set()
    for k in (3, 6, 18):
        for trial in range(60):
            L = rng.normal(size=(9, k, k))
            A = L @ L.transpose(0, 2, 1)
            if trial % 2:
                A[:, 0, 0] -= rng.uniform(0, 1.5, 9) * A[:, 0, 0]  # some indefinite
            if trial % 5 == 0:
                A[1] = np.nan
            if trial % 7 == 0:
                v = rng.normal(size=(9, k, 1))
                A = v @ v.transpose(0, 2, 1) + 1e-20 * np.eye(k)  # rank one + round-off
            for tol in (0.0, 1e-12):
                got = is_positive_definite(A, tol)
                np.testing.assert_array_equal(got, is_positive_definite_reference(A, tol))
                seen.update(got.tolist())
    assert seen == {True, False}


def test_one_loop_stores_what_is_asked_on_n_joints(ur5):
    """`simulate` runs an ArmScenario through the same loop as the 2-DoF arm: ``outputs`` selects the arrays
    (n or 2n wide), an output not asked for is an error when read, and an impossible batch is refused up front."""
    from fdd_ftc.loop import OutputNotStoredError

    sc = _ur5_scenario(horizon=0.01, seeds=(3, 4))
    res = simulate(sc, NTSC(arm=ur5), outputs=("x", "u", "u_applied"))
    assert res.x.shape == (2, 11, 12) and res.u.shape == res.u_applied.shape == (2, 11, 6)
    np.testing.assert_array_equal(res.u_applied, np.clip(res.u, -sc.tau_max, sc.tau_max))  # D5 per joint
    assert res.error.shape == (2, 11, 6)
    with pytest.raises(OutputNotStoredError, match="y"):
        res.y
    with pytest.raises(ConfigError, match="seeds"):
        simulate(sc.with_(horizon=10.0), NTSC(arm=ur5), seeds=range(10**7))
