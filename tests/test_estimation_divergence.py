"""Divergence and dropouts in the filters (issue 9; `fdd_ftc.estimation.ekf`, `run_filter`).

A run whose state or covariance stops being finite or P positive definite is stopped: ``diverged_at`` holds
its time, every later entry is NaN, and the other runs of the batch are untouched. A NaN measurement is a
dropout: the filter predicts only. Both on the compiled and on the numpy path.
"""

import numpy as np
import pytest

from fdd_ftc import kernels
from fdd_ftc.control import ComputedTorque
from fdd_ftc.estimation import make_filter, run_filter
from fdd_ftc.estimation.linalg import is_positive_definite
from fdd_ftc.experiments.common import diverged_at
from fdd_ftc.loop import simulate
from fdd_ftc.paper_scenarios import constant_noise
from fdd_ftc.scenario import Fault, Scenario

PATHS = [pytest.param(True, id="compiled"), pytest.param(False, id="numpy")]
PER_SAMPLE = ("x_hat", "p_diag", "q_hat_diag", "r_hat_diag", "innovation", "nis")


@pytest.fixture(scope="module")
def recorded():
    sc = Scenario(name="divergence-test", horizon=0.6, noise=constant_noise(1e-6, 1e-4), seeds=(0, 1, 2, 3),
                  faults=(Fault(actuator=1, magnitude=0.5, start=0.3),))
    res = simulate(sc, ComputedTorque(sc.arm))
    return sc, res.u_applied, res.y


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("enabled", PATHS)
def test_a_diverging_run_is_stopped_and_marked_the_others_continue(monkeypatch, recorded, enabled):
    monkeypatch.setattr(kernels, "ENABLED", enabled)
    sc, u, y = recorded
    y = y.copy()
    y[1, 200:] *= 1e155  # run 1: wildly scaled measurements from sample 200 on -> ξ ξᵀ overflows
    y[3, 100:] = 1e300
    res = run_filter("a_aekf", u, y, Te=sc.Te)
    assert np.isinf(res.diverged_at[[0, 2]]).all() and np.isfinite(res.diverged_at[[1, 3]]).all()
    assert res.diverged.tolist() == [False, True, False, True]
    for b in (1, 3):
        k = int(round(res.diverged_at[b] / sc.Te))
        assert 100 <= k < y.shape[1]
        assert res.t[k] == res.diverged_at[b]
        for key in PER_SAMPLE:
            a = getattr(res, key)[b]
            assert np.isnan(a[k:]).all(), f"{key} of run {b} not NaN from sample {k}"
            before = ~np.isnan(a[1:k]) if key == "nis" else np.isfinite(a[1:k])  # NIS may overflow to inf: a diagnostic
            assert before.all(), f"{key} of run {b} not finite before sample {k}"
        assert not res.guard_r[b, k:].any() and not res.guard_q[b, k:].any()
        assert np.isnan(res.Q_final[b]).all() and np.isnan(res.R_final[b]).all()
    # the experiments' own test (first non-finite sample) agrees with the filter's mark
    np.testing.assert_array_equal(diverged_at(res.t, res.x_hat), res.diverged_at)
    # the runs that did not diverge are exactly what they are alone
    alone = run_filter("a_aekf", u[[0, 2]], y[[0, 2]], Te=sc.Te)
    for key in PER_SAMPLE:
        np.testing.assert_allclose(getattr(res, key)[[0, 2]], getattr(alone, key), rtol=1e-12, atol=0, err_msg=key)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("enabled", PATHS)
def test_the_eig_clip_guard_leaves_a_non_finite_update_to_the_divergence_test(monkeypatch, recorded, enabled):
    """An update of R̂ that overflowed is not finite, so there is no spectrum to clip (an eigendecomposition of inf
    fails): the guard leaves it, and the divergence test stops the run."""
    monkeypatch.setattr(kernels, "ENABLED", enabled)
    sc, u, y = recorded
    y = y.copy()
    y[3, 100:] = 1e300  # ξ ξᵀ overflows to inf from sample 100
    res = run_filter("a_aekf", u, y, Te=sc.Te, guard="eig_clip")
    assert res.diverged.tolist() == [False, False, False, True]
    k = int(round(res.diverged_at[3] / sc.Te))
    assert 100 <= k < y.shape[1] and np.isnan(res.x_hat[3, k:]).all() and np.isfinite(res.x_hat[3, 1:k]).all()


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("enabled", PATHS)
def test_an_unguarded_filter_is_stopped_when_p_goes_indefinite(monkeypatch, recorded, enabled):
    """guard="off" (the plain Algorithm 2 update) loses positive definiteness in its first samples: every run
    is stopped at the sample where P stopped being positive definite (checked here by eigenvalues)."""
    monkeypatch.setattr(kernels, "ENABLED", enabled)
    sc, u, y = recorded
    f = make_filter("a_ekf", guard="off", Te=sc.Te)
    f.reset(u.shape[0])
    stopped = np.full(u.shape[0], -1)
    for k in range(1, 50):
        alive = f.diverged_k < 0
        f.step(u[:, k - 1], y[:, k])
        newly = alive & (f.diverged_k >= 0)
        stopped[newly] = k
        assert (f.diverged_k[newly] == k).all()
        live = f.diverged_k < 0  # a run still going has a positive definite P (to τ = 1e-12) and finite state
        assert np.isfinite(f.x[live]).all() and is_positive_definite(f.P[live], 1e-12).all()
    assert (stopped > 0).all()


@pytest.mark.parametrize("enabled", PATHS)
@pytest.mark.parametrize("name", ["ekf", "a_ekf", "aekf", "a_aekf"])
def test_a_nan_measurement_is_predict_only(monkeypatch, recorded, name, enabled):
    monkeypatch.setattr(kernels, "ENABLED", enabled)
    sc, u, y = recorded
    y = y.copy()
    drop = np.zeros(y.shape[:2], dtype=bool)
    drop[0, 50:60] = True  # a 10-sample dropout on run 0
    drop[2, 1::3] = True  # every third sample on run 2
    y[1, 70, 1] = np.nan  # one entry of one sample on run 1
    drop[1, 70] = True
    y[drop] = np.nan
    f, twin = make_filter(name, Te=sc.Te), make_filter(name, Te=sc.Te)
    f.reset(4)
    twin.reset(4)
    for k in range(1, 120):
        x, P, Q, R, upd = f.x.copy(), f.P.copy(), f.Q.copy(), f.R.copy(), f.updates.copy()
        f.step(u[:, k - 1], y[:, k])
        x_prior, F = f.model.predict(x, u[:, k - 1])
        P_prior = F @ P @ np.swapaxes(F, 1, 2)
        P_prior = 0.5 * (P_prior + np.swapaxes(P_prior, 1, 2)) + Q
        d = drop[:, k]
        np.testing.assert_allclose(f.x[d], x_prior[d], rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(f.P[d], P_prior[d], rtol=1e-12, atol=1e-15)
        np.testing.assert_array_equal(f.Q[d], Q[d])  # no adaptation at a dropout
        np.testing.assert_array_equal(f.R[d], R[d])
        np.testing.assert_array_equal(f.updates, upd + ~d)  # the k of Γ_k counts measurement updates
        assert np.isnan(f.innovation[d]).all() and np.isnan(f.nis[d]).all() and np.isfinite(f.nis[~d]).all()
        assert not (f.guard_r[d] | f.guard_q[d]).any()
    assert (f.diverged_k < 0).all()
    res = run_filter(name, u[:, :120], y[:, :120], Te=sc.Te)  # the record in one call: the same
    np.testing.assert_allclose(res.x_hat[:, -1], f.x, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(np.isnan(res.nis[:, 1:]), drop[:, 1:120])


def test_all_measurements_dropped_is_the_open_loop_prediction(recorded):
    sc, u, y = recorded
    res = run_filter("a_aekf", u[:, :80], np.full_like(y[:, :80], np.nan), Te=sc.Te, x0=(0.1, 0.2, 0.0, 0.0, 0.0, 0.0))
    f = make_filter("a_aekf", Te=sc.Te)
    x = np.tile([0.1, 0.2, 0.0, 0.0, 0.0, 0.0], (4, 1))
    for k in range(1, 80):
        x = f.model.predict(x, u[:, k - 1])[0]
        np.testing.assert_allclose(res.x_hat[:, k], x, rtol=1e-13, atol=1e-15)
    assert np.isnan(res.innovation[:, 1:]).all() and not res.guard_r.any() and np.isinf(res.diverged_at).all()


def test_inf_in_measurements_or_non_finite_inputs_are_config_errors(recorded):
    from fdd_ftc.errors import ConfigError

    sc, u, y = recorded
    y = y.copy()
    y[0, 3, 0] = np.inf
    with pytest.raises(ConfigError, match="y"):
        run_filter("a_ekf", u, y, Te=sc.Te)
    u = u.copy()
    u[0, 3, 0] = np.nan
    with pytest.raises(ConfigError, match="u"):
        run_filter("a_ekf", u, np.zeros_like(u), Te=sc.Te)


def _first_non_finite(name, u, y, Te, monkeypatch):
    """The first sample k at which x̂, P (adaptive: Q̂, R̂) of run 0 is not finite, by the numpy reference
    with the divergence stop switched off, and which of (x̂, P, Q̂, R̂) are finite there."""
    from fdd_ftc.estimation.ekf import AdaptiveEKF

    with monkeypatch.context() as m:
        m.setattr(kernels, "ENABLED", False)
        m.setattr(AdaptiveEKF, "_stop_diverged", lambda self, alive: None)
        f = make_filter(name, Te=Te)
        f.reset(1)
        for k in range(1, u.shape[1]):
            with np.errstate(all="ignore"):
                f.step(u[:1, k - 1], y[:1, k])
            finite = [bool(np.isfinite(a).all()) for a in (f.x, f.P, f.Q, f.R)]
            if not all(finite[:2]) or (f.adaptive and not all(finite)):
                return k, finite
    raise AssertionError("the run never stopped being finite")


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("enabled", PATHS)
@pytest.mark.parametrize("name", ["aekf", "a_aekf"])
def test_a_run_is_stopped_at_the_first_sample_whose_state_is_not_finite_while_its_covariances_are(
        monkeypatch, recorded, name, enabled):
    """A measurement of 1e307 makes K ξ overflow in x̂ at that sample, while P (which does not read y) and, with
    the guards, Q̂ and R̂ are still finite: the state alone stops the run, at that sample, not at the next one."""
    sc, u, y = recorded
    y = y.copy()
    y[0, 60, 0] += 1e307
    k, finite = _first_non_finite(name, u, y, sc.Te, monkeypatch)
    assert k == 60 and finite == [False, True, True, True]  # the case this test is about
    monkeypatch.setattr(kernels, "ENABLED", enabled)
    res = run_filter(name, u, y, Te=sc.Te)
    assert res.diverged.tolist() == [True, False, False, False]
    assert res.diverged_at[0] == res.t[60]
    assert np.isnan(res.x_hat[0, 60:]).all() and np.isfinite(res.x_hat[0, :60]).all()


@pytest.mark.parametrize("enabled", PATHS)
@pytest.mark.parametrize("scale, eps, stopped", [
    pytest.param(1e-4, 1e-14, True, id="small-P-stopped"),  # τ max P_ii = 1e-16 < ε < τ = 1e-12
    pytest.param(1e3, 1e-12, False, id="large-P-kept"),  # τ / max P_ii = 1e-15 < ε < τ max P_ii = 1e-9
])
def test_the_positive_definiteness_tolerance_is_tau_times_the_largest_diagonal_entry_of_p(
        monkeypatch, recorded, enabled, scale, eps, stopped):
    """P = scale I but for ρ₂'s variance −ε, u = 0 and no process noise on ρ: ρ does not enter θ̈ (u = 0) nor the
    measurement, so P⁺'s ρ block is P's, and P⁺ + τ max_i |P⁺_ii| I (τ = DIVERGENCE_TOL) decides. ε is set between
    the tolerance and the one a tolerance not scaled (τ) or scaled the wrong way (τ / max P_ii) would give."""
    from fdd_ftc.estimation.ekf import DIVERGENCE_TOL as tau

    monkeypatch.setattr(kernels, "ENABLED", enabled)
    sc, u, _ = recorded
    f = make_filter("aekf", Te=sc.Te)
    f.reset(1)
    P = np.diag([scale] * 5 + [-eps])[None]
    Q = f.Q.copy()
    Q[:, 4:, :] = Q[:, :, 4:] = 0.0
    f.P, f.Q = np.ascontiguousarray(P), np.ascontiguousarray(Q)
    reference = make_filter("aekf", Te=sc.Te)  # the same sample by the numpy reference, never stopped
    reference.reset(1)
    reference.P, reference.Q = P.copy(), Q.copy()
    with monkeypatch.context() as m:
        m.setattr(kernels, "ENABLED", False)
        m.setattr(type(reference), "_stop_diverged", lambda self, alive: None)
        reference.step(np.zeros((1, 2)), np.zeros((1, 2)))
    P1 = reference.P[0]
    np.testing.assert_array_equal(P1[4:, 4:], P[0, 4:, 4:])  # the ρ block went through untouched
    pmax = np.abs(np.diag(P1)).max()
    lowest = lambda shift: np.linalg.eigvalsh(P1 + shift * np.eye(6)).min()  # noqa: E731
    assert (lowest(tau * pmax) <= 0) == stopped  # the criterion, by eigenvalues
    # a tolerance not scaled would keep the small P, one scaled the wrong way would stop the large one
    other = tau if stopped else tau / pmax
    assert (lowest(other) <= 0) != stopped
    f.step(np.zeros((1, 2)), np.zeros((1, 2)))
    assert (f.diverged_k[0] == 1) == stopped
    assert np.isnan(f.x).all() == stopped
