"""Arm dynamics through pinocchio (issue 13), UR5: per-call cost of PinocchioArm's batched methods against
the bare pinocchio calls they make (peer: the same loop over runs calling ``pin.aba`` etc. directly), so the
ratio is the wrapper's overhead (1.0 = none); a batched RK4 step against its four bare ABA sweeps, and the
augmented Euler-map Jacobian (the A-AEKF's model, 18 states) against its bare ABA-derivatives sweep.
``extra_info["ours_us"]`` is the time per run (per call of pinocchio for the primitives)."""

import numpy as np
import pytest
from harness import compare

from fdd_ftc.arm import EulerModel, load
from fdd_ftc.arm.integrate import rk4_step


@pytest.fixture(scope="module")
def ur5():
    return load("ur5")


def _sample(B, n=6):
    rng = np.random.default_rng(0)
    return rng.uniform(-3, 3, (B, n)), rng.uniform(-2, 2, (B, n)), rng.normal(size=(B, n)) * 20


def _bare(ur5, fn_name, B):
    import pinocchio as pin

    fn, m, d = getattr(pin, fn_name), ur5.model, ur5.model.createData()
    q, v, t = _sample(B)

    def run():
        for i in range(B):
            fn(m, d, q[i], v[i], t[i])

    return run


@pytest.mark.parametrize("method, pin_fn", [("forward_dynamics", "aba"), ("inverse_dynamics", "rnea"),
                                            ("forward_dynamics_derivatives", "computeABADerivatives")])
def test_ur5_primitives_batch100(benchmark, ur5, method, pin_fn):
    q, v, t = _sample(100)
    ours = getattr(ur5, method)
    compare(benchmark, f"arm_ur5_{pin_fn}_batch100", lambda: ours(q, v, t), _bare(ur5, pin_fn, 100), per=100,
            peer_per=100)


@pytest.mark.parametrize("B", [1, 100])
def test_ur5_rk4_step(benchmark, ur5, B):
    q, v, t = _sample(B)
    x = np.concatenate([q, v], 1)
    aba = _bare(ur5, "aba", B)

    def four_aba_sweeps():
        for _ in range(4):
            aba()

    compare(benchmark, f"arm_ur5_rk4_batch{B}", lambda: rk4_step(ur5, x, t, 0.0, 1e-3), four_aba_sweeps, per=B,
            peer_per=B)


def test_ur5_augmented_euler_map_batch100(benchmark, ur5):
    q, v, t = _sample(100)
    X = np.concatenate([q, v, np.full((100, 6), 0.1)], 1)
    model = EulerModel(ur5, 1e-3, augmented=True)
    compare(benchmark, "arm_ur5_euler_map_augmented_batch100", lambda: model.predict(X, t),
            _bare(ur5, "computeABADerivatives", 100), per=100, peer_per=100)


# -- stage B: the UR5 filter step and closed loop (issue 13) ------------------------------------------------


@pytest.mark.parametrize("B", [1, 100])
def test_ur5_a_aekf_step(benchmark, ur5, B):
    """One A-AEKF step on the UR5 (18 states, 6 encoders; pinocchio's derivatives, the compiled filter
    `kernels.ekf_step.ekf_step_arm`) per run, vs filterpy's bare EKF step of the same size (18 states, 6
    measurements, linear F and H). The filter steps through E8's fault-free record (computed torque, 0.2 s),
    restarting at its end: constant random inputs drive the state far out (|θ̂| ~ 1e10 after 1000 steps),
    where pinocchio's sin/cos alone take 10x longer and the time depends on how long the timer ran."""
    from harness import filterpy_bare_step

    from fdd_ftc.control.computed_torque import ComputedTorque
    from fdd_ftc.estimation.ekf import FilterConfig
    from fdd_ftc.experiments.e8_ur5 import e8_scenario
    from fdd_ftc.loop import simulate

    rec = simulate(e8_scenario(2.0, range(B), faults=False).with_(horizon=0.2), ComputedTorque(arm=ur5))
    u, y, N = np.ascontiguousarray(rec.u_applied), np.ascontiguousarray(rec.y), rec.t.size
    filt = FilterConfig(name="a_aekf", arm=ur5, Q0=1e-20, R0=1e-20).build()
    filt.reset(B)
    at = [0]

    def step():
        k = at[0]
        if k == N - 1:
            filt.reset(B)
            k = 0
        filt.step(u[:, k], y[:, k + 1])
        at[0] = k + 1

    compare(benchmark, f"ur5_a_aekf_step_batch{B}", step, filterpy_bare_step(18, 6), per=B)


@pytest.mark.parametrize("B", [1, 100])
def test_ur5_closed_loop_step(benchmark, ur5, B):
    """E8's closed loop per run-step (encoders, A-AEKF, decision, NTSC-FTC, RK4 over PinocchioArm; 20 steps),
    vs the bare pinocchio calls one run-step makes (4 ABA for RK4, ABA derivatives for the filter's Jacobian,
    RNEA for the law): the ratio is the share of the time pinocchio itself takes."""
    import pinocchio as pin

    from fdd_ftc.arm_scenario import ArmScenario
    from fdd_ftc.control.ftc import FaultTolerant
    from fdd_ftc.control.ntsc import NTSC
    from fdd_ftc.estimation.decision import ThresholdDecision
    from fdd_ftc.estimation.ekf import FilterConfig
    from fdd_ftc.experiments.e8_ur5 import e8_scenario
    from fdd_ftc.loop import simulate

    steps = 20
    sc = e8_scenario(1.0, range(B)).with_(horizon=steps * 1e-3)
    assert isinstance(sc, ArmScenario)

    def ours():
        est = FilterConfig(name="a_aekf", arm=ur5, Q0=1e-20, R0=1e-20).build()
        simulate(sc, FaultTolerant(NTSC(arm=ur5)), estimator=est, decision=ThresholdDecision((0.1,) * 6, n_actuators=6),
                 feedback="estimate")

    m, d = ur5.model, ur5.model.createData()
    q, v, t = _sample(B)

    def bare():
        for _ in range(steps + 1):
            for i in range(B):
                for _ in range(4):
                    pin.aba(m, d, q[i], v[i], t[i])
                pin.computeABADerivatives(m, d, q[i], v[i], t[i])
                pin.rnea(m, d, q[i], v[i], t[i])

    compare(benchmark, f"ur5_closed_loop_batch{B}", ours, bare, per=B * (steps + 1), peer_per=B * (steps + 1), rounds=3)
