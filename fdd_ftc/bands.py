"""Monte Carlo bands: one definition of each band, shared by the figures (`fdd_ftc.figures`) and the
recordings (`fdd_ftc.recording.Recording.band`), so a viewer shows the band the PNG shows.

Statistics are pointwise over the run axis (axis 0) and use the runs whose value at that sample is finite
(a run stopped at divergence is NaN afterwards, by the shared divergence convention); where no run is
finite the band is NaN (a gap).

- :func:`rms_band`: ``±RMS_k``, ``RMS_k = sqrt(mean_b e_bk²)`` of an error over the runs, around 0. Its mean
  square over a window is the Monte Carlo mean of the runs' mean-square errors, the quantity an RMSE table
  (Table 5, 6) aggregates.
- :func:`mean_std_band`: mean ± sample standard deviation (ddof = 1, as in the tables; 0 for one run).
- :func:`quantile_band`: median and interquartile range (25 %, 75 %), for skewed costs (Fig. 3).
- :func:`stack_histories`: best-so-far curves of unequal length on one grid, a short run held at its final
  value (the best-so-far cannot change after the last evaluation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ConfigError


@dataclass(frozen=True)
class Band:
    """``lower <= center <= upper`` per sample (each (N,) or (N, k)), over ``runs`` runs; ``label`` says which band."""

    center: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    runs: int
    label: str  # e.g. "mean ± std over 30 runs"
    center_name: str = "mean"
    edge_names: tuple[str, str] = ("mean − std", "mean + std")


def _runs(samples, field: str) -> np.ndarray:
    a = np.asarray(samples, dtype=float)
    if a.ndim < 2 or a.shape[0] < 1:
        raise ConfigError(field, getattr(a, "shape", samples), "must be an array (runs, samples, ...) with at least one run")
    return a


def _finite_count(a: np.ndarray) -> np.ndarray:
    return np.sum(np.isfinite(a), axis=0)


def rms_band(errors, *, field: str = "errors") -> Band:
    """``±RMS`` of ``errors`` (runs, N, ...) over the runs, centred on 0."""
    a = _runs(errors, field)
    with np.errstate(invalid="ignore", over="ignore"):
        return rms_band_of_sums(_finite_count(a), np.nansum(a**2, axis=0), a.shape[0])


def rms_band_of_sums(count, sum_sq, runs: int) -> Band:
    """:func:`rms_band` from the count of finite errors and the sum of their squares over ``runs`` runs (what
    ``fdd_ftc.streaming.SquareSums`` streams over seeds): ``RMS = sqrt(sum_sq / count)``, NaN where count is 0."""
    n = np.asarray(count)
    with np.errstate(invalid="ignore", divide="ignore"):
        rms = np.sqrt(np.asarray(sum_sq, dtype=float) / n)
    rms = np.where(n > 0, rms, np.nan)
    zero = np.where(n > 0, 0.0, np.nan)
    return Band(zero, -rms, rms, runs, f"±RMS error over {runs} runs", "0", ("−RMS", "+RMS"))


def mean_std_band(samples, *, field: str = "samples") -> Band:
    """Mean ± sample std (ddof = 1; 0 where only one run is finite) of ``samples`` (runs, N, ...)."""
    a = _runs(samples, field)
    n = _finite_count(a)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.nansum(a, axis=0) / n
        dev = np.where(np.isfinite(a), a - mean, 0.0)
        std = np.sqrt(np.sum(dev**2, axis=0) / np.maximum(n - 1, 1))
    mean = np.where(n > 0, mean, np.nan)
    std = np.where(n > 0, std, np.nan)
    return Band(mean, mean - std, mean + std, a.shape[0], f"mean ± std over {a.shape[0]} runs")


def quantile_band(samples, *, field: str = "samples") -> Band:
    """Median and interquartile range (linear interpolation, ``numpy.nanquantile``) over the runs."""
    a = _runs(samples, field)
    n = _finite_count(a)
    q = np.full((3,) + a.shape[1:], np.nan)
    ok = n > 0  # nanquantile warns on an all-NaN column: those stay NaN
    q[:, ok] = np.nanquantile(a[:, ok], [0.25, 0.5, 0.75], axis=0)
    return Band(q[1], q[0], q[2], a.shape[0], f"median and interquartile range over {a.shape[0]} runs", "median",
                ("25th percentile", "75th percentile"))


def stack_histories(histories, *, field: str = "histories") -> np.ndarray:
    """(runs, K) from 1-D best-so-far arrays of lengths <= K, each padded with its final value."""
    arrays = [np.asarray(h, dtype=float).reshape(-1) for h in histories]
    if not arrays or any(h.size == 0 for h in arrays):
        raise ConfigError(field, len(arrays), "needs at least one non-empty best-so-far array")
    k = max(h.size for h in arrays)
    return np.stack([np.concatenate([h, np.full(k - h.size, h[-1])]) for h in arrays])
