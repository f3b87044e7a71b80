"""How many threads a batched kernel call spreads its runs over (decision D42).

The runs of a batch are independent: the filter kernel (`fdd_ftc.kernels.ekf_step.ekf_steps`) and the closed
loop (`fdd_ftc.kernels.closed_loop.closed_loop_chunk`) write only their own run's rows. Their ``*_split`` twins
cut the batch into ``parts`` contiguous slices and run the same serial kernel on each slice, one numba thread
per slice, so every run's arithmetic, and so every number, is the serial kernel's whatever ``parts`` is.

:func:`parts` is 1 (the serial kernel, no thread started) when splitting cannot pay or would not be safe:

- one run, or less than ``MIN_RUN_STEPS_PER_PART`` run-steps of work per slice: waking the threads would cost
  more than it saves (a call is a whole record or a 256-sample chunk, so this is rarely the case);
- a thread other than the main one: numba's built-in thread pool (``workqueue``, the one a pip install has)
  must not be entered from two threads at once, and a Dask worker runs its tasks on its own threads;
- a process forked after this process's pool was started: a fork does not copy the pool's threads;
- a process pool's worker (:func:`single_threaded`, called by `fdd_ftc.parallel`): the pool already uses the
  cores; and ``NUMBA_NUM_THREADS=1`` turns splitting off everywhere.
"""

from __future__ import annotations

import os
import threading

import numba

MIN_RUN_STEPS_PER_PART = 4096  # ~4 ms of filter work: the threads' wake-up (~10-100 µs) stays a few per cent

_single = False
_pool_pid: int | None = None  # the process that started numba's thread pool through a split kernel


def single_threaded() -> None:
    """Never split in this process (a worker of a process pool: the pool already spreads over the cores)."""
    global _single
    _single = True


def parts(batch: int, steps: int) -> int:
    """Number of slices to split a call on ``batch`` runs of ``steps`` samples each into: 1 or more (module
    docstring)."""
    global _pool_pid
    most = min(batch, batch * steps // MIN_RUN_STEPS_PER_PART)
    if _single or most < 2 or threading.current_thread() is not threading.main_thread():
        return 1
    if _pool_pid is not None and _pool_pid != os.getpid():
        return 1
    threads = numba.get_num_threads()  # starts the pool if it is not running yet
    _pool_pid = os.getpid()
    return min(threads, most)
