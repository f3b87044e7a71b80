"""FDD metrics at their edges (issue 17, survivors of `make mutants`; definitions in the docstring of
`fdd_ftc.estimation.fdd_metrics`), each value worked out by hand:

- a missed event (no flag, a window of one sample, a window with no sample at all): delay NaN, not isolated;
- isolation checks every other actuator (three actuators), the window ``[onset, end)`` of an interval event;
- false alarms before the onset count from ``startup`` inclusive to the onset exclusive, the last sample held
  for the previous sampling period (non-uniform, two-sample and one-sample time axes);
- the size error and the steady ρ̂ RMSE per run, the RMSE of a single steady sample;
- a float32 time axis or ρ̂ (a float32 recording) gives the metrics of the same numbers widened to float64;
- events of a ramp fault last to the end of the run.
"""

import numpy as np
import pytest

from fdd_ftc.estimation.decision import threshold_flags
from fdd_ftc.estimation.fdd_metrics import (
    FaultEvent, event_metrics, events_from_scenario, false_alarm_time, rho_rmse_steady, steady_mask,
)
from fdd_ftc.scenario import Fault, Scenario

T = np.array([0.0, 1.0, 2.0, 2.5, 3.5, 5.0, 7.0])  # non-uniform: the last period is 2 s


def _flags(B, N, n, up=()):
    f = np.zeros((B, N, n), dtype=bool)
    for b, k, i in up:
        f[b, k, i] = True
    return f


def test_a_missed_event_has_no_delay_and_is_not_isolated():
    rho = np.zeros((T.size, 2))
    rho[4:, 0] = 0.5
    flags = _flags(2, T.size, 2, [(1, 5, 0), (0, 6, 1)])  # run 0 never flags actuator 1, run 1 at 5 s
    m = event_metrics(T, flags, np.zeros((2, T.size, 2)), rho, [FaultEvent(1, 3.5, None, 0.5)])
    assert m["detected"][:, 0].tolist() == [False, True] and m["isolated"][:, 0].tolist() == [False, True]
    assert np.isnan(m["delay"][0, 0]) and m["delay"][1, 0] == 1.5


def test_an_event_window_of_one_sample_or_none_is_judged_without_error():
    rho = np.zeros((T.size, 2))
    flags = _flags(2, T.size, 2, [(0, 6, 0), (1, 4, 0)])
    events = [FaultEvent(1, 3.0, 4.0, 0.3),  # one sample (3.5 s) in [3, 4): run 1 flags it, run 0 does not
              FaultEvent(1, 7.5, None, 0.3),  # after the last sample: nothing to detect
              FaultEvent(2, 8.0, 9.0, 0.3)]
    m = event_metrics(T, flags, np.zeros((2, T.size, 2)), rho, events, startup=2.0)
    assert m["detected"].tolist() == [[False, False, False], [True, False, False]]
    assert m["isolated"].tolist() == [[False, False, False], [True, False, False]]
    np.testing.assert_array_equal(m["delay"], [[np.nan] * 3, [0.5, np.nan, np.nan]])
    # before an onset after the run, every flagged sample from start-up on counts, the last one for 2 s
    np.testing.assert_array_equal(m["false_alarm_before"][:, 1], [2.0, 1.5])
    np.testing.assert_array_equal(m["false_alarm_before"][:, 0], [0.0, 0.0])


def test_isolation_fails_if_any_healthy_actuator_is_flagged_at_detection():
    """Three actuators: a healthy actuator 2 flagged with actuator 1 spoils isolation even if 3 is quiet."""
    n, N = 3, T.size
    rho = np.zeros((N, n))
    rho[3:, 0] = 0.4
    rho[3:, 2] = 0.2  # actuator 3 is faulty too: its flag never spoils isolation
    flags = _flags(3, N, n, [(0, 4, 0), (0, 4, 1),  # run 0: 1 and healthy 2 together
                              (1, 4, 0), (1, 4, 2),  # run 1: 1 and faulty 3
                              (2, 4, 0), (2, 5, 1)])  # run 2: 2 flagged later, not at detection
    m = event_metrics(T, flags, np.zeros((3, N, n)), rho, [FaultEvent(1, 2.5, None, 0.4)])
    assert m["detected"][:, 0].tolist() == [True, True, True]
    assert m["isolated"][:, 0].tolist() == [False, True, True]


def test_an_interval_event_is_detected_only_inside_its_window():
    rho = np.zeros((T.size, 2))
    rho[3:5, 1] = 0.3  # on [2.5, 5)
    flags = _flags(2, T.size, 2, [(0, 5, 1), (1, 4, 1)])  # run 0 flags at 5 s: the end, outside
    m = event_metrics(T, flags, np.zeros((2, T.size, 2)), rho, [FaultEvent(2, 2.5, 5.0, 0.3)])
    assert m["detected"][:, 0].tolist() == [False, True]
    np.testing.assert_array_equal(m["delay"][:, 0], [np.nan, 1.0])


def test_false_alarms_before_the_onset_count_from_startup_inclusive_to_the_onset_exclusive():
    """A ramp: ρ(onset) = 0, so the actuator is still 'healthy' at its onset sample; a flag there is the
    detection (delay 0), not a false alarm."""
    rho = np.zeros((T.size, 2))
    rho[3:, 0] = [0.0, 0.1, 0.2, 0.3]  # a ramp from 2.5 s
    flags = _flags(1, T.size, 2, [(0, 1, 0), (0, 2, 0), (0, 3, 0)])  # at 1 s (start-up), 2 s (= startup), 2.5 s
    m = event_metrics(T, flags, np.zeros((1, T.size, 2)), rho, [FaultEvent(1, 2.5, None, 0.3)], startup=2.0)
    assert m["false_alarm_before"][0, 0] == 0.5  # the sample at 2 s, held to 2.5 s
    assert m["delay"][0, 0] == 0.0 and m["isolated"][0, 0]


def test_the_size_error_is_per_run_on_the_steady_window():
    rho = np.zeros((T.size, 2))
    rho[3:, 0] = 0.5
    rho_hat = np.zeros((2, T.size, 2))
    rho_hat[0, :, 0], rho_hat[1, :, 0] = 0.625, 0.375
    m = event_metrics(T, _flags(2, T.size, 2), rho_hat, rho, [FaultEvent(1, 2.5, None, 0.5)], settle=1.0)
    np.testing.assert_array_equal(m["size_error"][:, 0], [0.125, -0.125])


@pytest.mark.parametrize("t, expected", [
    (np.array([2.0, 2.5, 3.5, 5.0, 7.0]), 2.0),  # the last sample held for the last period
    (np.array([3.0, 3.5]), 0.5),  # two samples: the one period
    (np.array([4.0]), 1.0),  # one sample: no period to go by, counted as 1 s
])
def test_false_alarm_time_holds_the_last_sample_for_the_previous_period(t, expected):
    flags = np.zeros((1, t.size, 2), dtype=bool)
    flags[0, -1, 1] = True  # only the last sample, healthy and steady
    got = false_alarm_time(t, flags, np.zeros((t.size, 2)), startup=0.0, settle=1.0)
    assert got.tolist() == [[0.0, expected]]
    m = event_metrics(t, flags, np.zeros((1, t.size, 2)), np.zeros((t.size, 2)), [FaultEvent(2, 10.0, None, 0.2)],
                      startup=0.0)
    assert m["false_alarm_before"][0, 0] == expected


def test_the_steady_rmse_of_a_single_steady_sample_is_its_error():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    rho = np.zeros((4, 2))
    rho[3, 0] = 0.5  # changes at 3 s: settling to the end for actuator 1
    rho_hat = np.full((2, 4, 2), 0.25)
    mask = steady_mask(t, rho, startup=2.5, settle=1.0)
    assert mask.tolist() == [[False, False]] * 3 + [[False, True]]
    rmse = rho_rmse_steady(t, rho_hat, rho, startup=2.5, settle=1.0)
    np.testing.assert_array_equal(rmse, [[0.0, 0.25], [0.0, 0.25]])  # no steady sample: 0, not a division by 0


def _float32_run(N, k_change):
    """A float32 recording at 100 Hz: t = 0, 0.01, ..., ρ1 changing at sample ``k_change``, the last sample flagged."""
    t32 = (np.arange(N) * 0.01).astype(np.float32)
    rho = np.zeros((N, 2), dtype=np.float32)
    rho[k_change:, 0] = 0.3
    rng = np.random.default_rng(2)
    rho_hat = (rho[None] + rng.normal(0, 0.02, (2, N, 2))).astype(np.float32)
    flags = np.abs(rho_hat) > 0.03
    flags[:, -1, 1] = True  # held for the last period: t[-1] + (t[-1] − t[-2]) rounds in float32 for N = 401
    return t32, flags, rho_hat, rho


@pytest.mark.parametrize("N, k_change", [(700, 399), (401, 150)])  # t + settle, and the last period, round in float32
def test_float32_inputs_give_the_metrics_of_the_same_numbers_in_float64(N, k_change):
    t32, flags, rho_hat32, rho32 = _float32_run(N, k_change)
    t, rho_hat, rho = (a.astype(np.float64) for a in (t32, rho_hat32, rho32))
    events = [FaultEvent(1, 0.01 * k_change - 0.005, None, 0.3), FaultEvent(2, 2.005, 3.5, 0.3)]
    kw = {"startup": 1.0, "settle": 1.0}
    np.testing.assert_array_equal(steady_mask(t32, rho32, **kw), steady_mask(t, rho, **kw))
    np.testing.assert_array_equal(false_alarm_time(t32, flags, rho32, **kw), false_alarm_time(t, flags, rho, **kw))
    np.testing.assert_array_equal(rho_rmse_steady(t32, rho_hat32, rho32, **kw), rho_rmse_steady(t, rho_hat, rho, **kw))
    got, want = event_metrics(t32, flags, rho_hat32, rho32, events, **kw), event_metrics(t, flags, rho_hat, rho, events, **kw)
    assert sorted(got) == sorted(want)
    for k in want:
        assert got[k].dtype == want[k].dtype, k
        np.testing.assert_array_equal(got[k], want[k], err_msg=k)


def test_integer_residuals_are_compared_as_the_numbers_they_are():
    """|−128| in int8 would wrap to −128; the residual is read as the number −128."""
    r = np.array([[-128, 0], [1, -1]], dtype=np.int8)
    assert threshold_flags(r, (100.0, 0.5)).tolist() == [[True, False], [False, True]]


def test_events_of_a_scenario_last_as_the_fault_does():
    sc = Scenario(faults=(Fault(1, 0.3, 1.0), Fault(2, 0.2, 2.0, 3.0, kind="interval"),
                          Fault(1, 0.4, 4.0, 5.0, kind="ramp")))
    assert events_from_scenario(sc) == [FaultEvent(1, 1.0, None, 0.3), FaultEvent(2, 2.0, 3.0, 0.2),
                                        FaultEvent(1, 4.0, None, 0.4)]  # a ramp holds its magnitude after its end


def test_a_runs_size_error_does_not_depend_on_its_batch():
    """D39: a run alone gives the bits it gives in any batch (E5 simulates and reduces its seeds in chunks), the
    bits ``mean(axis=1)`` gave a batch of two or more runs before (summed sample after sample)."""
    rng = np.random.default_rng(7)
    t = np.arange(4001) * 1e-3
    rho = np.zeros((t.size, 2))
    rho[1000:, 0] = 0.7
    rho_hat = 0.7 + 0.1 * rng.standard_normal((3, t.size, 2))
    ev = [FaultEvent(1, 1.0, None, 0.7)]
    flags = np.ones((3, t.size, 2), dtype=bool)
    batch = event_metrics(t, flags, rho_hat, rho, ev, startup=0.5)["size_error"][:, 0]
    alone = [event_metrics(t, flags[b : b + 1], rho_hat[b : b + 1], rho, ev, startup=0.5)["size_error"][0, 0] for b in range(3)]
    assert batch.tolist() == alone
    steady = t >= 2.0
    assert np.array_equal(batch, (rho_hat[:, steady, 0] - rho[steady, 0]).mean(axis=1))
    pairwise = (rho_hat[0, steady, 0] - rho[steady, 0]).mean()  # what a batch of one gave before
    assert alone[0] == pytest.approx(pairwise, rel=1e-14)
