import fcntl
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

os.environ.setdefault("RERUN_ANALYTICS", "0")
ROOT = Path(__file__).resolve().parent.parent


def _rerun_cli() -> str:
    beside = Path(sys.executable).with_name("rerun")
    return str(beside) if beside.exists() else (shutil.which("rerun") or "rerun")


@pytest.fixture(scope="session")
def rerun_cli():
    """Run the ``rerun`` command-line tool that ships with rerun-sdk; returns the CompletedProcess."""

    def run(*args):
        return subprocess.run([_rerun_cli(), *map(str, args)], capture_output=True, text=True, timeout=120)

    return run


@pytest.fixture(scope="session")
def fdd_ftc_cli():
    """Run ``fdd-ftc`` in a subprocess (as a user would); returns the CompletedProcess."""

    def run(*args, cwd=ROOT):
        env = {**os.environ, "RERUN_ANALYTICS": "0"}
        return subprocess.run(
            [sys.executable, "-m", "fdd_ftc.cli", *map(str, args)], capture_output=True, text=True, cwd=cwd, env=env, timeout=900
        )

    return run


@pytest.fixture(scope="session")
def gains(tmp_path_factory):
    """A ``--gains`` file with SPEC §3's untuned NTSC gains, so E4/E5 tests need no E7 tuning run."""
    path = tmp_path_factory.mktemp("gains") / "gains.json"
    path.write_text(json.dumps({"ntsc": {"beta": 5.0, "mu": 0.05, "p": 5, "q": 3},
                                "provenance": {"experiment": "test", "profile": "quick", "seeds": [0], "commit": "-"}}))
    return path


@pytest.fixture(scope="session")
def dask_address():
    """The address of a ``distributed.LocalCluster`` of 2 worker processes (loopback only), for the session.

    Tests send work to it with ``fdd_ftc.parallel.scheduler(address)``; the cluster is not made the active
    backend here, so every other test keeps the local pool.
    """
    distributed = pytest.importorskip("distributed")
    from fdd_ftc.parallel import _local_cluster, sigint_shielded

    with sigint_shielded():
        cluster = _local_cluster(distributed, 2)
    try:
        yield cluster.scheduler_address
    finally:
        cluster.close()


# `make mutants` (tools/mutmut_run.py) sets FDD_FTC_MUTANTS=1: tests that run the package in a subprocess (the CLI,
# rerun, a Dask cluster) never execute the mutant in the process mutmut watches and cost minutes each, so they
# are left out of its selection; `make test` runs them as always.
_SUBPROCESS_FIXTURES = {"fdd_ftc_cli", "rerun_cli", "dask_address"}


def pytest_collection_modifyitems(config, items):
    if os.environ.get("FDD_FTC_MUTANTS") != "1":
        return
    kept = [item for item in items if not _SUBPROCESS_FIXTURES & set(getattr(item, "fixturenames", ()))]
    if len(kept) < len(items):
        config.hook.pytest_deselected(items=[item for item in items if item not in kept])
        items[:] = kept


QUICK_SEEDS = 2  # seeds (and logged seeds) of the shared quick reproduction


@pytest.fixture(scope="session")
def quick_reproduction(tmp_path_factory, fdd_ftc_cli):
    """Every experiment that judges claims (all but the readings study), as ``fdd-ftc reproduce ... --profile quick
    --seeds 2 --log-seeds 2``, and the report page (`write_overview`), into one folder: run once per test
    session and shared by the pytest-xdist workers (the first to ask runs it under a file lock, the others wait
    and read it). Read-only: a test that writes runs into its own folder."""
    from fdd_ftc.experiments.registry import run_order
    from fdd_ftc.report_page import write_overview

    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent  # the session's folder, above each worker's
    out, done, failed = base / "quick_reproduction", base / "quick_reproduction.done", base / "quick_reproduction.failed"
    with open(base / "quick_reproduction.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        if failed.exists():
            pytest.fail(failed.read_text())
        if not done.exists():
            ids = [e.id for e in run_order() if e.id != "readings"]  # the readings study writes no claims of its own
            # one job: the other xdist worker goes on with its tests meanwhile (2 jobs were slower here, D40)
            run = fdd_ftc_cli("reproduce", *ids, "--profile", "quick", "--seeds", QUICK_SEEDS, "--log-seeds", QUICK_SEEDS,
                              "--out", out, "--no-progress")
            if run.returncode != 0:
                failed.write_text(f"the shared quick reproduction failed: {run.stderr}")
                pytest.fail(failed.read_text())
            write_overview(out)
            done.write_text("\n".join(ids))
    return out
