"""The filterpy EKF baseline (fdd_ftc.estimation.filterpy_baseline, D9) on tiny inputs (issue 17, survivors of
`make mutants`): a linear model run through it equals filterpy's own ExtendedKalmanFilter driven step by step
by hand (F = A, B = G, its linear prediction), the arm model equals the EKF equations written out in numpy, the
defaults (P0 = I, Q = R = 1e-20 I) are the documented ones, integer inputs are read as numbers, and a bad
covariance is refused naming its field.
"""

import numpy as np
import pytest
from filterpy.kalman import ExtendedKalmanFilter

from fdd_ftc.errors import ConfigError
from fdd_ftc.estimation import ArmEulerModel
from fdd_ftc.estimation.filterpy_baseline import ModelEKF, run_filterpy_ekf
from fdd_ftc.estimation.models import LinearModel

A = np.array([[1.0, 0.0, 0.1, 0.0], [0.0, 1.0, 0.0, 0.1], [-0.2, 0.0, 0.9, 0.05], [0.0, -0.1, 0.0, 0.95]])
G = np.array([[0.0, 0.0], [0.0, 0.0], [0.1, 0.0], [0.02, 0.1]])
H = np.hstack([np.eye(2), np.zeros((2, 2))])
B_RUNS, N = 2, 6


def _data(seed=0):
    rng = np.random.default_rng(seed)
    return rng.normal(0, 1.0, (B_RUNS, N, 2)), rng.normal(0, 0.3, (B_RUNS, N, 2))


def _filterpy_by_hand(u, y, x0, P0, Q, R):
    """filterpy's own EKF with its linear prediction x = F x + B u: the Kalman filter of LinearModel(A, G)."""
    xs, Ps = np.empty((B_RUNS, N, 4)), np.empty((B_RUNS, N, 4, 4))
    for b in range(B_RUNS):
        f = ExtendedKalmanFilter(dim_x=4, dim_z=2)
        f.x = np.asarray(x0, dtype=float).reshape(4, 1)
        f.P, f.Q, f.R = P0 * np.eye(4), Q * np.eye(4), R * np.eye(2)
        f.F, f.B = A, G
        xs[b, 0], Ps[b, 0] = f.x[:, 0], f.P
        for k in range(1, N):
            f.predict(u=u[b, k - 1].reshape(2, 1))
            f.update(y[b, k].reshape(2, 1), HJacobian=lambda x: H, Hx=lambda x: H @ x)
            xs[b, k], Ps[b, k] = f.x[:, 0], f.P
    return xs, Ps


def _ekf_equations(model, u, y, x0, P0, Q, R):
    """The EKF written out: x⁻ = f(x, u), P⁻ = F P Fᵀ + Q, K = P⁻Hᵀ S⁻¹, Joseph-form P."""
    n = model.n
    Hm = np.hstack([np.eye(2), np.zeros((2, n - 2))])
    xs, Ps = np.empty((u.shape[0], N, n)), np.empty((u.shape[0], N, n, n))
    for b in range(u.shape[0]):
        x, P = np.asarray(x0, dtype=float), P0 * np.eye(n)
        xs[b, 0], Ps[b, 0] = x, P
        for k in range(1, N):
            xn, F = model.predict(x[None], u[b, k - 1][None])
            xp, Pp = xn[0], F[0] @ P @ F[0].T + Q * np.eye(n)
            S = Hm @ Pp @ Hm.T + R * np.eye(2)
            K = Pp @ Hm.T @ np.linalg.inv(S)
            x = xp + K @ (y[b, k] - Hm @ xp)
            IKH = np.eye(n) - K @ Hm
            P = IKH @ Pp @ IKH.T + K @ (R * np.eye(2)) @ K.T
            xs[b, k], Ps[b, k] = x, P
    return xs, Ps


def test_a_linear_model_equals_filterpy_driven_by_hand():
    u, y = _data(1)
    x0, settings = (0.1, -0.2, 0.0, 0.3), dict(P0=0.5, Q=1e-3, R=2e-2)
    xs, Ps = run_filterpy_ekf(LinearModel(A, G), u, y, x0=x0, **settings)
    ref_x, ref_P = _filterpy_by_hand(u, y, x0, **settings)
    assert xs.shape == (B_RUNS, N, 4) and Ps.shape == (B_RUNS, N, 4, 4)
    np.testing.assert_allclose(xs, ref_x, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(Ps, ref_P, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(xs[:, 0], np.broadcast_to(x0, (B_RUNS, 4)))  # k = 0: the initial estimate
    np.testing.assert_array_equal(Ps[:, 0], np.broadcast_to(0.5 * np.eye(4), (B_RUNS, 4, 4)))
    assert not np.allclose(xs[0, 1:], xs[1, 1:])  # the runs are filtered on their own data


def test_the_arm_model_equals_the_ekf_equations():
    model = ArmEulerModel(Te=1e-2, augmented=True)
    u, y = _data(2)
    x0, settings = np.array([0.2, -0.1, 0.5, 0.0, 0.1, 0.0]), dict(P0=0.3, Q=1e-4, R=1e-3)
    xs, Ps = run_filterpy_ekf(model, 5 * u, y, x0=x0, **settings)
    ref_x, ref_P = _ekf_equations(model, 5 * u, y, x0, **settings)
    np.testing.assert_allclose(xs, ref_x, rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(Ps, ref_P, rtol=1e-10, atol=1e-15)


def test_the_defaults_are_a_unit_initial_covariance_and_negligible_noise():
    model = ArmEulerModel(Te=1e-2)
    f = ModelEKF(model, x0=np.zeros(4))
    np.testing.assert_array_equal(f.P, np.eye(4))
    np.testing.assert_array_equal(f.Q, 1e-20 * np.eye(4))
    np.testing.assert_array_equal(f.R, 1e-20 * np.eye(2))
    u, y = _data(3)
    xs, Ps = run_filterpy_ekf(model, u, y, x0=np.zeros(4))
    ref_x, ref_P = _ekf_equations(model, u, y, np.zeros(4), P0=1.0, Q=1e-20, R=1e-20)
    np.testing.assert_array_equal(Ps[:, 0], np.broadcast_to(np.eye(4), (B_RUNS, 4, 4)))
    np.testing.assert_allclose(xs, ref_x, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(Ps, ref_P, rtol=1e-6, atol=1e-24)
    # R = 1e-20 against P⁻ ≈ I: the first update takes the measured angles as measured
    np.testing.assert_allclose(xs[:, 1, :2], y[:, 1], rtol=0, atol=1e-12)


def test_integer_inputs_are_read_as_numbers():
    model = ArmEulerModel(Te=1e-2)
    u = np.array([[[1, -2], [0, 3], [2, 2], [-1, 0], [1, 1], [0, 0]]] * B_RUNS)
    y = np.array([[[0, 0], [0, 0], [1, 0], [0, -1], [1, 1], [0, 1]]] * B_RUNS)
    x_int, P_int = run_filterpy_ekf(model, u, y, x0=(0, 0, 1, 0), P0=1, Q=1e-3, R=1e-2)
    x_flt, P_flt = run_filterpy_ekf(model, u.astype(float), y.astype(float), x0=(0.0, 0.0, 1.0, 0.0), P0=1.0,
                                    Q=1e-3, R=1e-2)
    np.testing.assert_array_equal(x_int, x_flt)
    np.testing.assert_array_equal(P_int, P_flt)
    f = ModelEKF(model, x0=[0, 0, 1, 0])
    assert f.x.dtype == float and f.x.shape == (4, 1)
    f.step([1, 2], [0, 1])
    assert f.x.dtype == float and np.isfinite(f.x).all()


@pytest.mark.parametrize("kwargs, field", [
    (dict(P0=-1.0), "filter.P0"),
    (dict(P0=np.ones(3)), "filter.P0"),
    (dict(Q=[[1.0, 2.0, 0, 0], [2.0, 1.0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]), "filter.Q0"),
    (dict(Q=np.nan), "filter.Q0"),
    (dict(R=0.0), "filter.R0"),
    (dict(R=np.eye(4)), "filter.R0"),
])
def test_a_bad_covariance_is_refused_naming_its_field(kwargs, field):
    model = ArmEulerModel()
    for call in (lambda: ModelEKF(model, x0=np.zeros(4), **kwargs),
                 lambda: run_filterpy_ekf(model, np.zeros((1, 3, 2)), np.zeros((1, 3, 2)), x0=np.zeros(4), **kwargs)):
        with pytest.raises(ConfigError) as err:
            call()
        assert err.value.field == field and str(err.value).startswith(f"{field} = ")
