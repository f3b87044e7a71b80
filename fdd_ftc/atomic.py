"""Atomic file writes: write to a temporary file beside the target, then rename over it.

An interrupted run therefore leaves either the previous good file or the new complete one,
never a truncated table or recording.

A run killed outright (SIGKILL, power loss) cannot delete its temporary file, so each temporary name
carries its creator: ``.<target>.<host>.<pid>.<random>.tmp``. :func:`remove_stale_temps` deletes the
temporary files whose creator is gone, and only those: a run sharing the output folder with another
live run (same host, its pid running and started before the file was last written) never loses the other
run's file. Files from another host are left alone (their pid means nothing here); files in the older
name format without a creator (``.<target>.<random>.tmp``) are removed once untouched for an hour.
"""

from __future__ import annotations

import contextlib
import glob
import os
import re
import socket
import tempfile
import time
from pathlib import Path

LEGACY_AGE = 3600.0  # s: an old-format temporary file untouched this long belongs to no running writer
_TEMP = re.compile(r"^\.(?P<target>.+)\.(?P<host>[A-Za-z0-9-]+)\.(?P<pid>\d+)\.[a-z0-9_]+\.tmp$")
_LEGACY = re.compile(r"^\.(?P<target>.+)\.[a-z0-9_]{8}\.tmp$")


def _host() -> str:
    return re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname().split(".")[0])[:40] or "host"


def _started_after(pid: int, when: float) -> bool:
    """True when process ``pid`` started after ``when`` (epoch s), so it cannot have written that file.
    Linux only (``/proc``); elsewhere False (the process is assumed to be the writer: the safe side)."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as f:
            start_ticks = int(f.read().rsplit(")", 1)[1].split()[19])  # field 22: start time since boot
        with open("/proc/stat", encoding="ascii") as f:
            boot = next(int(line.split()[1]) for line in f if line.startswith("btime "))
    except (OSError, ValueError, IndexError, StopIteration):
        return False
    return boot + start_ticks / os.sysconf("SC_CLK_TCK") > when + 1.0  # 1 s: btime is whole seconds


def _writer_alive(pid: int, mtime: float) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return not _started_after(pid, mtime)  # a reused pid that started after the file was written is not its writer


def is_stale(path: Path, *, now: float | None = None) -> bool:
    """Whether ``path`` is a temporary file of :func:`atomic_path` whose writer is gone."""
    try:
        mtime = path.stat().st_mtime
    except FileNotFoundError:
        return False
    m = _TEMP.match(path.name)
    if m:
        return m["host"] == _host() and not _writer_alive(int(m["pid"]), mtime)
    if _LEGACY.match(path.name):
        return (time.time() if now is None else now) - mtime > LEGACY_AGE
    return False


def remove_stale_temps(folder: str | Path, target: str | None = None) -> list[Path]:
    """Delete the stale temporary files in ``folder`` (not recursive), only those of ``target`` if given."""
    folder = Path(folder)
    pattern = f".{glob.escape(target)}.*.tmp" if target is not None else ".*.tmp"
    removed = []
    try:
        candidates = list(folder.glob(pattern))
    except OSError:
        return removed
    for p in candidates:
        if p.is_file() and is_stale(p):
            with contextlib.suppress(FileNotFoundError):  # another run cleaned it first
                p.unlink()
                removed.append(p)
    return removed


@contextlib.contextmanager
def atomic_path(path: str | Path):
    """Yield a temporary path in the target's folder; on success rename it to ``path``, else delete it.

    Stale temporary files of the same target (left by a killed run) are removed first.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temps(path.parent, path.name)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{_host()}.{os.getpid()}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file the permissions open() would
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_text_atomic(path: str | Path, text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)
