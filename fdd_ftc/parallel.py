"""Spread independent work over local processes (``--jobs N``) or a Dask cluster (``--scheduler``).

:func:`map_items` runs ``fn`` on each item, one item a task (tasks of very different cost keep every worker
busy), and yields the results in item order; :func:`map_tasks` is the same for argument tuples,
:func:`map_chunks` for a batch cut into contiguous chunks (e.g. Monte Carlo seeds, each chunk one vectorised
batch). Where the tasks run is chosen once, by the caller, with :func:`scheduler` (the CLI enters it):

- no scheduler: ``jobs`` local worker processes (``jobs`` is capped at the number of cores, with a one-line
  warning: every worker holds its own copy of the runs it simulates);
- ``"local:N"``: a ``distributed.LocalCluster`` of N worker processes on this machine (loopback only);
- ``"tcp://HOST:PORT"`` (any address a Dask client accepts): a running Dask scheduler and its workers.

Results never depend on where or in how many processes the tasks ran: every task or seed owns its random
stream, derived from the task's identity (its seed, function, run index), never from the worker (tests
check identical tables, claims and recordings for 1 and 2 jobs, ``local:1``, ``local:2`` and with a worker
killed mid-run, which Dask retries on another worker). Functions and items are pickled (cloudpickle under
Dask): ``fn`` must be a module-level function or a ``functools.partial`` of one, so the package must be
installed on the workers; each Dask task first checks that its worker runs the same fdd_ftc code as the
caller (:func:`package_digest`) and refuses otherwise, so a result can always be traced to one commit.

Interrupts (issue 9): worker processes never see Ctrl-C. They are started with SIGINT blocked
(:func:`sigint_shielded`; the mask is inherited by the child, and by the fork server the local workers are
forked from (D40), and their children, so no worker prints a ``KeyboardInterrupt``
traceback, even while it is still importing); a SIGINT that arrives meanwhile reaches the caller as soon as
the workers are up. The caller then cancels what is pending, stops the workers and
re-raises ``KeyboardInterrupt`` (the CLI turns it into one line and exit 130).
"""

from __future__ import annotations

import contextlib
import hashlib
import multiprocessing as mp
import os
import re
import signal
import sys
import threading
import uuid
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from functools import cache, partial
from pathlib import Path
from typing import Callable, Iterable, Iterator, Sequence, TypeVar

import numpy as np

from .errors import ConfigError
from .progress import progress_bar

T = TypeVar("T")

SCHEDULER_RULE = ("must be local:N (a Dask LocalCluster of N worker processes) or the address of a running Dask "
                  "scheduler, tcp://HOST:PORT")
INSTALL_HINT = "needs Dask: pip install 'fdd-ftc[dask]'"
CONNECT_TIMEOUT = 10.0  # s to reach a scheduler
WORKERS_TIMEOUT = 60.0  # s to wait for a scheduler's first worker
_ADDRESS = re.compile(r"^([a-z][a-z0-9+.-]*://)?[^\s:/]+:\d+$")  # [proto://]host:port


def cores() -> int:
    """The cores this process may run on (its CPU affinity where the OS tells it)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def check_jobs(jobs) -> int:
    if not isinstance(jobs, int) or isinstance(jobs, bool) or jobs < 1:
        raise ConfigError("jobs", jobs, "must be an integer >= 1")
    return jobs


_warned: set[tuple[str, int, int]] = set()


def cap_jobs(jobs: int, field: str = "jobs") -> int:
    """``jobs`` capped at :func:`cores`, with a one-line warning on stderr the first time a request is capped.

    Decision (issue 9): more local workers than cores cannot run faster, and each holds its own runs in memory
    (12 workers on 2 cores took 3.6 GB), so the request is capped rather than refused.
    """
    jobs, n = check_jobs(jobs), cores()
    if jobs <= n:
        return jobs
    if (field, jobs, n) not in _warned:
        _warned.add((field, jobs, n))
        print(f"fdd-ftc: warning: {field} = {jobs} capped at {n} worker processes, the number of cores of this "
              "machine", file=sys.stderr)
    return n


def split(items: Sequence, parts: int) -> list[list]:
    """``items`` cut into at most ``parts`` contiguous, nearly equal, non-empty chunks."""
    parts = max(1, min(parts, len(items)))
    bounds = np.linspace(0, len(items), parts + 1).round().astype(int)
    return [list(items[a:b]) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


# --- interrupts ---------------------------------------------------------------------------------------------

@contextlib.contextmanager
def sigint_shielded(stops=None):
    """Start processes and threads in here so that they never receive SIGINT.

    SIGINT is blocked in this thread: a child process and a new thread inherit the mask, across exec too, and
    Python never unblocks it, so a Ctrl-C that the terminal sends to the whole process group never reaches a
    worker. Meanwhile (main thread) a SIGINT that another thread takes is only noted; on exit the handler and
    the mask are restored and a noted or pending SIGINT is delivered to this process as usual.
    (Ignoring SIGINT instead would be inherited too, but loses a Ctrl-C taken by another thread.)
    """
    if not hasattr(signal, "pthread_sigmask"):  # not POSIX: nothing to inherit
        yield
        return
    from multiprocessing import resource_tracker

    # started now, outside the mask: starting it later unblocks SIGINT in this thread (CPython's bpo-33613 guard)
    resource_tracker.ensure_running()
    main = threading.current_thread() is threading.main_thread()
    noted: list[int] = []
    # ``stops``: the signals held back (default SIGINT). The local pool adds SIGTERM (the CLI treats it as
    # Ctrl-C): this process must not raise in the middle of starting a worker (the worker would read a
    # truncated start-up message); its workers unblock both once started (:func:`_ignore_sigint`)
    stops = set(stops or {signal.SIGINT})
    old_handlers = {sig: signal.getsignal(sig) for sig in stops} if main else {}
    for sig in old_handlers:
        signal.signal(sig, lambda signum, frame: noted.append(signum))
    old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, stops)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)  # a pending signal reaches the noting handler now
        for sig, handler in old_handlers.items():
            signal.signal(sig, signal.SIG_DFL if handler is None else handler)
        if noted:
            signal.raise_signal(noted[0])  # handled by the real handler (the CLI's: one line, exit 130)


def _ignore_sigint() -> None:
    """Worker initializer: ignore SIGINT (the caller handles Ctrl-C and stops the workers), then unblock what
    :func:`sigint_shielded` held back, so that SIGTERM (``terminate``) ends a worker again. A worker's kernels
    run on its one thread: the pool already spreads over the cores (D42)."""
    from .kernels.threads import single_threaded

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    single_threaded()


# --- the package the workers run ----------------------------------------------------------------------------

@cache
def package_digest() -> str:
    """SHA-256 of this process's fdd_ftc source files (path and bytes, sorted): the code that computes results."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


class WorkerCodeMismatch(RuntimeError):
    """A Dask worker runs other fdd_ftc code than the caller (raised on the worker, re-raised by the caller)."""


@dataclass(frozen=True)
class _Opaque:
    """Wraps an item so that Dask passes it through untouched (it would run a tuple ``(callable, ...)`` as a task)."""

    value: object


def _run_on_worker(item: _Opaque, *, fn, digest: str):
    if package_digest() != digest:
        import socket

        raise WorkerCodeMismatch(f"the worker on {socket.gethostname()} (pid {os.getpid()}) runs fdd_ftc code "
                                 f"{package_digest()[:12]}, the caller {digest[:12]}")
    return fn(item.value)


# --- backends -----------------------------------------------------------------------------------------------

def _name(fn) -> str:
    while isinstance(fn, partial):
        fn = fn.args[0] if fn.func is _call and fn.args else fn.func
    return getattr(fn, "__name__", type(fn).__name__)


# what the fork server imports once, before it forks a worker (D40): the caller's main module (as spawn runs it in
# every worker, so that a function defined there unpickles) and every experiment with the package's kernels
WORKER_PRELOAD = ("__main__", "fdd_ftc.experiments.preload")


@cache
def _worker_context():
    """The start method of the local workers (D40): a fork server where the platform has one, else spawn.

    The fork server is one process per caller, started (with SIGINT blocked, :func:`sigint_shielded`) by the
    first pool; it imports ``WORKER_PRELOAD`` once and forks every worker
    from that single-threaded state. So the workers start as clean as spawned ones (no inherited threads,
    recordings or caller state) but need not import numpy, scipy and the package again: ~4 s of every
    worker of every map before.
    """
    if "forkserver" not in mp.get_all_start_methods():
        return mp.get_context("spawn")
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(list(WORKER_PRELOAD))
    return ctx


class LocalPool:
    """``jobs`` local worker processes, one item at a time per worker; forked from a clean fork server
    (:func:`_worker_context`), never from the caller: they start with no inherited threads or open recordings."""

    def __init__(self, progress: bool = False):
        self.progress = progress

    def slots(self, jobs: int) -> int:
        return cap_jobs(jobs)

    def describe(self, n: int) -> str:
        return f"{n} process{'es' if n > 1 else ''}"

    def map(self, fn, items: list, jobs: int) -> Iterator:
        n = min(cap_jobs(jobs), len(items))
        if n <= 1:
            yield from map(fn, items)
            return
        pool = ProcessPoolExecutor(max_workers=n, mp_context=_worker_context(), initializer=_ignore_sigint)
        given = 0
        try:
            with sigint_shielded({signal.SIGINT, signal.SIGTERM}):  # map() submits every item, starting the workers
                results = pool.map(fn, items, chunksize=1)
            for result in results:
                given += 1
                yield result
        except GeneratorExit:  # the consumer stopped asking: early (stop the work) or after the last result
            # (e.g. ``zip(indices, map(...))`` never asks past the end): then the workers are idle and end cleanly;
            # terminating them there left semaphores behind (resource_tracker's "leaked semaphore" warning)
            if given == len(items):
                pool.shutdown(wait=True)
            else:
                _stop(pool)
            raise
        except BaseException:  # an error in a task, KeyboardInterrupt
            _stop(pool)
            raise
        pool.shutdown(wait=True)


def _stop(pool: ProcessPoolExecutor) -> None:
    """Cancel the pending tasks and end the workers now (not after their current task)."""
    if hasattr(pool, "terminate_workers"):  # Python >= 3.14
        pool.terminate_workers()
        return
    procs = list((getattr(pool, "_processes", None) or {}).values())  # before shutdown() forgets them
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    for proc in procs:
        proc.join(timeout=10)


class DaskBackend:
    """Tasks go to a Dask cluster through ``client``; the results come back in item order."""

    def __init__(self, client, address: str, progress: bool = False):
        self.client, self.address, self.progress = client, address, progress

    def slots(self, jobs: int) -> int:  # noqa: ARG002 (the cluster's threads decide, not --jobs)
        return max(1, sum(self.client.nthreads().values()))

    def describe(self, n: int) -> str:
        return f"dask {self.address}"

    def map(self, fn, items: list, jobs: int) -> Iterator:
        if not items:
            return
        token = uuid.uuid4().hex[:12]  # task keys name the function (as the dashboard shows them), unique per map
        futures = self.client.map(_run_on_worker, [_Opaque(x) for x in items], fn=fn, digest=package_digest(),
                                  key=[f"{_name(fn)}-{token}-{i}" for i in range(len(items))], pure=False)
        try:
            for future in futures:
                yield _result(future)
                future.release()  # the worker may forget it now
        except BaseException:
            self.client.cancel(futures)
            raise


def _result(future):
    try:
        return future.result()
    except WorkerCodeMismatch as exc:
        raise ConfigError("scheduler", "workers", f"{exc}: install the same fdd-ftc on every worker") from None
    except ModuleNotFoundError as exc:
        if exc.name and exc.name.split(".")[0] == "fdd_ftc":
            raise ConfigError("scheduler", "workers", "a Dask worker cannot import fdd_ftc: install the package on "
                                                      "every worker (functions are pickled by reference)") from None
        raise


_default = LocalPool()
_active: list = []


def active():
    """The backend entered last with :func:`scheduler`, else local processes without progress bars."""
    return _active[-1] if _active else _default


def parse_scheduler(spec) -> tuple[str, object]:
    """``None`` -> ("pool", None); ``"local:N"`` -> ("local", N); ``"tcp://HOST:PORT"`` -> ("address", spec)."""
    if spec is None or spec == "":
        return "pool", None
    if not isinstance(spec, str):
        raise ConfigError("scheduler", spec, SCHEDULER_RULE)
    if spec.startswith("local:"):
        n = spec[len("local:"):]
        if not n.isdigit() or int(n) < 1:
            raise ConfigError("scheduler", spec, "local:N needs an integer N >= 1 (worker processes)")
        return "local", int(n)
    if not _ADDRESS.match(spec):
        raise ConfigError("scheduler", spec, SCHEDULER_RULE)
    return "address", spec


def _import_distributed():
    try:
        import distributed
    except ImportError:
        return None
    return distributed


@contextlib.contextmanager
def scheduler(spec: str | None = None, *, progress: bool = False):
    """Send every map in the block to ``spec`` (see the module docstring); yields the backend.

    ``progress`` shows, on stderr, a bar per map of more than one task on Dask. ``local:N`` starts the cluster
    here and closes it on exit; an address connects to a running scheduler and waits for its first worker.
    """
    kind, arg = parse_scheduler(spec)
    if kind == "pool":
        # Decision: no bar of its own on the local pool (stderr as before issue 14; E6 draws its own bar);
        # on Dask the bar is the only sign of tasks running elsewhere
        backend = LocalPool(progress=False)
        _active.append(backend)
        try:
            yield backend
        finally:
            _active.remove(backend)
        return
    distributed = _import_distributed()
    if distributed is None:
        raise ConfigError("scheduler", spec, INSTALL_HINT)
    with contextlib.ExitStack() as stack:
        if kind == "local":
            n = cap_jobs(arg, "local workers")
            with sigint_shielded():  # the cluster's threads and worker processes never see SIGINT
                cluster = stack.enter_context(_local_cluster(distributed, n))
                client = stack.enter_context(distributed.Client(cluster, set_as_default=False))
            address = cluster.scheduler_address
            print(f"fdd-ftc: tasks go to a local Dask cluster of {n} worker process{'es' if n > 1 else ''} "
                  f"({address})", file=sys.stderr, flush=True)
        else:
            client = stack.enter_context(_connect(distributed, arg))
            address = arg
            print(f"fdd-ftc: tasks go to the Dask cluster at {address} ({len(client.nthreads())} workers)",
                  file=sys.stderr, flush=True)
        backend = DaskBackend(client, address, progress)
        _active.append(backend)
        try:
            yield backend
        finally:
            _active.remove(backend)


def _local_cluster(distributed, n: int):
    import logging

    return distributed.LocalCluster(
        n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1", scheduler_port=0,
        dashboard_address="127.0.0.1:0",  # None still serves on :8787 (a warning when taken); a free loopback port
        silence_logs=logging.CRITICAL,  # workers torn down mid-task (Ctrl-C) log heartbeat errors; task errors still reach the caller
    )


def _connect(distributed, address: str):
    try:
        client = distributed.Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise ConfigError("scheduler", address, f"no Dask scheduler answered within {CONNECT_TIMEOUT:g} s ({exc}); "
                                                "start one with `dask scheduler`") from None
    try:
        client.wait_for_workers(1, timeout=WORKERS_TIMEOUT)
    except (OSError, TimeoutError):
        client.close()
        raise ConfigError("scheduler", address, f"the scheduler has no worker after {WORKERS_TIMEOUT:g} s; start some "
                                                "with `dask worker ADDRESS`") from None
    return client


# --- the maps the experiments call --------------------------------------------------------------------------

def slots(jobs: int = 1) -> int:
    """How many tasks run at once on the active backend (capped ``jobs`` locally, the cluster's threads on Dask)."""
    return active().slots(check_jobs(jobs))


def map_items(fn: Callable[..., T], items: Iterable, jobs: int = 1) -> Iterator[T]:
    """``fn(item)`` for each item, in item order, lazily, on the active backend (locally in ``jobs`` processes)."""
    check_jobs(jobs)
    items = list(items)
    backend = active()
    results = backend.map(fn, items, jobs)
    if backend.progress and len(items) > 1:
        where = backend.describe(min(backend.slots(jobs), len(items)))
        results = progress_bar(results, total=len(items), desc=f"{_name(fn)} on {where}", unit="task")
    yield from results


def _call(fn, args: tuple):
    return fn(*args)


def map_tasks(fn: Callable[..., T], tasks: Iterable[tuple], jobs: int = 1) -> list[T]:
    """``[fn(*task) for task in tasks]``, the tasks spread over the active backend (:func:`map_items`)."""
    return list(map_items(partial(_call, fn), tasks, jobs))


def map_chunks(fn: Callable[[list], T], items: Sequence, jobs: int = 1) -> list[T]:
    """``[fn(chunk) for chunk in split(items, slots(jobs))]``: one contiguous chunk per worker of the backend."""
    chunks = split(list(items), slots(jobs))
    return list(map_items(fn, chunks, max(1, len(chunks))))
