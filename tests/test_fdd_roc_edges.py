"""The threshold-free diagnosis (fdd_ftc.estimation.roc) at its edges (issue 17, survivors of `make mutants`):
the AUC difference when the two estimators diverged in different runs, the sample counts per actuator, and the
refusals (a confidence level of 0 or 1, a false-alarm rate outside [0, 1), no healthy sample, a ρ̂ of another
shape) with field, value and rule.
"""

import numpy as np
import pytest

from fdd_ftc.errors import ConfigError
from fdd_ftc.estimation.roc import auc_difference, far_threshold, fdd_roc, sample_masks

T = np.arange(300) * 0.01
RHO = np.zeros((300, 2))
RHO[150:, 0] = 0.5  # actuator 1 loses half its effectiveness at 1.5 s; actuator 2 stays healthy
MASKS = dict(startup=0.2, settle=0.1)


def _rho_hat(seed, runs=4):
    rng = np.random.default_rng(seed)
    return RHO[None] * 0.8 + rng.normal(0, 0.15, (runs, 300, 2))


def _refusal(call):
    with pytest.raises(ConfigError) as err:
        call()
    return err.value.field, err.value.value, err.value.rule


def test_auc_difference_without_common_finite_runs_is_the_difference_with_no_interval():
    a_hat, b_hat = _rho_hat(1), _rho_hat(2)
    a_hat[2, 100:] = np.nan  # a diverged in run 2, b did not: no paired bootstrap
    a, b = (fdd_roc(T, r, RHO, n_boot=50, **MASKS) for r in (a_hat, b_hat))
    diff, ci = auc_difference(a, b)
    np.testing.assert_array_equal(diff, a.auc - b.auc)
    assert ci.shape == (2, 2) and np.isnan(ci).all()
    _, ci_paired = auc_difference(b, fdd_roc(T, _rho_hat(3), RHO, n_boot=50, **MASKS))
    assert np.isfinite(ci_paired[0]).all() and np.isnan(ci_paired[1]).all()  # actuator 2 never faulty: no AUC


def test_sample_counts_are_per_actuator_over_the_finite_runs():
    rho_hat = _rho_hat(4)
    rho_hat[1, 50:] = np.nan  # one run diverged: 3 finite runs count
    res = fdd_roc(T, rho_hat, RHO, n_boot=20, **MASKS)
    neg, pos = sample_masks(T, RHO, **MASKS)
    np.testing.assert_array_equal(res.n_negatives, neg.sum(axis=0) * 3)
    np.testing.assert_array_equal(res.n_positives, pos.sum(axis=0) * 3)
    assert res.n_positives[1] == 0 and res.n_positives[0] > 0 and res.n_negatives[1] > res.n_negatives[0]
    assert np.isnan(res.auc[1]) and np.isfinite(res.auc[0])  # no faulty sample on actuator 2: no curve


@pytest.mark.parametrize("level", [0.0, 1.0, 1.5])
def test_a_confidence_level_outside_the_open_unit_interval_is_refused(level):
    assert _refusal(lambda: fdd_roc(T, _rho_hat(5), RHO, n_boot=10, level=level, **MASKS)) == (
        "roc.level", level, "a confidence level in (0, 1)")


def test_a_rho_hat_of_another_shape_is_refused():
    assert _refusal(lambda: fdd_roc(T, _rho_hat(6)[:, :200], RHO, **MASKS)) == (
        "roc.rho_hat", "shape (4, 200, 2)", "(B, 300, 2) with rho_true (300, 2)")


@pytest.mark.parametrize("far", [1.0, -0.1, float("nan"), "0.1"])
def test_far_threshold_refuses_a_rate_outside_zero_one(far):
    field, value, rule = _refusal(lambda: far_threshold([0.1, 0.2], far))
    assert (field, rule) == ("roc.far", "a false-alarm rate must be a number in [0, 1)")
    assert value is far


def test_far_threshold_needs_a_healthy_sample():
    assert _refusal(lambda: far_threshold([], 0.05)) == (
        "roc.negatives", "[]", "needs at least one healthy sample after the start-up window")
