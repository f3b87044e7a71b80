"""Streaming reductions over seeds, for per-sample metrics that are too large to keep for every seed.

A Monte Carlo chunk (``fdd_ftc.montecarlo``) reduces its runs with ``Reducer.of(x)``, ``x`` of shape
(seeds of the chunk, ...); the caller merges the chunks' reducers in seed order with ``a.merge(b)``. Memory
is that of one reduction (the shape of ``x[0]``), whatever the number of seeds.

- :class:`Moments`: per element count, mean, variance (e.g. a pointwise mean ± std band over seeds).
- :class:`SquareSums`: per element sum of squares and count of the finite values (the ±RMS band of
  ``fdd_ftc.bands``, as E1/E2 record and draw it).
- :class:`Extrema`: per element minimum and maximum.
- :class:`Counts`: per element number of seeds where a boolean holds (e.g. a flag raised at sample k).
- :class:`Histogram`: counts of all values in fixed bins, plus those below, above and NaN (quantiles of a
  value pooled over seeds and samples, to the bin width).

NaN (a run stopped after it diverged, by the divergence convention) is skipped and not counted: ``Moments``
equals ``np.nanmean`` / ``np.nanvar`` over the seed axis, ``Extrema`` ``np.nanmin`` / ``np.nanmax``.

Exactness. ``Extrema``, ``Counts`` and ``Histogram`` are exact, so the merged result equals the unchunked
numpy computation bit for bit for any chunking. ``Moments`` is a floating-point fold: its result does not
depend on the chunking, because the fold order is fixed by seed position, not by chunk: seeds are taken in
blocks of :data:`SEED_BLOCK` (counted from the first seed), each block reduced with numpy, and the block
states folded left to right with Chan, Golub & LeVeque's pairwise update (Chan et al. 1979):
``n = na + nb``, ``δ = mb − ma``, ``m = ma + δ nb/n``, ``M2 = M2a + M2b + δ² na nb/n``. So ``Moments.of(x)`` on
all seeds and any merge of chunks whose sizes are multiples of SEED_BLOCK give identical bits (the Monte
Carlo mechanism picks such chunk sizes); against ``np.nanmean`` / ``np.nanvar`` the agreement is to rounding
(about 1e-15 relative), since numpy sums in another order. ``SquareSums`` folds its blocks the same way (plain
addition of the block sums), so with at most SEED_BLOCK seeds it equals ``np.nansum(x**2, axis=0)`` bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ConfigError

# Seeds per fold step of Moments and SquareSums; chunk sizes that are multiples of it give identical bits. D38: 32,
# not 16, so that a batch of up to 32 seeds (the paper profile's 30) is one block: its bands are then numpy's
# one-pass sums over the whole batch, bit for bit what E1/E2 computed before they streamed.
SEED_BLOCK = 32


def _seeds_first(x, what: str) -> np.ndarray:
    x = np.asarray(x)
    if x.ndim < 1 or x.shape[0] < 1:
        raise ConfigError(what, x.shape, "must be an array with a leading seed axis of length >= 1")
    return x


def _same_shape(a, b, what: str) -> None:
    if a.shape != b.shape:
        raise ConfigError(what, b.shape, f"must match the shape {a.shape} of the reduction it is merged into")


@dataclass(frozen=True)
class Moments:
    """Count, mean and variance per element over seeds (see the module docstring).

    ``state`` is the fold so far, ``blocks`` the block states not folded yet: :meth:`of` only reduces its
    blocks, and :meth:`merge` folds them in seed order, so the fold never depends on where chunks were cut.
    """

    state: tuple  # (count int64, mean, M2), each of the element shape
    blocks: tuple = ()  # block states (count, mean, M2) still to fold, in seed order

    @classmethod
    def of(cls, x) -> "Moments":
        """The moments of ``x`` (seeds, ...) over its first axis, reduced in blocks of SEED_BLOCK seeds."""
        x = _seeds_first(x, "Moments input shape").astype(float, copy=False)
        shape = x.shape[1:]
        empty = (np.zeros(shape, dtype=np.int64), np.zeros(shape), np.zeros(shape))
        return cls(empty, tuple(_block_moments(x[a : a + SEED_BLOCK]) for a in range(0, x.shape[0], SEED_BLOCK)))

    def merge(self, other: "Moments") -> "Moments":
        """``self`` followed, in seed order, by ``other``; everything folded."""
        _same_shape(self.state[0], other.state[0], "Moments shape")
        state = self._folded()
        for block in (*((other.state,) if other.state[0].any() else ()), *other.blocks):
            state = _fold(state, block)
        return Moments(state)

    def _folded(self) -> tuple:
        state = self.state
        for block in self.blocks:
            state = _fold(state, block)
        return state

    @property
    def count(self) -> np.ndarray:
        return self._folded()[0]

    @property
    def mean(self) -> np.ndarray:
        n, mean, _ = self._folded()
        return np.where(n > 0, mean, np.nan)

    def var(self, ddof: int = 1) -> np.ndarray:
        """Variance with ``ddof`` (1: the sample variance, as ``np.nanvar(ddof=1)``); NaN where count <= ddof."""
        n, _, m2 = self._folded()
        dof = n - ddof
        return np.divide(m2, dof, out=np.full(dof.shape, np.nan), where=dof > 0)

    def std(self, ddof: int = 1) -> np.ndarray:
        return np.sqrt(self.var(ddof))


def _fold(a: tuple, b: tuple) -> tuple:
    """Chan et al.'s update of the state ``a`` with the block ``b`` (module docstring); no data keeps 0."""
    na, ma, m2a = a
    nb, mb, m2b = b
    n = na + nb
    w = np.divide(nb, n, out=np.zeros(n.shape), where=n > 0)
    delta = mb - ma
    return n, ma + delta * w, m2a + m2b + delta * delta * na * w


def _block_moments(x: np.ndarray):
    finite = np.isfinite(x)
    n = finite.sum(axis=0)
    mean = np.divide(np.where(finite, x, 0.0).sum(axis=0), n, out=np.zeros(n.shape), where=n > 0)
    dev = np.where(finite, x - mean, 0.0)
    return n, mean, (dev * dev).sum(axis=0)


@dataclass(frozen=True)
class SquareSums:
    """Per element: the number of finite values over seeds and the sum of their squares (NaN skipped).

    Blocks of SEED_BLOCK seeds are reduced with numpy (``np.nansum(x**2)``, as ``bands.rms_band``) and folded by
    addition in seed order, so the result does not depend on where chunks were cut (module docstring).
    """

    count: np.ndarray  # int64, the element shape
    total: np.ndarray  # float, the element shape
    blocks: tuple = ()  # (count, total) of the blocks still to fold, in seed order

    @classmethod
    def of(cls, x) -> "SquareSums":
        x = _seeds_first(x, "SquareSums input shape").astype(float, copy=False)
        shape = x.shape[1:]
        with np.errstate(over="ignore"):  # a diverging run's huge error squares to inf, as in rms_band
            blocks = tuple((np.isfinite(b).sum(axis=0), np.nansum(b**2, axis=0))
                           for b in (x[a : a + SEED_BLOCK] for a in range(0, x.shape[0], SEED_BLOCK)))
        return cls(np.zeros(shape, dtype=np.int64), np.zeros(shape), blocks)

    def merge(self, other: "SquareSums") -> "SquareSums":
        _same_shape(self.count, other.count, "SquareSums shape")
        count, total = self._folded()
        for n, s in ((other.count, other.total), *other.blocks):
            count, total = count + n, total + s
        return SquareSums(count, total)

    def _folded(self) -> tuple:
        count, total = self.count, self.total
        for n, s in self.blocks:
            count, total = count + n, total + s
        return count, total

    @property
    def sums(self) -> tuple[np.ndarray, np.ndarray]:
        """``(count, sum of squares)`` with every block folded."""
        return self._folded()


@dataclass(frozen=True)
class Extrema:
    """Minimum and maximum per element over seeds, NaN skipped (NaN where every seed is NaN)."""

    min: np.ndarray
    max: np.ndarray

    @classmethod
    def of(cls, x) -> "Extrema":
        x = _seeds_first(x, "Extrema input shape")
        return cls(np.fmin.reduce(x, axis=0), np.fmax.reduce(x, axis=0))

    def merge(self, other: "Extrema") -> "Extrema":
        _same_shape(self.min, other.min, "Extrema shape")
        return Extrema(np.fmin(self.min, other.min), np.fmax(self.max, other.max))


@dataclass(frozen=True)
class Counts:
    """Number of seeds where a boolean holds, per element, and the number of seeds seen."""

    true: np.ndarray  # int64
    seeds: int

    @classmethod
    def of(cls, flags) -> "Counts":
        flags = _seeds_first(flags, "Counts input shape")
        if flags.dtype != bool:
            raise ConfigError("Counts input dtype", flags.dtype, "must be bool")
        return cls(flags.sum(axis=0, dtype=np.int64), int(flags.shape[0]))

    def merge(self, other: "Counts") -> "Counts":
        _same_shape(self.true, other.true, "Counts shape")
        return Counts(self.true + other.true, self.seeds + other.seeds)

    @property
    def share(self) -> np.ndarray:
        return self.true / self.seeds


@dataclass(frozen=True)
class Histogram:
    """Counts of all values in the bins ``edges`` (numpy's rule: the last bin includes its right edge)."""

    edges: np.ndarray
    counts: np.ndarray  # int64, len(edges) - 1
    below: int
    above: int
    nan: int

    @classmethod
    def of(cls, x, edges) -> "Histogram":
        x = np.asarray(x, dtype=float).ravel()
        edges = np.asarray(edges, dtype=float)
        if edges.ndim != 1 or edges.size < 2 or not np.all(np.isfinite(edges)) or np.any(np.diff(edges) <= 0):
            raise ConfigError("Histogram edges", edges, "must be at least 2 finite, strictly increasing values")
        nan = np.isnan(x)
        v = x[~nan]
        counts, _ = np.histogram(v, bins=edges)
        return cls(edges, counts.astype(np.int64), int(np.sum(v < edges[0])), int(np.sum(v > edges[-1])),
                   int(nan.sum()))

    def merge(self, other: "Histogram") -> "Histogram":
        if not np.array_equal(self.edges, other.edges):
            raise ConfigError("Histogram edges", other.edges, "must equal the edges of the histogram it is merged into")
        return Histogram(self.edges, self.counts + other.counts, self.below + other.below, self.above + other.above,
                         self.nan + other.nan)

    @property
    def total(self) -> int:
        return int(self.counts.sum()) + self.below + self.above + self.nan

    def quantile(self, q: float) -> float:
        """The ``q`` quantile of the finite values within the edges, linear within a bin (exact to a bin width)."""
        if not 0.0 <= q <= 1.0:
            raise ConfigError("q", q, "must be in [0, 1]")
        n = int(self.counts.sum())
        if n == 0:
            return float("nan")
        cum = np.concatenate([[0], np.cumsum(self.counts)])
        k = min(int(np.searchsorted(cum, q * n, side="left")), len(self.counts))
        k = max(k, 1)
        inside = (q * n - cum[k - 1]) / max(self.counts[k - 1], 1)
        return float(self.edges[k - 1] + inside * (self.edges[k] - self.edges[k - 1]))
