"""Run a filter offline over recorded sequences (E1-E3: both filters read the same u, y; SPEC §5).

``run_filter(filter, u, y, Te=...)`` is scipy-style: arrays in, a :class:`FilterResult` out. Timing is the
closed loop's (``fdd_ftc.blocks.Estimator``): ``u[:, k]`` is the torque applied over ``[t_k, t_{k+1})`` and
``y[:, k]`` the measurement at ``t_k``; the estimate at k = 0 is x̂0 (no update), at k >= 1 it is the
posterior after predicting with ``u[:, k−1]`` and updating with ``y[:, k]``. A NaN in ``y[:, k]`` is a
dropout (predict only, `fdd_ftc.estimation.ekf`); a diverged run is stopped and marked (``diverged_at``).
On the arm model the whole record runs in one call of the compiled kernel (no Python work per sample).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..validate import require_memory
from .ekf import SETTINGS, AdaptiveEKF, FilterConfig, check_settings


@dataclass(frozen=True)
class FilterResult:
    """Time histories of one filter over B runs and N samples.

    ``x_hat`` (B, N, n) is the full (possibly augmented) estimate; ``states`` its first ``n_state`` columns
    (θ, θ̇), ``rho_hat`` the last m for an augmented filter (else None). Diagonals ``p_diag``/``q_hat_diag``
    (B, N, n), ``r_hat_diag`` (B, N, m); ``innovation`` (B, N, m) (zeros at k = 0, NaN at dropouts);
    ``nis`` (B, N) the normalised innovation squared ``ξᵀ S⁻¹ ξ`` (NaN at k = 0 and at dropouts);
    ``guard_r``/``guard_q`` (B, N) bool, True where the Eq. 15 guard replaced the update; their totals per
    run in ``guard_r_count``/``guard_q_count`` (B,); final ``Q_final`` (B, n, n), ``R_final`` (B, m, m);
    ``diverged_at`` (B,) the time of the first bad sample of a stopped run (``inf`` if it ran to the end),
    every entry of a stopped run NaN from that sample on. The per-sample arrays are views of one packed
    array (:meth:`AdaptiveEKF.run`).
    """

    name: str
    t: np.ndarray
    x_hat: np.ndarray
    p_diag: np.ndarray
    q_hat_diag: np.ndarray
    r_hat_diag: np.ndarray
    innovation: np.ndarray
    nis: np.ndarray
    guard_r: np.ndarray
    guard_q: np.ndarray
    Q_final: np.ndarray
    R_final: np.ndarray
    diverged_at: np.ndarray
    n_state: int = 4

    @property
    def states(self) -> np.ndarray:
        return self.x_hat[:, :, : self.n_state]

    @property
    def rho_hat(self) -> np.ndarray | None:
        return self.x_hat[:, :, self.n_state :] if self.x_hat.shape[-1] > self.n_state else None

    @property
    def diverged(self) -> np.ndarray:
        """(B,) bool: the runs that were stopped."""
        return np.isfinite(self.diverged_at)

    @property
    def guard_r_count(self) -> np.ndarray:
        return self.guard_r.sum(axis=1)

    @property
    def guard_q_count(self) -> np.ndarray:
        return self.guard_q.sum(axis=1)


def _as_block(filt, Te: float, settings: dict) -> AdaptiveEKF:
    if isinstance(filt, AdaptiveEKF):
        if settings:
            raise ConfigError("settings", sorted(settings), "cannot be combined with a ready filter block")
        model_Te = getattr(filt.model, "Te", Te)
        if not np.isclose(model_Te, Te, rtol=1e-12, atol=0.0):
            raise ConfigError("Te", Te, f"must equal the filter model's sample period {model_Te}")
        return filt
    if isinstance(filt, FilterConfig):
        if settings:
            raise ConfigError("settings", sorted(settings), "cannot be combined with a FilterConfig")
        if not np.isclose(filt.Te, Te, rtol=1e-12, atol=0.0):
            raise ConfigError("Te", Te, f"must equal the FilterConfig's Te = {filt.Te}")
        return filt.build()
    if isinstance(filt, str):
        check_settings(settings, tuple(s for s in SETTINGS if s != "Te"))  # Te is run_filter's own argument
        return FilterConfig(name=filt, Te=Te, **settings).build()
    raise ConfigError("filter", repr(filt), "must be a filter name, a FilterConfig or an AdaptiveEKF")


def _as_runs(a, name: str) -> np.ndarray:
    try:
        a = np.asarray(a, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(name, a, "must be an array of numbers, (B, N, ·) or (N, ·)") from None
    return a[None] if a.ndim == 2 else a


def run_filter(filt, u: np.ndarray, y: np.ndarray, *, Te: float, t: np.ndarray | None = None, **settings) -> FilterResult:
    """Run ``filt`` (a SPEC §6 name, a :class:`FilterConfig` or an :class:`AdaptiveEKF`) over u, y.

    ``u`` (B, N, p) or (N, p) finite, ``y`` (B, N, m) or (N, m), NaN entries marking dropouts (inf is an
    error); p = 2 and m = 2 on the arm. ``settings`` go to :class:`FilterConfig` when ``filt`` is a name
    (e.g. ``Q0=1e-20, b=0.999, guard="eig_clip"``). All B runs are filtered together (batched).
    """
    if not (isinstance(Te, (int, float, np.integer, np.floating)) and not isinstance(Te, bool) and np.isfinite(Te) and Te > 0):
        raise ConfigError("Te", Te, "sample period must be a finite number > 0 s")
    Te = float(Te)  # a numpy number (np.float32, np.int64) is a sample period too; the blocks take a float
    u, y = _as_runs(u, "u"), _as_runs(y, "y")
    block = _as_block(filt, Te, settings)
    p = getattr(block.model, "n_input", None)
    if u.ndim != 3 or (p is not None and u.shape[-1] != p):
        raise ConfigError("u", u.shape, f"must have shape (B, N, {p or 'p'}) or (N, {p or 'p'})")
    if y.ndim != 3 or y.shape[-1] != block.m:
        raise ConfigError("y", y.shape, f"must have shape (B, N, {block.m}) or (N, {block.m})")
    if u.shape[:2] != y.shape[:2] or y.shape[1] < 1:
        raise ConfigError("u", u.shape, f"must have the same (B, N >= 1) as y {y.shape[:2]}")
    if not np.all(np.isfinite(u)):
        raise ConfigError("u", "non-finite", "recorded inputs must be finite")
    if np.isinf(y).any():
        raise ConfigError("y", "inf", "measurements must be finite or NaN (a dropout)")
    B, N = y.shape[:2]
    require_memory(B * N * (block.width * 8 + 2), "u/y", y.shape, "run_filter's outputs")
    if t is None:
        t = np.arange(N) * Te
    t = np.asarray(t, dtype=float)
    if t.shape != (N,):
        raise ConfigError("t", t.shape, f"must have shape ({N},), one time per sample")
    rows = block.run(u, y)  # (B, N, width), packed per sample (AdaptiveEKF.columns)
    col = lambda key: rows[:, :, block.columns[key]]
    return FilterResult(
        name=block.name, t=t, x_hat=col("x"), p_diag=col("p_diag"), q_hat_diag=col("q_hat_diag"),
        r_hat_diag=col("r_hat_diag"), innovation=col("innovation"), nis=col("nis")[:, :, 0],
        guard_r=col("guard_r")[:, :, 0] != 0.0, guard_q=col("guard_q")[:, :, 0] != 0.0,
        Q_final=block.Q.copy(), R_final=block.R.copy(),
        diverged_at=np.where(block.diverged_k >= 0, t[np.maximum(block.diverged_k, 0)], np.inf),
        n_state=block.n_state,
    )
