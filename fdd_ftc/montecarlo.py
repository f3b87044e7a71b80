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
unchunked computation).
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
    if not (isinstance(bytes_per_seed, (int, float)) and math.isfinite(bytes_per_seed) and bytes_per_seed > 0):
        raise ConfigError("bytes_per_seed", bytes_per_seed, "must be a positive number of bytes")
    if not (isinstance(budget, (int, float)) and math.isfinite(budget) and budget > 0):
        raise ConfigError("budget", budget, "must be a positive number of bytes")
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
) -> MonteCarloResult:
    """Run ``fn`` over chunks of ``seeds`` on the active backend and fold the results (module docstring).

    ``bytes_per_seed``: the caller's estimate of the memory one seed takes inside ``fn`` at its peak (e.g. the
    number of samples times the floats a run stores per sample, times 8); with ``budget`` it sets the chunk
    size. ``size``: seeds per chunk, instead of the size :func:`chunk_size` picks (results do not depend on it;
    ``Moments`` only to rounding unless it is a multiple of ``SEED_BLOCK``). ``keep``: the seeds whose whole runs
    come back. ``jobs``: local worker processes (ignored on Dask). ``fn`` must be picklable (a module-level
    function or a ``functools.partial`` of one). ``in_process``: run the chunks one after the other in this
    process, whatever the backend (the readings study: its chunks read and fill a cache of recorded runs that
    lives here).
    """
    seeds, keep = _check_seeds(seeds, keep)
    if size is None:
        size = chunk_size(len(seeds), bytes_per_seed, budget=budget, workers=1 if in_process else slots(jobs))
    elif isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 1:
        raise ConfigError("size", size, "must be a positive number of seeds per chunk")
    size = min(int(size), len(seeds))
    require_memory(size * bytes_per_seed, "seeds", len(seeds), f"one chunk of {size} seed(s)")
    chunks = plan(seeds, size, keep)
    per_seed: dict[str, list] = {}
    reduced: dict[str, Any] = {}
    kept: dict[int, Any] = {}
    names = None
    outs = map(fn, chunks) if in_process else map_items(fn, chunks, jobs)
    for chunk, out in zip(chunks, outs):  # results arrive in chunk (= seed) order
        metrics, runs = _unpack(chunk, out)
        if names is None:
            names = set(metrics)
        elif set(metrics) != names:
            raise ConfigError("metrics", sorted(metrics), f"chunk {chunk.index} must return the same metrics {sorted(names)}")
        for name, value in metrics.items():
            if hasattr(value, "merge"):
                reduced[name] = reduced[name].merge(value) if name in reduced else value
            else:
                per_seed.setdefault(name, []).append(value)
        kept.update(runs)
    return MonteCarloResult(seeds, {k: np.concatenate(v) for k, v in per_seed.items()}, reduced, kept, size, len(chunks))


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
