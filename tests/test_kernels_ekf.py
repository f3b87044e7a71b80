"""The compiled filter step (`fdd_ftc.kernels.ekf_step`) against its numpy definition
(`AdaptiveEKF.step_reference`), for every filter kind, every reading of Algorithm 2 / Eq. 15 (guard,
guard_trigger, q_shape; D25/D26) and adaptation mode.

The two run the same arithmetic in a different order, so they agree to round-off per step; the test runs
many steps on noisy arm data with large initial errors, which exercises the Eq. 15 guard on most runs.
"""

import numpy as np
import pytest

from fdd_ftc import kernels
from fdd_ftc.kernels import ekf_step as ks
from fdd_ftc.estimation import make_filter
from stepwise_filters import compare_stepwise

pytestmark = pytest.mark.skipif(not kernels.ENABLED, reason="FDD_FTC_NO_NUMBA=1: no compiled path to compare")

B, STEPS = 6, 300


def _inputs(seed=0):
    """Torques and noisy joint-angle measurements with a slow swing, (STEPS, B, 2) each."""
    rng = np.random.default_rng(seed)
    t = np.arange(STEPS)[:, None, None] * 1e-3
    u = 5.0 * np.sin(2 * np.pi * t + rng.uniform(0, 1, (1, B, 2))) + 10.0
    y = 0.3 * np.sin(np.pi * t + rng.uniform(0, 1, (1, B, 2))) + 0.01 * rng.standard_normal((STEPS, B, 2))
    return u, y


GUARDS = ("printed", "biased", "off", "forgetting_abs", "forgetting_max", "eig_clip")
CASES = (
    [("ekf", "printed", "not_pd", "full", "qr"), ("aekf", "printed", "not_pd", "full", "qr"),
     ("a_aekf", "printed", "not_pd", "full", "r"), ("a_ekf", "biased", "not_pd", "full", "q")]
    + [("a_aekf", g, t, "full", "qr") for g in GUARDS for t in ("not_pd", "neg_diag")]
    + [(f, g, "not_pd", q, "qr") for f in ("a_ekf", "a_aekf") for g in GUARDS for q in ("diagonal", "velocity")]
    + [("a_ekf", g, "neg_diag", "full", "qr") for g in GUARDS]
)


@pytest.mark.parametrize("name,guard,trigger,q_shape,adapt", CASES)
def test_compiled_step_matches_numpy_reference(name, guard, trigger, q_shape, adapt):
    """Step by step from the same state: before each step the reference filter is set to the compiled
    filter's state, so round-off differences cannot grow over the run (the unguarded filter diverges).
    Agreement to 1e-12 relative to the largest entry of each array."""
    u, y = _inputs()
    settings = dict(guard=guard, guard_trigger=trigger, q_shape=q_shape, adapt=adapt, Q0=1e-6, R0=1e-4)
    fast, ref = make_filter(name, **settings), make_filter(name, **settings)
    guarded = compare_stepwise(fast, ref, u, y)
    if name.startswith("a_") and guard != "off":
        assert guarded > 0, "the guard never fired: the comparison did not exercise it"


def test_block_output_is_the_same_on_both_paths(monkeypatch):
    """The block's packed output (x̂, ρ̂, diagnostics) from the kernel equals the one packed by numpy."""
    u, y = _inputs(1)
    outs = {}
    for enabled in (True, False):
        monkeypatch.setattr(kernels, "ENABLED", enabled)
        f = make_filter("a_aekf", Q0=1e-6, R0=1e-4)
        f.reset(B)
        seq = [f(u[k], y[k]) for k in range(50)]
        outs[enabled] = seq
    for a, b in zip(outs[True], outs[False]):
        np.testing.assert_allclose(a.x_hat, b.x_hat, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(a.rho_hat, b.rho_hat, rtol=1e-9, atol=1e-12)
        assert a.extras.keys() == b.extras.keys()
        for key in a.extras:
            np.testing.assert_allclose(a.extras[key], b.extras[key], rtol=1e-9, atol=1e-12, err_msg=key)


@pytest.mark.parametrize("name", ["a_ekf", "a_aekf"])
def test_the_kernel_packs_every_column_of_the_one_layout(monkeypatch, name):
    """`AdaptiveEKF.run`'s packed rows (kernel) against the numpy path, column by column of ``columns``: the
    kernel writes each quantity where `fdd_ftc.estimation.ekf.output_layout` puts it."""
    from fdd_ftc.estimation.ekf import OUTPUT_FIELDS

    u, y = _inputs(4)
    u, y = np.swapaxes(u, 0, 1)[:, :80], np.swapaxes(y, 0, 1)[:, :80].copy()
    y[1, 30:33] = np.nan  # dropouts: NaN innovation and NIS columns
    rows = {}
    for enabled in (True, False):
        monkeypatch.setattr(kernels, "ENABLED", enabled)
        f = make_filter(name, Q0=1e-6, R0=1e-4)
        rows[enabled] = f.run(u, y)
    assert set(f.columns) == set(OUTPUT_FIELDS) and f.width == rows[True].shape[-1]
    assert sorted((c.start, c.stop) for c in f.columns.values())[-1][1] == f.width
    for key, cols in f.columns.items():
        a, b = rows[True][..., cols], rows[False][..., cols]
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b), err_msg=key)
        fin = ~np.isnan(b)
        np.testing.assert_allclose(a[fin], b[fin], rtol=1e-6, atol=1e-12, err_msg=key)


def test_outputs_are_not_overwritten_by_later_steps():
    u, y = _inputs(2)
    f = make_filter("a_aekf")
    f.reset(B)
    f(u[0], y[0])
    first = f(u[1], y[1])
    kept = first.x_hat.copy(), first.extras["p_diag"].copy()
    for k in range(2, 10):
        f(u[k], y[k])
    np.testing.assert_array_equal(first.x_hat, kept[0])
    np.testing.assert_array_equal(first.extras["p_diag"], kept[1])


def test_a_singular_innovation_covariance_gives_nan_not_an_exception():
    """A diverged filter (here S = 0) must behave like numpy, non-finite values and no ZeroDivisionError,
    so a closed loop with a diverging A-AEKF runs to the end and its divergence is counted (E5)."""
    u, y = _inputs(3)
    fast, ref = make_filter("a_aekf"), make_filter("a_aekf")
    for f in (fast, ref):
        f.reset(B)
        f.P = np.zeros_like(f.P)
        f.Q = np.zeros_like(f.Q)
        f.R = np.zeros_like(f.R)
    fast.step(u[0], y[0])
    with np.errstate(all="ignore"):
        ref.step_reference(u[0], y[0])
    assert not np.isfinite(fast.x).all()
    np.testing.assert_array_equal(np.isfinite(fast.x), np.isfinite(ref.x))


# -- the guard's pieces, called on their own (issue 17: survivors of `make mutants`) ------------------------------

def _python(kernel):
    """The kernel's Python source (``py_func``; the function itself under NUMBA_DISABLE_JIT): no compile."""
    return getattr(kernel, "py_func", kernel)


def _adapt(X, U, guard, trigger):
    k = X.shape[0]
    return _python(ks._adapt)(X, U, np.zeros((k, k)), np.zeros(k), 0.5, guard, trigger, np.zeros(k), 0.0, np.eye(k),
                              np.ones((k, k)), False, np.empty((k, k)), np.empty((k, k)))


def test_the_negative_diagonal_trigger_fires_below_zero_not_at_zero():
    X = np.eye(2)  # (1 - 0.5) I + 0.5 diag(-1, 1) = diag(0, 1): a zero diagonal, not a negative one
    assert not _adapt(X, np.diag([-1.0, 1.0]), ks.GUARD_BIASED, ks.TRIGGER_NEG_DIAG)
    np.testing.assert_array_equal(X, np.diag([0.0, 1.0]))
    X = np.eye(2)  # diag(-0.25, 1): fires; the biased update 0.5 I + 0.5 v vT (v = 0) replaces it
    assert _adapt(X, np.diag([-1.5, 1.0]), ks.GUARD_BIASED, ks.TRIGGER_NEG_DIAG)
    np.testing.assert_array_equal(X, 0.5 * np.eye(2))


def test_eig_clip_floors_at_a_fraction_of_the_largest_eigenvalue_and_returns_an_exactly_symmetric_matrix():
    rng = np.random.default_rng(11)
    for k in (3, 4, 5):
        for _ in range(20):
            V, _r = np.linalg.qr(rng.normal(size=(k, k)))
            lam = np.r_[-1.0, 1e-3 * rng.uniform(0.5, 1.0, k - 2), 1e6]
            X = (V * lam) @ V.T
            X = 0.5 * (X + X.T)
            _python(ks._eig_clip)(X, 0.0)
            assert np.array_equal(X, X.T)  # bit for bit: P, Q, R stay symmetric (D11)
            w = np.linalg.eigvalsh(X)
            floor = ks.EIG_CLIP_REL * 1e6  # f = max(floor, EIG_CLIP_REL * max eigenvalue), not of the second largest
            np.testing.assert_allclose(w[0], floor, rtol=1e-3)
            np.testing.assert_allclose(w[1:], np.sort(lam[1:]), rtol=1e-6)
