"""Backends of fdd_ftc.parallel: the local pool (default), a Dask LocalCluster (``local:N``) and a running
scheduler (an address). Results must not depend on the backend, on the number of workers, or on a worker
dying mid-run; bad specs and a missing Dask give a ConfigError naming ``scheduler``; Ctrl-C leaves no worker
traceback."""

import os
import signal
import subprocess
import sys
import time
from functools import partial
from pathlib import Path

import cloudpickle
import numpy as np
import pytest

from fdd_ftc import parallel
from fdd_ftc.errors import ConfigError
from fdd_ftc.experiments import RunContext, run_experiment
from fdd_ftc.parallel import cap_jobs, map_items, map_tasks, parse_scheduler, scheduler

cloudpickle.register_pickle_by_value(sys.modules[__name__])  # Dask workers cannot import this test module
ROOT = Path(__file__).resolve().parent.parent


def _draw(seed: int, n: int = 5) -> np.ndarray:
    """A task whose result comes from the task's identity only (its seed), with uneven cost."""
    rng = np.random.default_rng(seed)
    time.sleep(0.01 * (seed % 3))
    return rng.standard_normal(n)


def _die_once(seed: int, marker: str) -> np.ndarray:
    """Kill the worker process running seed 3 the first time (no cleanup, as a crashed machine)."""
    if seed == 3 and not os.path.exists(marker):
        Path(marker).touch()
        os._exit(1)
    return _draw(seed)


def _fail(seed: int):
    if seed == 2:
        raise ZeroDivisionError("task 2 fails")
    return seed


SEEDS = list(range(8))


@pytest.mark.parametrize("spec, field", [("local:0", "scheduler"), ("local:x", "scheduler"), ("nowhere", "scheduler"),
                                         ("tcp://host", "scheduler"), (3, "scheduler")])
def test_bad_scheduler_spec_names_the_field(spec, field):
    with pytest.raises(ConfigError) as err:
        parse_scheduler(spec)
    assert err.value.field == field
    with pytest.raises(ConfigError):
        RunContext(scheduler=spec)


def test_scheduler_specs_parse():
    assert parse_scheduler(None) == ("pool", None) and parse_scheduler("") == ("pool", None)
    assert parse_scheduler("local:3") == ("local", 3)
    assert parse_scheduler("tcp://10.0.0.5:8786") == ("address", "tcp://10.0.0.5:8786")


def test_missing_dask_is_a_config_error(monkeypatch):
    monkeypatch.setattr(parallel, "_import_distributed", lambda: None)
    with pytest.raises(ConfigError, match=r"fdd-ftc\[dask\]") as err:
        with scheduler("local:1"):
            pass
    assert err.value.field == "scheduler"


def test_no_scheduler_at_the_address_is_a_config_error(monkeypatch):
    monkeypatch.setattr(parallel, "CONNECT_TIMEOUT", 1.0)
    with pytest.raises(ConfigError, match="no Dask scheduler answered") as err:
        with scheduler("tcp://127.0.0.1:9"):  # the discard port: nothing listens there
            pass
    assert err.value.field == "scheduler"


def test_jobs_capped_at_the_cores_with_one_warning(monkeypatch, capsys):
    monkeypatch.setattr(parallel, "cores", lambda: 2)
    monkeypatch.setattr(parallel, "_warned", set())
    assert cap_jobs(2) == 2 and capsys.readouterr().err == ""
    assert cap_jobs(12) == 2 and cap_jobs(12) == 2
    err = capsys.readouterr().err
    assert err.count("warning") == 1 and "jobs = 12 capped at 2" in err
    with pytest.raises(ConfigError):
        cap_jobs(0)


def test_same_results_serial_pool_and_dask(dask_address):
    serial = [_draw(s) for s in SEEDS]
    pooled = list(map_items(_draw, SEEDS, 2))
    with scheduler(dask_address) as backend:
        assert backend.slots(1) == 2
        on_dask = list(map_items(_draw, SEEDS))
        tasks = map_tasks(_draw, [(s, 3) for s in SEEDS])
    for a, b, c, d in zip(serial, pooled, on_dask, tasks):
        assert np.array_equal(a, b) and np.array_equal(a, c) and np.array_equal(a[:3], d)


def test_a_task_error_reaches_the_caller_unchanged(dask_address):
    with pytest.raises(ZeroDivisionError, match="task 2 fails"):
        list(map_items(_fail, SEEDS, 2))
    with scheduler(dask_address), pytest.raises(ZeroDivisionError, match="task 2 fails"):
        list(map_items(_fail, SEEDS))


def test_a_worker_killed_mid_run_changes_nothing(dask_address, tmp_path):
    marker = tmp_path / "killed"
    with scheduler(dask_address):
        got = list(map_items(partial(_die_once, marker=str(marker)), SEEDS))
    assert marker.exists()  # a worker did die, and Dask ran its task again elsewhere
    for s, r in zip(SEEDS, got):
        assert np.array_equal(r, _draw(s))


def _tables_and_claims(out: Path) -> dict[str, str]:
    files = sorted((out / "tables").glob("*.csv")) + sorted((out / "claims").glob("*.json"))
    return {p.name: p.read_text() for p in files}


def test_experiment_identical_on_pool_local1_and_local2(dask_address, tmp_path, rerun_cli):
    """E4 quick (E7's tuning runs, then the simulations, both maps): tables, claims and recordings are the same
    with the local pool, ``local:1`` and a cluster of 2 workers."""
    outs = {name: tmp_path / name for name in ("pool", "local1", "local2")}
    run_experiment("e4", RunContext(profile="quick", out_dir=outs["pool"]))
    with scheduler("local:1"):
        run_experiment("e4", RunContext(profile="quick", out_dir=outs["local1"], scheduler="local:1"))
    with scheduler(dask_address):
        run_experiment("e4", RunContext(profile="quick", out_dir=outs["local2"], scheduler=dask_address))
    ref = _tables_and_claims(outs["pool"])
    assert ref and _tables_and_claims(outs["local1"]) == ref and _tables_and_claims(outs["local2"]) == ref
    rrds = sorted(p.name for p in (outs["pool"] / "rrd").glob("*.rrd"))
    assert rrds
    for name in rrds:
        for other in ("local1", "local2"):
            check = rerun_cli("rrd", "compare", outs["pool"] / "rrd" / name, outs[other] / "rrd" / name)
            assert check.returncode == 0, f"{other} {name}: {check.stdout}{check.stderr}"


@pytest.mark.parametrize("where", [["--jobs", "2"], ["--scheduler", "local:2"]])
def test_ctrl_c_gives_one_line_and_no_worker_traceback(where, tmp_path):
    """SIGINT to the whole process group (what a terminal's Ctrl-C does) while workers run: exit 130, one line."""
    env = {**os.environ, "RERUN_ANALYTICS": "0", "PYTHONUNBUFFERED": "1"}
    env.pop("FDD_FTC_SCHEDULER", None)
    proc = subprocess.Popen([sys.executable, "-m", "fdd_ftc.cli", "reproduce", "e7", "--profile", "quick",
                             "--no-progress", "--out", str(tmp_path), *where], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        seen = ""
        while "tuning runs" not in seen and time.monotonic() < deadline:  # E7 has started its map
            line = proc.stderr.readline()
            if not line:
                break
            seen += line
        time.sleep(2.0)  # the workers are busy with tasks
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    err = seen + err
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert "fdd-ftc: interrupted" in err


def test_a_worker_with_other_code_is_refused(dask_address):
    with scheduler(dask_address) as backend:
        future = backend.client.submit(parallel._run_on_worker, parallel._Opaque(3), fn=_draw, digest="0" * 64,
                                       pure=False)
        with pytest.raises(ConfigError, match="runs fdd_ftc code") as err:
            parallel._result(future)
    assert err.value.field == "scheduler"


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_readme_cluster_commands(tmp_path, fdd_ftc_cli):
    """The README's `dask scheduler` / `dask worker ADDRESS` / `fdd-ftc reproduce --scheduler ADDRESS` on
    loopback: E6 quick with 1 run per algorithm (a map over (function, algorithm, run) tasks) gives the tables of the local pool."""
    bin_dir = Path(sys.executable).parent
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "RERUN_ANALYTICS": "0"}
    procs = [subprocess.Popen([str(bin_dir / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)]
    try:
        procs.append(subprocess.Popen([str(bin_dir / "dask"), "worker", address, "--nworkers", "2", "--nthreads", "1",
                                       "--host", "127.0.0.1", "--no-dashboard"], env=env, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL, start_new_session=True))
        on_cluster = fdd_ftc_cli("reproduce", "e6", "--profile", "quick", "--seeds", "1", "--no-progress", "--out", tmp_path / "cluster",
                                 "--scheduler", address)
    finally:
        for p in reversed(procs):
            os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
    assert on_cluster.returncode == 0, on_cluster.stderr
    assert f"tasks go to the Dask cluster at {address}" in on_cluster.stderr
    local = fdd_ftc_cli("reproduce", "e6", "--profile", "quick", "--seeds", "1", "--no-progress", "--out", tmp_path / "pool")
    assert local.returncode == 0, local.stderr
    ref = _tables_and_claims(tmp_path / "pool")
    assert ref and _tables_and_claims(tmp_path / "cluster") == ref


def test_local_pool_ends_idle_workers_cleanly_and_stops_busy_ones(monkeypatch):
    """A consumer that takes every result but never asks past the end (``zip(indices, map(...))``) leaves idle
    workers: they are shut down, not terminated (terminating them leaked semaphores); a consumer that stops early
    still stops the pending work."""
    stopped = []
    real_stop = parallel._stop
    monkeypatch.setattr(parallel, "_stop", lambda pool: (stopped.append(pool), real_stop(pool)))
    items = list(range(6))
    got = [r for _, r in zip(items, parallel.LocalPool().map(_draw, items, 2))]
    assert len(got) == 6 and not stopped
    early = parallel.LocalPool().map(_draw, items, 2)
    first = next(early)
    early.close()
    assert len(stopped) == 1 and np.array_equal(first, _draw(0))
