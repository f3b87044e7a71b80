"""Model properties of the 2-DoF arm (SPEC §1): each an identity or bound that could fail."""

import numpy as np
import pytest
from arm_reference import coriolis_matrix
from arm_reference import joint_acceleration as joint_acceleration_reference

from fdd_ftc.params import ArmParams
from fdd_ftc.plant import (
    Plant,
    drift,
    gravity_vector,
    inverse_mass_matrix,
    joint_acceleration,
    mass_matrix,
    mass_matrix_dot,
    rk4_step,
    total_energy,
)

# a general arm (distributed mass, link inertias) besides the paper's point-mass arm
ARMS = [ArmParams(), ArmParams(m1=2.0, m2=0.7, l1=0.8, l2=0.6, lc1=0.35, lc2=0.25, I1=0.05, I2=0.02)]


@pytest.fixture
def states():
    rng = np.random.default_rng(123)
    return np.concatenate([rng.uniform(-np.pi, np.pi, (200, 2)), rng.uniform(-5, 5, (200, 2))], axis=1)


@pytest.mark.parametrize("p", ARMS)
def test_mass_matrix_symmetric_positive_definite(p, states):
    D = mass_matrix(states[:, :2], p)
    np.testing.assert_array_equal(D, np.swapaxes(D, -1, -2))
    assert np.all(np.linalg.eigvalsh(D) > 0)
    np.testing.assert_allclose(inverse_mass_matrix(states[:, :2], p) @ D, np.broadcast_to(np.eye(2), D.shape), atol=1e-12)


@pytest.mark.parametrize("p", ARMS)
def test_mass_matrix_dot_matches_finite_difference(p, states):
    theta, dtheta = states[:, :2], states[:, 2:]
    h = 1e-6
    fd = (mass_matrix(theta + h * dtheta, p) - mass_matrix(theta - h * dtheta, p)) / (2 * h)
    np.testing.assert_allclose(mass_matrix_dot(theta, dtheta, p), fd, atol=1e-7)


@pytest.mark.parametrize("p", ARMS)
def test_Ddot_minus_2C_is_skew_symmetric(p, states):
    theta, dtheta = states[:, :2], states[:, 2:]
    N = mass_matrix_dot(theta, dtheta, p) - 2 * coriolis_matrix(theta, dtheta, p)
    np.testing.assert_allclose(N, -np.swapaxes(N, -1, -2), atol=1e-12)
    # and the quadratic form vanishes for any vector
    z = np.random.default_rng(0).normal(size=(len(states), 2))
    np.testing.assert_allclose(np.einsum("bi,bij,bj->b", z, N, z), 0.0, atol=1e-10)


@pytest.mark.parametrize("p", ARMS)
def test_gravity_compensation_holds_the_arm_at_rest(p):
    rng = np.random.default_rng(7)
    theta = rng.uniform(-np.pi, np.pi, (50, 2))
    x = np.concatenate([theta, np.zeros_like(theta)], axis=1)
    u = gravity_vector(theta, p)
    np.testing.assert_allclose(joint_acceleration(x, u, p), 0.0, atol=1e-12)
    xk = x.copy()
    for k in range(1000):  # 1 s at 1 ms
        xk = rk4_step(xk, u, k * 1e-3, 1e-3, p)
    np.testing.assert_allclose(xk, x, atol=1e-12)


@pytest.mark.parametrize("p", ARMS)
def test_energy_is_conserved_without_input_and_gravity(p):
    p0 = ArmParams(**{**p.__dict__, "g0": 0.0})
    x = np.array([[0.3, -0.8, 1.5, -2.0], [1.0, 2.0, -0.5, 3.0]])
    e0 = total_energy(x, p0)
    xk = x.copy()
    for k in range(5000):  # 5 s at 1 ms
        xk = rk4_step(xk, np.zeros((2, 2)), k * 1e-3, 1e-3, p0)
    assert np.all(np.abs(total_energy(xk, p0) - e0) / e0 < 1e-8)


def test_energy_balance_with_gravity_and_input():
    """d/dt (T + V) = θ̇ᵀ u: the power balance, which checks f, b and g together."""
    p = ArmParams()
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.uniform(-3, 3, (30, 2)), rng.uniform(-3, 3, (30, 2))], axis=1)
    u = rng.normal(size=(30, 2)) * 10
    dt = 1e-6
    xd = np.concatenate([x[:, 2:], joint_acceleration(x, u, p)], axis=1)
    dE = (total_energy(x + dt * xd, p) - total_energy(x - dt * xd, p)) / (2 * dt)
    np.testing.assert_allclose(dE, np.einsum("bi,bi->b", x[:, 2:], u), rtol=1e-5, atol=1e-5)


def _integrate(x0, dt, T, p):
    x = x0.copy()
    u = np.zeros((len(x0), 2))
    for k in range(int(round(T / dt))):
        x = rk4_step(x, u, k * dt, dt, p)
    return x


def test_rk4_error_shrinks_sixteen_fold_when_Te_halves():
    p = ArmParams()
    x0 = np.array([[0.5, 0.5, np.pi / 2, np.pi]])
    T = 1.0
    ref = _integrate(x0, 1e-4, T, p)
    e1 = np.abs(_integrate(x0, 4e-3, T, p) - ref).max()
    e2 = np.abs(_integrate(x0, 2e-3, T, p) - ref).max()
    assert 12.0 < e1 / e2 < 20.0, e1 / e2


def test_batch_equals_single_calls():
    p = ArmParams()
    plant = Plant(p, u_max=50.0, disturbance_amplitude=0.1)
    rng = np.random.default_rng(11)
    x = rng.normal(size=(8, 4))
    u = rng.normal(size=(8, 2)) * 80
    rho = rng.uniform(0, 0.9, (8, 2))
    batch = plant.step(x, u, 0.3, 1e-3, rho)
    for i in range(8):
        single = plant.step(x[i : i + 1], u[i : i + 1], 0.3, 1e-3, rho[i : i + 1])[0]
        np.testing.assert_array_equal(batch[i], single)  # same arithmetic: bit for bit
        unbatched = plant.step(x[i], u[i], 0.3, 1e-3, rho[i])  # numpy reference path
        np.testing.assert_allclose(batch[i], unbatched, rtol=1e-13, atol=1e-14)
    np.testing.assert_array_equal(drift(x, p)[3], drift(x[3], p))


def test_fault_scales_the_input_and_saturation_clips():
    p = ArmParams()
    x = np.array([0.1, 0.2, 0.3, 0.4])
    u = np.array([30.0, -20.0])
    rho = np.array([0.7, 0.4])
    a_fault = joint_acceleration(x, u, p, rho)
    a_equiv = joint_acceleration(x, (1 - rho) * u, p)
    np.testing.assert_allclose(a_fault, a_equiv, rtol=1e-14)
    plant = Plant(p, u_max=25.0)
    np.testing.assert_array_equal(plant.saturate(u), [25.0, -20.0])


@pytest.mark.parametrize(
    "kwargs, field",
    [({"m1": 0.0}, "arm.m1"), ({"lc2": 2.0}, "arm.lc2"), ({"I1": -1.0}, "arm.I1"), ({"l1": float("nan")}, "arm.l1")],
)
def test_bad_arm_parameters_are_rejected(kwargs, field):
    with pytest.raises(ValueError, match=field):
        ArmParams(**kwargs)


def test_bad_plant_options_are_rejected():
    with pytest.raises(ValueError, match="plant.u_max"):
        Plant(u_max=-1.0)
    with pytest.raises(ValueError, match="plant.integrator"):
        Plant(integrator="rk45")


@pytest.mark.parametrize("p", ARMS)
def test_fused_acceleration_equals_matrix_form(p, states):
    rng = np.random.default_rng(5)
    u, rho, d = rng.normal(size=(200, 2)) * 40, rng.uniform(0, 0.95, (200, 2)), rng.normal(size=(200, 2))
    np.testing.assert_allclose(
        joint_acceleration(states, u, p, rho, d), joint_acceleration_reference(states, u, p, rho, d), rtol=1e-11, atol=1e-11
    )


def test_compiled_rk4_kernel_matches_numpy_reference():
    from fdd_ftc.plant import rk4_step

    p = ArmParams(m1=2.0, m2=0.7, l1=0.8, l2=0.6, lc1=0.35, lc2=0.25, I1=0.05, I2=0.02)
    plant = Plant(p, u_max=None, disturbance_amplitude=0.3)
    rng = np.random.default_rng(2)
    x = rng.normal(size=(64, 4))
    u = rng.normal(size=(64, 2)) * 30
    rho = rng.uniform(0, 0.9, (64, 2))
    fast = plant.step(x, u, 0.37, 1e-3, rho)
    ref = rk4_step(x, u, 0.37, 1e-3, p, rho, plant.disturbance)
    np.testing.assert_allclose(fast, ref, rtol=1e-13, atol=1e-14)
