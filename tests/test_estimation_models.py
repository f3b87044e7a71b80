"""The filters' process model (D3, Eqs. 16-19): Euler step of the plant, analytic Jacobians."""

import numpy as np
import pytest

from fdd_ftc.errors import ConfigError
from fdd_ftc.estimation.models import ArmEulerModel, LinearModel
from fdd_ftc.params import ArmParams
from fdd_ftc.plant import euler_step

ARMS = [ArmParams(), ArmParams(m1=1.3, m2=0.7, l1=0.9, l2=1.1, lc1=0.5, lc2=0.6, I1=0.1, I2=0.05)]


def _points(n, seed=0, batch=7):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(batch, n)) * np.array([2.0, 2.0, 3.0, 3.0, 0.3, 0.3][:n])
    u = rng.normal(size=(batch, 2)) * 20.0
    return x, u


@pytest.mark.parametrize("arm", ARMS)
@pytest.mark.parametrize("augmented", [False, True])
def test_next_state_is_the_plants_euler_step(arm, augmented):
    m = ArmEulerModel(Te=1e-2, params=arm, augmented=augmented)
    x, u = _points(m.n)
    x_next, _ = m.predict(x, u)
    rho = x[:, 4:6] if augmented else 0.0
    np.testing.assert_allclose(x_next[:, :4], euler_step(x[:, :4], u, 1e-2, arm, rho=rho), rtol=1e-13, atol=1e-13)
    if augmented:  # Eq. 17: random walk, ρ_{k+1} = ρ_k
        np.testing.assert_array_equal(x_next[:, 4:], x[:, 4:])


@pytest.mark.parametrize("arm", ARMS)
@pytest.mark.parametrize("augmented", [False, True])
def test_jacobian_matches_central_differences(arm, augmented):
    """Includes ∂D⁻¹/∂θ2 (through θ̈) and ∂θ̈/∂ρ = −D⁻¹ diag(u)."""
    m = ArmEulerModel(Te=1e-2, params=arm, augmented=augmented)
    x, u = _points(m.n, seed=3, batch=12)
    _, F = m.predict(x, u)
    eps = 1e-6
    F_num = np.empty_like(F)
    for j in range(m.n):
        e = np.zeros(m.n)
        e[j] = eps
        F_num[:, :, j] = (m.predict(x + e, u)[0] - m.predict(x - e, u)[0]) / (2 * eps)
    np.testing.assert_allclose(F, F_num, rtol=1e-6, atol=1e-8)


def test_rho_column_is_minus_inverse_mass_times_diag_u():
    from fdd_ftc.plant import inverse_mass_matrix

    Te = 1e-3
    m = ArmEulerModel(Te=Te, augmented=True)
    x, u = _points(6, seed=5, batch=12)
    _, F = m.predict(x, u)
    expected = -np.einsum("bij,bj->bij", inverse_mass_matrix(x[:, :2], m.params), u)
    np.testing.assert_allclose(F[:, 2:4, 4:6], Te * expected, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("augmented", [False, True])
def test_prediction_does_not_depend_on_the_batch(augmented):
    """One run predicted alone equals the same run inside a batch (no batch-size dependent branches)."""
    m = ArmEulerModel(Te=1e-3, params=ARMS[1], augmented=augmented)
    x, u = _points(m.n, seed=7, batch=11)
    xb, Fb = m.predict(x, u)
    for b in range(11):
        x1, F1 = m.predict(x[b : b + 1], u[b : b + 1])
        np.testing.assert_allclose(x1[0], xb[b], rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(F1[0], Fb[b], rtol=1e-13, atol=1e-15)


def test_linear_model():
    A = np.array([[1.0, 0.1], [0.0, 0.9]])
    m = LinearModel(A=A)
    x = np.array([[1.0, 2.0], [3.0, 4.0]])
    x_next, F = m.predict(x, np.zeros((2, 2)))
    np.testing.assert_allclose(x_next, x @ A.T)
    np.testing.assert_allclose(F, np.broadcast_to(A, (2, 2, 2)))


@pytest.mark.parametrize("Te", [0, -1e-3, np.inf, np.nan, True, "1e-3", None])
def test_the_arm_model_refuses_a_sample_period_that_is_not_a_positive_finite_number(Te):
    with pytest.raises(ConfigError) as err:
        ArmEulerModel(Te=Te)
    assert (err.value.field, err.value.value, err.value.rule) == ("filter.Te", Te, "sample period must be a finite number > 0 s")


def test_the_arm_model_takes_an_int_or_a_float_sample_period():
    assert ArmEulerModel(Te=1).Te == 1 and ArmEulerModel(Te=np.float64(2e-3)).Te == 2e-3
