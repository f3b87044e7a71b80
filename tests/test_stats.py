"""fdd_ftc.stats against scipy and against independent computations (textbook formulas, exact enumeration)."""

import itertools
import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from fdd_ftc import stats
from fdd_ftc.errors import ConfigError

TABLE = np.random.default_rng(0).normal(size=(13, 5)) + np.array([0.0, 0.3, 0.6, 1.5, 2.0])  # 13 "functions" x 5 "algorithms"
NAMES = ["sbo", "it2fsbo", "ga", "pso", "de"]


def test_friedman_is_the_textbook_statistic_without_ties():
    res = stats.friedman(TABLE, NAMES)
    n, k = TABLE.shape
    ranks = np.argsort(np.argsort(TABLE, axis=1), axis=1) + 1.0  # no ties in continuous data
    R = ranks.sum(axis=0)
    chi2 = 12.0 / (n * k * (k + 1)) * np.sum(R**2) - 3.0 * n * (k + 1)  # Friedman (1937)
    assert res.statistic == pytest.approx(chi2, rel=1e-12)
    assert res.pvalue == pytest.approx(sps.chi2.sf(chi2, k - 1), rel=1e-10)
    np.testing.assert_allclose(res.mean_ranks.to_numpy(), R / n)
    assert list(res.mean_ranks.index) == NAMES and res.mean_ranks.sum() == pytest.approx(k * (k + 1) / 2)
    assert (res.n_blocks, res.n_treatments) == (13, 5)


def test_friedman_with_ties_and_a_dataframe():
    data = pd.DataFrame({"a": [1, 2, 3, 1, 2], "b": [1, 3, 2, 2, 2], "c": [2, 3, 4, 3, 1]})
    res = stats.friedman(data)
    ref = sps.friedmanchisquare(data.a, data.b, data.c)
    assert (res.statistic, res.pvalue) == (pytest.approx(ref.statistic), pytest.approx(ref.pvalue))
    # ties share the average rank: block 0 ranks (1.5, 1.5, 3)
    np.testing.assert_allclose(res.mean_ranks.to_numpy(), sps.rankdata(data.to_numpy(), axis=1).mean(axis=0))
    assert list(res.mean_ranks.index) == ["a", "b", "c"]


def test_nemenyi_matches_the_studentized_range_formula():
    p = stats.nemenyi(TABLE, NAMES)
    n, k = TABLE.shape
    R = stats.friedman(TABLE).mean_ranks.to_numpy()
    se = math.sqrt(k * (k + 1) / (6.0 * n))
    for i, j in itertools.combinations(range(k), 2):
        q = abs(R[i] - R[j]) / se * math.sqrt(2.0)
        assert p.iloc[i, j] == pytest.approx(sps.studentized_range.sf(q, k, np.inf), rel=1e-6, abs=1e-12)
        assert p.iloc[i, j] == p.iloc[j, i]
    assert list(p.index) == list(p.columns) == NAMES
    np.testing.assert_allclose(np.diag(p.to_numpy()), 1.0)


def test_critical_difference_agrees_with_demsar_and_with_nemenyi():
    # Demšar (2006), Table 5(a): q_0.05 = 1.960, 2.343, 2.569, 2.728 for k = 2..5
    for k, q in zip(range(2, 6), (1.960, 2.343, 2.569, 2.728)):
        assert stats.critical_difference(k, 1) == pytest.approx(q * math.sqrt(k * (k + 1) / 6.0), abs=2e-3)
    cd = stats.critical_difference(5, 13)
    R = stats.friedman(TABLE).mean_ranks.to_numpy()
    p = stats.nemenyi(TABLE).to_numpy()
    for i, j in itertools.combinations(range(5), 2):
        assert (abs(R[i] - R[j]) > cd) == (p[i, j] < 0.05)


def test_holm_by_hand():
    p = np.array([0.01, 0.04, 0.03, 0.005, 0.5])
    # sorted 0.005, 0.01, 0.03, 0.04, 0.5 times 5, 4, 3, 2, 1 = 0.025, 0.04, 0.09, 0.08 -> 0.09 (monotone), 0.5
    np.testing.assert_allclose(stats.holm(p), [0.04, 0.09, 0.09, 0.025, 0.5])
    np.testing.assert_allclose(stats.holm([0.9, 0.3]), [0.9, 0.6])  # 0.3 * 2 = 0.6, then max(0.6, 0.9 * 1)
    np.testing.assert_allclose(stats.holm([0.9, 0.8]), [1.0, 1.0])  # 0.8 * 2 capped at 1, monotone
    p = np.random.default_rng(1).random(20)
    adj = stats.holm(p)
    assert np.all((adj >= p) & (adj <= 1.0))


def test_holm_is_statsmodels_bit_for_bit():
    from statsmodels.stats.multitest import multipletests

    rng = np.random.default_rng(3)
    for p in (rng.random(1), rng.random(7), rng.random(40) ** 4, np.repeat(rng.random(5), 3), np.array([0.2, 0.2, 1.0, 0.0])):
        np.testing.assert_array_equal(stats.holm(p), multipletests(p, method="holm")[1])


def test_mann_whitney_is_scipy_and_the_rank_sum_test():
    rng = np.random.default_rng(2)
    x, y = rng.normal(size=30), rng.normal(0.5, size=30)
    res = stats.mann_whitney(x, y)
    ref = sps.mannwhitneyu(x, y)
    assert (res.statistic, res.pvalue) == (ref.statistic, ref.pvalue)
    # without ties the normal approximation without continuity correction is scipy's ranksums
    u = sps.mannwhitneyu(x, y, method="asymptotic", use_continuity=False)
    assert u.pvalue == pytest.approx(sps.ranksums(x, y).pvalue, rel=1e-10)
    less = stats.mann_whitney(x, y, alternative="less")
    assert less.pvalue < res.pvalue and less.alternative == "less"


def test_mann_whitney_exact_against_enumeration():
    x, y = np.array([1.1, 2.5, 0.3]), np.array([3.0, 4.2, 2.7, 5.1])
    res = stats.mann_whitney(x, y, alternative="less")
    u_obs = sum(a > b for a in x for b in y)  # U of x (x beats y)
    pool = np.concatenate([x, y])
    us = [sum(pool[i] > pool[j] for i in idx for j in set(range(7)) - set(idx))
          for idx in itertools.combinations(range(7), 3)]
    assert res.statistic == u_obs
    assert res.pvalue == pytest.approx(np.mean(np.array(us) <= u_obs))


def test_mann_whitney_corrects_ties():
    x, y = [1, 1, 2, 2, 2, 3, 3, 4] * 2, [2, 3, 3, 4, 4, 4, 5, 5] * 2
    res = stats.mann_whitney(x, y)
    n1 = n2 = 16
    ranks = sps.rankdata(np.concatenate([x, y]))
    u = ranks[:n1].sum() - n1 * (n1 + 1) / 2
    _, t = np.unique(np.concatenate([x, y]), return_counts=True)
    n = n1 + n2
    sigma = math.sqrt(n1 * n2 / 12 * ((n + 1) - np.sum(t**3 - t) / (n * (n - 1))))  # tie-corrected
    z = (abs(u - n1 * n2 / 2) - 0.5) / sigma  # with continuity correction
    assert res.statistic == u and res.pvalue == pytest.approx(2 * sps.norm.sf(z), rel=1e-10)


def test_wilcoxon_and_sign_test():
    x = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0])
    y = x + np.array([0.5, 1.5, -0.2, 2.5, 0.0, 3.1, 1.1, 0.7])  # y higher in 6 pairs, lower in 1, one tie
    w = stats.wilcoxon(x, y, alternative="less")
    ref = sps.wilcoxon(x, y, alternative="less")
    assert (w.statistic, w.pvalue) == (ref.statistic, ref.pvalue)
    assert (w.wins, w.ties, w.n) == (6, 1, 8)
    s = stats.sign_test(x, y, alternative="less")
    assert s.pvalue == pytest.approx(sum(math.comb(7, i) for i in (6, 7)) / 2**7)  # P(W >= 6), W ~ B(7, 1/2)
    assert stats.sign_test(x, y, alternative="greater").pvalue == pytest.approx(
        sum(math.comb(7, i) for i in range(7)) / 2**7)
    assert stats.sign_test(x, y).pvalue == pytest.approx(sps.binomtest(6, 7).pvalue)
    assert np.isnan(stats.wilcoxon(x, x).pvalue) and np.isnan(stats.sign_test(x, x).pvalue)


def test_paired_test_switches_at_six_pairs():
    x, y = np.arange(6.0), np.arange(6.0) + 1.0
    assert stats.paired_test(x, y, alternative="less").test == "Wilcoxon signed-rank"
    small = stats.paired_test(x[:5], y[:5], alternative="less")
    assert small.test == "exact sign test" and small.pvalue == pytest.approx(1 / 32)
    # the signed-rank test on 6 pairs all lower reaches 1/64 < 0.05; it is why the switch is at 6
    assert stats.paired_test(x, y, alternative="less").pvalue == pytest.approx(1 / 64)


def test_compare_to_control_holm():
    rng = np.random.default_rng(3)
    samples = {"it2fsbo": rng.normal(0.0, 1, 20), "ga": rng.normal(2.0, 1, 20), "pso": rng.normal(0.1, 1, 20),
               "de": rng.normal(-2.0, 1, 20)}
    out = stats.compare_to_control(samples, "it2fsbo")
    assert list(out.treatment) == ["ga", "pso", "de"]
    raw = [sps.mannwhitneyu(samples[m], samples["it2fsbo"]).pvalue for m in ("ga", "pso", "de")]
    np.testing.assert_allclose(out.p, raw)
    np.testing.assert_allclose(out.p_holm, stats.holm(raw))
    assert list(out.reject) == [True, False, True]
    paired = stats.compare_to_control(samples, "it2fsbo", paired=True, alternative="less")
    assert set(paired.test) == {"Wilcoxon signed-rank"}
    assert paired.set_index("treatment").loc["de", "p"] < 0.01


@pytest.mark.parametrize(
    ("call", "field"),
    [
        (lambda: stats.friedman(np.ones((5, 2))), "data"),
        (lambda: stats.friedman([[1, 2, np.nan], [1, 2, 3]]), "data"),
        (lambda: stats.friedman(np.ones((3, 3)), ["a", "b"]), "treatments"),
        (lambda: stats.mann_whitney([1, 2], [np.inf, 1]), "y"),
        (lambda: stats.mann_whitney([], [1.0]), "x"),
        (lambda: stats.wilcoxon([1, 2, 3], [1, 2]), "y"),
        (lambda: stats.sign_test([1, 2], [2, 3], alternative="lower"), "alternative"),
        (lambda: stats.holm([0.5, 1.5]), "pvalues"),
        (lambda: stats.critical_difference(1, 10), "k"),
        (lambda: stats.critical_difference(5, 10, alpha=0.0), "alpha"),
        (lambda: stats.compare_to_control({"a": [1, 2]}, "b"), "control"),
    ],
)
def test_bad_input_is_a_config_error(call, field):
    with pytest.raises(ConfigError) as err:
        call()
    assert err.value.field == field
