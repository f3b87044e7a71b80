"""The compiled filter step on an n-joint arm (`fdd_ftc.kernels.ekf_step.ekf_step_arm`, issue 13) against
the numpy definition (`AdaptiveEKF.step_reference` over `fdd_ftc.arm.euler_model.EulerModel`).

- UR5 (18 states, 6 encoders; pinocchio's derivatives): step by step from the same state, every filter kind
  and reading of the Eq. 15 guard, with dropouts, to round-off.
- The analytic 2-DoF arm through the n-joint path agrees with the paper's 2-DoF kernel (`ekf_steps`) to
  round-off: one per-sample update (`_sample`) serves both.
- The m x m inverse of the innovation covariance (Cholesky for m > 2) against numpy's.
- Batch = each run alone; a singular S gives NaN and a divergence mark, not an exception.
"""

import numpy as np
import pytest

from fdd_ftc import kernels
from fdd_ftc.arm import AnalyticArm, load
from fdd_ftc.estimation.ekf import FilterConfig
from fdd_ftc.kernels.ekf_step import _spd_inverse
from fdd_ftc.params import ArmParams
from stepwise_filters import compare_stepwise

pytestmark = pytest.mark.skipif(not kernels.ENABLED, reason="FDD_FTC_NO_NUMBA=1: no compiled path to compare")

B, STEPS = 3, 80


@pytest.fixture(scope="module")
def ur5():
    return load("ur5")


def _inputs(n, seed=0, steps=STEPS, batch=B):
    """Torques about a constant and noisy slow joint angles, (steps, batch, n) each; a dropout every 17th
    sample in run 1."""
    rng = np.random.default_rng(seed)
    t = np.arange(steps)[:, None, None] * 1e-3
    u = 5.0 * np.sin(2 * np.pi * t + rng.uniform(0, 1, (1, batch, n))) + 10.0
    y = 0.3 * np.sin(np.pi * t + rng.uniform(0, 1, (1, batch, n))) + 0.01 * rng.standard_normal((steps, batch, n))
    if batch > 1:
        y[5::17, 1, n // 2] = np.nan
    return u, y


CASES = [("ekf", "printed", "full"), ("aekf", "printed", "full"), ("a_ekf", "printed", "full"),
         ("a_aekf", "printed", "full"), ("a_aekf", "biased", "full"), ("a_aekf", "eig_clip", "full"),
         ("a_aekf", "forgetting_max", "diagonal"), ("a_aekf", "printed", "velocity"), ("a_ekf", "off", "full")]


@pytest.mark.parametrize("name,guard,q_shape", CASES)
def test_ur5_compiled_step_matches_numpy_reference(ur5, name, guard, q_shape):
    u, y = _inputs(6)
    cfg = FilterConfig(name=name, arm=ur5, Q0=1e-6, R0=1e-4, guard=guard, q_shape=q_shape)
    fast, ref = cfg.build(), cfg.build()
    assert fast._kernel is not None and fast._kernel["arm"] is ur5  # the compiled n-joint path is the one tested
    guarded = compare_stepwise(fast, ref, u, y)
    if name.startswith("a_") and guard != "off":
        assert guarded > 0, "the guard never fired: the comparison did not exercise it"
    if guard != "off":  # the dropouts of run 1 were filtered (predict only), not lost to a divergence
        assert fast.diverged_k[1] < 0 and fast.updates[1] == STEPS - np.isnan(y[:, 1]).any(axis=1).sum()


@pytest.mark.parametrize("name", ["ekf", "a_ekf", "aekf", "a_aekf"])
def test_analytic_arm_through_the_n_joint_kernel_equals_the_2dof_kernel(name):
    """Same filter, two compiled paths: ``ekf_steps`` on the paper's arm model and ``ekf_step_arm`` on
    `AnalyticArm` (its derivatives computed in numpy). Over the whole record (no resync), to round-off."""
    u, y = _inputs(2, seed=3, steps=200, batch=4)
    settings = dict(name=name, Q0=1e-6, R0=1e-4)
    two = FilterConfig(**settings).build()
    arm = FilterConfig(arm=AnalyticArm(ArmParams()), **settings).build()
    assert two._kernel["arm"] is None and arm._kernel["arm"] is not None
    ra, rb = two.run(np.swapaxes(u, 0, 1), np.swapaxes(y, 0, 1)), arm.run(np.swapaxes(u, 0, 1), np.swapaxes(y, 0, 1))
    assert np.array_equal(np.isnan(ra), np.isnan(rb))
    fin = ~np.isnan(ra)
    np.testing.assert_allclose(rb[fin], ra[fin], rtol=1e-9, atol=1e-12)
    for attr in ("guard_r_count", "guard_q_count", "updates", "diverged_k"):
        np.testing.assert_array_equal(getattr(arm, attr), getattr(two, attr), err_msg=attr)


@pytest.mark.parametrize("m", [1, 2, 3, 6])
def test_innovation_covariance_inverse_matches_numpy(m):
    rng = np.random.default_rng(m)
    A = rng.normal(size=(m, m))
    S = A @ A.T + 0.1 * np.eye(m)
    Si, L = np.empty((m, m)), np.empty((m, m))
    _spd_inverse(S, Si, L)
    np.testing.assert_allclose(Si, np.linalg.inv(S), rtol=1e-10, atol=1e-12 * np.abs(np.linalg.inv(S)).max())
    assert np.array_equal(Si, Si.T)


def test_ur5_batch_equals_each_run_alone(ur5):
    u, y = _inputs(6, seed=5, steps=30)
    cfg = FilterConfig(name="a_aekf", arm=ur5, Q0=1e-6, R0=1e-4)
    f = cfg.build()
    rows = f.run(np.swapaxes(u, 0, 1), np.swapaxes(y, 0, 1))
    for b in range(B):
        alone = cfg.build().run(np.swapaxes(u, 0, 1)[b:b + 1], np.swapaxes(y, 0, 1)[b:b + 1])
        np.testing.assert_array_equal(rows[b:b + 1], alone)


def test_ur5_singular_innovation_covariance_gives_nan_and_a_divergence_mark(ur5):
    u, y = _inputs(6, seed=6, steps=2)
    fast, ref = (FilterConfig(name="a_aekf", arm=ur5).build() for _ in range(2))
    for f in (fast, ref):
        f.reset(B)
        f.P = np.zeros_like(f.P)
        f.Q = np.zeros_like(f.Q)
        f.R = np.zeros_like(f.R)
    fast.step(u[0], y[0])
    with np.errstate(all="ignore"):
        ref.step_reference(u[0], y[0])
    assert not np.isfinite(fast.x).any()
    np.testing.assert_array_equal(fast.diverged_k, ref.diverged_k)
    np.testing.assert_array_equal(fast.diverged_k, np.ones(B, dtype=np.int64))
