"""The numpy pivot test `is_positive_definite_reference` against numpy's Cholesky (issue 17: survivors of
`make mutants` in it changed the elimination, the pivot condition and the relative shift, which the compiled
kernel test alone, comparing the two implementations of one definition, could not see)."""

import numpy as np
import pytest

from fdd_ftc.errors import ConfigError
import warnings

from fdd_ftc.estimation.linalg import as_covariance, is_positive_definite, is_positive_definite_reference, solve_each


def cholesky_ok(A):
    try:
        np.linalg.cholesky(A)
        return True
    except np.linalg.LinAlgError:
        return False


@pytest.mark.parametrize("n", [1, 2, 4, 6])
def test_the_pivot_test_agrees_with_cholesky(n):
    rng = np.random.default_rng(n)
    G = rng.normal(size=(400, n, n))
    shift = rng.uniform(-1.5, 1.5, size=(400, 1, 1)) * n  # about half of them indefinite
    A = G @ np.swapaxes(G, 1, 2) / n + shift * np.eye(n)
    want = np.array([cholesky_ok(a) for a in A])
    assert 0.2 < want.mean() < 0.8
    np.testing.assert_array_equal(is_positive_definite_reference(A), want)


def test_the_relative_shift_adds_tau_times_the_largest_diagonal():
    A = np.array([[[1.0, 0.0], [0.0, -1e-3]], [[4.0, 0.0], [0.0, -1e-3]]])
    # the shift is 1e-3 * max |A_ii| per run: it lifts -1e-3 to 0 (not > 0) in the first, to 3e-3 in the second
    np.testing.assert_array_equal(is_positive_definite_reference(A, 1e-3), [False, True])
    np.testing.assert_array_equal(is_positive_definite_reference(A), [False, False])


def test_the_relative_shift_on_a_small_matrix_is_not_floored_at_one():
    # max |A_ii| = 1e-3: the shift 1e-3 * 1e-3 = 1e-6 lifts -5e-7 above 0 but not -5e-6 (a floor of 1 would lift both)
    A = np.array([[[1e-3, 0.0], [0.0, -5e-7]], [[1e-3, 0.0], [0.0, -5e-6]]])
    np.testing.assert_array_equal(is_positive_definite_reference(A, 1e-3), [True, False])


def test_overflowing_or_infinite_entries_give_a_verdict_without_a_warning():
    # the elimination of these overflows (1e300 * 1e300) or meets inf - inf; the verdict is still per run, silently
    A = np.array([[[1.0, 1e300], [1e300, 1.0]], [[np.inf, np.inf], [np.inf, np.inf]], [[2.0, 0.0], [0.0, 3.0]]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ok = is_positive_definite_reference(A)
    assert ok[0] == cholesky_ok(A[0]) and not ok[0] and ok[2]


def test_solve_each_solves_the_regular_runs_when_one_is_singular():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(4, 3, 3)) + 3 * np.eye(3)
    A[2] = 0.0  # singular: np.linalg.solve of the whole batch raises, so every run is solved alone
    B = rng.normal(size=(4, 3, 2))
    x = solve_each(A, B)
    assert x.shape == (4, 3, 2)
    for b in (0, 1, 3):
        np.testing.assert_allclose(x[b], np.linalg.solve(A[b], B[b]), rtol=1e-12)
    assert np.isnan(x[2]).all()
    np.testing.assert_allclose(solve_each(A[[0, 1]], B[[0, 1]]), np.linalg.solve(A[[0, 1]], B[[0, 1]]), rtol=1e-12)


# -- as_covariance: every form it takes and every refusal, with field, value and rule (issue 17) ---------------------

def test_a_covariance_from_a_number_a_diagonal_or_a_matrix():
    np.testing.assert_array_equal(as_covariance(2, 3, "f"), 2.0 * np.eye(3))
    np.testing.assert_array_equal(as_covariance([1, 2, 3], 3, "f"), np.diag([1.0, 2.0, 3.0]))
    lower = 0.5 + 1e-15
    M = np.array([[2.0, 0.5], [lower, 1.0]])  # symmetric to round-off: accepted and symmetrised
    out = as_covariance(M, 2, "f")
    assert out.dtype == float and (out == out.T).all() and out[0, 1] == 0.5 * (0.5 + lower)
    semi = np.array([[1.0, 1.0], [1.0, 1.0]])  # positive semi-definite only
    np.testing.assert_array_equal(as_covariance(semi, 2, "f", strict=False), semi)


@pytest.mark.parametrize("value, rule", [
    (True, "must be a number, a length-2 diagonal or an 2x2 matrix"),
    (np.bool_(False), "must be a number, a length-2 diagonal or an 2x2 matrix"),
    ("big", "must be a number, a length-2 diagonal or an 2x2 matrix"),
    ([[1.0, 0.0], [0.0]], "must be a number, a length-2 diagonal or an 2x2 matrix"),
    ([1.0, 2.0, 3.0], "must be a finite number, a length-2 diagonal or an 2x2 matrix"),
    (np.inf, "must be a finite number, a length-2 diagonal or an 2x2 matrix"),
    ([1.0, np.nan], "must be a finite number, a length-2 diagonal or an 2x2 matrix"),
    ([[1.0, 0.5], [0.4, 1.0]], "must be symmetric"),
    ([[1.0, 0.5], [0.5 * (1 + 1e-9), 1.0]], "must be symmetric"),  # 1e-9 apart: beyond round-off
    ([[1.0, 2.0], [2.0, 1.0]], "must be positive definite (all eigenvalues > 0)"),
    (0.0, "must be positive definite (all eigenvalues > 0)"),
    (-1e-3, "must be positive definite (all eigenvalues > 0)"),
])
@pytest.mark.filterwarnings("error")  # refused with this error, not after a numpy warning
def test_a_bad_covariance_is_refused_naming_field_value_and_rule(value, rule):
    with pytest.raises(ConfigError) as err:
        as_covariance(value, 2, "filter.Q0")
    assert (err.value.field, err.value.rule) == ("filter.Q0", rule) and err.value.value is value


@pytest.mark.parametrize("enabled", [True, False])
@pytest.mark.parametrize("n", [2, 3, 6])
def test_the_dispatcher_agrees_with_cholesky_of_the_shifted_matrix(monkeypatch, enabled, n):
    """is_positive_definite (closed form, compiled pivots or the numpy reference) against Cholesky of
    A + τ max|A_ii| I, on matrices of every scale, about half of them indefinite, with and without τ."""
    from fdd_ftc import kernels
    from fdd_ftc.estimation.linalg import is_positive_definite

    monkeypatch.setattr(kernels, "ENABLED", enabled)
    rng = np.random.default_rng(10 + n)
    G = rng.normal(size=(300, n, n))
    scale = 10.0 ** rng.uniform(-6, 3, (300, 1, 1))  # many with every |A_ii| < 1: a shift floored at 1 would show
    A = scale * (G @ np.swapaxes(G, 1, 2) / n + rng.uniform(-1.2, 0.3, (300, 1, 1)) * np.eye(n))
    for tau in (0.0, 1e-3, 0.3):
        shift = tau * np.abs(np.einsum("bii->bi", A)).max(axis=1)
        want = np.array([cholesky_ok(a + s * np.eye(n)) for a, s in zip(A, shift)])
        assert 0.1 < want.mean() < 0.9
        np.testing.assert_array_equal(is_positive_definite(A, tau), want)


def test_an_integer_batch_is_tested_as_floats():
    """Integer matrices are read as floats: in int64 the 2x2 closed form's a11·a22 = (4e9)² would wrap around
    to a negative number and call an identity-like matrix indefinite."""
    A = np.array([[[4_000_000_000, 0], [0, 4_000_000_000]], [[1, 2], [2, 1]]])
    np.testing.assert_array_equal(is_positive_definite(A), [True, False])
    np.testing.assert_array_equal(is_positive_definite(A), is_positive_definite(A.astype(float)))
