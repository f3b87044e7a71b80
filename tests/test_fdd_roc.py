"""Threshold-free fault diagnosis (fdd_ftc.estimation.roc, issue 18): ROC/AUC, bootstrap over seeds, operating points."""

import numpy as np
import pytest
from sklearn.metrics import roc_auc_score

from fdd_ftc.claims import NOT_JUDGED, NOT_REPRODUCED, REPRODUCED
from fdd_ftc.errors import ConfigError
from fdd_ftc.estimation.decision import threshold_flags
from fdd_ftc.estimation.fdd_metrics import FaultEvent
from fdd_ftc.estimation.roc import (
    auc_difference, bootstrap_counts, far_threshold, fdd_roc, pair_counts, roc_figure, sample_masks, weighted_auc,
)
from fdd_ftc.experiments.roc_report import roc_claims, roc_table

TE = 1e-3


def _schedule(horizon=6.0):
    """ρ1 = 0.7 from 4 s, ρ2 = 0.4 on [2.5 s, 5 s): both classes on both actuators after the 2 s start-up."""
    t = np.arange(0.0, horizon, TE)
    rho = np.zeros((t.size, 2))
    rho[t >= 4.0, 0] = 0.7
    rho[(t >= 2.5) & (t < 5.0), 1] = 0.4
    events = [FaultEvent(1, 4.0, None, 0.7), FaultEvent(2, 2.5, 5.0, 0.4)]
    return t, rho, events


def _noisy(rho, B, sigma, seed=0):
    return rho[None] + sigma * np.random.default_rng(seed).standard_normal((B, *rho.shape))


def test_a_perfect_separator_has_auc_one_and_an_interval_at_one():
    t, rho, events = _schedule()
    rng = np.random.default_rng(1)
    rh = np.where(rho[None] > 0, 0.5 + 0.5 * rng.random((4, *rho.shape)), 0.1 * rng.random((4, *rho.shape)))
    r = fdd_roc(t, rh, rho, events, n_boot=200)
    np.testing.assert_array_equal(r.auc, [1.0, 1.0])
    np.testing.assert_array_equal(r.auc_ci, [[1.0, 1.0], [1.0, 1.0]])
    for i in range(2):  # the curve reaches TPR 1 at FAR 0
        assert np.any((r.fpr[i] == 0) & (r.tpr[i] == 1))


def test_identical_distributions_have_auc_one_half_within_the_sampling_error():
    t, rho, events = _schedule()
    B = 3
    rh = np.random.default_rng(2).standard_normal((B, t.size, 2))  # residual blind to the fault: iid in every sample
    r = fdd_roc(t, rh, rho, events, n_boot=50)
    neg, pos = sample_masks(t, rho)
    for i in range(2):
        n0, n1 = B * neg[:, i].sum(), B * pos[:, i].sum()
        se = np.sqrt((n0 + n1 + 1) / (12 * n0 * n1))  # Mann-Whitney AUC standard error under identical distributions
        assert abs(r.auc[i] - 0.5) < 4 * se, (r.auc[i], se)


def test_the_bootstrap_auc_is_sklearns_auc_of_the_resampled_pool():
    t, rho, events = _schedule()
    B = 4
    rh = _noisy(rho, B, 0.3, seed=3)
    neg, pos = sample_masks(t, rho)
    counts = bootstrap_counts(B, 5, seed=7)
    r = fdd_roc(t, rh, rho, events, n_boot=5, seed=7)
    np.testing.assert_array_equal(r.boot_counts, counts)
    for i in range(2):
        negs, poss = np.abs(rh[:, neg[:, i], i]), np.abs(rh[:, pos[:, i], i])
        for k in range(3):
            idx = np.repeat(np.arange(B), counts[k])
            y = np.r_[np.zeros(negs[idx].size), np.ones(poss[idx].size)]
            assert r.auc_boot[k, i] == pytest.approx(roc_auc_score(y, np.r_[negs[idx].ravel(), poss[idx].ravel()]), abs=1e-12)
        # unit weights: the pooled AUC itself (ties count one half in both)
        U = pair_counts(negs, poss)
        assert weighted_auc(U, np.full(B, poss.shape[1]), np.full(B, negs.shape[1]), np.ones(B))[0] == pytest.approx(r.auc[i], abs=1e-12)


def test_tied_scores_count_one_half():
    U = pair_counts([np.array([0.0, 1.0])], [np.array([1.0, 2.0])])
    assert U[0, 0] == 3.5  # 1 > 0; 1 = 1 (½); 2 > 0, 2 > 1
    y, s = [0, 0, 1, 1], [0.0, 1.0, 1.0, 2.0]
    assert weighted_auc(U, [2], [2], [1])[0] == pytest.approx(roc_auc_score(y, s))


@pytest.mark.parametrize("far", [0.0, 0.01, 0.05, 0.2])
def test_the_operating_point_of_a_requested_far_achieves_it_within_one_sample(far):
    t, rho, events = _schedule()
    rh = _noisy(rho, 3, 0.2, seed=4)
    r = fdd_roc(t, rh, rho, events, far_targets=(far,), n_boot=10)
    p = r.points[0]
    neg, pos = sample_masks(t, rho)
    flags = threshold_flags(rh, p.thresholds)  # Eq. 20 on the data, independently of how the threshold was found
    for i in range(2):
        n = 3 * neg[:, i].sum()
        achieved = flags[:, neg[:, i], i].sum() / n
        assert far - 1.0 / n < achieved <= far + 1e-15
        assert p.far[i] == pytest.approx(achieved, abs=1e-15)
        assert p.tpr[i] == pytest.approx(flags[:, pos[:, i], i].mean(), abs=1e-15)
        # the smallest such threshold: the next residual below it would flag one more negative and exceed the target
        negs = np.abs(rh[:, neg[:, i], i]).ravel()
        below = negs[negs < p.thresholds[i]]
        if below.size:
            assert np.mean(negs > below.max()) > far


def test_far_threshold_by_hand_and_bad_input():
    neg = np.array([0.5, 0.1, 0.4, 0.2, 0.3])  # sorted descending: 0.5, 0.4, 0.3, 0.2, 0.1
    assert far_threshold(neg, 0.0) == 0.5  # nothing above the largest
    assert far_threshold(neg, 0.2) == 0.4  # one of five may exceed: 0.5 > 0.4
    assert far_threshold(neg, 0.39) == 0.4  # floor(1.95) = 1
    assert far_threshold(neg, 0.4) == 0.3
    for bad in (-0.1, 1.0, float("nan"), "0.1"):
        with pytest.raises(ConfigError, match="roc.far"):
            far_threshold(neg, bad)
    with pytest.raises(ConfigError, match="roc.negatives"):
        far_threshold([], 0.1)


def test_delay_and_isolation_agree_with_a_hand_computation():
    # 10 Hz, 5 s; start-up 1 s, settle 0.2 s. Actuator 1 fails at 3 s; actuator 2 stays healthy.
    t = np.round(np.arange(0.0, 5.0, 0.1), 10)
    rho = np.zeros((t.size, 2))
    rho[t >= 3.0, 0] = 0.5
    ev = [FaultEvent(1, 3.0, None, 0.5)]
    rh = np.zeros((2, t.size, 2))
    healthy1 = (t >= 1.0) & (t < 3.0)  # 20 negatives of actuator 1: 0.01, 0.02, ..., 0.20
    rh[:, healthy1, 0] = np.arange(1, 21) * 0.01
    rh[:, t >= 1.0, 1] = 0.01  # actuator 2: a flat healthy residual...
    rh[1, t == 3.5, 1] = 0.5  # ...except one spike in run 1
    rh[0, t >= 3.0, 0] = np.where(t[t >= 3.0] >= 3.3, 0.4, 0.0)  # run 0 crosses at 3.3 s
    rh[1, t >= 3.0, 0] = np.where(t[t >= 3.0] >= 3.5, 0.4, 0.0)  # run 1 at 3.5 s, when actuator 2 spikes
    r = fdd_roc(t, rh, rho, ev, far_targets=(0.1,), n_boot=10, startup=1.0, settle=0.2)
    p = r.points[0]
    # FAR 10 % of 40 pooled negatives of actuator 1 (0.01..0.20 twice): 4 may exceed (0.20, 0.20, 0.19, 0.19), the 5th
    # largest is the threshold; actuator 2: 80 negatives, the spike alone exceeds the flat 0.01 (Eq. 20: >, not >=)
    assert p.thresholds == pytest.approx((0.18, 0.01))
    assert p.far == pytest.approx([4 / 40, 1 / 80])
    np.testing.assert_allclose(p.delay[:, 0], [0.3, 0.5], atol=1e-9)
    np.testing.assert_array_equal(p.detected[:, 0], [1, 1])
    np.testing.assert_array_equal(p.isolated[:, 0], [1, 0])  # run 1: healthy actuator 2 flagged at the detection
    assert p.mean_delay()[0] == pytest.approx(0.4)
    assert p.rate("isolated")[0] == pytest.approx(0.5)


def test_a_diverged_run_is_excluded_and_counted():
    t, rho, events = _schedule()
    rh = _noisy(rho, 3, 0.2, seed=5)
    bad = rh.copy()
    bad[1, 3000:, 0] = np.nan
    r = fdd_roc(t, bad, rho, events, n_boot=20)
    only = fdd_roc(t, rh[[0, 2]], rho, events, n_boot=20)
    assert r.diverged == 1 and r.runs == 3
    np.testing.assert_array_equal(r.finite, [True, False, True])
    np.testing.assert_allclose(r.auc, only.auc, rtol=0, atol=0)  # the same AUC as without the diverged run
    np.testing.assert_array_equal(r.auc_ci, only.auc_ci)  # only the finite runs are resampled
    assert (r.boot_counts[:, 1] == 0).all()
    for p, q in zip(r.points, only.points):
        np.testing.assert_array_equal(p.thresholds, q.thresholds)
        assert np.isnan(p.delay[1]).all() and np.isnan(p.isolated[1]).all()
        np.testing.assert_array_equal(p.isolated[[0, 2]], q.isolated)
    # never silently used in a claim: a candidate better on its finite runs is NOT JUDGED, not REPRODUCED
    blunt = fdd_roc(t, _noisy(rho, 3, 0.6, seed=9), rho, events, n_boot=20)
    claims = roc_claims("x", {"a_aekf": r, "aekf": blunt}, events, Te=TE)
    assert [c.verdict for c in claims] == [NOT_JUDGED, NOT_JUDGED]
    assert np.isnan(claims[0].measurements["auc_diff_low"].array).all()  # not paired: the runs used differ
    assert claims[0].with_measurements(a_aekf_finite=[1, 1, 1], auc_diff_low=[0.1, 0.1]).verdict == REPRODUCED
    assert claims[1].with_measurements(a_aekf_finite=[1, 1, 1]).verdict == REPRODUCED
    table = roc_table("x_roc", "x", {"a_aekf": r, "aekf": blunt}, events).frame
    assert set(table[table.estimator == "a_aekf"]["diverged runs"]) == {1}
    assert set(table[table.estimator == "a_aekf"]["runs"]) == {2}


def test_every_run_diverged_gives_nan_numbers_and_claims_not_judged():
    t, rho, events = _schedule()
    good = fdd_roc(t, _noisy(rho, 2, 0.6, seed=9), rho, events, n_boot=20)
    gone = fdd_roc(t, np.full((2, t.size, 2), np.nan), rho, events, n_boot=20)
    assert gone.diverged == 2 and np.isnan(gone.auc).all() and np.isnan(gone.auc_ci).all()
    assert [p.label for p in gone.points] == ["FAR 1 %", "FAR 5 %"]
    assert all(np.isnan(p.thresholds).all() and np.isnan(p.far).all() and np.isnan(p.delay).all() for p in gone.points)
    claims = roc_claims("x", {"a_aekf": gone, "aekf": good}, events, Te=TE)
    assert [c.verdict for c in claims] == [NOT_JUDGED, NOT_JUDGED]
    frame = roc_table("x_roc", "x", {"a_aekf": gone, "aekf": good}, events).frame
    assert (frame[frame.estimator == "a_aekf"]["runs"] == 0).all()


def test_claims_compare_a_better_and_a_worse_detector():
    t, rho, events = _schedule()
    sharp, blunt = _noisy(rho, 4, 0.05, seed=6), _noisy(rho, 4, 0.4, seed=6)
    res = {"a_aekf": fdd_roc(t, sharp, rho, events, n_boot=100, seed=1),
           "aekf": fdd_roc(t, blunt, rho, events, n_boot=100, seed=1)}
    auc, faster = roc_claims("x", res, events, Te=TE)
    assert auc.verdict == REPRODUCED and faster.verdict == REPRODUCED
    swapped = roc_claims("x", {"a_aekf": res["aekf"], "aekf": res["a_aekf"]}, events, Te=TE)
    assert [c.verdict for c in swapped] == [NOT_REPRODUCED, NOT_REPRODUCED]
    assert faster.measurements["chance_delay"].value == pytest.approx(TE * 0.99 / 0.01)
    diff, ci = auc_difference(res["a_aekf"], res["aekf"])
    assert (ci[:, 0] <= diff).all() and (diff <= ci[:, 1]).all() and (ci[:, 0] > 0).all()


def test_deterministic_and_the_paired_difference_needs_the_same_resamples():
    t, rho, events = _schedule()
    rh = _noisy(rho, 3, 0.2, seed=8)
    a, b = fdd_roc(t, rh, rho, events, n_boot=30, seed=3), fdd_roc(t, rh, rho, events, n_boot=30, seed=3)
    np.testing.assert_array_equal(a.auc_boot, b.auc_boot)
    np.testing.assert_array_equal(a.auc_ci, b.auc_ci)
    with pytest.raises(ConfigError, match="auc_difference"):
        auc_difference(a, fdd_roc(t, rh, rho, events, n_boot=30, seed=4))


def test_bad_input_names_the_field():
    t, rho, events = _schedule()
    with pytest.raises(ConfigError, match="roc.rho_hat"):
        fdd_roc(t, np.zeros((2, t.size, 3)), rho, events)
    with pytest.raises(ConfigError, match="roc.n_boot"):
        fdd_roc(t, _noisy(rho, 2, 0.1), rho, events, n_boot=0)
    with pytest.raises(ConfigError, match="roc.level"):
        fdd_roc(t, _noisy(rho, 2, 0.1), rho, events, level=1.5)


def test_the_figure_has_one_panel_per_actuator():
    t, rho, events = _schedule()
    r = fdd_roc(t, _noisy(rho, 2, 0.2), rho, events, n_boot=10, fixed={"paper Th": (0.05, 0.06)})
    fig = roc_figure([r])
    assert len(fig.axes) == 2
    assert all(len(ax.lines) >= 1 + len(r.points) for ax in fig.axes)
