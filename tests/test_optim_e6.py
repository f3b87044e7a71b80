"""E6 (Tables 2-3): the quick profile runs end to end and writes its tables, claims and a valid recording."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fdd_ftc.experiments import RunContext, run_experiment
from fdd_ftc.experiments.e6_benchmarks import PROFILES, Task, friedman_table, rank_table, run_seeds, run_task, summary_table
from fdd_ftc.recording import recorded_entities

RERUN = Path(sys.executable).parent / "rerun"


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("e6")
    result, written, _ = run_experiment("e6", RunContext(profile="quick", out_dir=out))
    return out, result, written


def test_quick_profile_writes_tables_claims_and_recording(quick_run):
    out, result, written = quick_run
    for name in ("table2_benchmark_functions", "table3_benchmark_results", "table3_friedman_ranks", "table3_friedman_test"):
        assert (out / "tables" / f"{name}.md").is_file()
    t3 = pd.read_csv(out / "tables" / "table3_benchmark_results.csv", comment="#")
    prof = PROFILES["quick"]
    assert len(t3) == len(prof.functions) * 5
    assert set(t3.algorithm) == {"sbo", "it2fsbo", "ga", "pso", "de"}
    assert t3.loc[t3.algorithm == "it2fsbo", "p_vs_it2fsbo"].isna().all()
    assert t3.loc[t3.algorithm != "it2fsbo", "p_vs_it2fsbo"].between(0, 1).all()
    others = t3[t3.algorithm != "it2fsbo"]
    assert (others.p_holm_vs_it2fsbo >= others.p_vs_it2fsbo).all() and others.p_holm_vs_it2fsbo.le(1).all()
    ranks = pd.read_csv(out / "tables" / "table3_friedman_ranks.csv", comment="#").set_index("algorithm")
    np.testing.assert_allclose(ranks.loc[list(prof.runs), "mean_rank"],
                               t3.groupby("algorithm")["rank"].mean().loc[list(prof.runs)])
    assert "mealpy 3" in (out / "tables" / "table3_benchmark_results.md").read_text()
    assert {c.id for c in result.claims} == {"e6-it2fsbo-beats-sbo", "e6-it2fsbo-competitive"}
    assert (out / "claims" / "e6.json").is_file()

    rrd = out / "rrd" / "e6.rrd"
    assert rrd in written
    check = subprocess.run([str(RERUN), "rrd", "verify", str(rrd)], capture_output=True, text=True)
    assert check.returncode == 0, check.stderr
    entities = recorded_entities(rrd)
    for fn in prof.functions:
        for m in ("sbo", "it2fsbo", "ga", "pso", "de"):
            assert f"table3/{fn}/{m}/best" in entities


def test_run_seeds_are_deterministic_and_distinct():
    assert run_seeds(0, "F9") == run_seeds(0, "F9")
    assert len({run_seeds(s, f) for s in range(5) for f in ("F1", "F9", "F13")}) == 15


def test_run_task_is_reproducible():
    t = Task("F7", "it2fsbo", 0, 3, 5, 500, 20)
    a, b = run_task(t), run_task(t)
    assert a[1] == b[1] and np.array_equal(a[2], b[2])


def test_statistics_on_a_hand_made_sample():
    from math import comb

    from scipy.stats import friedmanchisquare

    methods = ["sbo", "it2fsbo", "ga", "pso", "de"]
    rows = [("F1", "it2fsbo", [1.0, 2.0, 3.0]), ("F1", "sbo", [4.0, 5.0, 6.0]), ("F1", "ga", [1.0, 2.0, 3.0]),
            ("F1", "pso", [0.1, 0.2, 0.3]), ("F1", "de", [7.0, 8.0, 9.0]),
            ("F2", "it2fsbo", [0.0, 0.0, 0.0]), ("F2", "sbo", [1.0, 1.0, 2.0]), ("F2", "ga", [0.0, 0.0, 0.0]),
            ("F2", "pso", [3.0, 4.0, 5.0]), ("F2", "de", [6.0, 7.0, 8.0])]
    finals = pd.DataFrame([{"function": f, "method": m, "final": v} for f, m, vs in rows for v in vs])
    t3 = summary_table(finals, ["F1", "F2"], methods)
    f1 = t3[t3.function == "F1"].set_index("algorithm")
    assert f1.loc["sbo", "mean"] == 5.0 and f1.loc["sbo", "std"] == 1.0 and f1.loc["sbo", "median"] == 5.0
    assert f1.loc["ga", "p_vs_it2fsbo"] == pytest.approx(1.0)
    # complete separation of 3 vs 3 runs without ties: the exact two-sided p is 2 / C(6, 3), not ranksums' 0.0495
    assert f1.loc["sbo", "p_vs_it2fsbo"] == pytest.approx(2 / comb(6, 3))
    # Holm over F1's four comparisons (raw p 0.1, 1, 0.1, 0.1): the three smallest times 4, 3, 2, then monotone
    np.testing.assert_allclose(f1.loc[["sbo", "ga", "pso", "de"], "p_holm_vs_it2fsbo"], [0.4, 1.0, 0.4, 0.4])
    assert np.isnan(f1.loc["it2fsbo", "p_holm_vs_it2fsbo"])
    assert f1["rank"].to_dict() == {"sbo": 4.0, "it2fsbo": 2.5, "ga": 2.5, "pso": 1.0, "de": 5.0}
    f2 = t3[t3.function == "F2"].set_index("algorithm")
    assert f2.loc["ga", "p_vs_it2fsbo"] == 1.0  # identical samples: no difference
    ranks = rank_table(t3, methods).set_index("algorithm")
    # the Friedman mean ranks are Table 3's per-function ranks averaged
    assert ranks.loc["pso", "mean_rank"] == 2.5 and ranks.loc["it2fsbo", "mean_rank"] == 2.0
    assert ranks.loc["de", "rank_minus_it2fsbo"] == 3.0
    assert ranks.loc["it2fsbo", "it2fsbo_significantly_better"] == 0 and np.isnan(ranks.loc["it2fsbo", "nemenyi_p_vs_it2fsbo"])
    test = friedman_table(t3, methods).iloc[0]
    means = [t3.loc[t3.algorithm == m, "mean"].to_numpy() for m in methods]
    assert test["chi2"] == pytest.approx(friedmanchisquare(*means).statistic)
    assert test["dof"] == 4 and test["functions"] == 2


def test_results_do_not_depend_on_jobs():
    from fdd_ftc.experiments.e6_benchmarks import _run_all

    tasks = [Task(fn, m, 0, 1, 4, 200, 10) for fn in ("F1", "F7") for m in ("it2fsbo", "de")]
    serial = _run_all(tasks, RunContext(jobs=1))
    parallel = _run_all(tasks, RunContext(jobs=2))
    for (t1, v1, h1, _), (t2, v2, h2, _) in zip(serial, parallel):
        assert t1 == t2 and v1 == v2 and np.array_equal(h1, h2)


def test_median_curve_pads_runs_that_stopped_early():
    from fdd_ftc.experiments.e6_benchmarks import median_curve

    curve = median_curve([np.array([5.0, 3.0, 1.0]), np.array([4.0, 2.0]), np.array([6.0, 6.0, 0.5])])
    np.testing.assert_array_equal(curve, [5.0, 3.0, 1.0])
