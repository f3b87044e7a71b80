"""The analytic 2-DoF arm written once (`fdd_ftc.arm.analytic`) and the generic algorithms over it.

Each test checks an identity against an independent computation: the matrix forms written from SPEC D2
(``tests/arm_reference.py``), central finite differences, the filters' model of before, or the same formula
evaluated on another substrate (Python floats, numpy arrays, compiled).
"""

import math

import arm_reference as ref
import numpy as np
import pytest
from numba import njit

from fdd_ftc.arm import AnalyticArm, EulerModel, JointLimits, euler_map, joint_acceleration, torque_for_acceleration
from fdd_ftc.arm import analytic
from fdd_ftc.arm.integrate import rk4_step
from fdd_ftc.errors import ConfigError
from fdd_ftc.estimation.models import ArmEulerModel
from fdd_ftc.params import ArmParams

PARAMS = [ArmParams(), ArmParams(m1=2.0, m2=0.7, l1=0.8, l2=0.6, lc1=0.35, lc2=0.25, I1=0.05, I2=0.02)]


@pytest.fixture
def sample():
    rng = np.random.default_rng(42)
    x = np.concatenate([rng.uniform(-np.pi, np.pi, (300, 2)), rng.uniform(-6, 6, (300, 2))], axis=1)
    return x, rng.normal(size=(300, 2)) * 40, rng.uniform(0, 0.95, (300, 2)), rng.normal(size=(300, 2))


@pytest.mark.parametrize("p", PARAMS)
def test_one_source_agrees_with_the_matrix_forms_of_D2(p, sample):
    x, u, rho, d = sample
    arm = AnalyticArm(p)
    q, dq = x[:, :2], x[:, 2:]
    np.testing.assert_allclose(arm.mass_matrix(q), ref.mass_matrix(q, p), rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(arm.inverse_mass_matrix(q) @ ref.mass_matrix(q, p), np.broadcast_to(np.eye(2), (300, 2, 2)),
                               atol=1e-12)
    np.testing.assert_allclose(arm.gravity(q), ref.gravity_vector(q, p), rtol=1e-14, atol=1e-13)
    np.testing.assert_allclose(joint_acceleration(arm, x, u, rho, d), ref.joint_acceleration(x, u, p, rho, d),
                               rtol=1e-11, atol=1e-11)
    np.testing.assert_allclose(torque_for_acceleration(arm, x, u), ref.inverse_dynamics(x, u, p), rtol=1e-13, atol=1e-12)
    # the gradient of V is g (angles from the horizontal, D2)
    np.testing.assert_allclose(ref.central_jacobian(lambda th: arm.potential_energy(th)[:, None], q)[:, 0],
                               arm.gravity(q), rtol=1e-7, atol=1e-7)


@pytest.mark.parametrize("p", PARAMS)
def test_inverse_of_forward_is_the_identity(p, sample):
    x, u, _, _ = sample
    arm = AnalyticArm(p)
    q, dq = x[:, :2], x[:, 2:]
    acc = arm.forward_dynamics(q, dq, u)
    np.testing.assert_allclose(arm.inverse_dynamics(q, dq, acc), u, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(arm.forward_dynamics(q, dq, arm.inverse_dynamics(q, dq, u)), u, rtol=1e-12, atol=1e-10)


@pytest.mark.parametrize("p", PARAMS)
def test_forward_derivatives_match_central_differences(p, sample):
    x, u, _, _ = sample
    arm = AnalyticArm(p)
    q, dq = x[:50, :2], x[:50, 2:]
    tau = u[:50]
    fd = arm.forward_dynamics_derivatives(q, dq, tau)
    np.testing.assert_array_equal(fd.ddq, arm.forward_dynamics(q, dq, tau))  # the same formula, bit for bit
    num_q = ref.central_jacobian(lambda v: arm.forward_dynamics(v, dq, tau), q)
    num_dq = ref.central_jacobian(lambda v: arm.forward_dynamics(q, v, tau), dq)
    num_tau = ref.central_jacobian(lambda v: arm.forward_dynamics(q, dq, v), tau)
    np.testing.assert_allclose(fd.d_q, num_q, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(fd.d_dq, num_dq, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(fd.minv, num_tau, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(fd.minv, arm.inverse_mass_matrix(q), rtol=1e-13)


def test_batch_equals_single_and_any_leading_axes(sample):
    x, u, rho, d = sample
    arm = AnalyticArm(PARAMS[1])
    batch = joint_acceleration(arm, x[:12], u[:12], rho[:12], d[:12])
    for i in range(12):
        np.testing.assert_array_equal(joint_acceleration(arm, x[i], u[i], rho[i], d[i]), batch[i])
    grid = joint_acceleration(arm, x[:12].reshape(3, 4, 4), u[:12].reshape(3, 4, 2), rho[:12].reshape(3, 4, 2),
                              d[:12].reshape(3, 4, 2))
    np.testing.assert_array_equal(grid.reshape(12, 2), batch)
    fd = arm.forward_dynamics_derivatives(x[:12, :2].reshape(3, 4, 2), x[:12, 2:].reshape(3, 4, 2), u[:12].reshape(3, 4, 2))
    assert fd.d_q.shape == (3, 4, 2, 2) and fd.minv.shape == (3, 4, 2, 2)
    np.testing.assert_array_equal(fd.d_q[1, 2], arm.forward_dynamics_derivatives(x[6, :2], x[6, 2:], u[6]).d_q)


@njit(cache=False, error_model="numpy")
def _compiled_formulas(w1, w2, t1, t2, s1, c1, s2, c2, s12, c12, k):
    a = analytic.forward(w1, w2, t1, t2, c1, c2, s2, c12, k)
    b = analytic.inverse(w1, w2, t1, t2, c1, c2, s2, c12, k)
    acc1, acc2, dq, dw, dr = analytic.acc_terms(w1, w2, t1, t2, 0.3, 0.1, s1, c1, s2, c2, s12, c12, k)
    return a[0], a[1], b[0], b[1], acc1, acc2, dq[0], dq[1], dq[2], dq[3], dw[0], dw[1], dw[2], dw[3], dr[0], dr[3]


def _python_formulas(w1, w2, t1, t2, s1, c1, s2, c2, s12, c12, k):
    a = analytic.forward(w1, w2, t1, t2, c1, c2, s2, c12, k)
    b = analytic.inverse(w1, w2, t1, t2, c1, c2, s2, c12, k)
    acc1, acc2, dq, dw, dr = analytic.acc_terms(w1, w2, t1, t2, 0.3, 0.1, s1, c1, s2, c2, s12, c12, k)
    return (a[0], a[1], b[0], b[1], acc1, acc2, *dq, *dw, dr[0], dr[3])


@pytest.mark.parametrize("p", PARAMS)
def test_one_formula_on_floats_arrays_and_compiled_gives_identical_bits(p, sample):
    """The same sines and cosines in, the same IEEE operations: Python floats, numpy arrays and the
    compiled kernel agree bit for bit (the one-source property the kernels rely on)."""
    x, u, _, _ = sample
    k = analytic.constants(p)
    karr = np.array(k)
    q1, q2, w1, w2 = (x[:40, j] for j in range(4))
    trig = (np.sin(q1), np.cos(q1), np.sin(q2), np.cos(q2), np.sin(q1 + q2), np.cos(q1 + q2))
    arrays = np.array(_python_formulas(w1, w2, u[:40, 0], u[:40, 1], *trig, k))
    for i in range(40):
        args = (float(w1[i]), float(w2[i]), float(u[i, 0]), float(u[i, 1]), *(float(t[i]) for t in trig))
        floats = _python_formulas(*args, k)
        compiled = _compiled_formulas(*args, karr)
        assert floats == tuple(arrays[:, i])
        assert compiled == floats


@pytest.mark.parametrize("augmented", [False, True])
@pytest.mark.parametrize("p", PARAMS)
def test_generic_euler_model_is_the_filters_model_bit_for_bit(p, augmented, sample):
    x, u, rho, _ = sample
    X = np.concatenate([x, rho], 1) if augmented else x
    ours = EulerModel(AnalyticArm(p), 1e-3, augmented).predict(X, u)
    theirs = ArmEulerModel(1e-3, p, augmented).predict(X, u)
    np.testing.assert_array_equal(ours[0], theirs[0])
    np.testing.assert_array_equal(ours[1], theirs[1])


@pytest.mark.parametrize("augmented", [False, True])
def test_euler_map_jacobians_match_central_differences(augmented, sample):
    x, u, rho, _ = sample
    model = EulerModel(AnalyticArm(PARAMS[1]), 1e-2, augmented)
    X = (np.concatenate([x, rho], 1) if augmented else x)[:30]
    _, F = model.predict(X, u[:30])
    num = ref.central_jacobian(lambda v: model.predict(v, u[:30])[0], X)
    np.testing.assert_allclose(F, num, rtol=1e-6, atol=1e-7)
    assert model.n == (6 if augmented else 4) and model.n_meas == 2
    em = euler_map(model.arm, X[:, :4], u[:30], 1e-2, X[:, 4:] if augmented else 0.0)
    np.testing.assert_allclose(em.F_rho[:, 2:], -1e-2 * model.arm.inverse_mass_matrix(X[:, :2]) * u[:30, None, :],
                               rtol=1e-13)


def test_rk4_error_shrinks_at_the_fourth_order_rate():
    arm = AnalyticArm(PARAMS[1])
    x0 = np.array([[0.5, 0.5, np.pi / 2, np.pi]])

    def run(dt, T=0.5):
        x = x0
        for k in range(int(round(T / dt))):
            x = rk4_step(arm, x, np.zeros((1, 2)), k * dt, dt)
        return x

    exact = run(1e-4)
    ratio = np.abs(run(4e-3) - exact).max() / np.abs(run(2e-3) - exact).max()
    assert 12.0 < ratio < 20.0, ratio


def test_link_points_in_3d_are_the_planar_points_in_the_xz_plane():
    arm = AnalyticArm(PARAMS[1])
    q = np.array([[0.3, -1.1], [math.pi / 2, 0.0]])
    pts = arm.link_points(q)
    assert pts.shape == (2, 4, 3)
    np.testing.assert_array_equal(pts[..., 1], 0.0)
    np.testing.assert_allclose(pts[..., 2:, [0, 2]], arm.link_points_2d(q)[..., 1:, :])
    np.testing.assert_allclose(pts[1, -1], [0.0, 0.0, PARAMS[1].l1 + PARAMS[1].l2], atol=1e-15)  # straight up
    seg = np.linalg.norm(np.diff(pts, axis=-2), axis=-1)
    np.testing.assert_allclose(seg[..., 1:], np.broadcast_to([PARAMS[1].l1, PARAMS[1].l2], (2, 2)))


def test_limits_and_bad_input_give_clear_errors():
    arm = AnalyticArm()
    assert arm.limits.tau_max == (200.0, 200.0) and arm.limits.q_min == (-math.inf, -math.inf)  # D5
    with pytest.raises(ConfigError, match="arm.limits.tau_max"):
        JointLimits.of(2, tau_max=0.0)
    with pytest.raises(ConfigError, match="arm.limits.q_min"):
        JointLimits.of(2, q_min=1.0, q_max=0.0)
    with pytest.raises(ConfigError, match="arm.limits.dq_max"):
        JointLimits((0.0,), (1.0,), (float("nan"),), (1.0,))
    with pytest.raises(ConfigError, match="arm.limits"):
        AnalyticArm(limits=JointLimits.of(3))
    with pytest.raises(ConfigError, match="last axis 2n = 4"):
        joint_acceleration(arm, np.zeros(6), np.zeros(2))
    with pytest.raises(ConfigError, match="filter.Te"):
        EulerModel(arm, Te=-1.0)
    with pytest.raises(ConfigError, match="filter.arm"):
        EulerModel("ur5")
    with pytest.raises(ConfigError, match="filter state"):
        EulerModel(arm, augmented=True).predict(np.zeros((1, 4)), np.zeros((1, 2)))


def test_the_urdf_is_plain_xml_whose_effort_limits_read_back_as_the_arms():
    """`AnalyticArm.urdf`: no stray text between its elements, and a torque limit per joint that URDF can hold: a
    finite effort, 0 for an unbounded joint (how `PinocchioArm` reads "no limit", its module docstring)."""
    import xml.etree.ElementTree as ET

    arm = AnalyticArm(limits=JointLimits.of(2, tau_max=(math.inf, 150.0)))
    root = ET.fromstring(arm.urdf())
    assert root.tag == "robot" and root.get("name") == arm.name
    for el in root.iter():
        assert not (el.text or "").strip() and not (el.tail or "").strip(), el.tag
    assert [e.get("name") for e in root.iter("link")] == ["base_link", "link1", "link2", "tip"]
    efforts = [float(j.find("limit").get("effort")) for j in root.iter("joint") if j.get("type") == "revolute"]
    assert efforts == [0.0, 150.0]
    pytest.importorskip("pinocchio")
    from fdd_ftc.arm.pinocchio_arm import PinocchioArm

    assert PinocchioArm.from_xml(arm.urdf()).limits.tau_max == (math.inf, 150.0)
