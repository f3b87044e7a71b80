"""Ctrl-C and SIGTERM during ``reproduce`` (issue 9): one line, exit 130, no worker traceback, no worker left,
no temporary file left; temporary files of killed runs are removed by the next run."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from fdd_ftc import atomic
from fdd_ftc.cli import EXIT_INTERRUPTED

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists() or os.name != "posix", reason="needs Linux /proc")

INTERRUPT_LINE = "fdd-ftc: interrupted ({}); finished files are complete, nothing partial was left in place"


def _stat(pid: int) -> list[str] | None:
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text.rsplit(")", 1)[1].split()  # fields from 3 (state) on


def group_members(pgid: int, *, live_only: bool = True) -> list[int]:
    """Processes of process group ``pgid`` (zombies left out when ``live_only``: in a container whose init
    does not reap, an orphan that exited stays a zombie; it runs nothing)."""
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            st = _stat(int(entry.name))
            if st and int(st[2]) == pgid and not (live_only and st[0] in "ZX"):
                out.append(int(entry.name))
    return out


def _cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return b""


def workers_of(pid: int) -> list[int]:
    """The pool workers of ``pid``: the processes its fork server forked (the fork server itself and the
    resource tracker left out; a forked worker shows the fork server's command line, so it is told by its parent)."""
    members = group_members(pid)
    parent = {child: int(st[1]) for child in members if (st := _stat(child))}
    servers = {c for c in members if parent.get(c) == pid and b"forkserver" in _cmdline(c)}
    return [c for c in members if parent.get(c) in servers]


class Run:
    """``python -m fdd_ftc reproduce ...`` in its own process group (as a shell job), stderr read as it comes."""

    def __init__(self, out: Path, *args: str):
        env = {**os.environ, "RERUN_ANALYTICS": "0"}
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "fdd_ftc", "reproduce", *args, "--out", str(out), "--no-progress"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env, start_new_session=True,
        )
        self.lines: list[str] = []
        self._reader = threading.Thread(target=lambda: self.lines.extend(self.proc.stderr), daemon=True)
        self._reader.start()

    def wait_for(self, cond, timeout: float = 300.0, step: float = 0.01) -> None:
        end = time.monotonic() + timeout
        while not cond():
            assert self.proc.poll() is None, f"exited early: {self.lines}"
            assert time.monotonic() < end, f"timed out: {self.lines}"
            time.sleep(step)

    def finish(self, timeout: float = 120.0) -> tuple[int, list[str]]:
        code = self.proc.wait(timeout=timeout)
        self._reader.join(timeout=10)
        return code, [ln.rstrip("\n") for ln in self.lines]


def assert_clean_interrupt(run: Run, out: Path, signame: str) -> None:
    code, lines = run.finish()
    assert code == EXIT_INTERRUPTED, lines
    assert not any("Traceback" in ln or "Error" in ln for ln in lines), lines
    assert [ln for ln in lines if not ln.startswith("[")] == [INTERRUPT_LINE.format(signame)], lines
    end = time.monotonic() + 15
    while group_members(run.proc.pid) and time.monotonic() < end:  # workers are terminated, not waited for
        time.sleep(0.05)
    assert not group_members(run.proc.pid)
    assert not list(out.rglob("*.tmp")) if out.exists() else True


@pytest.mark.parametrize("when", ["while the workers start", "while the workers run"])
def test_ctrl_c_to_the_process_group_during_a_parallel_run(tmp_path, when):
    out = tmp_path / "out"
    run = Run(out, "e6", "--profile", "quick", "--jobs", "2")
    run.wait_for(lambda: workers_of(run.proc.pid))  # the first worker exists (it may still be importing)
    if when == "while the workers run":
        run.wait_for(lambda: len(workers_of(run.proc.pid)) == 2)
        time.sleep(3.0)
    os.killpg(run.proc.pid, signal.SIGINT)  # what the terminal does on Ctrl-C: every process of the job
    assert_clean_interrupt(run, out, "SIGINT")


def test_sigterm_to_the_parent_only_stops_its_workers(tmp_path):
    out = tmp_path / "out"
    run = Run(out, "e6", "--profile", "quick", "--jobs", "2")
    run.wait_for(lambda: len(workers_of(run.proc.pid)) == 2)
    workers = workers_of(run.proc.pid)
    time.sleep(2.0)
    run.proc.send_signal(signal.SIGTERM)  # `kill PID`: the workers get nothing from outside
    assert_clean_interrupt(run, out, "SIGTERM")
    assert not [w for w in workers if (_stat(w) or ["Z"])[0] not in "ZX"]


def test_a_stale_temporary_file_is_removed_by_the_next_run_and_a_live_one_kept(tmp_path, fdd_ftc_cli):
    out = tmp_path / "out"
    (out / "tables").mkdir(parents=True)
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()  # a pid that no longer runs (reuse within this test is checked by start time in atomic)
    host = atomic._host()
    stale = out / "tables" / f".e0_example_tracking.md.{host}.{dead.pid}.abc123_x.tmp"
    live = out / "tables" / f".other.md.{host}.{os.getpid()}.def456_y.tmp"  # this test's own process: alive
    foreign = out / f".claims.md.otherhost-zz.{dead.pid}.ghi789_z.tmp"  # another machine's: never touched
    for p in (stale, live, foreign):
        p.write_text("partial")
    assert atomic.is_stale(stale) and not atomic.is_stale(live) and not atomic.is_stale(foreign)
    done = fdd_ftc_cli("reproduce", "e0", "--profile", "quick", "--seeds", "1", "--out", out, "--no-progress")
    assert done.returncode == 0, done.stderr
    assert not stale.exists() and live.exists() and foreign.exists()
    assert (out / "tables/e0_example_tracking.md").is_file()


def test_atomic_temp_names_carry_the_writer_and_are_removed_on_failure(tmp_path):
    target = tmp_path / "t.txt"
    with pytest.raises(RuntimeError):
        with atomic.atomic_path(target) as tmp:
            tmp = Path(tmp)
            assert tmp.parent == tmp_path and f".{atomic._host()}.{os.getpid()}." in tmp.name
            tmp.write_text("half")
            raise RuntimeError("interrupted")
    assert not target.exists() and not list(tmp_path.iterdir())
    old = tmp_path / ".t.txt.abcd1234.tmp"  # the older name format, without a writer
    old.write_text("x")
    assert not atomic.is_stale(old)
    assert atomic.is_stale(old, now=time.time() + atomic.LEGACY_AGE + 1)


@pytest.mark.parametrize("gap", [0.01, 0.05, 0.3])
def test_a_second_ctrl_c_while_stopping_is_still_one_line_and_130(tmp_path, gap):
    """The second signal lands in the handling of the first or in the exit (where Python resets the handlers
    to the default, which would kill the process with -2): still exit 130 and one line."""
    out = tmp_path / "out"
    run = Run(out, "e1", "--profile", "quick")
    run.wait_for(lambda: any("running" in ln for ln in run.lines))
    time.sleep(0.3)
    os.killpg(run.proc.pid, signal.SIGINT)
    time.sleep(gap)
    try:
        os.killpg(run.proc.pid, signal.SIGINT)
    except ProcessLookupError:  # already gone: the test then shows the first signal alone
        pass
    assert_clean_interrupt(run, out, "SIGINT")
