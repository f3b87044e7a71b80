"""The readings of Algorithm 2 / Eq. 15 (D25, D26; `fdd_ftc.estimation.ekf`): guard, guard_trigger, q_shape.

Each option is checked against its definition, computed here independently from a twin filter with
``guard="off"`` stepped from the same state (its estimate is the plain update ``X̂off = (1 − Γ) X̂ + Γ U``),
on the compiled and the numpy path; the non-printed guards keep R̂, Q̂ symmetric positive definite over a
long noisy run; a bad option is a ConfigError naming the field and the allowed values.
"""

import numpy as np
import pytest

from fdd_ftc import kernels
from fdd_ftc.control import ComputedTorque
from fdd_ftc.errors import ConfigError
from fdd_ftc.estimation import FilterConfig, make_filter, run_filter
from fdd_ftc.estimation.linalg import is_positive_definite
from fdd_ftc.loop import simulate
from fdd_ftc.paper_scenarios import constant_noise
from fdd_ftc.scenario import Fault, Scenario

B = 6
STATE = ("x", "P", "Q", "R", "innovation", "nis", "guard_r", "guard_q", "guard_r_count", "guard_q_count", "updates",
         "diverged_k", "k")
PATHS = [pytest.param(True, id="compiled"), pytest.param(False, id="numpy")]


@pytest.fixture(scope="module")
def recorded():
    sc = Scenario(name="readings-test", horizon=2.0, noise=constant_noise(1e-6, 1e-4), seeds=(0, 1, 2),
                  faults=(Fault(actuator=1, magnitude=0.5, start=1.0),))
    return sc, simulate(sc, ComputedTorque(sc.arm))


def _inputs(seed=0, steps=60):
    """Torques and noisy angle measurements far from the filter's x̂0 = 0: the guard fires often."""
    rng = np.random.default_rng(seed)
    t = np.arange(steps)[:, None, None] * 1e-3
    u = 5.0 * np.sin(2 * np.pi * t + rng.uniform(0, 1, (1, B, 2))) + 10.0
    y = 0.3 * np.sin(np.pi * t + rng.uniform(0, 1, (1, B, 2))) + 0.01 * rng.standard_normal((steps, B, 2))
    return u, y


def _copy_state(dst, src):
    for a in STATE:
        v = getattr(src, a)
        setattr(dst, a, v.copy() if isinstance(v, np.ndarray) else v)


def _clip(X, floor):
    w, V = np.linalg.eigh(X)
    C = (V * np.maximum(w, np.maximum(floor, 1e-12 * w[:, -1:]))[:, None, :]) @ np.swapaxes(V, 1, 2)
    return 0.5 * (C + np.swapaxes(C, 1, 2))


@pytest.mark.parametrize("enabled", PATHS)
@pytest.mark.parametrize("trigger", ["not_pd", "neg_diag"])
@pytest.mark.parametrize("guard", ["forgetting_abs", "forgetting_max", "eig_clip"])
@pytest.mark.parametrize("name", ["a_ekf", "a_aekf"])
def test_fallbacks_follow_their_definitions(monkeypatch, name, guard, trigger, enabled):
    monkeypatch.setattr(kernels, "ENABLED", enabled)
    u, y = _inputs()
    Q0 = np.diag(np.linspace(1.0, 2.0, 6 if name == "a_aekf" else 4)) * 1e-6  # unequal: floors per entry
    R0 = np.diag([1e-4, 3e-4])
    settings = dict(Q0=Q0, R0=R0, guard_trigger=trigger)
    f, off = make_filter(name, guard=guard, **settings), make_filter(name, guard="off", **settings)
    f.reset(B)
    off.reset(B)
    fired_r = fired_q = kept_r = kept_q = 0
    for k in range(len(u)):
        X = {"R": f.R.copy(), "Q": f.Q.copy()}
        _copy_state(off, f)
        f.step(u[k], y[k])
        off.step(u[k], y[k])
        g = f.gamma(int(f.updates[0]))
        live = (f.diverged_k < 0) & (off.diverged_k < 0)  # a run the twin stopped has no plain update to compare
        for key, fired, X0 in (("R", f.guard_r[live], R0), ("Q", f.guard_q[live], Q0)):
            plain, X[key] = getattr(off, key)[live], X[key][live]  # (1 − Γ) X̂ + Γ U
            scale = np.abs(plain).max(initial=0) + np.abs(X[key]).max(initial=0)
            # the trigger, evaluated on the plain update
            if trigger == "neg_diag":
                expect = (np.diagonal(plain, axis1=1, axis2=2) < 0).any(axis=1)
            else:
                expect = np.linalg.eigvalsh(plain).min(axis=1) <= 0
                clear = np.abs(np.linalg.eigvalsh(plain)).min(axis=1) > 1e-9 * scale  # away from the boundary
                fired, expect = fired[clear], expect[clear]
            np.testing.assert_array_equal(fired, expect, err_msg=f"{key} trigger at step {k}")
            fired = (f.guard_r if key == "R" else f.guard_q)[live]
            dU = (np.diagonal(plain, axis1=1, axis2=2) - (1 - g) * np.diagonal(X[key], axis1=1, axis2=2)) / g
            if guard == "forgetting_abs":
                fb = (1 - g) * X[key] + g * np.einsum("bi,ij->bij", np.abs(dU), np.eye(dU.shape[1]))
            elif guard == "forgetting_max":
                fb = (1 - g) * X[key] + g * np.einsum("bi,ij->bij", np.maximum(dU, np.diag(X0)), np.eye(dU.shape[1]))
            else:
                fb = _clip(plain, np.linalg.eigvalsh(X0).min())
            expected = np.where(fired[:, None, None], fb, plain)
            np.testing.assert_allclose(getattr(f, key)[live], expected, rtol=0, atol=1e-9 * scale, err_msg=f"{key} at step {k}")
            n_fired = int(fired.sum())
            if key == "R":
                fired_r, kept_r = fired_r + n_fired, kept_r + live.sum() - n_fired
            else:
                fired_q, kept_q = fired_q + n_fired, kept_q + live.sum() - n_fired
    assert min(fired_r, fired_q, kept_r, kept_q) > 0, "both branches of the guard must be exercised"


@pytest.mark.parametrize("enabled", PATHS)
@pytest.mark.parametrize("q_shape", ["diagonal", "velocity"])
@pytest.mark.parametrize("name", ["a_ekf", "a_aekf"])
def test_q_shape_adapts_only_its_entries(monkeypatch, name, q_shape, enabled):
    """From the same state, a shaped update that the guard lets through equals the full one on the adapted
    entries and Q̂0 elsewhere; over a run the fixed entries stay at Q̂0 exactly, under every guard."""
    monkeypatch.setattr(kernels, "ENABLED", enabled)
    u, y = _inputs(1, steps=40)
    n = 6 if name == "a_aekf" else 4
    Q0 = np.diag(np.linspace(1.0, 2.0, n)) * 1e-6
    if q_shape == "diagonal":
        mask = np.eye(n, dtype=bool)
    else:
        mask = np.zeros((n, n), dtype=bool)
        mask[2:4, 2:4] = True
        mask[4:, 4:] = True
    shaped, full = make_filter(name, q_shape=q_shape, Q0=Q0), make_filter(name, Q0=Q0)
    shaped.reset(B)
    full.reset(B)
    compared = 0
    for k in range(len(u)):
        _copy_state(full, shaped)
        shaped.step(u[k], y[k])
        full.step(u[k], y[k])
        plain = ~shaped.guard_q & ~full.guard_q & (shaped.diverged_k < 0) & (full.diverged_k < 0)
        np.testing.assert_array_equal(shaped.Q[plain], np.where(mask, full.Q[plain], Q0), err_msg=f"step {k}")
        compared += int(plain.sum())
    assert compared > 0
    for guard in ("printed", "biased", "forgetting_abs", "forgetting_max", "eig_clip"):
        f = make_filter(name, guard=guard, q_shape=q_shape, Q0=Q0)
        f.reset(B)
        for k in range(len(u)):
            f.step(u[k], y[k])
            assert (f.Q[:, ~mask] == Q0[~mask]).all(), f"{guard}: a fixed entry moved at step {k}"
        assert f.guard_q_count.sum() > 0, f"{guard}: the guard never fired"


@pytest.mark.parametrize("guard", ["biased", "forgetting_abs", "forgetting_max", "eig_clip"])
@pytest.mark.parametrize("name", ["a_ekf", "a_aekf"])
def test_non_printed_guards_keep_the_estimates_positive_definite(recorded, name, guard):
    """2 s (2000 samples) of noisy closed-loop data, 3 runs, the paper's Q̂0 = R̂0 = 1e-20: after every sample
    R̂ and Q̂ are exactly symmetric and positive definite (pivot test), and no run diverges.

    One exception, by definition: ``forgetting_abs`` at the first update (Γ_1 = 1) is ``diag(|diag U|)``, and
    the augmented filter's ρ entries of U_Q are exactly 0 there (ρ is not yet correlated with the measured
    angles, so K_ρ = 0 and P⁺_ρρ = (F P⁺ Fᵀ)_ρρ): positive semi-definite only, then definite from Γ_2 < 1 on."""
    sc, res = recorded
    f = make_filter(name, guard=guard, Q0=1e-20, R0=1e-20, Te=sc.Te)
    f.reset(3)
    fired = 0
    for k in range(1, res.y.shape[1]):
        f.step(res.u_applied[:, k - 1], res.y[:, k])
        for X in (f.R, f.Q):
            assert np.array_equal(X, np.swapaxes(X, 1, 2)), f"not symmetric at sample {k}"
            tol = 1e-12 if (guard == "forgetting_abs" and k == 1) else 0.0  # semi-definite: PD once shifted
            assert is_positive_definite(X, tol).all(), f"not positive definite at sample {k}"
        fired += int(f.guard_r.sum() + f.guard_q.sum())
    assert (f.diverged_k < 0).all() and fired > 0


@pytest.mark.parametrize("field, value", [
    ("guard", "sometimes"), ("guard_trigger", "always"), ("q_shape", "block"), ("guard", 3), ("q_shape", None),
])
def test_unknown_options_are_config_errors_listing_the_allowed_values(recorded, field, value):
    sc, res = recorded
    allowed = {"guard": "forgetting_abs", "guard_trigger": "neg_diag", "q_shape": "velocity"}[field]
    for make in (lambda: FilterConfig(name="a_aekf", **{field: value}), lambda: make_filter("a_ekf", **{field: value}),
                 lambda: run_filter("a_aekf", res.u_applied[:, :5], res.y[:, :5], Te=sc.Te, **{field: value})):
        with pytest.raises(ConfigError) as err:
            make()
        assert err.value.field == f"filter.{field}" and allowed in str(err.value)


def test_unknown_setting_is_a_config_error(recorded):
    sc, res = recorded
    with pytest.raises(ConfigError) as err:
        run_filter("a_aekf", res.u_applied[:, :5], res.y[:, :5], Te=sc.Te, gaurd="printed")
    assert err.value.field == "filter.gaurd" and "guard_trigger" in str(err.value)


def test_the_defaults_are_the_literal_reading(recorded):
    """Naming the literal options changes nothing, bit for bit (the experiments' defaults)."""
    sc, res = recorded
    a = run_filter("a_aekf", res.u_applied, res.y, Te=sc.Te)
    b = run_filter("a_aekf", res.u_applied, res.y, Te=sc.Te, guard="printed", guard_trigger="not_pd", q_shape="full",
                   b=0.999, Q0=1e-20, R0=1e-20)
    for key in ("x_hat", "p_diag", "q_hat_diag", "r_hat_diag", "Q_final", "R_final"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
