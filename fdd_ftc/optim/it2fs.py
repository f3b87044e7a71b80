"""Interval type-2 fuzzy system that sets SBO's step size alpha per bird (Eqs. 33-37, SPEC D17/D18).

Pipeline, vectorised over birds (leading axis N):

* fuzzifier (Eq. 33, D18): three interval type-2 Gaussian sets S, M, B per input, centred at 0, 0.5, 1, with an
  uncertain standard deviation in ``[0.15, 0.25]``: the upper membership uses the larger std, the lower
  membership the smaller one;
* rules (Eq. 34, D18): the 3 x 3 rule base :data:`RULE_TABLE` (antecedent In1 = row, In2 = column);
* inference (Eq. 34): firing interval ``[f_lower, f_upper]`` = product t-norm of the lower and of the upper
  memberships;
* type reduction (Eq. 35): centre-of-sets ``[yl, yr]`` by the Karnik-Mendel procedure;
* defuzzifier (Eq. 36): ``alpha = (yl + yr) / 2``;
* consequents (Eq. 37): interval constants ``S = [0.05, 0.15] gamma``, ``M = [0.45, 0.55] gamma``,
  ``B = [0.85, 0.95] gamma``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from fdd_ftc.errors import ConfigError

__all__ = [
    "RULE_TABLE",
    "IntervalType2FLS",
    "karnik_mendel",
    "type_reduce_exhaustive",
    "normalised_magnitude",
]

SETS = ("S", "M", "B")
_TIE_ULPS = 16  # |y_i - c| within this many ulps counts as a tie in Karnik-Mendel's switch test

#: D18 rule base: RULE_TABLE[i][j] is the consequent of "In1 is SETS[i] and In2 is SETS[j]".
RULE_TABLE = (
    ("S", "S", "M"),
    ("M", "M", "M"),
    ("B", "B", "M"),
)

#: Eq. 37 interval consequents ``(set, lower, upper)``, in units of gamma.
CONSEQUENTS = (("S", 0.05, 0.15), ("M", 0.45, 0.55), ("B", 0.85, 0.95))


def normalised_magnitude(v: np.ndarray) -> np.ndarray:
    """D17: |v| divided by its largest (finite) value in the population, so inputs lie in [0, 1].

    All zeros if that largest value is 0; a non-finite entry (a bird with an infinite cost) maps to 1.
    """
    a = np.abs(np.asarray(v, dtype=float))
    finite = np.isfinite(a)
    top = a.max(initial=0.0, where=finite)
    scaled = a / top if top > 0.0 else np.zeros_like(a)
    return np.where(finite, scaled, 1.0)


def karnik_mendel(
    f_lower: np.ndarray, f_upper: np.ndarray, y_left: np.ndarray, y_right: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Centre-of-sets type reduction ``[yl, yr]`` by the Karnik-Mendel procedure (Eq. 35), vectorised over rows.

    ``f_lower, f_upper``: firing intervals, shape ``(N, M)``; ``y_left, y_right``: the consequent intervals
    ``[y_i, ybar_i]`` of the M rules, shape ``(M,)`` (shared by every row). Eq. 35:

        yl = (sum_{i<=L} y_i fbar_i + sum_{i>L} y_i f_i) / (sum_{i<=L} fbar_i + sum_{i>L} f_i)
        yr = (sum_{i<=R} ybar_i f_i + sum_{i>R} ybar_i fbar_i) / (sum_{i<=R} f_i + sum_{i>R} fbar_i)

    with the rules sorted by consequent and the switch points L, R found iteratively. ``yl`` is the minimum and
    ``yr`` the maximum of the weighted mean over the firing box ``f_i <= w_i <= fbar_i`` (Eq. 35's meaning).
    The loop runs over KM iterations (at most M + 1), never over rows.

    Decisions (issue 9; the paper and SPEC are silent on degenerate firing):

    * A row whose KM iterate ends on a zero denominator (possible when lower strengths are all zero, e.g. a
      fuzzy system with a tiny ``sigma_lower``), that has not reached a fixed point after M + 1 iterations, or
      whose endpoint ties (within 16 ulps) a consequent whose strength interval is not a point, is solved by
      :func:`type_reduce_exhaustive` instead (every switch point evaluated, zero denominators skipped). A KM
      fixed point with a positive denominator and no such tie satisfies the optimality conditions of the
      weighted mean over the box (``y_i <= c`` for the rules at ``fbar``, ``y_i > c`` for those at ``f``), so
      it is the endpoint; those rows keep KM's value bit for bit (the D18 system never reaches the fallback).
      A tie matters when the other strengths are negligible next to the tied rule's (``c`` rounds onto
      ``y_i`` and the switch test cannot tell the side).
    * The endpoints are returned ordered (``min``, ``max``): they can cross only by round-off, when the
      interval is a point (e.g. a single rule with ``y_i = ybar_i``).
    * A row where no rule fires at all (every upper strength 0) has no type-reduced set; it gets the plain
      mean of the consequents, ``[mean y_i, mean ybar_i]`` (so still ``yl <= yr``).
    """
    f_lower = np.asarray(f_lower, dtype=float)
    f_upper = np.asarray(f_upper, dtype=float)
    # Solve both endpoints at once, stacked on a leading axis of 2: [yl, yr].
    y = np.stack([np.asarray(y_left, dtype=float), np.asarray(y_right, dtype=float)])
    order = np.argsort(y, axis=1, kind="stable")
    y = np.take_along_axis(y, order, axis=1)[:, None, :]  # (2, 1, M), sorted ascending
    lo = f_lower[:, order].transpose(1, 0, 2)  # (2, N, M), rules sorted per endpoint
    hi = f_upper[:, order].transpose(1, 0, 2)
    # Eq. 35: yl takes the upper strengths up to its switch point L, yr the lower ones up to R.
    first = np.stack([hi[0], lo[1]])
    rest = np.stack([lo[0], hi[1]])
    ranks = np.arange(y.shape[-1])
    fallback = np.broadcast_to(y.mean(axis=-1), lo.shape[:2])  # only where no rule fires (see above)

    c = _weighted_mean(0.5 * (lo + hi), y, fallback)  # KM step 1: start from the mid strengths
    switch = None
    positive = None
    for _ in range(y.shape[-1] + 1):
        # KM step 2: switch point = last rule whose consequent is <= the current estimate.
        new_switch = np.sum(y <= c[..., None], axis=-1) - 1
        if switch is not None and np.all(new_switch == switch):
            break  # KM step 4: switch points unchanged, c is the endpoint
        switch = new_switch
        w = np.where(ranks <= switch[..., None], first, rest)  # KM step 3
        positive = w.sum(axis=-1) > 0.0
        c = _weighted_mean(w, y, fallback)
    else:  # iterations used up: a row is done only if its switch point is a fixed point
        switch = np.where(np.sum(y <= c[..., None], axis=-1) - 1 == switch, switch, -2)
    # A consequent within round-off of c whose strength can move leaves the side of the switch point to
    # rounding; it matters when the other rules' strengths are negligible next to its own (degenerate firing).
    tie = np.abs(y - c[..., None]) <= _TIE_ULPS * np.finfo(float).eps * np.maximum(np.abs(y), np.abs(c[..., None]))
    bad = (switch == -2) | ~positive | np.any(tie & (hi > lo), axis=-1)
    if np.any(bad):
        rows = np.flatnonzero(np.any(bad, axis=0))
        el, er = type_reduce_exhaustive(f_lower[rows], f_upper[rows], y_left, y_right)
        c[:, rows] = np.where(bad[:, rows], np.stack([el, er]), c[:, rows])
    # yl > yr only by round-off (a degenerate interval, e.g. one rule with y = ybar): order the endpoints
    return np.minimum(c[0], c[1]), np.maximum(c[0], c[1])


def _weighted_mean(w: np.ndarray, y: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """``Σ w y / Σ w`` over the rules, ``fallback`` where ``Σ w = 0``.

    The weights are first scaled by a power of two that brings their largest into [0.5, 1): exact, so the
    result is bit for bit unchanged in the normal floating-point range, while subnormal strengths (a tiny
    ``sigma_lower``) keep their precision instead of losing it in ``w * y``.
    """
    w = np.ldexp(w, -np.frexp(w.max(axis=-1))[1][..., None])
    total = w.sum(axis=-1)
    return np.divide((w * y).sum(axis=-1), total, out=fallback.copy(), where=total > 0.0)


def type_reduce_exhaustive(
    f_lower: np.ndarray, f_upper: np.ndarray, y_left: np.ndarray, y_right: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 35 evaluated at every switch point (0..M) of the sorted rules, min (yl) / max (yr) taken.

    The reference KM is tested against, and KM's answer on the rows where its iteration cannot be trusted.
    A switch point whose denominator is 0 is skipped; a row where every switch point has a zero denominator
    (no rule fires) gets the mean of the consequents, as in :func:`karnik_mendel`.
    """
    f_lower = np.atleast_2d(np.asarray(f_lower, dtype=float))
    f_upper = np.atleast_2d(np.asarray(f_upper, dtype=float))
    out = []
    for y, left in ((np.asarray(y_left, float), True), (np.asarray(y_right, float), False)):
        order = np.argsort(y, kind="stable")
        y, lo, hi = y[order], f_lower[:, order], f_upper[:, order]
        first = np.arange(y.size + 1)[:, None] > np.arange(y.size)[None, :]  # (M + 1, M): rule i < k
        w = np.where(first[None], hi[:, None], lo[:, None]) if left else np.where(first[None], lo[:, None], hi[:, None])
        empty = np.full(w.shape[:-1], np.inf if left else -np.inf)  # (N, M + 1): skipped when Σ w = 0
        cands = _weighted_mean(w, y, empty)
        best = cands.min(axis=1) if left else cands.max(axis=1)
        out.append(np.where(np.isfinite(best), best, y.mean()))
    return out[0], out[1]


@dataclass(frozen=True)
class IntervalType2FLS:
    """The D18 interval type-2 fuzzy logic system mapping (In1, In2) in [0, 1]^2 to alpha (Eqs. 33-37)."""

    centres: tuple[float, float, float] = (0.0, 0.5, 1.0)
    sigma_lower: float = 0.15  # std of the lower membership function (D18)
    sigma_upper: float = 0.25  # std of the upper membership function (D18)
    rules: tuple[tuple[str, str, str], ...] = RULE_TABLE
    gamma: float = 1.0  # Eq. 37 scale
    consequents: tuple[tuple[str, float, float], ...] = CONSEQUENTS

    def __post_init__(self):
        if not (0.0 < self.sigma_lower <= self.sigma_upper):
            raise ConfigError("sigma_lower", (self.sigma_lower, self.sigma_upper), "0 < sigma_lower <= sigma_upper")
        if not (np.isfinite(self.gamma) and self.gamma > 0.0):
            raise ConfigError("gamma", self.gamma, "a finite value > 0")
        if len(self.centres) != len(SETS) or len(self.rules) != len(SETS) or any(len(r) != len(SETS) for r in self.rules):
            raise ConfigError("rules", self.rules, "a 3 x 3 table over the sets S, M, B")
        names = [c[0] for c in self.consequents]
        for row in self.rules:
            for out in row:
                if out not in names:
                    raise ConfigError("rules", out, f"a consequent among {names}")
        for name, lo, hi in self.consequents:
            if not lo <= hi:
                raise ConfigError(f"consequents[{name}]", (lo, hi), "an interval with lower <= upper")

    @cached_property
    def _rule_arrays(self):
        """Flattened rule base: antecedent set indices of In1 and In2 and the consequent interval per rule."""
        n = len(SETS)
        a1 = np.repeat(np.arange(n), n)
        a2 = np.tile(np.arange(n), n)
        table = {name: (lo, hi) for name, lo, hi in self.consequents}
        outs = [table[o] for row in self.rules for o in row]
        y_left = self.gamma * np.array([o[0] for o in outs])
        y_right = self.gamma * np.array([o[1] for o in outs])
        return a1, a2, y_left, y_right

    def memberships(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Eq. 33 / D18: lower and upper memberships of x (N,) in S, M, B, each shape (N, 3)."""
        d2 = (np.asarray(x, float)[:, None] - np.asarray(self.centres)[None, :]) ** 2
        return np.exp(-0.5 * d2 / self.sigma_lower**2), np.exp(-0.5 * d2 / self.sigma_upper**2)

    def firing(self, in1: np.ndarray, in2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Eq. 34: firing intervals of the 9 rules by product t-norm, each shape (N, 9)."""
        a1, a2, _, _ = self._rule_arrays
        lo1, up1 = self.memberships(in1)
        lo2, up2 = self.memberships(in2)
        return lo1[:, a1] * lo2[:, a2], up1[:, a1] * up2[:, a2]

    def type_reduce(self, in1: np.ndarray, in2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Eq. 35: centre-of-sets interval [yl, yr] per bird by Karnik-Mendel."""
        _, _, y_left, y_right = self._rule_arrays
        f_lo, f_up = self.firing(in1, in2)
        return karnik_mendel(f_lo, f_up, y_left, y_right)

    def __call__(self, in1: np.ndarray, in2: np.ndarray) -> np.ndarray:
        """Eq. 36: alpha = (yl + yr) / 2 per bird, inputs already normalised to [0, 1] (D17)."""
        yl, yr = self.type_reduce(in1, in2)
        return 0.5 * (yl + yr)
