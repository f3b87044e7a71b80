"""NTSC and SMC control laws: the equations, the verifiable ψ decay (SPEC §3), batching."""

import numpy as np
import pytest

from fdd_ftc.control.ftc import make_controller
from fdd_ftc.control.gains import NTSCGains, SMCGains
from fdd_ftc.control.ntsc import NTSC, ntsc_terms, torque_for_acceleration
from fdd_ftc.control.smc import SMC
from fdd_ftc.loop import simulate
from fdd_ftc.params import ArmParams
from fdd_ftc.plant import drift, mass_matrix, rk4_step
from fdd_ftc.scenario import Scenario

# A start where ė stays away from 0 over 5 μ, so the ε regularisation (D14) plays no part.
X0_CLEAN = (-0.3, 0.7, 2.0, 1.0)


def test_torque_for_acceleration_is_b_inverse_times_acc_minus_drift():
    p = ArmParams(m1=1.3, m2=0.7, l1=1.1, l2=0.9, lc1=0.5, lc2=0.4, I1=0.1, I2=0.05)
    rng = np.random.default_rng(3)
    x, acc = rng.normal(size=(7, 4)) * 2, rng.normal(size=(7, 2)) * 3
    ref = np.einsum("...ij,...j->...i", mass_matrix(x[:, :2], p), acc - drift(x, p))
    np.testing.assert_allclose(torque_for_acceleration(x, acc, p), ref, rtol=1e-12, atol=1e-12)


def test_ntsc_law_gives_the_manifold_acceleration():
    """On the nominal model, θ̈ = θ̈d + ë*, and ψ̇ from Eq. 24 equals −ψ/μ wherever ė ≠ 0."""
    p, g = ArmParams(), NTSCGains(eps=1e-12)
    rng = np.random.default_rng(0)
    x = rng.normal(size=(5, 4))
    ref = (np.array([0.1, -0.2]), np.array([0.3, 0.4]), np.array([-0.5, 0.6]))
    out = NTSC(p, g)(0.0, x, ref, None, None)
    acc = np.einsum("...ij,...j->...i", np.linalg.inv(mass_matrix(x[:, :2], p)), out.u) + drift(x, p)
    e, de = x[:, :2] - ref[0], x[:, 2:] - ref[1]
    psi = out.extras["psi"]
    np.testing.assert_allclose(psi, e + np.sign(de) * np.abs(de) ** (5 / 3) / 5.0)  # Eqs. 21-22 (D13)
    psi_dot = de + (5 / (3 * 5.0)) * np.abs(de) ** (5 / 3 - 1) * (acc - ref[2])  # Eq. 24
    np.testing.assert_allclose(psi_dot, -psi / 0.05, rtol=1e-9)  # Eq. 23


def test_printed_variant_uses_exponent_one_minus_q_over_p():
    g_d, g_p = NTSCGains(), NTSCGains(variant="printed")
    e, de = np.array([[0.2, -0.1]]), np.array([[0.5, -2.0]])
    psi, edd_d = ntsc_terms(e, de, g_d)
    _, edd_p = ntsc_terms(e, de, g_p)
    base = -(3 * 5.0 / 5) * (de + psi / 0.05)
    np.testing.assert_allclose(edd_d, base * (np.abs(de) + 1e-3) ** (1 - 5 / 3))
    np.testing.assert_allclose(edd_p, base * (np.abs(de) + 1e-3) ** (1 - 3 / 5))


def _psi_decay_error(Te: float, variant: str = "derived") -> float:
    sc = Scenario(name="decay", horizon=0.25, Te=Te, u_max=None, x0=X0_CLEAN)  # no noise/fault/saturation
    r = simulate(sc, NTSC(sc.arm, NTSCGains(variant=variant)))
    psi = r.extras["control/psi"][0]
    exact = psi[0] * np.exp(-r.t / 0.05)[:, None]
    return float(np.max(np.abs(psi - exact)) / np.max(np.abs(psi[0])))


def test_psi_decays_as_exponential_and_the_discretisation_error_shrinks_with_Te():
    """SPEC §3: ψ(t) = ψ(0) e^{−t/μ} on the exact model; ZOH makes the error O(Te)."""
    err_1ms, err_05ms = _psi_decay_error(1e-3), _psi_decay_error(5e-4)
    assert err_1ms < 0.01 and err_05ms < 0.005
    assert 1.8 < err_1ms / err_05ms < 2.2  # first order in Te


def test_printed_variant_does_not_follow_the_manifold():
    assert _psi_decay_error(5e-4, "printed") > 0.1


def test_d15_robustness_term_opposes_psi_and_vanishes_without_dm():
    p = ArmParams()
    x = np.array([[0.3, 0.2, 0.5, -0.4], [-0.3, 0.1, -0.5, 0.4]])
    ref = (np.zeros(2), np.zeros(2), np.zeros(2))
    base = NTSC(p, NTSCGains())(0.0, x, ref)
    rob = NTSC(p, NTSCGains(dm=0.1))(0.0, x, ref)
    # acceleration change = D⁻¹ Δu = −dm tanh(ψ/φ): sign opposite to ψ
    dacc = np.einsum("...ij,...j->...i", np.linalg.inv(mass_matrix(x[:, :2], p)), rob.u - base.u)
    psi = base.extras["psi"]
    np.testing.assert_allclose(dacc, -0.1 * np.tanh(psi / 0.01), atol=1e-12)
    assert np.all(np.sign(dacc) == -np.sign(psi))


def test_d15_term_improves_tracking_under_a_bounded_disturbance():
    sc = Scenario(name="dist", horizon=2.0, disturbance=2.0, u_max=None, x0=X0_CLEAN)
    r0 = simulate(sc, NTSC(sc.arm, NTSCGains()))
    r1 = simulate(sc, NTSC(sc.arm, NTSCGains(dm=2.0)))
    after = r0.t >= 1.0
    assert np.abs(r1.error[:, after]).max() < np.abs(r0.error[:, after]).max()


def test_smc_law_and_sliding():
    """ṡ = −k sgn(s) on the nominal model: s reaches 0 by |s0|/k and then stays within one switching step."""
    sc = Scenario(name="smc", horizon=1.0, u_max=None, x0=X0_CLEAN)
    r = simulate(sc, SMC(sc.arm, SMCGains(lam=5.0, k=5.0)))
    s = r.extras["control/s"][0]
    t_reach = np.abs(s[0]) / 5.0
    for j in range(2):
        after = r.t > t_reach[j] + 0.01
        assert np.abs(s[after, j]).max() < 5.0 * sc.Te * 1.01
    # the discontinuous term switches every few samples: the torque chatters
    assert np.sum(np.abs(np.diff(np.sign(s[r.t > 0.5]), axis=0)) > 0) > 100


@pytest.mark.parametrize("name", ["ntsc", "smc", "ntsc_ftc", "smc_ftc"])
def test_batch_with_per_run_gains_equals_single_runs(name):
    p = ArmParams()
    betas = np.array([[5.0, 5.0], [8.0, 3.0], [2.0, 12.0]])
    ps, qs = np.array([[5, 5], [7, 9], [5, 11]]), np.array([[3, 3], [5, 7], [3, 7]])
    lams = np.array([[5.0, 5.0], [2.0, 9.0], [7.0, 1.0]])
    rng = np.random.default_rng(7)
    x = rng.normal(size=(3, 4))
    rho_hat, flags = rng.uniform(-0.2, 1.0, size=(3, 2)), rng.uniform(size=(3, 2)) > 0.4
    ref = (np.array([0.1, 0.9]), np.array([1.0, -0.1]), np.array([-0.1, -0.9]))

    def build(i=None):
        if i is None:
            return make_controller(name, p, ntsc=NTSCGains(beta=betas, p=ps, q=qs), smc=SMCGains(lam=lams))
        return make_controller(name, p, ntsc=NTSCGains(beta=betas[i], p=ps[i], q=qs[i]), smc=SMCGains(lam=lams[i]))

    c = build()
    c.reset(3)
    batch = c(0.0, x, ref, rho_hat, flags)
    for i in range(3):
        one = build(i)
        one.reset(1)
        single = one(0.0, x[i : i + 1], ref, rho_hat[i : i + 1], flags[i : i + 1])
        np.testing.assert_array_equal(batch.u[i : i + 1], single.u)
        for k in batch.extras:
            np.testing.assert_array_equal(batch.extras[k][i : i + 1], single.extras[k])


def test_closed_loop_batch_equals_single_runs():
    sc = Scenario(name="b", horizon=0.5, seeds=(0, 1, 2))
    from fdd_ftc.paper_scenarios import constant_noise

    sc = sc.with_(noise=constant_noise(1e-6, 1e-4))
    gains = NTSCGains(mu=np.array([[0.05, 0.05], [0.1, 0.02], [0.2, 0.3]]))
    batch = simulate(sc, NTSC(sc.arm, gains))
    for i, seed in enumerate(sc.seeds):
        one = simulate(sc, NTSC(sc.arm, NTSCGains(mu=gains.mu[i])), seeds=(seed,))
        np.testing.assert_allclose(batch.x[i], one.x[0], rtol=0, atol=1e-12)


def test_controllers_integrate_with_rk4_without_the_loop():
    """The blocks work on their own: a hand-written loop with the plant's RK4 (tracking after 2 s)."""
    p, Te = ArmParams(), 1e-3
    from fdd_ftc.reference import Reference

    ref = Reference()
    for c in (NTSC(p), SMC(p)):
        x = np.array([[0.5, 0.5, np.pi / 2, np.pi]])
        c.reset(1)
        for k in range(2000):
            u = c(k * Te, x, ref.sample(k * Te), None, None).u
            x = rk4_step(x, u, k * Te, Te, p)
        assert np.abs(x[0, :2] - ref.sample(2.0)[0]).max() < 2e-3


@pytest.mark.parametrize("name", ["ntsc", "ntsc_printed", "ntsc_dm", "smc"])
def test_compiled_law_matches_the_numpy_reference(name):
    """The numba kernels (fdd_ftc.kernels) compute the same law as the numpy definition, to round-off."""
    p = ArmParams(m1=1.3, m2=0.7, l1=1.1, l2=0.9, lc1=0.5, lc2=0.4, I1=0.1, I2=0.05)
    rng = np.random.default_rng(11)
    B = 6
    x = rng.normal(size=(B, 4)) * 1.5
    x[0, 2:] = [0.0, 1e-9]  # ė = 0 and tiny: the ε-regularised factor (D14)
    ref = (np.array([0.2, 0.9]), np.array([0.8, -0.3]), np.array([-0.2, -0.9]))
    mu = rng.uniform(0.01, 0.5, size=(B, 2))
    if name == "smc":
        c = SMC(p, SMCGains(lam=rng.uniform(1, 9, size=(B, 2)), k=[5.0, 2.0]))
    else:
        g = NTSCGains(mu=mu, beta=[5.0, 2.5], p=[5, 7], q=[3, 5], dm=0.3 if name == "ntsc_dm" else 0.0,
                      variant="printed" if name == "ntsc_printed" else "derived")
        c = NTSC(p, g)
    c.reset(B)
    fast, ref_out = c(0.0, x, ref), c._numpy(0.0, x, ref)
    np.testing.assert_allclose(fast.u, ref_out.u, rtol=1e-12, atol=1e-9)
    for k in ref_out.extras:
        np.testing.assert_allclose(fast.extras[k], ref_out.extras[k], rtol=1e-12, atol=1e-15)


def test_computed_torque_is_the_inverse_dynamics_of_the_pd_acceleration_and_checks_its_gains():
    """Issue 17 (survivors of `make mutants`): u = D(θ)(θ̈d − Kp e − Kd ė) + C θ̇ + g with e = θ − θd (D23), the
    acceleration computed here by hand; e is returned; a gain <= 0 or a foreign arm is an error naming the field."""
    from fdd_ftc.control.computed_torque import ComputedTorque
    from fdd_ftc.control.ntsc import torque_for_acceleration
    from fdd_ftc.errors import ConfigError
    from fdd_ftc.params import ArmParams

    x = np.array([[0.3, -0.2, 0.5, 0.1], [1.0, 0.4, -0.3, 0.2]])
    thd, dthd, ddthd = np.array([0.1, 0.2]), np.array([0.0, 0.3]), np.array([0.5, -0.4])
    law = ComputedTorque(kp=7.0, kd=3.0)
    out = law(0.0, x, (thd, dthd, ddthd))
    e, de = x[:, :2] - thd, x[:, 2:] - dthd
    np.testing.assert_array_equal(out.extras["e"], e)
    np.testing.assert_allclose(out.u, torque_for_acceleration(x, ddthd - 7.0 * e - 3.0 * de, ArmParams()), rtol=1e-12)
    assert not np.allclose(out.u, ComputedTorque()(0.0, x, (thd, dthd, ddthd)).u)  # the gains matter
    for kwargs, field in (({"kp": 0.0}, "computed_torque.kp"), ({"kd": -1.0}, "computed_torque.kd"),
                          ({"arm": "ur5"}, "computed_torque.arm")):
        with pytest.raises(ConfigError) as err:
            ComputedTorque(**kwargs)
        assert err.value.field == field
