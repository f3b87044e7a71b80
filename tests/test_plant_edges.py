"""The plant block and the analytic arm at their edges (issue 17, survivors of `make mutants` in the plant group):

- validation names the field, the value and the rule (u_max = 0, an infinite disturbance, an unknown integrator,
  an analytic arm with limits for 3 joints);
- the Euler plant on a batch is ``euler_step`` (not the compiled RK4), with the fault and the disturbance;
  ``sample_step`` without saturation runs; the disturbance of a time axis is (N, 2);
- the module's functions are the analytic arm's, for non-default parameters, with every argument passed on;
- float32 inputs give the float64 answer of the same values; batch shapes broadcast from whichever input has them,
  and (..., 2, 2) matrices keep the batch axes in front.
"""

import numpy as np
import pytest

from fdd_ftc import plant as P
from fdd_ftc.arm.analytic import AnalyticArm, analytic_arm
from fdd_ftc.arm.model import JointLimits
from fdd_ftc.errors import ConfigError
from fdd_ftc.params import ArmParams

# not the defaults, so a wrapper that drops p shows
PARAMS = ArmParams(m1=1.3, m2=0.7, l1=0.9, l2=0.6, lc1=0.5, lc2=0.3, I1=0.02, I2=0.01)
RNG = np.random.default_rng(11)
X = RNG.normal(size=(3, 4))
U = RNG.normal(size=(3, 2)) * 20.0
RHO = np.array([0.3, 0.6])
D = np.array([0.4, -0.2])


@pytest.mark.parametrize("kwargs, field, rule", [
    (dict(u_max=0.0), "plant.u_max", "must be > 0 (or omitted for no saturation)"),
    (dict(u_max=-1.0), "plant.u_max", "must be > 0 (or omitted for no saturation)"),
    (dict(disturbance_amplitude=np.inf), "plant.disturbance_amplitude", "must be >= 0"),
    (dict(disturbance_amplitude=-0.5), "plant.disturbance_amplitude", "must be >= 0"),
    (dict(integrator="rk5"), "plant.integrator", f"must be one of {P.INTEGRATORS}"),
])
def test_plant_refuses_bad_settings_naming_field_value_and_rule(kwargs, field, rule):
    with pytest.raises(ConfigError) as err:
        P.Plant(**kwargs)
    (value,) = kwargs.values()
    assert (err.value.field, err.value.rule) == (field, rule)
    assert err.value.value == value


def test_analytic_arm_refuses_limits_for_another_number_of_joints():
    limits = JointLimits.of(3, tau_max=50.0)
    with pytest.raises(ConfigError) as err:
        AnalyticArm(limits=limits)
    assert (err.value.field, err.value.value, err.value.rule) == ("arm.limits", limits, "the analytic arm has 2 joints")


@pytest.mark.parametrize("dm", [0.0, 0.5])
def test_euler_plant_on_a_batch_is_euler_step_with_fault_and_disturbance(dm):
    pl = P.Plant(params=PARAMS, integrator="euler", disturbance_amplitude=dm)
    rho = np.broadcast_to(RHO, (3, 2))
    want = P.euler_step(X, U, 1e-3, PARAMS, rho, pl.disturbance(0.25) if dm else 0.0)
    np.testing.assert_array_equal(pl.advance(X, U, 0.25, 1e-3, rho), want)
    x_out, ua_out = np.empty_like(X), np.empty_like(U)
    w = RNG.normal(size=(3, 2)) * 1e-3
    pl.sample_step(X, U, 0.25, 1e-3, RHO, w, x_out, ua_out)
    want = P.euler_step(X, np.clip(U, -200.0, 200.0), 1e-3, PARAMS, rho, pl.disturbance(0.25) if dm else 0.0)
    want[:, 2:] += w
    np.testing.assert_array_equal(x_out, want)


def test_unsaturated_rk4_sample_step_is_advance_plus_noise():
    pl = P.Plant(params=PARAMS, u_max=None)
    x_out, ua_out = np.empty_like(X), np.empty_like(U)
    w = np.full((3, 2), 1e-3)
    pl.sample_step(X, U * 50.0, 0.0, 1e-3, RHO, w, x_out, ua_out)
    np.testing.assert_array_equal(ua_out, U * 50.0)
    want = pl.advance(X, U * 50.0, 0.0, 1e-3, np.broadcast_to(RHO, (3, 2)))
    want[:, 2:] += w
    np.testing.assert_array_equal(x_out, want)


def test_disturbance_of_a_time_axis_is_one_row_per_time():
    t = np.array([0.0, 0.1, 0.2])
    d = P.Plant(disturbance_amplitude=2.0).disturbance(t)
    np.testing.assert_array_equal(d, 2.0 * np.stack([np.sin(2 * t), np.cos(2 * t)], -1))


def test_module_functions_are_the_analytic_arms_with_every_argument():
    arm = analytic_arm(PARAMS)
    acc = P.joint_acceleration(X, U, PARAMS, RHO, D)
    np.testing.assert_allclose(acc, arm.forward_dynamics(X[:, :2], X[:, 2:], (1 - RHO) * U) + D, rtol=1e-12)
    np.testing.assert_array_equal(P.state_derivative(X, U, PARAMS, RHO, D), np.concatenate([X[:, 2:], acc], -1))
    euler = X + 1e-3 * np.concatenate([X[:, 2:], acc], -1)
    np.testing.assert_array_equal(P.euler_step(X, U, 1e-3, PARAMS, RHO, D), euler)
    np.testing.assert_array_equal(P.drift(X, PARAMS), P.joint_acceleration(X, np.zeros((3, 2)), PARAMS))
    assert P.drift(X[None], PARAMS).shape == (1, 3, 2)
    np.testing.assert_array_equal(P.link_points(X[:, :2], PARAMS), arm.link_points_2d(X[:, :2]))
    np.testing.assert_array_equal(P.potential_energy(X[:, :2], PARAMS), arm.potential_energy(X[:, :2]))
    assert not np.allclose(P.potential_energy(X[:, :2], PARAMS), P.potential_energy(X[:, :2], ArmParams()))


def test_link_points_by_hand():
    # θ1 = θ2 = 90°: the elbow straight up at l1, the forearm pointing back along −x
    pts = analytic_arm(PARAMS).link_points_2d(np.array([np.pi / 2, np.pi / 2]))
    np.testing.assert_allclose(pts, [[0.0, 0.0], [0.0, 0.9], [-0.6, 0.9]], atol=1e-15)


def _arm_outputs(arm, q, dq, tau):
    fd = arm.forward_dynamics_derivatives(q, dq, tau)
    return [arm.mass_matrix(q), arm.inverse_mass_matrix(q), arm.forward_dynamics(q, dq, tau), fd.ddq, fd.d_q, fd.d_dq,
            fd.minv, arm.inverse_dynamics(q, dq, tau), arm.gravity(q), arm.potential_energy(q), arm.link_points_2d(q)]


def test_float32_inputs_give_the_float64_answer_of_the_same_values():
    arm = analytic_arm(PARAMS)
    q, dq, tau = (RNG.normal(size=(4, 2)).astype(np.float32) for _ in range(3))
    for got, want in zip(_arm_outputs(arm, q, dq, tau), _arm_outputs(arm, *(a.astype(float) for a in (q, dq, tau)))):
        assert got.dtype == np.float64
        np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("batched", [0, 1, 2])
def test_the_batch_shape_comes_from_whichever_input_has_it(batched):
    arm = analytic_arm(PARAMS)
    args = [RNG.normal(size=(5, 2)) if i == batched else RNG.normal(size=2) for i in range(3)]
    fd = arm.forward_dynamics_derivatives(*args)
    assert fd.d_q.shape == fd.d_dq.shape == fd.minv.shape == (5, 2, 2)
    assert arm.inverse_dynamics(*args).shape == (5, 2)


def test_matrices_keep_several_batch_axes_in_front():
    arm = analytic_arm(PARAMS)
    q = RNG.normal(size=(3, 4, 2))
    for f, shape in ((arm.mass_matrix, (3, 4, 2, 2)), (arm.inverse_mass_matrix, (3, 4, 2, 2)),
                     (arm.gravity, (3, 4, 2)), (arm.link_points_2d, (3, 4, 3, 2))):
        out = f(q)
        assert out.shape == shape
        np.testing.assert_array_equal(out[2, 1], f(q[2, 1]))


def test_as_batch_gives_contiguous_float64_and_passes_a_ready_array_through():
    ready = np.ones((3, 2))
    assert P._as_batch(ready, (3, 2)) is ready  # no copy on the hot path
    for a in (np.arange(6).reshape(3, 2), np.ones((3, 2), np.float32), np.ones((2, 3)).T, 0.5):
        out = P._as_batch(a, (3, 2))
        assert out.dtype == np.float64 and out.flags.c_contiguous and out.shape == (3, 2)
        np.testing.assert_array_equal(out, np.broadcast_to(np.asarray(a, dtype=float), (3, 2)))


def test_the_defaults_are_a_healthy_arm_without_disturbance():
    zeros = np.zeros((3, 2))
    np.testing.assert_array_equal(P.state_derivative(X, U, PARAMS), P.state_derivative(X, U, PARAMS, zeros, zeros))
    np.testing.assert_array_equal(P.euler_step(X, U, 1e-3, PARAMS), P.euler_step(X, U, 1e-3, PARAMS, zeros, zeros))
    for integrator in P.INTEGRATORS:
        pl = P.Plant(params=PARAMS, integrator=integrator)
        np.testing.assert_array_equal(pl.advance(X, U, 0.0, 1e-3), pl.advance(X, U, 0.0, 1e-3, zeros))
        np.testing.assert_array_equal(pl.step(X, U, 0.0, 1e-3), pl.step(X, U, 0.0, 1e-3, zeros))


def test_disturbance_at_a_float32_time_is_the_float64_value():
    t = np.array([0.1, 0.7], dtype=np.float32)
    d = P.Plant(disturbance_amplitude=2.0).disturbance(t)
    assert d.dtype == np.float64
    np.testing.assert_array_equal(d, P.Plant(disturbance_amplitude=2.0).disturbance(t.astype(float)))
