"""fdd_ftc.estimation.roc against independent computations (issue 17, survivors of `make mutants`).

Tiny synthetic runs on a 0.1 s grid; every expected value comes from a definition: the samples of the module
docstring built by hand, scikit-learn's ``roc_curve``/``roc_auc_score`` or a brute-force pair count on the pooled
samples, ``numpy.percentile`` for the intervals, ``numpy.random.default_rng(seed).multinomial`` for the resamples.
"""

import math
import warnings

import numpy as np
import pytest
from sklearn.metrics import roc_auc_score, roc_curve

from fdd_ftc.errors import ConfigError
from fdd_ftc.estimation.roc import (
    auc_difference, bootstrap_counts, far_threshold, fdd_roc, finite_runs, operating_point, pair_counts,
    percentile_interval, sample_masks, weighted_auc,
)

T = np.round(np.arange(0.0, 3.0, 0.1), 10)  # 30 samples, 0.5 s and 2.0 s exactly on the grid
STARTUP, SETTLE = 0.5, 0.3  # both differ from the defaults (2 s, 1 s): a call that drops them changes the samples
RHO = np.zeros((T.size, 2))
RHO[T >= 1.5, 0] = 0.5  # actuator 1 fails at 1.5 s
RHO[(T >= 1.0) & (T < 2.0), 1] = 0.4  # actuator 2 faulty on [1, 2 s), healthy again after
MASKS = dict(startup=STARTUP, settle=SETTLE)

# the samples by the module docstring: negatives healthy, after the start-up, not within `settle` after a change
# of the true rho (actuator 2 recovers at 2.0 s: [2.0, 2.3) excluded); positives faulty after the start-up
NEG = np.stack([(T >= 0.5) & (T < 1.5), ((T >= 0.5) & (T < 1.0)) | (T >= 2.3 - 1e-9)], axis=1)
POS = np.stack([T >= 1.5, (T >= 1.0) & (T < 2.0)], axis=1)


def _rho_hat(seed=0, runs=3, decimals=1):
    """Healthy residuals in [0, 0.4), faulty ones in [0.2, 0.8): overlapping classes, rounded so that scores tie."""
    rng = np.random.default_rng(seed)
    low, high = 0.4 * rng.random((runs, T.size, 2)), 0.2 + 0.6 * rng.random((runs, T.size, 2))
    return np.round(np.where(RHO[None] > 0, high, low), decimals)


def _brute_auc(neg, pos):
    """P(positive > negative) + ½ P(tie) over every pair, by a double loop."""
    neg, pos = np.ravel(neg), np.ravel(pos)
    return sum((p > n) + 0.5 * (p == n) for p in pos for n in neg) / (pos.size * neg.size)


def _refusal(call):
    with pytest.raises(ConfigError) as err:
        call()
    return err.value.field, err.value.value, err.value.rule


# -- samples --------------------------------------------------------------------------------------------------------


def test_the_samples_follow_the_definition_with_a_given_settle():
    neg, pos = sample_masks(T, RHO, **MASKS)
    np.testing.assert_array_equal(neg, NEG)
    np.testing.assert_array_equal(pos, POS)


def test_a_faulty_sample_exactly_at_the_end_of_the_start_up_is_a_positive():
    t = np.arange(8) * 0.25  # exact in binary: 0.5 is a grid point
    rho = np.zeros((8, 2))
    rho[:, 0] = 0.3  # faulty from the first sample
    _, pos = sample_masks(t, rho, startup=0.5, settle=0.1)
    np.testing.assert_array_equal(pos[:, 0], t >= 0.5)
    assert pos[2, 0]  # t = 0.5 itself


def test_finite_runs_treats_a_missing_value_as_not_finite():
    rh = [[[None, 0.1]], [[0.2, 0.1]], [[np.inf, 0.0]]]  # a nested list, one None: coerced to NaN
    np.testing.assert_array_equal(finite_runs(rh), [False, True, False])


# -- AUC -------------------------------------------------------------------------------------------------------------


def test_pair_counts_are_a_brute_force_count_per_pair_of_runs():
    rh = _rho_hat(1)
    negs, poss = np.abs(rh[:, NEG[:, 0], 0]), np.abs(rh[:, POS[:, 0], 0])
    U = pair_counts(negs, poss)
    for a in range(3):
        for b in range(3):
            by_hand = sum((p > n) + 0.5 * (p == n) for p in poss[a] for n in negs[b])
            assert U[a, b] == by_hand
    assert (U != np.round(U)).any()  # the rounding made ties: the ½ counts are exercised


def test_weighted_auc_is_the_brute_force_auc_of_the_runs_repeated():
    rh = _rho_hat(2)
    negs, poss = np.abs(rh[:, NEG[:, 0], 0]), np.abs(rh[:, POS[:, 0], 0])
    U = pair_counts(negs, poss)
    P, N = np.full(3, poss.shape[1]), np.full(3, negs.shape[1])
    w = np.array([[1, 1, 1], [2, 0, 1], [0, 3, 0], [1, 0, 0]])
    got = weighted_auc(U, P, N, w)
    for k in range(len(w)):
        idx = np.repeat(np.arange(3), w[k])
        assert got[k] == pytest.approx(_brute_auc(negs[idx], poss[idx]), abs=1e-12)
    # the AUC of a pool does not change when every run is taken c times: fractional weights as well
    for c in (0.5, 0.25, 3.0):
        np.testing.assert_allclose(weighted_auc(U, P, N, c * w), got, rtol=1e-12, atol=0)


def test_weighted_auc_of_a_single_pair_and_of_an_empty_class():
    # one positive above one negative: den = 1 pair, AUC 1; the same with half a pair
    assert weighted_auc([[1.0]], [1], [1], [1])[0] == 1.0
    assert weighted_auc([[1.0]], [1], [1], [0.5])[0] == 1.0
    # no positive at all (or the runs with positives weighted 0): no AUC, a float NaN
    for U, P, N, w in (([[0.0]], [0], [4], [1]), ([[2.0, 0.0], [0.0, 0.0]], [1, 0], [2, 2], [0, 2])):
        out = weighted_auc(U, P, N, w)
        assert out.dtype == float and np.isnan(out).all()
    mixed = weighted_auc([[1.0]], [1], [1], [[1], [0]])  # one resample with the pair, one without
    assert mixed.dtype == float and mixed[0] == 1.0 and np.isnan(mixed[1])


def test_fdd_roc_curve_and_auc_are_sklearns_on_the_samples_built_by_hand():
    rh = _rho_hat(3)
    r = fdd_roc(T, rh, RHO, n_boot=5, **MASKS)
    for i in range(2):
        negs, poss = rh[:, NEG[:, i], i].ravel(), rh[:, POS[:, i], i].ravel()
        y, s = np.r_[np.zeros(negs.size), np.ones(poss.size)], np.r_[negs, poss]
        f, tp, th = roc_curve(y, s)
        np.testing.assert_array_equal(r.fpr[i], f)
        np.testing.assert_array_equal(r.tpr[i], tp)
        np.testing.assert_array_equal(r.thresholds[i], th)
        assert r.auc[i] == pytest.approx(roc_auc_score(y, s), abs=1e-12)
        assert r.auc[i] == pytest.approx(_brute_auc(negs, poss), abs=1e-12)
    np.testing.assert_array_equal(r.n_negatives, 3 * NEG.sum(axis=0))
    np.testing.assert_array_equal(r.n_positives, 3 * POS.sum(axis=0))


def test_an_actuator_without_positives_has_a_nan_curve_and_the_other_one_is_still_judged():
    rho = RHO.copy()
    rho[:, 0] = 0.0  # actuator 1 never fails: no positive; actuator 2 as before
    rh = _rho_hat(4)
    rh[:, :, 0] = np.abs(rh[:, :, 0]) * 0.5
    r = fdd_roc(T, rh, rho, n_boot=6, **MASKS)
    for arr in (r.fpr[0], r.tpr[0], r.thresholds[0]):
        assert arr.shape == (1,) and arr.dtype == float and np.isnan(arr).all()
    assert np.isnan(r.auc[0]) and np.isnan(r.auc_boot[:, 0]).all()
    negs, poss = rh[:, NEG[:, 1], 1].ravel(), rh[:, POS[:, 1], 1].ravel()
    assert r.auc[1] == pytest.approx(_brute_auc(negs, poss), abs=1e-12)
    assert np.isfinite(r.auc_boot[:, 1]).all()
    assert r.auc_boot.shape == (6, 2) and r.auc_ci.shape == (2, 2)
    assert r.name == ""  # the documented default


def test_a_missing_value_in_rho_hat_is_a_diverged_run():
    rh = _rho_hat(5)
    listed = rh.astype(object)
    listed[1, 7, 0] = None
    r = fdd_roc(T, listed, RHO, n_boot=8, **MASKS)
    nan = rh.copy()
    nan[1, 7, 0] = np.nan
    ref = fdd_roc(T, nan, RHO, n_boot=8, **MASKS)
    np.testing.assert_array_equal(r.finite, [True, False, True])
    np.testing.assert_array_equal(r.auc, ref.auc)
    np.testing.assert_array_equal(r.auc_ci, ref.auc_ci)


# -- the bootstrap ---------------------------------------------------------------------------------------------------


def test_the_resamples_are_multinomial_draws_of_the_generator_of_the_seed_zero_by_default():
    by_hand = np.random.default_rng(0).multinomial(3, [1 / 3] * 3, size=7)
    np.testing.assert_array_equal(bootstrap_counts(3, 7), by_hand)
    r = fdd_roc(T, _rho_hat(6), RHO, n_boot=7, **MASKS)  # no seed given: 0
    np.testing.assert_array_equal(r.boot_counts, by_hand)
    assert np.issubdtype(r.boot_counts.dtype, np.integer)  # multiplicities are counts
    assert (r.boot_counts.sum(axis=1) == 3).all()


def test_a_single_resample_is_allowed():
    c = bootstrap_counts(4, 1, seed=2)
    assert c.shape == (1, 4) and c.sum() == 4
    np.testing.assert_array_equal(c, np.random.default_rng(2).multinomial(4, [0.25] * 4, size=1))


@pytest.mark.parametrize("n_boot", [0, -3, 2.0, "10"])
def test_a_bad_number_of_resamples_is_refused_with_field_value_and_rule(n_boot):
    assert _refusal(lambda: bootstrap_counts(3, n_boot)) == ("roc.n_boot", n_boot, "must be an integer >= 1")


def test_a_single_finite_run_is_resampled_as_itself():
    rh = _rho_hat(7, runs=2)
    rh[1, 10, 1] = np.nan  # run 1 diverged: one finite run, every resample takes it once
    r = fdd_roc(T, rh, RHO, n_boot=4, **MASKS)
    np.testing.assert_array_equal(r.boot_counts, [[1, 0]] * 4)
    for i in range(2):
        auc = _brute_auc(rh[0, NEG[:, i], i], rh[0, POS[:, i], i])
        assert r.auc[i] == pytest.approx(auc, abs=1e-12)
        np.testing.assert_allclose(r.auc_boot[:, i], auc, rtol=0, atol=1e-12)
        np.testing.assert_allclose(r.auc_ci[i], [auc, auc], rtol=0, atol=1e-12)


def test_percentile_intervals_are_numpys_at_the_level_asked():
    s = np.linspace(0.0, 1.0, 101) ** 2
    for level in (0.9, 0.5):
        q = 50 * (1 - level)
        np.testing.assert_allclose(percentile_interval(s, level), np.percentile(s, [q, 100 - q]), rtol=0, atol=1e-15)
    # NaN and missing (None) resamples are left out
    with_gaps = list(s) + [np.nan, None]
    np.testing.assert_allclose(percentile_interval(with_gaps, 0.9), np.percentile(s, [5, 95]), rtol=0, atol=1e-15)


def test_the_auc_interval_and_the_paired_difference_use_the_level():
    a = fdd_roc(T, _rho_hat(8), RHO, n_boot=40, seed=3, level=0.5, **MASKS)
    b = fdd_roc(T, _rho_hat(9), RHO, n_boot=40, seed=3, level=0.5, **MASKS)
    for i in range(2):
        np.testing.assert_allclose(a.auc_ci[i], np.percentile(a.auc_boot[:, i], [25, 75]), rtol=0, atol=1e-15)
    diff, ci = auc_difference(a, b)
    np.testing.assert_array_equal(diff, a.auc - b.auc)
    d = a.auc_boot - b.auc_boot
    for i in range(2):
        np.testing.assert_allclose(ci[i], np.percentile(d[:, i], [25, 75]), rtol=0, atol=1e-15)
    assert (ci[:, 1] - ci[:, 0] < np.percentile(d, 97.5, axis=0) - np.percentile(d, 2.5, axis=0)).all()


def test_auc_difference_refuses_other_resamples_with_field_value_and_rule():
    a = fdd_roc(T, _rho_hat(10), RHO, name="a", n_boot=5, seed=0, **MASKS)
    b = fdd_roc(T, _rho_hat(11), RHO, name="b", n_boot=5, seed=1, **MASKS)
    assert _refusal(lambda: auc_difference(a, b)) == (
        "roc.auc_difference", "a vs b", "results bootstrapped on the same runs and seed")


# -- operating points ------------------------------------------------------------------------------------------------


def _far_tpr_by_hand(rh, th):
    flagged = np.abs(rh) > np.asarray(th)
    return ([flagged[:, NEG[:, i], i].mean() for i in range(2)], [flagged[:, POS[:, i], i].mean() for i in range(2)])


def test_far_and_fixed_points_are_judged_on_the_given_samples_and_keep_their_labels():
    rh = _rho_hat(12)
    rh[0, T >= 2.75, 1] = 0.9  # two false alarms of healthy actuator 2 after its recovery's settle window
    r = fdd_roc(T, rh, RHO, far_targets=(0.1,), fixed={"paper": (0.3, 0.3)}, n_boot=5, **MASKS)
    p, q = r.points
    assert p.label == "FAR 10 %" and p.far_target == 0.1
    assert q.label == "paper" and math.isnan(q.far_target)
    for point in (p, q):
        far, tpr = _far_tpr_by_hand(rh, point.thresholds)
        np.testing.assert_allclose(point.far, far, rtol=0, atol=1e-15)
        np.testing.assert_allclose(point.tpr, tpr, rtol=0, atol=1e-15)
    # the FAR threshold: (m+1)-th largest pooled negative, m = floor(0.1 n)
    for i in range(2):
        negs = np.sort(rh[:, NEG[:, i], i].ravel())[::-1]
        assert p.thresholds[i] == negs[int(np.floor(0.1 * negs.size + 1e-9))]
    assert q.thresholds == (0.3, 0.3)
    assert p.far[1] >= 2 / NEG[:, 1].sum() / 3  # the two false alarms after the settle window are counted


def test_operating_point_by_hand_with_its_defaults():
    rh = _rho_hat(13)
    op = operating_point(T, rh, RHO, (0.25, 0.35), [], **MASKS)
    far, tpr = _far_tpr_by_hand(rh, (0.25, 0.35))
    np.testing.assert_allclose(op.far, far, rtol=0, atol=1e-15)
    np.testing.assert_allclose(op.tpr, tpr, rtol=0, atol=1e-15)
    assert op.label == "" and math.isnan(op.far_target) and op.thresholds == (0.25, 0.35)


def test_an_infinite_threshold_never_flags_and_a_nan_one_gives_nan_rates():
    rh = _rho_hat(14)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # quietly: no deprecated stand-in for the infinite threshold
        op = operating_point(T, rh, RHO, (np.inf, 0.3), [], **MASKS)
    far, tpr = _far_tpr_by_hand(rh, (np.inf, 0.3))
    assert op.far[0] == 0.0 and op.tpr[0] == 0.0
    np.testing.assert_allclose([op.far[1], op.tpr[1]], [far[1], tpr[1]], rtol=0, atol=1e-15)
    op = operating_point(T, rh, RHO, (np.nan, 0.3), [], **MASKS)
    assert np.isnan(op.far[0]) and np.isnan(op.tpr[0])
    np.testing.assert_allclose([op.far[1], op.tpr[1]], [far[1], tpr[1]], rtol=0, atol=1e-15)


def test_an_operating_point_without_finite_runs_has_float_nan_rates():
    op = operating_point(T, np.full((2, T.size, 2), np.nan), RHO, (0.3, 0.3), [], **MASKS)
    for a in (op.far, op.tpr):
        assert a.dtype == float and np.isnan(a).all()


def test_far_threshold_on_a_grid_point_and_with_ties():
    neg = [0.4, 0.1, 0.3, 0.2, 0.3]  # descending: 0.4, 0.3, 0.3, 0.2, 0.1
    assert far_threshold(neg, 0.2) == 0.3  # floor(0.2 * 5) = 1 exactly: the 2nd largest; only 0.4 exceeds it
    assert far_threshold(neg, 0.4) == 0.3  # m = 2, the tie: still 0.3, FAR 1/5 <= 0.4
    assert far_threshold(neg, 0.6) == 0.2
    assert far_threshold([0.0, 0.0], 0.0) > 0.0  # an Eq. 20 threshold is > 0 even when every negative is 0
