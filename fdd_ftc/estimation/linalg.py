"""Small batched linear-algebra helpers for the filters (leading axis = runs)."""

from __future__ import annotations

import numpy as np
from numba import njit

from .. import kernels
from ..errors import ConfigError
from ..kernels.ekf_step import _pd


@njit(cache=True, error_model="numpy")
def _pd_batch(A, shift):
    """(B,) ``A_b + shift_b I ≻ 0`` by the kernels' pivot test (`fdd_ftc.kernels.ekf_step`, the arithmetic of
    :func:`is_positive_definite_reference`) for a C-contiguous batch A (B, k, k): ~50x faster for k = 18."""
    B, k = A.shape[0], A.shape[1]
    W = np.empty((k, k))
    out = np.empty(B, dtype=np.bool_)
    for b in range(B):
        out[b] = _pd(A[b], W, shift[b])
    return out


def sym(A: np.ndarray) -> np.ndarray:
    """``(A + Aᵀ)/2`` over the last two axes (D11: covariances are kept symmetric)."""
    return 0.5 * (A + np.swapaxes(A, -1, -2))


def is_positive_definite(A: np.ndarray, rel_tol: float = 0.0) -> np.ndarray:
    """Per-run test ``A_b + rel_tol · max_i |A_b,ii| I ≻ 0`` for a batch of symmetric matrices (B, n, n) -> (B,).

    Symmetric Gaussian elimination without pivoting (the pivots of a batched Cholesky/LDLᵀ): positive
    definite iff every pivot is > 0 (NaN fails). Unlike ``np.linalg.cholesky`` this does not raise for the
    whole batch when one run fails, so the Eq. 15 guard and the divergence test act run by run. A 2x2
    matrix (``rel_tol = 0``) uses the closed form ``a11 > 0 and det > 0``. ``rel_tol > 0`` accepts a matrix
    that is positive definite to that relative precision (the divergence test, `fdd_ftc.estimation.ekf`).
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[-1]
    if n == 2 and rel_tol == 0.0:
        return (A[:, 0, 0] > 0) & (A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] * A[:, 1, 0] > 0)
    if kernels.ENABLED and A.ndim == 3 and A.shape[0] > 0:  # compiled: the same pivots, run by run (tests)
        diag = np.einsum("bii->bi", A)
        shift = rel_tol * np.abs(diag).max(axis=1, initial=0.0) if rel_tol else np.zeros(A.shape[0])
        return _pd_batch(np.ascontiguousarray(A), np.ascontiguousarray(shift, dtype=float))
    return is_positive_definite_reference(A, rel_tol)


def is_positive_definite_reference(A: np.ndarray, rel_tol: float = 0.0) -> np.ndarray:
    """The numpy definition of :func:`is_positive_definite` (the elimination vectorised over runs)."""
    A = np.asarray(A, dtype=float)
    n = A.shape[-1]
    W = np.array(A, dtype=float, copy=True)
    if rel_tol:
        diag = np.einsum("bii->bi", W)  # a writable view of the diagonals
        diag += rel_tol * np.abs(diag).max(axis=1, initial=0.0)[:, None]
    ok = np.ones(A.shape[0], dtype=bool)
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        for j in range(n):
            d = W[:, j, j]
            ok &= d > 0
            if j + 1 < n:
                safe = np.where(d > 0, d, 1.0)
                col = W[:, j + 1 :, j] / safe[:, None]
                W[:, j + 1 :, j + 1 :] -= col[:, :, None] * W[:, None, j, j + 1 :]
    return ok


def solve_each(A: np.ndarray, Bm: np.ndarray) -> np.ndarray:
    """``A_b⁻¹ B_b`` for a batch (B, m, m), (B, m, k); NaN for a run whose ``A_b`` is singular (no exception,
    so one degenerate run cannot stop the batch)."""
    try:
        return np.linalg.solve(A, Bm)
    except np.linalg.LinAlgError:
        out = np.full(np.broadcast_shapes(A.shape[:-1], Bm.shape[:-2] + (A.shape[-1],)) + Bm.shape[-1:], np.nan)
        for b in range(A.shape[0]):
            try:
                out[b] = np.linalg.solve(A[b], Bm[b])
            except np.linalg.LinAlgError:
                pass
        return out


def as_covariance(value, n: int, field: str, *, strict: bool = True) -> np.ndarray:
    """A scalar (``v I``), a length-``n`` vector (diagonal) or an ``n x n`` matrix -> symmetric (n, n).

    ``strict`` requires positive definite; raises :class:`ConfigError` naming ``field`` otherwise.
    """
    if isinstance(value, (bool, np.bool_)):
        raise ConfigError(field, value, f"must be a number, a length-{n} diagonal or an {n}x{n} matrix")
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(field, value, f"must be a number, a length-{n} diagonal or an {n}x{n} matrix") from None
    if a.ndim == 0:
        a = np.diag(np.full(n, float(a)))  # v I, without 0 · inf off the diagonal (a NaN and a warning) for v = inf
    elif a.shape == (n,):
        a = np.diag(a)
    if a.shape != (n, n) or not np.all(np.isfinite(a)):
        raise ConfigError(field, value, f"must be a finite number, a length-{n} diagonal or an {n}x{n} matrix")
    if not np.allclose(a, a.T, rtol=1e-12, atol=0.0):
        raise ConfigError(field, value, "must be symmetric")
    if strict and not bool(is_positive_definite(a[None])[0]):
        raise ConfigError(field, value, "must be positive definite (all eigenvalues > 0)")
    return 0.5 * (a + a.T)
