"""Spread independent work over local processes (``--jobs N``).

:func:`map_items` runs ``fn`` on each item, one item at a time per worker (tasks of very different cost keep
every worker busy), and yields the results in item order; :func:`map_tasks` is the same for argument
tuples, :func:`map_chunks` for a batch cut into ``jobs`` contiguous chunks (e.g. Monte Carlo seeds, each
chunk one vectorised batch). Each task or seed owns its random stream, so results do not depend on ``jobs``
(tests check this). Workers are spawned, not forked: they start clean (no inherited threads or open
recordings); ``fn`` must be picklable (a module-level function or a ``functools.partial`` of one).

Interrupts (issue 9): Ctrl-C reaches every process of the terminal's process group, workers included. Only
the parent reacts (``fdd_ftc.cli``: one line, exit 130): workers are started with SIGINT and SIGTERM held
back in both processes (:func:`_stop_signals_deferred`), and their initializer ignores SIGINT before
unblocking (a pending Ctrl-C is then discarded, SIGTERM keeps its default action). When the parent stops waiting (an interrupt or an error), it cancels the queued tasks and
terminates its workers at once instead of waiting for the running ones.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import signal
import threading
from concurrent.futures import ProcessPoolExecutor
from functools import partial
from typing import Callable, Iterable, Iterator, Sequence, TypeVar

import numpy as np

from .errors import ConfigError

T = TypeVar("T")
_STOP_SIGNALS = {getattr(signal, n) for n in ("SIGINT", "SIGTERM") if hasattr(signal, n)}


@contextlib.contextmanager
def _stop_signals_deferred():
    """SIGINT/SIGTERM held back for the block, then handled as usual.

    Two things are needed. The processes started in the block inherit the blocked mask through fork+exec
    (a worker importing numpy never sees the Ctrl-C). And this process must not raise in the middle of
    starting a worker (the worker would then read a truncated start-up message and print an EOFError):
    blocking the main thread is not enough, since a process-directed signal goes to any other thread and
    Python then runs its handler in the main thread anyway, so the Python handlers are replaced by one that
    only notes the signal, and a noted signal is raised again once the real handlers are back.
    """
    noted: list[int] = []
    handlers = {}
    if threading.current_thread() is threading.main_thread():
        for sig in _STOP_SIGNALS:
            handlers[sig] = signal.signal(sig, lambda signum, frame: noted.append(signum))
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, _STOP_SIGNALS) if hasattr(signal, "pthread_sigmask") else None
    try:
        yield
    finally:
        if mask is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # a pending signal reaches the noting handler now
        for sig, handler in handlers.items():
            signal.signal(sig, signal.SIG_DFL if handler is None else handler)
        if noted:
            signal.raise_signal(noted[0])  # handled by the real handler (the CLI's: one line, exit 130)


def _worker_init() -> None:
    """A worker ignores Ctrl-C (the parent handles it and terminates the workers); see the module docstring."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOP_SIGNALS)


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Cancel the queued tasks and terminate the workers now (``shutdown`` alone waits for running tasks).
    ``_processes`` is CPython's map of the pool's workers: there is no public way before Python 3.14."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    for proc in procs:
        proc.join(timeout=10)


def split(items: Sequence, parts: int) -> list[list]:
    """``items`` cut into at most ``parts`` contiguous, nearly equal, non-empty chunks."""
    parts = max(1, min(parts, len(items)))
    bounds = np.linspace(0, len(items), parts + 1).round().astype(int)
    return [list(items[a:b]) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


def map_items(fn: Callable[..., T], items: Iterable, jobs: int = 1) -> Iterator[T]:
    """``fn(item)`` for each item, in item order, lazily; with ``jobs > 1`` in that many worker processes."""
    if not isinstance(jobs, int) or jobs < 1:
        raise ConfigError("jobs", jobs, "must be an integer >= 1")
    items = list(items)
    if jobs == 1 or len(items) <= 1:
        yield from map(fn, items)
        return
    pool = ProcessPoolExecutor(max_workers=min(jobs, len(items)), mp_context=mp.get_context("spawn"),
                               initializer=_worker_init)
    try:
        with _stop_signals_deferred():  # map submits every item now, which starts every worker
            results = pool.map(fn, items, chunksize=1)
        yield from results
    except BaseException:  # an interrupt, a failed task, or the consumer closing the generator early
        _stop_workers(pool)
        raise
    finally:
        pool.shutdown(wait=True)


def _call(fn, args: tuple):
    return fn(*args)


def map_tasks(fn: Callable[..., T], tasks: Iterable[tuple], jobs: int = 1) -> list[T]:
    """``[fn(*task) for task in tasks]``, the tasks spread over ``jobs`` processes (:func:`map_items`)."""
    return list(map_items(partial(_call, fn), tasks, jobs))


def map_chunks(fn: Callable[[list], T], items: Sequence, jobs: int = 1) -> list[T]:
    """``[fn(chunk) for chunk in split(items, jobs)]``, the chunks run in ``jobs`` processes."""
    if not isinstance(jobs, int) or jobs < 1:
        raise ConfigError("jobs", jobs, "must be an integer >= 1")
    chunks = split(list(items), jobs)
    return list(map_items(fn, chunks, len(chunks)))
