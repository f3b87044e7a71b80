"""CLI conventions (issue 12): ``python -m fdd_ftc``, ``--version``, several ids in one call, the summary."""

from __future__ import annotations

import importlib.metadata
import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from fdd_ftc import cli
from fdd_ftc.claims import Claim, Compare
from fdd_ftc.experiments import experiment, registry
from fdd_ftc.reports import DIVERGED_COL, FIRST_DIVERGENCE_COL, Table


def run_module(*args, cwd=None):
    env = {**os.environ, "RERUN_ANALYTICS": "0"}
    return subprocess.run([sys.executable, "-m", "fdd_ftc", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=300)


def test_python_dash_m_and_version_agree_with_the_installed_metadata():
    done = run_module("--version")
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == f"fdd-ftc {importlib.metadata.version('fdd-ftc')}"
    import fdd_ftc

    assert fdd_ftc.__version__ == importlib.metadata.version("fdd-ftc")  # one source (pyproject reads it)


def test_python_dash_m_lists_the_same_experiments_as_the_registry():
    done = run_module("list")
    assert done.returncode == 0, done.stderr
    assert [line.split("\t")[0] for line in done.stdout.splitlines()] == [e.id for e in registry.all_experiments()]


def test_selected_ids_follow_the_run_order_once_each_and_all_means_every_one():
    order = [e.id for e in registry.run_order()]
    picked = cli.selected_ids(["e7", "e4", "e4", "e1"])  # a repeated id runs once
    assert picked == [e for e in order if e in {"e1", "e4", "e7"}] and len(picked) == 3
    assert cli.selected_ids(["e1", "all"]) == order


@pytest.fixture
def scratch_registry(monkeypatch):
    registry.all_experiments()
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))


def _claim(cid: str, value: float) -> Claim:
    return Claim(cid, "v > 0.5", {"v": value}, Compare("v", ">", 0.5), "v = {v}")


@pytest.fixture
def three_experiments(scratch_registry):
    """e91: claims of every verdict; e92: a table whose rows report diverged runs; e93: no claims, no such column."""

    @experiment("e91", title="verdicts", reproduces="-")
    def e91(ctx):
        claims = [_claim("e91.a", 1.0), _claim("e91.b", 1.0), _claim("e91.c", 0.0), _claim("e91.d", float("nan"))]
        return registry.ExperimentResult(tables=[Table("e91_t", "t", pd.DataFrame({"a": [1.0]}))], claims=claims, seeds=[0])

    @experiment("e92", title="diverging", reproduces="-")
    def e92(ctx):
        frame = pd.DataFrame({"metric": ["x", "x", "y"], "mean": [np.nan, 1.0, np.nan],
                              DIVERGED_COL: [3, 0, 2], FIRST_DIVERGENCE_COL: [0.25, np.nan, 0.5]})
        return registry.ExperimentResult(tables=[Table("e92_t", "t", frame)], claims=[_claim("e92.a", float("nan"))], seeds=[0])

    @experiment("e93", title="plain", reproduces="-")
    def e93(ctx):
        return registry.ExperimentResult(tables=[Table("e93_t", "t", pd.DataFrame({"a": [1.0]}))], seeds=[0])


def test_several_ids_in_one_call_end_with_a_summary_that_counts_verdicts_and_divergence(three_experiments, tmp_path, capsys):
    code = cli.main(["reproduce", "e93", "e91", "e92", "--profile", "quick", "--out", str(tmp_path), "--no-progress"])
    out, err = capsys.readouterr()
    assert code == 0, err
    lines = err.splitlines()
    start = lines.index("fdd-ftc: summary (3 experiments)")
    summary = lines[start:]
    by_id = {ln.split(":")[0].strip(): ln for ln in summary[1:4]}
    assert list(by_id) == ["e91", "e92", "e93"]  # the registry's order, not the command line's
    assert "claims 2 reproduced, 1 not reproduced, 1 not judged; runs diverged: not reported;" in by_id["e91"]
    assert "claims 0 reproduced, 0 not reproduced, 1 not judged; runs diverged: up to 3 (in 2 table rows)" in by_id["e92"]
    assert "no claims; runs diverged: not reported;" in by_id["e93"]  # no table has the column
    assert summary[4] == ("  total: claims 2 reproduced, 1 not reproduced, 2 not judged; experiments with diverged runs: e92")
    assert summary[5] == f"  files: {tmp_path / 'tables'}, {tmp_path / 'claims.md'}"
    assert summary[6].startswith("fdd-ftc: warning: runs diverged in e92")
    # the files written are on stdout, one a line, and exist
    written = out.splitlines()
    assert written and all((tmp_path / p).is_file() or os.path.isfile(p) for p in written)
    # the summary's counts agree with claims.md, written independently by the reports module
    md = (tmp_path / "claims.md").read_text()
    assert "2 of 5 claims reproduced, 1 not reproduced, 2 not judged" in md


def test_a_bad_id_among_several_runs_nothing(three_experiments, tmp_path, capsys):
    code = cli.main(["reproduce", "e91", "e9x", "--profile", "quick", "--out", str(tmp_path / "o"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == cli.EXIT_USAGE and "e9x" in err and "running" not in err
    assert not (tmp_path / "o").exists()


def test_diverged_runs_reads_the_table_column_only():
    result = registry.ExperimentResult(tables=[Table("t", "t", pd.DataFrame({"a": [1.0]}))])
    assert cli.diverged_runs(result) is None
    frame = pd.DataFrame({DIVERGED_COL: [0, 5, np.nan, 1]})
    result = registry.ExperimentResult(tables=[Table("t", "t", frame), Table("u", "u", pd.DataFrame({DIVERGED_COL: [2]}))])
    assert cli.diverged_runs(result) == (5, 3)


def test_jobs_beyond_the_cores_are_capped_with_a_warning(tmp_path, capsys):
    cores = cli.available_cores()
    code = cli.main(["reproduce", "e0", "--profile", "quick", "--seeds", "1", "--jobs", str(cores + 7),
                     "--out", str(tmp_path), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 0, err
    assert f"fdd-ftc: warning: --jobs {cores + 7} capped at the {cores} cores available" in err.splitlines()[0]
    timing = (tmp_path / "timings").glob("*.json")
    assert any(f'"jobs": {cores}' in p.read_text() for p in timing)  # the run used the capped count
