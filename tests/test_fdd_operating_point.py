"""The per-event summaries of an operating point and the lookup of one by label (issue 17, `make mutants` survivors).

``OperatingPoint`` holds (B, E) arrays per run and fault event; its summaries are taken per event (axis 0) over
the finite runs. Every expected value below is worked out by hand from the arrays written in the test.
"""

import math

import numpy as np
import pytest

from fdd_ftc.errors import ConfigError
from fdd_ftc.estimation.evaluation import run_variants
from fdd_ftc.estimation.roc import OperatingPoint, fdd_roc, far_label

NAN = math.nan


def _point(delay, detected, isolated=None, label="p"):
    detected = np.asarray(detected, dtype=float)
    return OperatingPoint(label, NAN, (0.1, 0.1), np.full(2, NAN), np.full(2, NAN), np.asarray(delay, dtype=float),
                          detected, detected if isolated is None else np.asarray(isolated, dtype=float))


# 4 runs x 2 events. Run 3 diverged (NaN row). Event 0: detected by runs 0 and 1 (delays 0.2, 0.4), missed by run 2.
# Event 1: detected by run 1 only (delay 0.3), missed by runs 0 and 2.
DELAY = [[0.2, NAN], [0.4, 0.3], [NAN, NAN], [NAN, NAN]]
DETECTED = [[1, 0], [1, 1], [0, 0], [NAN, NAN]]


def test_a_missed_event_waits_forever_and_a_diverged_run_stays_unknown():
    d = _point(DELAY, DETECTED).delay_or_inf()
    assert d.dtype == float
    np.testing.assert_array_equal(d[:3], [[0.2, np.inf], [0.4, 0.3], [np.inf, np.inf]])
    assert np.isnan(d[3]).all()


def test_the_mean_delay_is_per_event_over_the_runs_that_detected_it():
    m = _point(DELAY, DETECTED).mean_delay()
    assert m.shape == (2,) and m.dtype == float
    np.testing.assert_allclose(m, [(0.2 + 0.4) / 2, 0.3], rtol=0, atol=1e-15)  # one hit: that run's delay itself


def test_an_event_no_run_detected_has_no_mean_delay():
    m = _point([[NAN, 0.5], [NAN, NAN]], [[0, 1], [0, 0]]).mean_delay()
    assert np.isnan(m[0]) and m[1] == 0.5


def test_the_rates_are_shares_of_the_finite_runs_per_event():
    p = _point(DELAY, DETECTED, isolated=[[0, 0], [1, 1], [0, 0], [NAN, NAN]])
    np.testing.assert_allclose(p.rate("detected"), [2 / 3, 1 / 3], rtol=0, atol=1e-15)
    np.testing.assert_allclose(p.rate("isolated"), [1 / 3, 1 / 3], rtol=0, atol=1e-15)


def test_a_rate_over_one_finite_run_is_that_run_itself():
    p = _point([[0.1, NAN], [NAN, NAN]], [[1, 0], [NAN, NAN]])
    np.testing.assert_array_equal(p.rate("detected"), [1.0, 0.0])


def test_an_event_with_no_finite_run_has_no_rate():
    # per event: event 0 known for two runs, event 1 for none
    r = _point([[0.1, NAN], [NAN, NAN], [NAN, NAN]], [[1, NAN], [0, NAN], [NAN, NAN]]).rate("detected")
    assert r.dtype == float
    assert r[0] == 0.5 and np.isnan(r[1])


# -- the lookup by label ------------------------------------------------------------------------------------------


def _roc():
    t = np.round(np.arange(0.0, 3.0, 0.1), 10)
    rho = np.zeros((t.size, 2))
    rho[t >= 1.5, 0] = 0.5
    rng = np.random.default_rng(3)
    rho_hat = np.where(rho[None] > 0, 0.3 + 0.4 * rng.random((2, t.size, 2)), 0.4 * rng.random((2, t.size, 2)))
    return fdd_roc(t, rho_hat, rho, far_targets=(0.1, 0.2), fixed={"paper": (0.3, 0.3)}, n_boot=5,
                   startup=0.5, settle=0.2)


def test_an_operating_point_is_found_by_its_label():
    r = _roc()
    labels = [p.label for p in r.points]
    assert labels == [far_label(0.1), far_label(0.2), "paper"]
    for p in r.points:
        assert r.point(p.label) is p


def test_an_unknown_label_is_refused_with_the_labels_there_are():
    r = _roc()
    with pytest.raises(ConfigError) as err:
        r.point("FAR 5 %")
    assert (err.value.field, err.value.value) == ("roc.point", "FAR 5 %")
    assert err.value.rule == f"one of {[far_label(0.1), far_label(0.2), 'paper']}"


# -- the runs a sensitivity study uses ----------------------------------------------------------------------------


class _Recorded:
    """A recorded simulation with more runs (5) than time samples (3)."""

    def __init__(self, runs=5, samples=3):
        rng = np.random.default_rng(0)
        self.t = np.arange(samples) * 1e-3
        self.y = rng.normal(0.0, 1e-3, (runs, samples, 2))
        self.u_applied = np.zeros((runs, samples, 2))


def test_the_variants_run_on_the_first_runs_whatever_the_record_length():
    sim = _Recorded()
    out = run_variants(sim, {"ekf": ("ekf", {}), "a_ekf": ("a_ekf", {})}, Te=1e-3, runs=4)
    assert {k: v.x_hat.shape[0] for k, v in out.items()} == {"ekf": 4, "a_ekf": 4}
    assert run_variants(sim, {"ekf": ("ekf", {})}, Te=1e-3, runs=9)["ekf"].x_hat.shape[0] == 5
