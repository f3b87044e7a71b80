"""Monte Carlo over many seeds in bounded memory: chunks of seeds, metrics reduced as they stream.

The experiment gives ``fn(chunk) -> (metrics, kept)`` for a :class:`Chunk` (its seeds, and those of them
whose whole run is to be kept). ``metrics`` maps a name to either

- an array whose first axis runs over ``chunk.seeds`` (a per-seed metric: an RMSE, a count, a flag, ...):
  the chunks' arrays are concatenated in seed order, so a mean, std, median or Wilcoxon test computed at the
  end equals the one computed on an unchunked batch bit for bit (every seed owns its random stream, so a
  seed's run does not depend on the batch it is simulated in); or
- a streaming reduction of per-sample arrays over the chunk's seeds (``fdd_ftc.streaming``: ``Moments``,
  ``Extrema``, ``Counts``, ``Histogram``), merged in seed order; see there which merges are bit-identical;

and ``kept`` maps each seed of ``chunk.keep`` to its whole run (whatever a recording or a figure logs).

:func:`monte_carlo` cuts the seeds into chunks of :func:`chunk_size` seeds (from the memory one chunk may
take, ``budget``, and the caller's estimate ``bytes_per_seed``), maps them over the active backend of
``fdd_ftc.parallel`` (local processes or a Dask cluster) and folds the results in seed order as they come
back. Memory bound: each process that simulates holds one chunk at a time, at most ``budget`` (when
``bytes_per_seed`` is an upper bound; ``require_memory`` refuses a chunk beyond the machine), so the machine
holds at most ``workers * budget`` of whole runs; the caller holds the per-seed metrics (``seeds`` times a few
floats: 144 bytes per seed for E1), one reduction per streamed metric (the shape of one run's metric), the
kept runs, and the results of chunks that finished before an earlier one (at most about ``workers`` of them,
since tasks start in seed order). Measured for E1 (``montecarlo_e1``, serial, 2 s horizon, default budget,
chunks of 416 seeds): peak RSS 791 MiB for 1,000 seeds, 880 MiB for 10,000 (x86_64, 2 cores, shared).
Results do not depend on the budget, the backend or the number of workers (tests check this against the
unchunked computation). :func:`monte_carlo_groups` runs several of them (E4's runs, E5's variants, D39) as one map,
one task per group and chunk, so their chunks share the workers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from .errors import ConfigError
from .parallel import map_items, slots
from .streaming import SEED_BLOCK
from .validate import require_memory

DEFAULT_BUDGET = 512 * 2**20  # bytes one chunk may take (each worker holds one chunk at a time)


@dataclass(frozen=True)
class Chunk:
    """A contiguous run of the Monte Carlo seeds; ``index`` counts chunks from 0 in seed order."""

    index: int
    seeds: tuple[int, ...]
    keep: tuple[int, ...] = ()  # the seeds of this chunk whose whole run ``fn`` returns

    @property
    def keep_positions(self) -> tuple[int, ...]:
        """Where the kept seeds sit in ``seeds`` (the run axis of the chunk's batch)."""
        return tuple(self.seeds.index(s) for s in self.keep)


@dataclass
class MonteCarloResult:
    """Per-seed metrics (seed order), streamed reductions and the kept runs of :func:`monte_carlo`."""

    seeds: tuple[int, ...]
    metrics: dict[str, np.ndarray]  # name -> array, first axis over ``seeds``
    reduced: dict[str, Any]  # name -> merged fdd_ftc.streaming reduction
    kept: dict[int, Any]  # seed -> whole run, as ``fn`` returned it
    chunk_size: int
    chunks: int = field(default=0)


def chunk_size(n_seeds: int, bytes_per_seed: float, *, budget: float = DEFAULT_BUDGET, workers: int = 1) -> int:
    """Seeds per chunk: as many as ``budget`` holds, but no more than needed to give every worker a chunk.

    Both bounds are rounded to a multiple of ``streaming.SEED_BLOCK`` (the budget's down, the spread's up), so
    streamed ``Moments`` are bit-identical whatever the budget or the number of workers; only when one block of
    seeds does not fit the budget is the chunk smaller (then ``Moments`` agree to rounding). Decision: one chunk
    per worker at most, not several, because the per-step cost of the closed loop falls with the batch size.
    """
    if not isinstance(n_seeds, int) or n_seeds < 1:
        raise ConfigError("seeds", n_seeds, "must be a positive number of seeds")
    _check_bytes("bytes_per_seed", bytes_per_seed)
    _check_bytes("budget", budget)
    fit = int(budget // bytes_per_seed)
    fit = max(1, fit - fit % SEED_BLOCK if fit >= SEED_BLOCK else fit)
    spread = -(-n_seeds // max(1, workers))  # ceil: one chunk per worker
    spread += -spread % SEED_BLOCK
    return min(fit, spread, n_seeds)


def plan(seeds: Sequence[int], size: int, keep: Sequence[int] = ()) -> list[Chunk]:
    """``seeds`` cut into chunks of ``size`` (the last one shorter), each told which of its seeds to keep."""
    keep = set(keep)
    chunks = []
    for i, a in enumerate(range(0, len(seeds), size)):
        part = tuple(seeds[a : a + size])
        chunks.append(Chunk(i, part, tuple(s for s in part if s in keep)))
    return chunks


def _check_bytes(field: str, value, *, zero: bool = False) -> None:
    """A finite number of bytes, > 0 (or >= 0 with ``zero``), else a ConfigError naming ``field``."""
    if not (isinstance(value, (int, float)) and math.isfinite(value) and (value >= 0 if zero else value > 0)):
        raise ConfigError(field, value, "must be a number of bytes >= 0" if zero else "must be a positive number of bytes")


def _check_seeds(seeds, keep) -> tuple[tuple[int, ...], tuple[int, ...]]:
    seeds = tuple(seeds)
    if not seeds or not all(isinstance(s, (int, np.integer)) and not isinstance(s, bool) and s >= 0 for s in seeds):
        raise ConfigError("seeds", seeds, "must be a non-empty sequence of integers >= 0")
    seeds = tuple(int(s) for s in seeds)
    if len(set(seeds)) != len(seeds):
        raise ConfigError("seeds", seeds, "must not repeat a seed")
    keep = tuple(int(s) for s in keep)
    missing = sorted(set(keep) - set(seeds))
    if missing:
        raise ConfigError("keep", missing, "must name seeds of the run")
    return seeds, keep


def monte_carlo(
    fn: Callable[[Chunk], tuple[dict, dict]],
    seeds: Sequence[int],
    *,
    bytes_per_seed: float,
    budget: float = DEFAULT_BUDGET,
    keep: Sequence[int] = (),
    jobs: int = 1,
    size: int | None = None,
    in_process: bool = False,
    held_bytes_per_seed: float = 0.0,
) -> MonteCarloResult:
    """Run ``fn`` over chunks of ``seeds`` on the active backend and fold the results (module docstring).

    ``bytes_per_seed``: the caller's estimate of the memory one seed takes inside ``fn`` at its peak (e.g. the
    number of samples times the floats a run stores per sample, times 8); with ``budget`` it sets the chunk
    size. ``size``: seeds per chunk, instead of the size :func:`chunk_size` picks (results do not depend on it;
    ``Moments`` only to rounding unless it is a multiple of ``SEED_BLOCK``). ``keep``: the seeds whose whole runs
    come back. ``jobs``: local worker processes (ignored on Dask). ``fn`` must be picklable (a module-level
    function or a ``functools.partial`` of one). ``in_process``: run the chunks one after the other in this
    process, whatever the backend (the readings study: its chunks read and fill a cache of recorded runs that
    lives here). ``held_bytes_per_seed``: what the caller keeps of every seed until the end beyond a few numbers
    (every seed's ρ̂ where a ROC pools all samples, D41); the whole request is refused before any work when the
    seeds' share does not fit (``require_memory``).
    """
    return monte_carlo_groups({None: fn}, seeds, bytes_per_seed=bytes_per_seed, budget=budget, keep=keep, jobs=jobs,
                              size=size, in_process=in_process, held_bytes_per_seed=held_bytes_per_seed)[None]


def monte_carlo_groups(
    fns: dict,
    seeds: Sequence[int] | dict,
    *,
    bytes_per_seed: float,
    budget: float = DEFAULT_BUDGET,
    keep: Sequence[int] | dict = (),
    jobs: int = 1,
    size: int | None = None,
    in_process: bool = False,
    held_bytes_per_seed: float = 0.0,
) -> dict:
    """Several Monte Carlos at once (E4's cases and controllers, E5's variants): ``{key: MonteCarloResult}``.

    Every ``(key, chunk)`` is one task of a single map over the active backend, so the groups' chunks share the
    workers (a Dask cluster gets them all). ``fns``: ``{key: fn}``, each as :func:`monte_carlo`'s ``fn``;
    ``seeds``: the seeds of every group, or ``{key: seeds}`` per group (E4's noise-free pair runs one seed);
    ``keep``: the seeds kept whole in every group, or ``{key: seeds}`` per group (a group not named keeps none).
    One chunk size for all groups, from the longest: it spreads the seeds over the workers a group gets
    (``slots / len(fns)``, at least one); ``held_bytes_per_seed`` is over all groups; the rest is
    :func:`monte_carlo`'s.
    """
    if not isinstance(fns, dict) or not fns:
        raise ConfigError("fns", fns, "must be a non-empty dict {group: fn}")
    groups = {k: _check_seeds(seeds[k] if isinstance(seeds, dict) else seeds,
                              keep.get(k, ()) if isinstance(keep, dict) else keep) for k in fns}
    longest = max(len(g[0]) for g in groups.values())
    if size is None:
        workers = 1 if in_process else -(-slots(jobs) // len(fns))
        size = chunk_size(longest, bytes_per_seed, budget=budget, workers=workers)
    elif isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 1:
        raise ConfigError("size", size, "must be a positive number of seeds per chunk")
    size = min(int(size), longest)
    require_memory(size * bytes_per_seed, "seeds", longest, f"one chunk of {size} seed(s)")
    _check_bytes("held_bytes_per_seed", held_bytes_per_seed, zero=True)
    require_memory(longest * held_bytes_per_seed, "seeds", longest,  # D41: what grows with the seeds, said before the run
                   f"keeping every seed's per-sample results of {longest} seeds to the end (a ROC pools them all, D41)")
    tasks = [(k, fns[k], chunk) for k, (s, kp) in groups.items() for chunk in plan(s, size, kp)]
    outs = map(_run_task, tasks) if in_process else map_items(_run_task, tasks, jobs)
    folds = {k: _Fold() for k in fns}
    for (key, _, chunk), out in zip(tasks, outs):  # results arrive in task (= group, then seed) order
        folds[key].add(chunk, out)
    return {k: MonteCarloResult(groups[k][0], {n: np.concatenate(v) for n, v in f.per_seed.items()}, f.reduced, f.kept,
                                min(size, len(groups[k][0])), f.chunks) for k, f in folds.items()}


def _run_task(task):
    """One ``(group, fn, chunk)`` task of :func:`monte_carlo_groups`: ``fn(chunk)``."""
    _, fn, chunk = task
    return fn(chunk)


class _Fold:
    """One group's chunks folded in seed order: per-seed arrays listed, reductions merged, kept runs collected."""

    def __init__(self):
        self.per_seed: dict[str, list] = {}
        self.reduced: dict[str, Any] = {}
        self.kept: dict[int, Any] = {}
        self.names = None
        self.chunks = 0

    def add(self, chunk: Chunk, out) -> None:
        metrics, runs = _unpack(chunk, out)
        if self.names is None:
            self.names = set(metrics)
        elif set(metrics) != self.names:
            raise ConfigError("metrics", sorted(metrics, key=repr),
                              f"chunk {chunk.index} must return the same metrics {sorted(self.names, key=repr)}")
        for name, value in metrics.items():
            if hasattr(value, "merge"):
                self.reduced[name] = self.reduced[name].merge(value) if name in self.reduced else value
            else:
                self.per_seed.setdefault(name, []).append(value)
        self.kept.update(runs)
        self.chunks += 1


def _unpack(chunk: Chunk, out) -> tuple[dict, dict]:
    """Check one chunk's ``(metrics, kept)``: per-seed arrays have one row per seed, kept runs are those asked."""
    if not (isinstance(out, tuple) and len(out) == 2 and isinstance(out[0], dict) and isinstance(out[1], dict)):
        raise ConfigError("fn result", type(out).__name__, "must be a pair (metrics dict, kept runs dict)")
    metrics, runs = out
    for name, value in list(metrics.items()):
        if hasattr(value, "merge"):
            continue
        value = np.asarray(value)
        if value.base is not None:  # a view (e.g. the last sample of a run array) would keep the chunk's runs alive
            value = value.copy()
        if value.ndim < 1 or value.shape[0] != len(chunk.seeds):
            raise ConfigError(f"metrics[{name!r}] shape", value.shape,
                              f"must have a first axis of {len(chunk.seeds)} (the chunk's seeds), or be a streaming reduction")
        metrics[name] = value
    if set(runs) != set(chunk.keep):
        raise ConfigError("kept runs", sorted(runs), f"chunk {chunk.index} must return exactly the seeds {list(chunk.keep)}")
    return metrics, runs
