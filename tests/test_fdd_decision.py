"""Decision making (Eq. 20), threshold calibration (D12) and the FDD metrics, on arrays and on runs."""

import numpy as np
import pytest

from fdd_ftc.errors import ConfigError
from fdd_ftc.estimation import run_filter
from fdd_ftc.estimation.calibration import Condition, calibrate, record_fault_free, thresholds_from_residuals
from fdd_ftc.estimation.decision import PAPER_THRESHOLDS, ThresholdDecision, threshold_flags
from fdd_ftc.estimation.fdd_metrics import (
    FaultEvent, event_metrics, events_from_scenario, false_alarm_time, rho_rmse_steady, steady_mask,
)
from fdd_ftc.paper_scenarios import E3_FAULTS
from fdd_ftc.scenario import Scenario


def test_eq20_flags():
    dec = ThresholdDecision()
    assert dec.thresholds == PAPER_THRESHOLDS == (0.05, 0.06)
    rho_hat = np.array([[0.049, 0.061], [-0.051, -0.059], [np.nan, 0.0]])
    np.testing.assert_array_equal(dec(rho_hat), [[False, True], [True, False], [True, False]])
    assert threshold_flags(np.zeros((2, 5, 2)), (0.1, 0.1)).shape == (2, 5, 2)


@pytest.mark.parametrize("bad", [(0.05,), (0.05, -0.1), (0.0, 0.1), ("a", 1), (np.inf, 0.1)])
def test_bad_thresholds_raise(bad):
    with pytest.raises(ConfigError, match="decision.thresholds"):
        ThresholdDecision(bad)


def test_calibration_takes_the_max_after_startup_times_margin():
    t = np.arange(0, 5.0, 0.001)
    rho_hat = np.zeros((3, t.size, 2))
    rho_hat[:, t < 2.0] = 5.0  # start-up transient, excluded (D12)
    rho_hat[1, 3000, 0] = -0.04
    rho_hat[2, 4000, 1] = 0.02
    cal = thresholds_from_residuals(t, rho_hat, margin=1.2)
    np.testing.assert_allclose(cal.thresholds, (0.048, 0.024))
    np.testing.assert_allclose(cal.max_residual, (0.04, 0.02))
    rho_hat[0, 4500, 1] = np.nan
    assert not thresholds_from_residuals(t, rho_hat).valid
    with pytest.raises(ConfigError, match="calibration.margin"):
        thresholds_from_residuals(t, rho_hat, margin=0.5)


def _two_faults():
    t = np.arange(0, 10.0, 0.01)
    rho = np.zeros((t.size, 2))
    rho[t >= 6.0, 0] = 0.7
    rho[(t >= 3.0) & (t < 8.0), 1] = 0.4
    events = [FaultEvent(1, 6.0, None, 0.7), FaultEvent(2, 3.0, 8.0, 0.4)]
    return t, rho, events


def test_event_metrics_on_a_synthetic_run():
    t, rho, events = _two_faults()
    flags = np.zeros((2, t.size, 2), dtype=bool)
    # run 0: both faults flagged 0.2 s after onset, a false alarm on actuator 1 during [2.5, 3.0) s
    flags[0, (t >= 6.2), 0] = True
    flags[0, (t >= 3.2) & (t < 8.1), 1] = True
    flags[0, (t >= 2.5) & (t < 3.0), 0] = True
    # run 1: actuator 2's fault detected while healthy actuator 1 is flagged too (wrong location); ρ1 missed
    flags[1, (t >= 3.3) & (t < 5.0), 0] = True
    flags[1, (t >= 3.5) & (t < 8.0), 1] = True
    rho_hat = np.repeat(rho[None], 2, axis=0) + 0.01
    m = event_metrics(t, flags, rho_hat, rho, events)
    np.testing.assert_array_equal(m["detected"], [[True, True], [False, True]])
    np.testing.assert_allclose(m["delay"][0], [0.2, 0.2], atol=1e-9)
    assert np.isnan(m["delay"][1, 0]) and m["delay"][1, 1] == pytest.approx(0.5, abs=1e-9)
    np.testing.assert_array_equal(m["isolated"], [[True, True], [False, False]])
    np.testing.assert_allclose(m["false_alarm_before"][0], [0.5, 0.0], atol=1e-9)
    np.testing.assert_allclose(m["size_error"], 0.01, atol=1e-12)
    fa = false_alarm_time(t, flags, rho)
    assert fa[0, 0] == pytest.approx(0.5, abs=1e-9) and fa[0, 1] == pytest.approx(0.0)
    np.testing.assert_allclose(rho_rmse_steady(t, rho_hat, rho), 0.01, atol=1e-12)


def test_steady_mask_excludes_startup_and_settling():
    t, rho, _ = _two_faults()
    mask = steady_mask(t, rho, startup=2.0, settle=1.0)
    assert not mask[t < 2.0].any()
    assert not mask[(t >= 6.0) & (t < 7.0), 0].any() and mask[(t >= 7.0), 0].all()
    assert not mask[(t >= 8.0) & (t < 9.0), 1].any() and mask[(t >= 4.0) & (t < 8.0), 1].all()


def test_events_from_the_e3_schedule():
    ev = events_from_scenario(Scenario(faults=E3_FAULTS))
    assert [(e.actuator, e.onset, e.end, e.magnitude) for e in ev] == [(1, 10.0, None, 0.7), (2, 4.0, 16.0, 0.4)]


def test_a_fault_free_run_raises_no_flag_after_startup_with_calibrated_thresholds():
    """Calibrate the AEKF on fault-free runs of two grid conditions, then check a held-out seed (D12)."""
    base = Scenario(name="cal-test", horizon=3.5)
    grid = [Condition(1e-7, 1e-3, 0.0), Condition(1e-7, 1e-3, 0.1)]
    t, u, y, labels = record_fault_free(base, grid, seeds=[11, 12])
    cal = calibrate(["aekf"], t, u, y, Te=base.Te, conditions=labels)["aekf"]
    assert cal.valid and len(cal.conditions) == 4
    t2, u2, y2, _ = record_fault_free(base, [Condition(1e-7, 1e-3, 0.05)], seeds=[13])
    rho_hat = run_filter("aekf", u2, y2, Te=base.Te).rho_hat
    flags = threshold_flags(rho_hat, cal.thresholds)
    assert not flags[:, t2 >= cal.startup].any(), (np.abs(rho_hat[:, t2 >= 2.0]).max(axis=1), cal.thresholds)


# -- issue 17: tests written against the survivors of `make mutants` (group decision) ------------------------------


def test_threshold_errors_name_the_field_the_value_and_the_count():
    from fdd_ftc.estimation.decision import validate_thresholds

    for bad, n, count in (((0.1,), 2, "two"), ("ab", 2, "two"), ((0.1, 0.2), 3, "3"), ((0.1, -1.0, 0.2), 3, "3")):
        with pytest.raises(ConfigError) as err:
            validate_thresholds(bad, n=n)
        assert (err.value.field, err.value.value, err.value.rule) == (
            "decision.thresholds", bad, f"must be {count} finite numbers > 0, one per actuator")
    assert validate_thresholds([1, 2]) == (1.0, 2.0)  # n defaults to the paper's two actuators


def test_residual_is_the_float_difference_from_the_nominal():
    from fdd_ftc.estimation.decision import residual

    r = residual([1, 2], 0)
    assert r.dtype == float and r.tolist() == [1.0, 2.0]
    assert residual([0.3, 0.5], 0.1) == pytest.approx([0.2, 0.4])


def test_flags_of_a_scalar_and_of_three_actuators():
    from fdd_ftc.estimation.decision import ThresholdDecision, threshold_flags

    assert threshold_flags(0.055, (0.05, 0.06)).tolist() == [True, False]  # a scalar residual against both thresholds
    assert threshold_flags([[0.2, 0.0, 0.4]], (0.1, 0.1, 0.3)).tolist() == [[True, False, True]]
    d = ThresholdDecision([0.1, 0.2, 0.3], n_actuators=3)
    assert d.thresholds == (0.1, 0.2, 0.3) and isinstance(d.thresholds, tuple)
    assert d(np.array([[0.15, 0.15, 0.35]])).tolist() == [[True, False, True]]


def test_fdd_metrics_by_hand_on_ten_samples():
    """One run, 1 s samples, ρ1 = 0.5 on [5, 8); flags given as 0/1 integers. By hand: actuator 1 is flagged at 3 s
    (a false alarm before the onset), at 6 and 7 s (detected at 6 s: delay 1 s) and at 9 s; actuator 2 (healthy) at 6 s (so
    the detection is not isolated) and at the last sample, 9 s (its interval counts a full second)."""
    from fdd_ftc.estimation.fdd_metrics import FaultEvent, event_metrics, false_alarm_time, rho_rmse_steady

    t = np.arange(10.0)
    rho_true = np.zeros((10, 2))
    rho_true[5:8, 0] = 0.5
    flags = np.zeros((1, 10, 2), dtype=int)
    flags[0, [3, 6, 7], 0] = 1
    flags[0, [6, 9], 1] = 1
    flags[0, 9, 0] = 1  # healthy again since 8 s: a false alarm unless the settle window covers it
    rho_hat = rho_true[None].copy()
    rho_hat[0, 6, 0], rho_hat[0, 7, 0] = 0.4, 0.7  # errors -0.1, +0.2 on the steady window [6, 8)
    rho_hat[0, 9, 1] = 0.1
    rho_hat[0, 0, 1] = 5.0  # before start-up: never counted
    out = event_metrics(t, flags, rho_hat, rho_true, [FaultEvent(1, 5.0, 8.0, 0.5)], startup=2.0, settle=1.0)
    assert out["detected"].dtype == bool and out["isolated"].dtype == bool
    assert (out["detected"].tolist(), out["isolated"].tolist()) == ([[True]], [[False]])
    assert (out["delay"][0, 0], out["false_alarm_before"][0, 0]) == (1.0, 1.0)
    assert out["size_error"][0, 0] == pytest.approx(0.05)
    # healthy and steady: actuator 1 on t = 2, 3, 4, 9 (5 and 8 are within 1 s of a change); actuator 2 on 2..9
    assert false_alarm_time(t, flags, rho_true, startup=2.0, settle=1.0).tolist() == [[2.0, 2.0]]
    assert false_alarm_time(t, flags, rho_true, startup=4.0, settle=1.0).tolist() == [[1.0, 2.0]]  # 3 s is start-up
    assert false_alarm_time(t, flags, rho_true, startup=2.0, settle=2.0).tolist() == [[1.0, 2.0]]  # 9 s is settling
    rmse = rho_rmse_steady(t, rho_hat, rho_true, startup=2.0, settle=1.0)
    assert rmse[0] == pytest.approx([np.sqrt(0.05 / 6), np.sqrt(0.01 / 8)])
    assert rho_rmse_steady(t, rho_hat, rho_true, startup=4.0, settle=1.0)[0] == pytest.approx([np.sqrt(0.05 / 4), np.sqrt(0.01 / 6)])
    assert rho_rmse_steady(t, rho_hat, rho_true, startup=2.0, settle=2.0)[0] == pytest.approx([np.sqrt(0.04 / 4), np.sqrt(0.01 / 8)])
