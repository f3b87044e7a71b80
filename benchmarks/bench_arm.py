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
