"""The experiments' paired comparisons go through ``fdd_ftc.stats`` and give scipy's numbers (issue 12)."""

import numpy as np
import pytest
from scipy import stats as sps

from fdd_ftc.estimation.evaluation import paired_lower
from fdd_ftc.experiments.e7_ntsc_tuning import paired_test


def test_e7_paired_test_is_the_signed_rank_test_from_six_seeds_and_the_sign_test_below():
    rng = np.random.default_rng(3)
    sbo = rng.uniform(1.0, 2.0, 8)
    ours = sbo - rng.uniform(-0.2, 0.5, 8)
    t = paired_test(ours, sbo)
    assert t["test"] == "Wilcoxon signed-rank" and t["n"] == 8 and t["wins"] == int(np.sum(ours < sbo))
    assert t["p"] == pytest.approx(sps.wilcoxon(ours, sbo, alternative="less").pvalue, rel=1e-12)
    small = paired_test(ours[:4], sbo[:4])
    wins = int(np.sum(ours[:4] < sbo[:4]))
    assert small["test"] == "exact sign test"
    assert small["p"] == pytest.approx(sps.binomtest(wins, 4, 0.5, alternative="greater").pvalue)


def test_e7_paired_test_with_a_non_finite_cost_has_no_p():
    t = paired_test(np.array([1.0, np.inf, 2.0]), np.array([2.0, 3.0, 4.0]))
    assert np.isnan(t["p"]) and t["wins"] == 2 and t["n"] == 3


def test_paired_lower_tests_the_finite_pairs_one_sided():
    a = np.array([2.0, 3.0, 1.5, 4.0, 2.5, 3.5, 1.0, np.inf])
    b = np.array([1.0, 2.5, 1.6, 3.0, 2.0, 3.0, 0.5, 2.0])
    out = paired_lower(a, b)
    finite = np.isfinite(a)
    assert out["p"] == pytest.approx(sps.wilcoxon(a[finite] - b[finite], alternative="greater").pvalue, rel=1e-12)
    assert out["wins"] == 7 and out["n"] == 8  # a diverged baseline run counts as a win of b
    assert np.isnan(paired_lower(a[:3], a[:3])["p"])  # every difference zero: nothing to rank
