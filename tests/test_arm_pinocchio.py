"""`PinocchioArm` (issue 13): agreement with the analytic arm, with finite differences, with physics.

The 2-DoF arm of D2 written as a URDF (`AnalyticArm.urdf`: joints about −y so that angles are measured from
the horizontal x axis towards z, gravity −z) must give the analytic arm's mass matrix, forward and inverse
dynamics and derivatives to 1e-10 through pinocchio's CRBA, ABA, RNEA and ABA derivatives.
"""

import math

import arm_reference as ref
import numpy as np
import pytest

from fdd_ftc.arm import AnalyticArm, EulerModel, euler_map, joint_acceleration, total_energy
from fdd_ftc.arm.integrate import rk4_step
from fdd_ftc.arm.pinocchio_arm import ROBOTS, PinocchioArm, load, robot_urdf
from fdd_ftc.errors import ConfigError
from fdd_ftc.params import ArmParams

PARAMS = [ArmParams(), ArmParams(m1=2.0, m2=0.7, l1=0.8, l2=0.6, lc1=0.35, lc2=0.25, I1=0.05, I2=0.02, g0=9.7)]


@pytest.fixture(scope="module")
def ur5():
    return load("ur5")


def _states(n, B=40, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-np.pi, np.pi, (B, n)), rng.uniform(-3, 3, (B, n)), rng.normal(size=(B, n)) * 10


@pytest.mark.parametrize("p", PARAMS)
def test_the_d2_arm_through_pinocchio_agrees_with_the_analytic_arm(p):
    ana = AnalyticArm(p)
    pin_arm = PinocchioArm.from_xml(ana.urdf(), gravity=(0.0, 0.0, -p.g0))
    q, dq, tau = _states(2, B=100)
    tol = dict(rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(pin_arm.mass_matrix(q), ana.mass_matrix(q), **tol)
    np.testing.assert_allclose(pin_arm.forward_dynamics(q, dq, tau), ana.forward_dynamics(q, dq, tau), **tol)
    np.testing.assert_allclose(pin_arm.inverse_dynamics(q, dq, tau), ana.inverse_dynamics(q, dq, tau), **tol)
    np.testing.assert_allclose(pin_arm.gravity(q), ana.gravity(q), **tol)
    for a, b in zip(pin_arm.forward_dynamics_derivatives(q, dq, tau), ana.forward_dynamics_derivatives(q, dq, tau)):
        np.testing.assert_allclose(a, b, **tol)
    # energies differ by a constant at most (the potential's zero); here both are zero at θ = 0
    np.testing.assert_allclose(pin_arm.potential_energy(q), ana.potential_energy(q), **tol)
    np.testing.assert_allclose(pin_arm.kinetic_energy(q, dq), ana.kinetic_energy(q, dq), **tol)
    np.testing.assert_allclose(pin_arm.link_points(q), ana.link_points(q), **tol)
    assert pin_arm.limits.tau_max == (200.0, 200.0) and pin_arm.joint_names == ("joint1", "joint2")


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_aba_derivatives_match_central_differences(name):
    arm = load(name)
    q, dq, tau = _states(arm.n, B=4, seed=1)
    fd = arm.forward_dynamics_derivatives(q, dq, tau)
    # pinocchio's derivative pass recomputes θ̈ with another operation order than ABA: round-off apart
    np.testing.assert_allclose(fd.ddq, arm.forward_dynamics(q, dq, tau), rtol=1e-12, atol=1e-12)
    scale = 1.0 + np.abs(fd.ddq).max()
    np.testing.assert_allclose(fd.d_q, ref.central_jacobian(lambda v: arm.forward_dynamics(v, dq, tau), q),
                               rtol=1e-5, atol=1e-6 * scale)
    np.testing.assert_allclose(fd.d_dq, ref.central_jacobian(lambda v: arm.forward_dynamics(q, v, tau), dq),
                               rtol=1e-5, atol=1e-6 * scale)
    np.testing.assert_allclose(fd.minv, np.linalg.inv(arm.mass_matrix(q)), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("augmented", [False, True])
def test_euler_map_jacobian_of_the_ur5_matches_central_differences(ur5, augmented):
    model = EulerModel(ur5, 1e-2, augmented)
    q, dq, u = _states(6, B=3, seed=2)
    rho = np.random.default_rng(3).uniform(0, 0.8, (3, 6))
    X = np.concatenate([q, dq, rho] if augmented else [q, dq], axis=1)
    x_next, F = model.predict(X, u)
    assert x_next.shape == (3, model.n) and F.shape == (3, model.n, model.n) and model.n_meas == 6
    np.testing.assert_allclose(F, ref.central_jacobian(lambda v: model.predict(v, u)[0], X), rtol=1e-5, atol=1e-7)
    em = euler_map(ur5, X[:, :12], u, 1e-2, rho if augmented else 0.0)
    np.testing.assert_allclose(em.F_rho, ref.central_jacobian(lambda r: euler_map(ur5, X[:, :12], u, 1e-2, r).x_next, rho),
                               rtol=1e-5, atol=1e-9)


def test_unforced_ur5_conserves_energy_with_rk4_at_the_fourth_order_rate(ur5):
    """No torque, no damping in the model: T + V is constant; RK4's energy error shrinks ~16x per halving."""
    x0 = np.array([[0.2, -1.0, 1.2, -0.5, 0.8, 0.3, 0.5, -0.4, 0.8, 1.0, -0.7, 0.9]])
    e0 = total_energy(ur5, x0)[0]
    zero = np.zeros((1, 6))

    def energy_error(dt, T=0.4):
        x = x0
        for k in range(int(round(T / dt))):
            x = rk4_step(ur5, x, zero, k * dt, dt)
        return abs(total_energy(ur5, x)[0] - e0)

    errors = [energy_error(dt) for dt in (8e-3, 4e-3, 2e-3)]
    assert errors[-1] < 1e-7 * abs(e0) + 1e-9, errors
    rates = [errors[i] / errors[i + 1] for i in range(2)]
    assert all(11.0 < r < 23.0 for r in rates), (errors, rates)


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_inverse_of_forward_is_the_identity(name):
    arm = load(name)
    q, dq, tau = _states(arm.n, B=20, seed=4)
    acc = arm.forward_dynamics(q, dq, tau)
    np.testing.assert_allclose(arm.inverse_dynamics(q, dq, acc), tau, rtol=1e-9, atol=1e-9)
    # the mass matrix is the RNEA's response to a unit acceleration
    cols = [arm.inverse_dynamics(q, dq, acc + np.eye(arm.n)[j]) - tau for j in range(arm.n)]
    np.testing.assert_allclose(np.stack(cols, -1), arm.mass_matrix(q), rtol=1e-8, atol=1e-8)
    assert np.all(np.linalg.eigvalsh(arm.mass_matrix(q)) > 0)


def test_batch_equals_single_and_the_fault_model(ur5):
    q, dq, u = _states(6, B=5, seed=5)
    rho = np.random.default_rng(6).uniform(0, 0.9, (5, 6))
    x = np.concatenate([q, dq], 1)
    batch = joint_acceleration(ur5, x, u, rho, 0.5)
    for i in range(5):
        np.testing.assert_array_equal(joint_acceleration(ur5, x[i], u[i], rho[i], 0.5), batch[i])
    np.testing.assert_array_equal(batch, ur5.forward_dynamics(q, dq, (1 - rho) * u) + 0.5)  # Eq. 16
    grid = ur5.forward_dynamics(q[:4].reshape(2, 2, 6), dq[:4].reshape(2, 2, 6), u[:4].reshape(2, 2, 6))
    np.testing.assert_array_equal(grid.reshape(4, 6), ur5.forward_dynamics(q[:4], dq[:4], u[:4]))
    assert ur5.link_points(q.reshape(5, 1, 6)).shape == (5, 1, 8, 3)


def test_an_arm_pickles_for_worker_processes(ur5):
    import pickle

    copy = pickle.loads(pickle.dumps(ur5))
    q, dq, tau = _states(6, B=3, seed=7)
    np.testing.assert_array_equal(copy.forward_dynamics(q, dq, tau), ur5.forward_dynamics(q, dq, tau))
    assert copy.limits == ur5.limits and copy.joint_names == ur5.joint_names


def test_robots_limits_and_drawing():
    ur5 = load("ur5")
    assert ur5.n == 6 and ur5.limits.tau_max == (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)
    assert ur5.limits.dq_max[0] == 3.15 and ur5.limits.q_max[2] == pytest.approx(math.pi)
    panda = load("panda")
    assert panda.n == 7 and all(j.startswith("panda_joint") for j in panda.joint_names)  # fingers locked
    dp = load("double_pendulum")  # its URDF writes effort = velocity = 0 and lower = upper = 0
    assert dp.n == 2 and dp.limits.tau_max == (math.inf, math.inf) and dp.limits.q_min == (-math.inf, -math.inf)
    pts = ur5.link_points(np.zeros(6))
    assert pts.shape == (8, 3)
    np.testing.assert_array_equal(pts[0], 0.0)
    assert np.linalg.norm(pts[-1] - pts[-2]) == pytest.approx(0.0823, abs=1e-9)  # tool0 beyond wrist 3
    assert robot_urdf("ur5").is_file()


def test_bad_input_gives_clear_errors(tmp_path):
    with pytest.raises(ConfigError, match="arm.robot"):
        load("ur10e")
    with pytest.raises(ConfigError, match="arm.urdf"):
        PinocchioArm.from_urdf(tmp_path / "missing.urdf")
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot>")
    with pytest.raises(ConfigError, match="arm.urdf"):
        PinocchioArm.from_urdf(bad)
    with pytest.raises(ConfigError, match="one coordinate"):
        PinocchioArm.from_urdf(robot_urdf("double_pendulum").with_name("double_pendulum_continuous.urdf"))
    with pytest.raises(ConfigError, match="arm.locked"):
        PinocchioArm.from_urdf(robot_urdf("ur5"), locked=("no_such_joint",))
    with pytest.raises(ConfigError, match="arm.gravity"):
        PinocchioArm.from_xml(AnalyticArm().urdf(), gravity=(0.0, 9.81))
    with pytest.raises(ConfigError, match="last axis n = 6"):
        load("ur5").forward_dynamics(np.zeros(2), np.zeros(2), np.zeros(2))
