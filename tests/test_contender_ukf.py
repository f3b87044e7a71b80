"""Issue 16: the shipped UKF contender (filterpy's UnscentedKalmanFilter) against the EKF where they must agree."""

import numpy as np
import pytest

from fdd_ftc.contenders import EstimationProblem
from fdd_ftc.contenders.ukf import UKFContender, psd_sqrt, run_ukf
from fdd_ftc.estimation.filterpy_baseline import run_filterpy_ekf
from fdd_ftc.estimation.models import ArmEulerModel, LinearModel
from fdd_ftc.estimation.run import run_filter
from fdd_ftc.params import ArmParams
from fdd_ftc.plant import gravity_vector

TE = 1e-3


def test_on_a_linear_model_the_ukf_is_the_kalman_filter():
    """Sigma points propagate a Gaussian exactly through a linear map: UKF = KF (filterpy's EKF here) to round-off."""
    rng = np.random.default_rng(0)
    A = np.array([[1, 0, TE, 0], [0, 1, 0, TE], [0, 0, 1, 0], [0, 0, 0.999, 1]])
    G = np.array([[0, 0], [0, 0], [TE, 0], [0, TE]])
    model, N = LinearModel(A=A, G=G), 500
    u = rng.normal(size=(2, N, 2))
    x = np.zeros((2, N, 4))
    x[:, 0] = [0.1, -0.1, 0.2, 0.0]
    for k in range(N - 1):
        x[:, k + 1] = x[:, k] @ A.T + u[:, k] @ G.T
        x[:, k + 1, 2:] += 1e-3 * rng.normal(size=(2, 2))
    y = x[:, :, :2] + 1e-2 * rng.normal(size=(2, N, 2))
    Q, R = [1e-8, 1e-8, 1e-6, 1e-6], 1e-4
    xu = run_ukf(model, u, y, Q=Q, R=R, P0=1.0)
    xe, _ = run_filterpy_ekf(model, u, y, x0=np.zeros(4), P0=1.0, Q=Q, R=R)
    np.testing.assert_allclose(xu, xe, rtol=0, atol=1e-8)
    y[0, 100:110] = np.nan  # dropouts: predict only (filterpy's EKF has no dropouts; the project's EKF does)
    xd = run_ukf(model, u, y, Q=Q, R=R, P0=1.0)
    assert np.all(np.isfinite(xd)) and np.array_equal(xd[:, :100], xu[:, :100]) and not np.array_equal(xd[0, 100:], xu[0, 100:])


def test_agrees_with_the_ekf_in_the_linear_limit_of_the_arm():
    """Small angles (gravity compensated, |θ| <= 0.011 rad) and tiny noise, P0 = 1e-4: the estimate stays where the
    arm is linear to first order. Tolerance: 1e-8 rad on angles, 1e-5 rad/s on velocities, and below a tenth of
    the EKF's own largest error after 0.2 s (measured: 3e-10 rad and 1e-6 rad/s, against errors of 4e-6 / 4e-5)."""
    rng = np.random.default_rng(1)
    model, p, N = ArmEulerModel(Te=TE), ArmParams(), 2000
    x = np.zeros((2, N, 4))
    x[:, 0] = [0.01, -0.01, 0.0, 0.0]
    u = np.zeros((2, N, 2))
    for k in range(N - 1):
        u[:, k] = gravity_vector(x[:, k, :2], p) + 1e-3 * rng.normal(size=(2, 2))
        x[:, k + 1] = model.predict(x[:, k], u[:, k])[0]
        x[:, k + 1, 2:] += 1e-6 * rng.normal(size=(2, 2))
    y = x[:, :, :2] + 1e-5 * rng.normal(size=(2, N, 2))
    assert np.abs(x[..., :2]).max() < 0.011  # the premise: small angles
    Q, R = [1e-14, 1e-14, 1e-12, 1e-12], 1e-10
    xu = run_ukf(model, u, y, Q=Q, R=R, P0=1e-4)
    xe = run_filter("ekf", u, y, Te=TE, Q0=Q, R0=R, P0=1e-4).x_hat
    diff = np.abs(xu - xe).max(axis=(0, 1))
    assert diff[:2].max() < 1e-8 and diff[2:].max() < 1e-5
    ekf_err = np.abs(xe - x)[:, 200:].max(axis=(0, 1))
    assert np.all(diff < 0.1 * ekf_err)


def test_psd_sqrt_is_a_square_root_and_survives_round_off():
    rng = np.random.default_rng(2)
    M = rng.normal(size=(6, 6))
    A = M @ M.T
    U = psd_sqrt(A)
    np.testing.assert_allclose(U.T @ U, A, atol=1e-12)
    tiny = np.diag([1.0, -1e-18, 1.0])  # indefinite by round-off, as P becomes under Q̂ = R̂ = 1e-20
    with pytest.raises(np.linalg.LinAlgError):
        np.linalg.cholesky(tiny)
    U = psd_sqrt(tiny)
    np.testing.assert_allclose(U.T @ U, tiny, atol=1e-17)


def test_contender_splits_runs_without_changing_them():
    """The runs are independent: two processes give the numbers one gives (and the augmented model returns ρ̂)."""
    rng = np.random.default_rng(3)
    N, t = 60, np.arange(60) * TE
    u, y = rng.normal(size=(3, N, 2)), 0.01 * rng.normal(size=(3, N, 2))
    one = UKFContender().estimate(EstimationProblem(u, y, t, TE, fault=True, jobs=1))
    two = UKFContender().estimate(EstimationProblem(u, y, t, TE, fault=True, jobs=2))
    assert one.shape == (3, N, 6)
    np.testing.assert_array_equal(one, two)
