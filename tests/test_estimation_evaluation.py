"""Unit tests of the shared E1-E3 pieces (`fdd_ftc.estimation.evaluation`) and of the threshold calibration
(`fdd_ftc.estimation.calibration`): RMSE and tables against numpy by hand, the paired test against scipy,
window and stride boundaries, the calibration margin, the Rerun entities read back from a written .rrd, and
the wiring of the recorded runs to the filters (spies on ``simulate``/``record_runs``, a 0.4 s scenario)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import scipy.stats

from fdd_ftc.control import ComputedTorque
from fdd_ftc.errors import ConfigError
from fdd_ftc.estimation import calibration as cal
from fdd_ftc.estimation import evaluation as ev
from fdd_ftc.estimation import run_filter
from fdd_ftc.estimation.fdd_metrics import DEFAULT_STARTUP
from fdd_ftc.estimation.run import FilterResult
from fdd_ftc.params import ArmParams
from fdd_ftc.paper_scenarios import constant_noise
from fdd_ftc.recording import Recording, recorded_entities
from fdd_ftc.scenario import Fault, NoiseSchedule, NoiseSegment, Scenario

STATES = ("theta1", "theta2", "dtheta1", "dtheta2")
# θ1, θ2 in rad, θ̇1, θ̇2 in rad/s (SPEC §6 state order)
STATE_COLS = {"theta1": ("θ1", "rad"), "theta2": ("θ2", "rad"), "dtheta1": ("θ̇1", "rad/s"), "dtheta2": ("θ̇2", "rad/s")}
STATE_LABELS = {"theta1": "θ1 [rad]", "theta2": "θ2 [rad]", "dtheta1": "θ̇1 [rad/s]", "dtheta2": "θ̇2 [rad/s]"}


def rmse_by_hand(err, keep):
    """(B, k) root-mean-square over the samples n with keep[n], by explicit loops."""
    B, N, k = err.shape
    out = np.empty((B, k))
    for b in range(B):
        for j in range(k):
            sq = [err[b, n, j] ** 2 for n in range(N) if keep[n]]
            out[b, j] = np.sqrt(sum(sq) / len(sq))
    return out


def logged_scalars(path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``{entity: (times [s], values)}`` of the scalar series in a .rrd (the reader `recorded_styles` uses)."""
    from rerun.chunk import RrdReader

    acc: dict[str, list] = {}
    for chunk in RrdReader(str(path)).store().stream():
        if chunk.is_static:
            continue
        for row in chunk.to_record_batch().to_pylist():
            if row.get("Scalars:scalars") is None:
                continue
            acc.setdefault(str(chunk.entity_path).lstrip("/"), []).append(
                (row["sim_time"].total_seconds(), row["Scalars:scalars"][0]))
    out = {}
    for e, pairs in acc.items():
        pairs.sort()
        out[e] = (np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs]))
    return out


# --- rmse, rmse_values -----------------------------------------------------------------------------------------

def test_rmse_equals_the_root_mean_square_by_hand_over_the_masked_samples():
    rng = np.random.default_rng(1)
    err = rng.normal(size=(2, 7, 3))
    keep = np.array([True, False, True, True, False, False, True])
    np.testing.assert_allclose(ev.rmse(err, keep), rmse_by_hand(err, keep), rtol=1e-13)
    np.testing.assert_allclose(ev.rmse(err), rmse_by_hand(err, np.ones(7, bool)), rtol=1e-13)
    # a 0/1 integer mask is a boolean mask (not sample indices)
    np.testing.assert_allclose(ev.rmse(err, keep.astype(int).tolist()), rmse_by_hand(err, keep), rtol=1e-13)


def test_rmse_reads_integers_as_floats_without_overflow():
    err = np.full((1, 2, 1), 4_000_000_000, dtype=np.int64)  # its square overflows int64
    np.testing.assert_allclose(ev.rmse(err), [[4e9]], rtol=1e-15)


def test_rmse_values_per_window_and_filter_against_the_errors_by_hand():
    rng = np.random.default_rng(2)
    x_true = rng.normal(size=(3, 6, 4))
    est = {"ekf": x_true + rng.normal(size=x_true.shape), "a_aekf": x_true + 0.1 * rng.normal(size=x_true.shape)}
    late = np.array([False, False, False, True, True, True])
    windows = {"whole": np.ones(6, bool), "late": late}
    out = ev.rmse_values(x_true, est, windows)
    assert list(out) == ["whole", "late"] and all(list(v) == ["ekf", "a_aekf"] for v in out.values())
    for f, e in est.items():
        np.testing.assert_allclose(out["whole"][f], rmse_by_hand(e - x_true, np.ones(6, bool)), rtol=1e-13)
        np.testing.assert_allclose(out["late"][f], rmse_by_hand(e - x_true, late), rtol=1e-13)


def test_rmse_values_and_sensitivity_table_silence_non_finite_arithmetic():
    """A diverged estimate (inf against inf, squares beyond the float range) gives nan/inf, never a
    floating-point error, even where the caller asks numpy to raise."""
    x_true = np.zeros((1, 3, 4))
    x_true[0, 1, 0] = np.inf
    est = np.zeros((1, 3, 4))
    est[0, 1, 0] = np.inf  # inf - inf: invalid
    est[0, 2, 1] = 1e200   # square overflows
    with np.errstate(all="raise"):
        r = ev.rmse_values(x_true, {"f": est}, {"all": np.ones(3, bool)})["all"]["f"]
        sim = SimpleNamespace(t=np.array([0.0, 1.0, 2.0]), x=x_true)
        res = SimpleNamespace(x_hat=est, states=est, guard_r=np.zeros((1, 3), bool), guard_q=np.zeros((1, 3), bool))
        table = ev.state_sensitivity_table("n", "t", sim, {"v": res}, after=0.0)
    assert np.isnan(r[0, 0]) and np.isposinf(r[0, 1]) and r[0, 2] == 0.0
    assert np.isnan(table.frame["RMSE θ1 [rad] after 0 s"].iloc[0])
    assert np.isposinf(table.frame["RMSE θ2 [rad] after 0 s"].iloc[0])


# --- paired_lower ----------------------------------------------------------------------------------------------

def scipy_p(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    f = np.isfinite(a) & np.isfinite(b)
    return scipy.stats.wilcoxon(a[f], b[f], alternative="greater").pvalue


def test_paired_lower_below_six_seeds_needs_every_seed_lower():
    a = [1.0, 2.0, 3.0, 4.0, 5.0]
    out = ev.paired_lower(a, [0.5, 1.5, 2.5, 3.5, 4.5])
    assert set(out) == {"wins", "n", "p", "lower"}
    assert out["wins"] == 5 and out["n"] == 5 and out["lower"] is True
    assert out["p"] == pytest.approx(scipy_p(a, [0.5, 1.5, 2.5, 3.5, 4.5]), rel=1e-12)
    one_tie = ev.paired_lower(a, [0.5, 1.5, 2.5, 3.5, 5.0])  # a tie is not a win
    assert one_tie["wins"] == 4 and one_tie["lower"] is False
    one_loss = ev.paired_lower(a, [0.5, 1.5, 2.5, 3.5, 5.5])
    assert one_loss["wins"] == 4 and one_loss["lower"] is False
    assert one_loss["p"] == pytest.approx(scipy_p(a, [0.5, 1.5, 2.5, 3.5, 5.5]), rel=1e-12)


def test_paired_lower_counts_a_diverged_baseline_as_a_win_and_tests_only_finite_pairs():
    inf = np.inf
    a = np.array([inf, 2.0, inf, 4.0, 5.0])
    b = np.array([1.0, inf, inf, 3.0, 6.0])
    out = ev.paired_lower(a, b)
    # wins: seed 0 (a diverged, b finite) and seed 3; not seed 1 (b diverged), 2 (both) or 4 (b higher)
    assert out["wins"] == 2 and out["n"] == 5 and out["lower"] is False
    assert out["p"] == pytest.approx(scipy_p(a, b), rel=1e-12)  # on seeds 3, 4 only
    nothing_finite = ev.paired_lower([inf, inf, inf], [1.0, 2.0, 3.0])
    assert nothing_finite["wins"] == 3 and nothing_finite["lower"] is True and np.isnan(nothing_finite["p"])
    equal = ev.paired_lower([1.0, 2.0], [1.0, 2.0])
    assert equal["wins"] == 0 and equal["lower"] is False and np.isnan(equal["p"])


def test_paired_lower_takes_a_missing_measurement_as_not_finite():
    # a seed whose metric is missing (None, e.g. a run that produced no value) on either side is no win and is
    # left out of the test, as NaN would be
    a = [5.0, 6.0, None, 7.0]
    b = [4.0, 5.0, 1.0, None]
    out = ev.paired_lower(a, b)
    assert out["wins"] == 2 and out["n"] == 4 and out["lower"] is False
    assert out["p"] == pytest.approx(scipy_p([5.0, 6.0], [4.0, 5.0]), rel=1e-12)
    assert ev.paired_lower(b, a)["wins"] == 0


def test_paired_lower_from_six_seeds_uses_the_wilcoxon_p():
    a = np.full(6, 10.0)
    b = a - np.array([-0.1, 1.0, 2.0, 3.0, 4.0, 5.0])  # five wins, the loss the smallest difference
    p = scipy_p(a, b)
    assert p < ev.ALPHA
    out = ev.paired_lower(a, b)
    assert out["wins"] == 5 and out["n"] == 6 and out["lower"] is True
    assert out["p"] == pytest.approx(p, rel=1e-12)
    assert ev.paired_lower(a[:5], b[:5])["lower"] is False  # the same five pairs minus one: all must win


def test_paired_lower_rejects_a_significant_p_when_the_mean_is_not_lower():
    a = np.full(10, 10.0)
    d = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, -5.0])  # nine small wins, one large loss
    b = a - d
    assert scipy_p(a, b) < ev.ALPHA and b.mean() > a.mean()
    out = ev.paired_lower(a, b)
    assert out["wins"] == 9 and out["lower"] is False


def test_paired_lower_equal_means_are_not_lower():
    a = np.full(10, 10.0)
    d = np.array([0.125 * k for k in range(1, 10)] + [-5.625])  # dyadic: the means are exactly equal
    b = a - d
    assert scipy_p(a, b) < ev.ALPHA and b.mean() == a.mean()
    out = ev.paired_lower(a, b)
    assert out["wins"] == 9 and out["lower"] is False


def test_paired_lower_rejects_a_lower_mean_without_significance():
    a = np.full(8, 10.0)
    d = np.array([5.0, -1.0, -2.0, 3.0, -0.5, 4.0, -1.5, 0.2])
    b = a - d
    assert scipy_p(a, b) >= ev.ALPHA and b.mean() < a.mean()
    out = ev.paired_lower(a, b)
    assert out["wins"] == 4 and out["lower"] is False


def test_paired_lower_every_seed_lower_wins_even_with_too_few_finite_pairs():
    inf = np.inf
    a = np.array([inf, inf, inf, inf, 3.0, 4.0, 5.0])
    b = np.array([1.0, 1.0, 1.0, 1.0, 2.0, 3.0, 4.0])
    assert scipy_p(a, b) >= ev.ALPHA  # 3 finite pairs: p = 1/8
    out = ev.paired_lower(a, b)
    assert out["wins"] == 7 and out["n"] == 7 and out["lower"] is True


# --- rmse_table ------------------------------------------------------------------------------------------------

def test_rmse_table_rows_values_and_comparisons_against_the_inputs():
    rng = np.random.default_rng(3)
    B = 7
    values = {w: {"ekf": rng.uniform(1.0, 2.0, (B, 4)), "a_aekf": rng.uniform(0.5, 1.5, (B, 4))}
              for w in ("whole", "after 1 s")}
    values["whole"]["ekf"][2, 1] = np.nan
    diverged = {"ekf": np.array([0.7, np.inf, np.inf, 1.5, np.inf, np.inf, np.inf])}
    table, cmp = ev.rmse_table("tab", "Title", values, baseline="ekf", candidate="a_aekf", diverged=diverged)
    assert (table.name, table.title, table.notes) == ("tab", "Title", "")
    df = table.frame
    assert list(df.columns) == ["window", "state", "unit", "filter", "RMSE seed0", "RMSE mean", "RMSE std", "runs",
                                "diverged runs", "first divergence [s]", "a_aekf lower (seeds)", "Wilcoxon p (one-sided)"]
    assert len(df) == 2 * 4 * 2
    i = 0
    for w, per in values.items():
        for j, s in enumerate(STATES):
            a, b = per["ekf"][:, j], per["a_aekf"][:, j]
            c = cmp[(w, s)]
            np.testing.assert_array_equal(c["a"], a)
            np.testing.assert_array_equal(c["b"], b)
            wins = int(np.sum(b < a))
            assert c["wins"] == wins and c["n"] == B
            assert c["p"] == pytest.approx(scipy_p(a, b), rel=1e-12)
            for f in ("ekf", "a_aekf"):
                row = df.iloc[i]
                i += 1
                v = per[f][:, j]
                gone = np.isfinite(diverged[f]) if f in diverged else np.zeros(B, bool)
                kept = v[np.isfinite(v) & ~gone]
                assert (row["window"], row["state"], row["unit"], row["filter"]) == (w, *STATE_COLS[s], f)
                if gone[0]:
                    assert np.isnan(row["RMSE seed0"])
                else:
                    assert row["RMSE seed0"] == v[0]
                assert row["RMSE mean"] == pytest.approx(np.mean(kept), rel=1e-13)
                assert row["RMSE std"] == pytest.approx(np.std(kept, ddof=1), rel=1e-12)
                assert row["runs"] == kept.size
                assert row["diverged runs"] == gone.sum()
                if gone.any():
                    assert row["first divergence [s]"] == 0.7
                else:
                    assert np.isnan(row["first divergence [s]"])
                if f == "a_aekf":
                    assert row["a_aekf lower (seeds)"] == wins
                    assert row["Wilcoxon p (one-sided)"] == pytest.approx(c["p"], rel=1e-12)
                else:
                    assert np.isnan(row["a_aekf lower (seeds)"]) and np.isnan(row["Wilcoxon p (one-sided)"])
    assert ev.rmse_table("n", "t", values, baseline="ekf", candidate="a_aekf", notes="N")[0].notes == "N"


def test_rmse_table_without_divergence_keeps_every_run():
    values = {"w": {"ekf": np.arange(12.0).reshape(3, 4) + 1, "a_aekf": np.ones((3, 4))}}
    df = ev.rmse_table("n", "t", values, baseline="ekf", candidate="a_aekf")[0].frame
    assert (df["runs"] == 3).all() and (df["diverged runs"] == 0).all()
    np.testing.assert_array_equal(df[df["filter"] == "ekf"]["RMSE seed0"], [1.0, 2.0, 3.0, 4.0])


# --- small helpers ---------------------------------------------------------------------------------------------

def test_fmt_three_significant_digits_and_nan_for_non_finite():
    assert ev.fmt(0.123456) == "0.123"
    assert ev.fmt(12345.0) == "1.23e+04"
    assert ev.fmt(-2.0) == "-2"
    assert ev.fmt(np.nan) == "nan" and ev.fmt(np.inf) == "nan" and ev.fmt(-np.inf) == "nan"


@pytest.mark.parametrize("n, max_points, stride", [
    (0, 5000, 1), (1, 5000, 1), (5000, 5000, 1), (5001, 5000, 2), (10000, 5000, 2), (10001, 5000, 3),
    (25, 10, 3), (30, 10, 3), (9, 10, 1),
])
def test_stride_for_is_the_smallest_stride_keeping_at_most_max_points(n, max_points, stride):
    got = ev.stride_for(n, max_points) if max_points != 5000 else ev.stride_for(n)
    assert got == stride
    assert len(range(0, n, got)) <= max_points or got == 1


# --- blueprints ------------------------------------------------------------------------------------------------

def test_states_grid_one_row_per_state_estimate_left_error_right():
    g = ev.states_grid(["ekf", "a_aekf"])
    assert g.name == "states and errors (Fig. 4 layout)" and g.grid_columns == 2
    assert len(g.contents) == 8
    for i, s in enumerate(STATES):
        left, right = g.contents[2 * i], g.contents[2 * i + 1]
        assert left.name == STATE_LABELS[s] and right.name == f"error {STATE_LABELS[s]}"
        assert left.contents == [f"/truth/{s}", f"/ekf/estimate/{s}", f"/a_aekf/estimate/{s}"]
        assert right.contents == [f"/ekf/error/{s}", f"/a_aekf/error/{s}"]
    assert ev.states_grid(["ekf"], name="other").name == "other"


def test_noise_grid_views_and_the_true_noise_switch():
    g = ev.noise_grid("a_aekf")
    assert g.name == "noise estimates" and g.grid_columns == 2
    assert [v.name for v in g.contents] == ["R̂ diagonal vs true R", "Q̂ diagonal vs true Q (velocities)", "innovations",
                                            "Eq. 15 guard uses (cumulative)"]
    assert [v.contents for v in g.contents] == [["/a_aekf/r_hat/**", "/noise/true/R/**"],
                                                ["/a_aekf/q_hat/**", "/noise/true/Q/**"],
                                                ["/*/innovation/**"], ["/a_aekf/guard_count/**"]]
    h = ev.noise_grid("aekf", with_true=False, name="n2")
    assert h.name == "n2"
    assert [v.contents for v in h.contents] == [["/aekf/r_hat/**"], ["/aekf/q_hat/**"], ["/*/innovation/**"],
                                                ["/aekf/guard_count/**"]]


# --- Rerun logging ---------------------------------------------------------------------------------------------

def synthetic_result(rng, B, N, n, *, guard_r=None, guard_q=None):
    z = lambda *s: rng.normal(size=s)
    return FilterResult(
        name="f", t=np.arange(N) * 0.1, x_hat=z(B, N, n), p_diag=z(B, N, n), q_hat_diag=z(B, N, n),
        r_hat_diag=z(B, N, 2), innovation=z(B, N, 2), nis=z(B, N),
        guard_r=np.zeros((B, N), bool) if guard_r is None else guard_r,
        guard_q=np.zeros((B, N), bool) if guard_q is None else guard_q,
        Q_final=np.zeros((B, n, n)), R_final=np.zeros((B, 2, 2)), diverged_at=np.full(B, np.inf),
    )


@pytest.fixture  # per test, not per module: mutmut runs a mutant against the tests that called it (D34)
def logged(tmp_path_factory):
    rng = np.random.default_rng(4)
    B, N = 2, 7
    t = np.arange(N) / 8  # exact in binary and in nanoseconds
    x_true = rng.normal(size=(B, N, 4))
    y = rng.normal(size=(B, N, 2))
    gr = np.zeros((B, N), bool)
    gr[0, [2, 3, 6]] = True
    gr[1, [1, 4]] = True
    gq = np.zeros((B, N), bool)  # no Q̂ guard use: the guard count is still logged because of R̂
    results = {"ekf": synthetic_result(rng, B, N, 4), "a_aekf": synthetic_result(rng, B, N, 6, guard_r=gr, guard_q=gq)}
    path = tmp_path_factory.mktemp("rrd") / "est.rrd"
    with Recording(path, "test") as rec:
        ev.log_estimates(rec, t, x_true, y, results)
        ev.log_estimates(rec.under("seeds/seed1/"), t, x_true, y, results, run=1, stride=3)
    return SimpleNamespace(path=path, t=t, x_true=x_true, y=y, results=results, data=logged_scalars(path))


def expected_estimate_series(prefix, t, x_true, y, results, run, stride):
    sl = slice(None, None, stride)
    aug = STATES + ("rho1", "rho2")
    out = {}
    for j, s in enumerate(STATES):
        out[f"{prefix}truth/{s}"] = x_true[run, sl, j]
    for j, s in enumerate(("theta1", "theta2")):
        out[f"{prefix}measurement/{s}"] = y[run, sl, j]
    for f, r in results.items():
        n = r.x_hat.shape[-1]
        for j, s in enumerate(STATES):
            out[f"{prefix}{f}/estimate/{s}"] = r.x_hat[run, sl, j]
            out[f"{prefix}{f}/error/{s}"] = r.x_hat[run, sl, j] - x_true[run, sl, j]
        for j, m in enumerate(("y1", "y2")):
            out[f"{prefix}{f}/innovation/{m}"] = r.innovation[run, sl, j]
            out[f"{prefix}{f}/r_hat/{m}"] = r.r_hat_diag[run, sl, j]
        for j, s in enumerate(aug[:n]):
            out[f"{prefix}{f}/q_hat/{s}"] = r.q_hat_diag[run, sl, j]
            out[f"{prefix}{f}/p/{s}"] = r.p_diag[run, sl, j]
        if r.guard_r.any() or r.guard_q.any():
            out[f"{prefix}{f}/guard_count/r"] = np.cumsum(r.guard_r[run])[sl]
            out[f"{prefix}{f}/guard_count/q"] = np.cumsum(r.guard_q[run])[sl]
    return out


def test_log_estimates_entities_are_the_spec_paths(logged):
    expected = {**expected_estimate_series("", logged.t, logged.x_true, logged.y, logged.results, 0, 1),
                **expected_estimate_series("seeds/seed1/", logged.t, logged.x_true, logged.y, logged.results, 1, 3)}
    assert recorded_entities(logged.path) == set(expected)
    assert "ekf/guard_count/r" not in expected and "a_aekf/q_hat/rho2" in expected and "ekf/p/rho1" not in expected


@pytest.mark.parametrize("prefix, run, stride", [("", 0, 1), ("seeds/seed1/", 1, 3)])
def test_log_estimates_values_and_times_read_back(logged, prefix, run, stride):
    expected = expected_estimate_series(prefix, logged.t, logged.x_true, logged.y, logged.results, run, stride)
    for entity, values in expected.items():
        times, got = logged.data[entity]
        np.testing.assert_allclose(times, logged.t[::stride], atol=1e-9, err_msg=entity)
        np.testing.assert_allclose(got, values, rtol=1e-15, atol=0, err_msg=entity)


def test_log_true_noise_diagonals_per_sample_across_a_schedule_change(tmp_path):
    Q0 = [[4e-6, 1e-6], [1e-6, 9e-6]]
    R0 = [[1e-4, 2e-5], [2e-5, 3e-4]]
    noise = NoiseSchedule((NoiseSegment(0.0, Q=Q0, R=R0), NoiseSegment(0.25, Q=[2e-6, 7e-6], R=5e-4)))
    t = np.arange(11) / 20  # 0 .. 0.5 s, 0.25 s is sample 5
    path = tmp_path / "noise.rrd"
    with Recording(path, "test") as rec:
        ev.log_true_noise(rec, t, noise)
        ev.log_true_noise(rec.under("strided"), t, noise, stride=4)
    data = logged_scalars(path)
    assert recorded_entities(path) == {f"{p}noise/true/{k}" for p in ("", "strided/")
                                       for k in ("Q/dtheta1", "Q/dtheta2", "R/y1", "R/y2")}
    late = t >= 0.25  # a segment is in force from its start on
    want = {"Q/dtheta1": np.where(late, 2e-6, 4e-6), "Q/dtheta2": np.where(late, 7e-6, 9e-6),
            "R/y1": np.where(late, 5e-4, 1e-4), "R/y2": np.where(late, 5e-4, 3e-4)}
    for prefix, stride in (("", 1), ("strided/", 4)):
        for k, v in want.items():
            times, got = data[f"{prefix}noise/true/{k}"]
            np.testing.assert_allclose(times, t[::stride], atol=1e-9)
            np.testing.assert_allclose(got, v[::stride], rtol=1e-15)


# --- state_sensitivity_table -----------------------------------------------------------------------------------

def test_state_sensitivity_table_rmse_after_the_start_and_guard_shares_by_hand():
    rng = np.random.default_rng(5)
    t = np.arange(9) * 0.25  # 0 .. 2 s; sample 4 is exactly 1 s
    sim = SimpleNamespace(t=t, x=rng.normal(size=(4, 9, 4)))
    gr = rng.random((3, 9)) < 0.4
    gq = rng.random((3, 9)) < 0.2
    xa = rng.normal(size=(3, 9, 6))
    xb = rng.normal(size=(2, 9, 4))
    results = {"A": SimpleNamespace(x_hat=xa, states=xa[..., :4], guard_r=gr, guard_q=gq),
               "B": SimpleNamespace(x_hat=xb, states=xb, guard_r=np.zeros((2, 9), bool), guard_q=np.ones((2, 9), bool))}
    table = ev.state_sensitivity_table("sens", "Sensitivity", sim, results)
    assert (table.name, table.title, table.notes) == ("sens", "Sensitivity", "")
    df = table.frame
    assert list(df.columns) == ["variant", "runs", *[f"RMSE {STATE_LABELS[s]} after 1 s" for s in STATES],
                                "guard share R̂", "guard share Q̂"]
    assert list(df["variant"]) == ["A", "B"] and list(df["runs"]) == [3, 2]
    for i, (label, res) in enumerate(results.items()):
        B = res.x_hat.shape[0]
        r = rmse_by_hand(res.states - sim.x[:B], t >= 1.0)
        for j, s in enumerate(STATES):
            assert df.iloc[i][f"RMSE {STATE_LABELS[s]} after 1 s"] == pytest.approx(r[:, j].mean(), rel=1e-12)
        # share of the N - 1 update steps (k >= 1) where the guard acted, averaged over the runs
        assert df.iloc[i]["guard share R̂"] == pytest.approx(np.mean([g.sum() / 8 for g in res.guard_r]), rel=1e-12)
        assert df.iloc[i]["guard share Q̂"] == pytest.approx(np.mean([g.sum() / 8 for g in res.guard_q]), rel=1e-12)
    other = ev.state_sensitivity_table("s", "t", sim, results, after=0.5, notes="N")
    assert other.notes == "N"
    r = rmse_by_hand(xa[..., :4] - sim.x[:3], t >= 0.5)
    assert other.frame.iloc[0]["RMSE θ̇2 [rad/s] after 0.5 s"] == pytest.approx(r[:, 3].mean(), rel=1e-12)


# --- calibration: grid, residual maxima, thresholds ------------------------------------------------------------

def test_calibration_grids():
    assert cal.calibration_grid(quick=True) == [cal.Condition(1e-7, 1e-3, 0.0), cal.Condition(1e-6, 1e-4, 0.1)]
    full = cal.calibration_grid()
    expected = [(q, r, dm) for q in (1e-7, 1e-5) for r in (1e-4, 1e-3) for dm in (0.0, 0.1)]
    assert [(c.Q, c.R, c.dm) for c in full] == expected
    assert cal.Condition(1e-7, 1e-3).dm == 0.0
    assert cal.Condition(1e-7, 1e-3, 0.1).label == "Q=1e-07, R=0.001, dm=0.1"


def test_max_abs_residual_window_starts_at_the_startup_sample():
    t = np.array([0.0, 0.5, 1.0, 1.5])
    rho = np.zeros((2, 4, 2))
    rho[0, 0, 0] = 100.0      # before the start: ignored
    rho[0, 2, 0] = -3.0       # exactly at startup: counted
    rho[0, 3, 0] = 2.0
    rho[1, 2, 1] = np.nan     # a diverged run: infinite
    rho[0, 1:, 1] = [7.0, -0.5, 0.25]
    got = cal.max_abs_residual(t, rho, startup=1.0)
    np.testing.assert_array_equal(got, [[3.0, 0.5], [0.0, np.inf]])
    np.testing.assert_array_equal(cal.max_abs_residual(t.tolist(), rho, startup=1.5), [[2.0, 0.25], [0.0, 0.0]])


def test_max_abs_residual_without_samples_after_startup_names_the_field():
    t = np.array([0.0, 0.5, 1.0])
    with pytest.raises(ConfigError) as e:
        cal.max_abs_residual(t, np.zeros((1, 3, 2)), startup=1.25)
    assert e.value.field == "startup" and e.value.value == 1.25
    assert "leaves no samples" in e.value.rule and "1.0 s" in e.value.rule
    with pytest.raises(ConfigError) as e:
        cal.max_abs_residual(np.array([0.0, 1.0]), np.zeros((1, 2, 2)))  # default start-up 2 s
    assert e.value.field == "startup" and e.value.value == DEFAULT_STARTUP


def test_thresholds_are_margin_times_the_maximum_over_runs():
    rng = np.random.default_rng(6)
    t = np.linspace(0.0, 3.0, 31)
    rho = rng.normal(size=(4, 31, 2))
    after = t >= 2.0
    per_run = np.abs(rho[:, after]).max(axis=1)
    c = cal.thresholds_from_residuals(t, rho)
    assert c.filter == "" and c.margin == 1.2 and c.startup == DEFAULT_STARTUP and c.conditions == ()
    np.testing.assert_array_equal(c.per_run_max, per_run)
    assert c.max_residual == tuple(per_run.max(axis=0))
    np.testing.assert_allclose(c.thresholds, 1.2 * per_run.max(axis=0), rtol=1e-15)
    assert c.valid
    d = cal.thresholds_from_residuals(t, rho, name="aekf", startup=0.5, margin=1.0, conditions=["c1", "c2"])
    assert d.filter == "aekf" and d.startup == 0.5 and d.margin == 1.0 and d.conditions == ("c1", "c2")
    assert d.thresholds == tuple(np.abs(rho[:, t >= 0.5]).max(axis=(0, 1)))  # margin 1: the maximum itself
    rho[2, -1, 1] = np.nan
    assert not cal.thresholds_from_residuals(t, rho).valid


@pytest.mark.parametrize("margin", [0.999, 0.0, np.nan, np.inf])
def test_thresholds_margin_must_be_finite_and_at_least_one(margin):
    with pytest.raises(ConfigError) as e:
        cal.thresholds_from_residuals(np.arange(5.0), np.zeros((1, 5, 2)), startup=0.0, margin=margin)
    assert e.value.field == "calibration.margin" and e.value.rule == "must be a finite number >= 1"
    assert e.value.value is margin or e.value.value == margin


# --- wiring: record_runs, filter_runs, run_variants, record_fault_free, calibrate ------------------------------

@pytest.fixture(scope="module")
def recorded():
    """0.4 s of fault-free computed-torque tracking, 2 seeds (data for the filters)."""
    from fdd_ftc.loop import simulate

    sc = Scenario(name="eval-test", horizon=0.4, noise=constant_noise(1e-6, 1e-4), seeds=(0, 1))
    return sc, simulate(sc, ComputedTorque(sc.arm))


class SimulateSpy:
    def __init__(self, real):
        self.real, self.calls = real, []

    def __call__(self, scenario, controller, **kw):
        self.calls.append((scenario, controller, kw))
        return self.real(scenario, controller, **kw)


def test_record_runs_simulates_computed_torque_on_the_arm_and_caches(monkeypatch, recorded):
    import fdd_ftc.loop

    sc, ref = recorded
    spy = SimulateSpy(fdd_ftc.loop.simulate)
    monkeypatch.setattr(fdd_ftc.loop, "simulate", spy)
    arm = ArmParams(m2=1.4)
    sc2 = sc.with_(arm=arm, seeds=(0,))
    sim = ev.record_runs(sc2)
    assert len(spy.calls) == 1
    scenario, ctrl, kw = spy.calls[0]
    assert scenario is sc2 and isinstance(ctrl, ComputedTorque) and ctrl.params == arm and kw == {"progress": False}
    assert sim.y.shape == (1, ref.y.shape[1], 2)
    cache = {}
    first = ev.record_runs(sc, cache=cache)
    assert list(cache) == [sc] and cache[sc] is first and len(spy.calls) == 2
    np.testing.assert_array_equal(first.y, ref.y)  # the same closed loop as simulate(sc, ComputedTorque(arm))
    assert ev.record_runs(sc, cache=cache) is first and len(spy.calls) == 2  # from the cache, not simulated
    fake = SimpleNamespace()
    assert ev.record_runs(sc2, cache={sc2: fake}) is fake and len(spy.calls) == 2


def test_filter_runs_filters_the_recorded_runs_with_the_scenario_arm(monkeypatch, recorded):
    sc0, ref = recorded
    sc = sc0.with_(arm=ArmParams(m2=1.3))
    sim = SimpleNamespace(t=ref.t + 5.0, u_applied=ref.u_applied, y=ref.y)
    calls = []

    def spy(scenario, *, progress, cache):
        calls.append((scenario, progress, cache))
        return sim

    monkeypatch.setattr(ev, "record_runs", spy)
    cache = {}
    got_sim, res = ev.filter_runs(sc, ["ekf", "aekf"], cache=cache, Q0=1e-5)
    assert got_sim is sim and calls == [(sc, False, cache)] and calls[0][2] is cache
    assert list(res) == ["ekf", "aekf"]
    for f in ("ekf", "aekf"):
        want = run_filter(f, ref.u_applied, ref.y, Te=sc.Te, t=sim.t, params=sc.arm, Q0=1e-5)
        np.testing.assert_array_equal(res[f].x_hat, want.x_hat)
        np.testing.assert_array_equal(res[f].t, sim.t)
    default_arm = run_filter("aekf", ref.u_applied, ref.y, Te=sc.Te, Q0=1e-5)
    assert not np.array_equal(default_arm.x_hat, res["aekf"].x_hat)  # the scenario's arm is the filter's model
    _, res2 = ev.filter_runs(sc, ["aekf"], progress=True, params=ArmParams())  # an explicit setting wins
    assert calls[-1][1] is True and calls[-1][2] is None
    np.testing.assert_array_equal(res2["aekf"].x_hat, run_filter("aekf", ref.u_applied, ref.y, Te=sc.Te).x_hat)


def test_run_variants_on_the_first_runs(recorded):
    sc, ref = recorded
    u = np.concatenate([ref.u_applied] * 4)  # 8 runs, the measurements of each pair shifted differently
    y = np.concatenate([ref.y + 1e-3 * k for k in range(4)])
    sim = SimpleNamespace(t=ref.t + 1.0, u_applied=u, y=y)
    variants = {"plain": ("ekf", {}), "big Q": ("aekf", {"Q0": 1e-4})}
    out = ev.run_variants(sim, variants, Te=sc.Te)
    assert list(out) == ["plain", "big Q"]
    for label, (name, settings) in variants.items():
        want = run_filter(name, u[:5], y[:5], Te=sc.Te, t=sim.t, **settings)
        np.testing.assert_array_equal(out[label].x_hat, want.x_hat)
        np.testing.assert_array_equal(out[label].t, sim.t)
    assert ev.run_variants(sim, variants, Te=sc.Te, runs=20)["plain"].x_hat.shape[0] == 8
    two = ev.run_variants(sim, {"v": ("aekf", {})}, Te=sc.Te, runs=3)["v"]
    np.testing.assert_array_equal(two.x_hat, run_filter("aekf", u[:3], y[:3], Te=sc.Te).x_hat)


def test_record_fault_free_one_fault_free_scenario_per_condition(monkeypatch, recorded):
    base = recorded[0].with_(faults=(Fault(actuator=1, magnitude=0.5, start=0.1),), disturbance=0.3)
    conds = [cal.Condition(1e-7, 1e-3, 0.0), cal.Condition(2e-6, 5e-4, 0.1)]
    seeds = [3, 5]
    N = 4
    calls = []

    def spy(scenario, *, progress, cache):
        k = len(calls)
        calls.append((scenario, progress, cache))
        return SimpleNamespace(t=np.arange(N) * 0.1, u_applied=np.full((2, N, 2), k), y=np.full((2, N, 2), 10 + k))

    monkeypatch.setattr(ev, "record_runs", spy)
    cache = {}
    t, u, y, labels = cal.record_fault_free(base, conds, seeds, cache=cache)
    assert len(calls) == 2
    for (sc, progress, c), cond in zip(calls, conds):
        assert progress is False and c is cache
        assert sc.faults == () and sc.disturbance == cond.dm and sc.seeds == (3, 5)
        assert sc.name != base.name and "calibration" in sc.name
        ts = np.array([0.0, 0.2, 0.39])
        np.testing.assert_array_equal(sc.noise.Q(ts), np.broadcast_to(cond.Q * np.eye(2), (3, 2, 2)))
        np.testing.assert_array_equal(sc.noise.R(ts), np.broadcast_to(cond.R * np.eye(2), (3, 2, 2)))
        assert (sc.horizon, sc.Te, sc.arm, sc.x0) == (base.horizon, base.Te, base.arm, base.x0)
    np.testing.assert_array_equal(t, np.arange(N) * 0.1)
    np.testing.assert_array_equal(u[:, 0, 0], [0, 0, 1, 1])  # condition-major
    np.testing.assert_array_equal(y[:, 0, 0], [10, 10, 11, 11])
    assert labels == [conds[0].label] * 2 + [conds[1].label] * 2
    cal.record_fault_free(base, conds[:1], seeds, progress=True)
    assert calls[-1][1] is True and calls[-1][2] is None


def test_calibrate_thresholds_from_the_filters_rho_hat(recorded):
    sc, ref = recorded
    t = ref.t
    out = cal.calibrate(["aekf", "a_aekf"], t, ref.u_applied, ref.y, Te=sc.Te, startup=0.2, margin=1.5,
                        conditions=("c",), Q0=1e-5)
    assert list(out) == ["aekf", "a_aekf"]
    for name, c in out.items():
        rho = run_filter(name, ref.u_applied, ref.y, Te=sc.Te, Q0=1e-5).x_hat[:, :, 4:]
        mx = np.abs(rho[:, t >= 0.2]).max(axis=(0, 1))
        assert c.filter == name and c.startup == 0.2 and c.margin == 1.5 and c.conditions == ("c",)
        np.testing.assert_allclose(c.max_residual, mx, rtol=1e-15)
        np.testing.assert_allclose(c.thresholds, 1.5 * mx, rtol=1e-15)
    plain = run_filter("aekf", ref.u_applied, ref.y, Te=sc.Te).x_hat[:, :, 4:]
    assert not np.allclose(np.abs(plain[:, t >= 0.2]).max(axis=(0, 1)), out["aekf"].max_residual)  # settings matter
    d = cal.calibrate(["aekf"], t, ref.u_applied, ref.y, Te=sc.Te, startup=0.2)["aekf"]
    assert d.margin == 1.2 and d.conditions == ()
    with pytest.raises(ConfigError) as e:
        cal.calibrate(["ekf"], t, ref.u_applied, ref.y, Te=sc.Te, startup=0.2)
    assert e.value.field == "filters" and e.value.value == "ekf"
    assert e.value.rule == "calibration needs an augmented filter (aekf or a_aekf)"
