"""Control metrics at their edges (issue 17, survivors of `make mutants`; SPEC §3 definitions in
`fdd_ftc.control.metrics`): inputs of any real dtype computed in float64, batch shapes, the settling band's
boundary ``|e| = tol``, and `tracking_metrics` passing its options on."""

import numpy as np
import pytest

from fdd_ftc.control.metrics import (
    METRIC_NAMES, chattering_index, control_energy, iae, max_abs_after, rmse, time_to_reach, tracking_metrics,
)

T = np.array([0.0, 0.1, 0.3, 0.6, 1.0, 1.5])


def _signals(seed=0):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(3, T.size, 2)) * 0.05, rng.normal(size=(3, T.size, 2)) * 7.0


def test_float32_samples_give_the_float64_metrics_of_the_same_numbers():
    """A float32 recording: each metric equals, bit for bit, the metric of the same values widened to float64."""
    e, u = _signals()
    e32, u32, t32 = e.astype(np.float32), u.astype(np.float32), T.astype(np.float32)
    e64, u64, t64 = (a.astype(np.float64) for a in (e32, u32, t32))
    pairs = {
        "rmse": (rmse(e32), rmse(e64)),
        "iae": (iae(t32, e32), iae(t64, e64)),
        "max_abs_after": (max_abs_after(t32, e32, 0.2), max_abs_after(t64, e64, 0.2)),
        "energy": (control_energy(t32, u32), control_energy(t64, u64)),
        "chattering": (chattering_index(u32), chattering_index(u64)),
        "t_reach": (time_to_reach(t32, e32, 0.04), time_to_reach(t64, e64, 0.04)),
    }
    assert sorted(pairs) == sorted(METRIC_NAMES)
    for name, (got, want) in pairs.items():
        assert got.dtype == np.float64, name
        np.testing.assert_array_equal(got, want, err_msg=name)


def test_integer_samples_do_not_wrap_around():
    """int8 / uint8 samples (|−128| and differences of unsigned values) are read as the numbers they are."""
    e = np.array([[-128, 3], [100, -2], [-128, 1]], dtype=np.int8)
    u = np.array([[200, 3], [10, 250], [0, 7]], dtype=np.uint8)
    t = np.array([0.0, 1.0, 2.0])
    ef, uf = e.astype(float), u.astype(float)
    np.testing.assert_array_equal(rmse(e), np.sqrt(np.mean(ef**2, axis=0)))
    np.testing.assert_array_equal(iae(t, e), [128 / 2 + 100 + 128 / 2, 3 / 2 + 2 + 1 / 2])
    np.testing.assert_array_equal(max_abs_after(t, e, 0.0), [128.0, 3.0])
    np.testing.assert_array_equal(control_energy(t, u), [200.0**2 + 10.0**2, 9.0 + 250.0**2])
    np.testing.assert_array_equal(chattering_index(u), [190.0 + 10.0, 247.0 + 243.0])
    np.testing.assert_array_equal(time_to_reach(t, e, 0.5), [np.nan, np.nan])
    np.testing.assert_array_equal(time_to_reach(t, e, 100.0), [np.nan, 0.0])  # |−128| ≥ 100 at the end


def test_a_time_axis_that_is_not_one_dimensional_is_refused_with_its_shape():
    for f in (lambda t: iae(t, np.zeros((4, 2))), lambda t: time_to_reach(t, np.zeros((4, 2)))):
        with pytest.raises(ValueError, match=r"^t must be 1-D, got shape \(2, 2\)$"):
            f(np.zeros((2, 2)))


def test_max_abs_after_a_window_without_samples_is_nan_per_run_and_joint():
    e = np.ones((3, T.size, 2))
    for shape, out in (((3, T.size, 2), (3, 2)), ((T.size, 2), (2,)), ((4, 3, T.size, 2), (4, 3, 2))):
        got = max_abs_after(T, np.ones(shape), t0=T[-1] + 1.0)
        assert got.shape == out and np.isnan(got).all()
    e[1, 3, 0] = -5.0
    np.testing.assert_array_equal(max_abs_after(T, e, t0=0.6), [[1.0, 1.0], [5.0, 1.0], [1.0, 1.0]])
    np.testing.assert_array_equal(max_abs_after(T, e, t0=0.6 + 1e-12), np.ones((3, 2)))


def test_an_error_exactly_at_the_tolerance_is_outside_the_band():
    """Settled means |e| < tol (strict): an error equal to tol at the last sample is not settled."""
    tol = 0.25
    e = np.zeros((T.size, 2))
    e[-1, 0] = tol  # joint 1 ends on the band's edge
    e[2, 1] = -tol  # joint 2 touches it once, then stays inside
    t_reach = time_to_reach(T, e, tol)
    assert np.isnan(t_reach[0]) and t_reach[1] == T[3]
    np.testing.assert_array_equal(time_to_reach(T, e, np.nextafter(tol, 1.0)), [T[0], T[0]])


def test_time_to_reach_is_per_run_and_joint():
    """A joint that never leaves the band settles at t0, whatever the other joints and runs do."""
    e = np.zeros((2, T.size, 2))
    e[0, :3, 0] = 1.0  # run 0, joint 1 leaves the band until sample 2
    e[1, :, 1] = 1.0  # run 1, joint 2 never settles
    np.testing.assert_array_equal(time_to_reach(T, e, 0.5), [[T[3], T[0]], [T[0], np.nan]])


def test_tracking_metrics_passes_the_transient_and_the_tolerance_on():
    e, u = _signals(3)
    got = tracking_metrics(T, e, u, t_transient=0.5, tol=0.08)
    np.testing.assert_array_equal(got["max_abs_after"], max_abs_after(T, e, 0.5))
    np.testing.assert_array_equal(got["t_reach"], time_to_reach(T, e, 0.08))
    # the options matter for these signals: the defaults (2 s, 0.01 rad) give other values
    assert np.isnan(max_abs_after(T, e)).all() and not np.isnan(got["max_abs_after"]).any()
    assert not np.array_equal(time_to_reach(T, e), got["t_reach"], equal_nan=True)
