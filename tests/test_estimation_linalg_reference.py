"""The numpy pivot test `is_positive_definite_reference` against numpy's Cholesky (issue 17: survivors of
`make mutants` in it changed the elimination, the pivot condition and the relative shift, which the compiled
kernel test alone, comparing the two implementations of one definition, could not see)."""

import numpy as np
import pytest

from fdd_ftc.estimation.linalg import is_positive_definite_reference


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
