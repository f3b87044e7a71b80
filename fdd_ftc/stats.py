"""Statistical tests of the experiments, on ``scipy.stats`` and ``scikit-posthocs`` (issue 12).

One module for every comparison the experiments make, so none is written by hand:

* several algorithms over several problems (Table 3, SPEC section 4 "Table 3 protocol"):
  :func:`friedman` (Friedman chi-square and the mean ranks, ``scipy.stats.friedmanchisquare``), then
  :func:`nemenyi` (all pairs, ``scikit_posthocs.posthoc_nemenyi_friedman``) with its :func:`critical_difference`,
  or :func:`compare_to_control` (each algorithm against one, Holm-corrected, :func:`holm`);
* two independent samples (final best values of two algorithms over independent runs): :func:`mann_whitney`
  (``scipy.stats.mannwhitneyu``, ties corrected; the Wilcoxon rank-sum test of SPEC's Table 3 protocol);
* two paired samples (the same seeds under two filters or two tuners): :func:`wilcoxon` (signed-rank,
  ``scipy.stats.wilcoxon``), :func:`sign_test` (exact, ``scipy.stats.binomtest``) and :func:`paired_test`, which
  picks the signed-rank test from :data:`MIN_PAIRS_FOR_SIGNED_RANK` pairs on and the sign test below.

Conventions: lower values are better (costs, errors), rank 1 is the lowest; every function returns a frozen
result object with ``statistic`` and ``pvalue`` (as ``scipy.stats``) or a ``pandas.DataFrame`` labelled by the
treatment names; bad input raises :class:`~fdd_ftc.errors.ConfigError`, never an error from inside scipy.
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats as sps

from .errors import ConfigError

__all__ = [
    "ALTERNATIVES",
    "MIN_PAIRS_FOR_SIGNED_RANK",
    "FriedmanResult",
    "PairedResult",
    "TwoSampleResult",
    "compare_to_control",
    "critical_difference",
    "friedman",
    "holm",
    "mann_whitney",
    "nemenyi",
    "paired_test",
    "sign_test",
    "wilcoxon",
]

ALTERNATIVES = ("two-sided", "less", "greater")
#: From 6 pairs on the one-sided exact signed-rank p can fall below 0.05 (its smallest value is 1/2^n); below,
#: :func:`paired_test` uses the exact sign test (decision, as in E7: with fewer pairs no signed-rank test can
#: support a claim at the 5 % level).
MIN_PAIRS_FOR_SIGNED_RANK = 6


@dataclass(frozen=True)
class TwoSampleResult:
    """``statistic`` and ``pvalue`` of a two-sample test, and which test and alternative gave them."""

    statistic: float
    pvalue: float
    test: str
    alternative: str


@dataclass(frozen=True)
class PairedResult(TwoSampleResult):
    """A paired test, with ``wins`` (pairs where ``x < y``), ``ties`` (``x == y``) and ``n`` pairs."""

    wins: int = 0
    ties: int = 0
    n: int = 0


@dataclass(frozen=True)
class FriedmanResult:
    """Friedman test of ``k`` treatments over ``n`` blocks: chi-square ``statistic``, ``pvalue`` and the
    ``mean_ranks`` (a Series by treatment, rank 1 = lowest value, ties share the average rank)."""

    statistic: float
    pvalue: float
    mean_ranks: pd.Series
    n_blocks: int
    n_treatments: int


# ---------------------------------------------------------------------------------------------- validation
def _sample(x, field: str, min_size: int = 1) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(field, x, "a 1-D sequence of numbers") from None
    if a.ndim != 1 or a.size < min_size:
        raise ConfigError(field, x, f"a 1-D sequence of at least {min_size} numbers")
    if not np.all(np.isfinite(a)):
        raise ConfigError(field, x, "finite values (drop or count diverged runs before testing)")
    return a


def _pair(x, y, min_size: int = 1) -> tuple[np.ndarray, np.ndarray]:
    x, y = _sample(x, "x", min_size), _sample(y, "y", min_size)
    if x.size != y.size:
        raise ConfigError("y", f"{y.size} values", f"as many values as x ({x.size}): the samples are paired")
    return x, y


def _alternative(alternative) -> str:
    if alternative not in ALTERNATIVES:
        raise ConfigError("alternative", alternative, f"one of {', '.join(ALTERNATIVES)}")
    return alternative


def _table(data, treatments) -> pd.DataFrame:
    """``data`` as a blocks x treatments frame of finite numbers (a DataFrame keeps its column names)."""
    if isinstance(data, pd.DataFrame):
        frame = data.astype(float) if treatments is None else data.set_axis(list(treatments), axis=1).astype(float)
    else:
        try:
            a = np.asarray(data, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError("data", data, "a 2-D array of numbers, blocks x treatments") from None
        if a.ndim != 2:
            raise ConfigError("data", data, "a 2-D array, blocks (rows) x treatments (columns)")
        names = list(range(a.shape[1])) if treatments is None else list(treatments)
        if len(names) != a.shape[1]:
            raise ConfigError("treatments", treatments, f"one name per column ({a.shape[1]})")
        frame = pd.DataFrame(a, columns=names)
    if frame.shape[1] < 3 or frame.shape[0] < 2:
        raise ConfigError("data", f"shape {frame.shape}", "at least 2 blocks (rows) and 3 treatments (columns)")
    if not np.all(np.isfinite(frame.to_numpy())):
        raise ConfigError("data", "non-finite entries", "finite values in every block")
    return frame


def _alpha(alpha) -> float:
    if not (isinstance(alpha, numbers.Real) and not isinstance(alpha, bool) and 0.0 < alpha < 1.0):
        raise ConfigError("alpha", alpha, "a significance level in (0, 1)")
    return float(alpha)


# ---------------------------------------------------------------------------------- several treatments
def friedman(data, treatments: Sequence[str] | None = None) -> FriedmanResult:
    """Friedman test: do ``k >= 3`` treatments (columns) differ over ``n >= 2`` blocks (rows)?

    ``data`` is an ``(n, k)`` array or a DataFrame (its columns name the treatments), e.g. the mean final best
    value of each algorithm (columns) on each benchmark function (rows) for Table 3. The statistic is scipy's
    ``friedmanchisquare`` (chi-square with ``k - 1`` degrees of freedom, corrected for ties within a block);
    ``mean_ranks`` are the ranks within each block (1 = lowest value) averaged over the blocks.
    """
    frame = _table(data, treatments)
    values = frame.to_numpy()
    res = sps.friedmanchisquare(*values.T)
    ranks = sps.rankdata(values, axis=1).mean(axis=0)
    return FriedmanResult(float(res.statistic), float(res.pvalue), pd.Series(ranks, index=frame.columns, name="mean_rank"),
                          int(values.shape[0]), int(values.shape[1]))


def nemenyi(data, treatments: Sequence[str] | None = None) -> pd.DataFrame:
    """Nemenyi post-hoc test after :func:`friedman`: the ``k x k`` matrix of p-values of every pair (diagonal 1).

    ``scikit_posthocs.posthoc_nemenyi_friedman`` on the same ``(n, k)`` data: two treatments differ at level
    ``alpha`` when their mean ranks differ by more than :func:`critical_difference` ``(k, n, alpha)``.
    """
    import scikit_posthocs as sp

    frame = _table(data, treatments)
    p = sp.posthoc_nemenyi_friedman(frame.to_numpy())
    p.index = p.columns = frame.columns
    return p


def critical_difference(k: int, n: int, alpha: float = 0.05) -> float:
    """Nemenyi's critical difference of mean ranks, ``q_alpha sqrt(k (k + 1) / (6 n))`` (Demšar 2006), with
    ``q_alpha`` the studentized range quantile of ``k`` means at infinite degrees of freedom over ``sqrt(2)``."""
    for name, v, low in (("k", k, 2), ("n", n, 1)):
        if not (isinstance(v, numbers.Integral) and not isinstance(v, bool) and v >= low):
            raise ConfigError(name, v, f"an integer >= {low}")
    q = sps.studentized_range.ppf(1.0 - _alpha(alpha), k, np.inf) / np.sqrt(2.0)
    return float(q * np.sqrt(k * (k + 1) / (6.0 * n)))


def holm(pvalues) -> np.ndarray:
    """Holm's step-down adjustment of ``m`` p-values (``statsmodels``' ``multipletests(method="holm")``): the
    ``i``-th smallest becomes ``max_{j <= i} min(1, (m - j + 1) p_(j))``, in the input order. Rejecting where
    the adjusted p is below ``alpha`` controls the family-wise error rate at ``alpha``.

    statsmodels' operations in its order (bit-identical, tests/test_stats.py), written here because its holm
    branch runs ``gc.collect()`` on every call: ~0.1 s each with this package's heap, a tenth of E6's report."""
    p = _sample(pvalues, "pvalues")
    if np.any((p < 0.0) | (p > 1.0)):
        raise ConfigError("pvalues", pvalues, "probabilities in [0, 1]")
    order = np.argsort(p)
    adjusted = np.maximum.accumulate(p[order] * np.arange(p.size, 0, -1))
    adjusted[adjusted > 1.0] = 1.0
    out = np.empty_like(adjusted)
    out[order] = adjusted
    return out


def compare_to_control(
    samples: Mapping[str, Sequence[float]],
    control: str,
    *,
    paired: bool = False,
    alternative: str = "two-sided",
    alpha: float = 0.05,
) -> pd.DataFrame:
    """Each treatment against ``control``, Holm-corrected over the comparisons.

    ``samples`` maps treatment names to their values (e.g. the 30 final best values of each algorithm on one
    function). Independent runs (``paired=False``, Table 3): :func:`mann_whitney`; the same seeds
    (``paired=True``): :func:`paired_test`. ``alternative`` is about the treatment against the control
    (``"less"``: the treatment is lower). One row per treatment other than the control, in the mapping's
    order: ``statistic``, ``p``, ``p_holm`` (:func:`holm`), ``reject`` (``p_holm < alpha``), ``test``.
    """
    alpha = _alpha(alpha)
    if control not in samples:
        raise ConfigError("control", control, f"one of the treatments: {', '.join(map(str, samples))}")
    others = [name for name in samples if name != control]
    if not others:
        raise ConfigError("samples", list(samples), "at least one treatment besides the control")
    rows = []
    for name in others:
        res = (paired_test if paired else mann_whitney)(samples[name], samples[control], alternative=alternative)
        rows.append({"treatment": name, "statistic": res.statistic, "p": res.pvalue, "test": res.test})
    out = pd.DataFrame(rows)
    out["p_holm"] = holm(out["p"].to_numpy())
    out["reject"] = out["p_holm"] < alpha
    return out[["treatment", "statistic", "p", "p_holm", "reject", "test"]]


# ------------------------------------------------------------------------------------------ two samples
def mann_whitney(x, y, *, alternative: str = "two-sided") -> TwoSampleResult:
    """Mann-Whitney U test (Wilcoxon rank-sum) of independent samples ``x`` and ``y``: scipy's ``mannwhitneyu``,
    exact for small samples without ties, else the normal approximation with tie correction and continuity
    correction. ``statistic`` is ``U`` of ``x``; ``alternative="less"``: ``x`` tends to be lower."""
    x, y = _sample(x, "x"), _sample(y, "y")
    res = sps.mannwhitneyu(x, y, alternative=_alternative(alternative), method="auto")
    return TwoSampleResult(float(res.statistic), float(res.pvalue), "Mann-Whitney U", alternative)


def wilcoxon(x, y, *, alternative: str = "two-sided") -> PairedResult:
    """Wilcoxon signed-rank test of the paired differences ``x - y`` (scipy's ``wilcoxon``, zero differences
    dropped, exact when possible). ``alternative="less"``: ``x`` tends to be lower than ``y``. If every
    difference is zero the test has nothing to rank: ``statistic`` and ``pvalue`` are NaN."""
    x, y = _pair(x, y)
    alternative = _alternative(alternative)
    d = x - y
    if not np.any(d != 0.0):
        stat, p = np.nan, np.nan
    else:
        res = sps.wilcoxon(x, y, alternative=alternative)
        stat, p = float(res.statistic), float(res.pvalue)
    return PairedResult(stat, p, "Wilcoxon signed-rank", alternative, *_counts(d))


def sign_test(x, y, *, alternative: str = "two-sided") -> PairedResult:
    """Exact sign test of paired samples: among the pairs with ``x != y``, is ``x < y`` more (``"less"``) or
    less often than half? ``scipy.stats.binomtest(wins, n - ties, 0.5)``; ``statistic`` is the number of wins.
    Ties are dropped (the usual sign test; a decision: E7's version counted them as losses)."""
    x, y = _pair(x, y)
    alternative = _alternative(alternative)
    wins, ties, n = _counts(x - y)
    if n - ties == 0:
        return PairedResult(float(wins), np.nan, "exact sign test", alternative, wins, ties, n)
    # "less" (x below y) means more wins than half: binomtest's "greater" on the number of wins
    flipped = {"less": "greater", "greater": "less", "two-sided": "two-sided"}[alternative]
    p = sps.binomtest(wins, n - ties, 0.5, alternative=flipped).pvalue
    return PairedResult(float(wins), float(p), "exact sign test", alternative, wins, ties, n)


def paired_test(x, y, *, alternative: str = "two-sided", min_pairs: int = MIN_PAIRS_FOR_SIGNED_RANK) -> PairedResult:
    """:func:`wilcoxon` with at least ``min_pairs`` pairs, else :func:`sign_test` (see
    :data:`MIN_PAIRS_FOR_SIGNED_RANK`); ``test`` says which ran."""
    x, y = _pair(x, y)
    return (wilcoxon if x.size >= min_pairs else sign_test)(x, y, alternative=alternative)


def _counts(d: np.ndarray) -> tuple[int, int, int]:
    return int(np.sum(d < 0.0)), int(np.sum(d == 0.0)), int(d.size)
