"""E1 (Table 5) over many seeds in bounded memory: the chunk task of ``fdd_ftc.montecarlo`` for E1's set-up.

:func:`e1_chunk` simulates one chunk of seeds exactly as E1 does (``experiments.e1_ekf_constant_noise``:
its scenario, filters and assumed Q̂0 = R̂0; the closed loop of SPEC §5 with computed torque on the true
state, D23) and returns, per seed, the per-state RMSE over the whole horizon and after 1 s (D24, the two
windows of Table 5) and the time of the first non-finite estimate (the divergence convention); streamed over
the seeds, the pointwise mean ± std and the maximum of |x̂ − x| (a Fig. 4-like band). Only the seeds in
``chunk.keep`` come back whole (``t``, ``x`` and each filter's ``x_hat``).

:func:`e1_monte_carlo` runs it over any number of seeds with :func:`fdd_ftc.montecarlo.monte_carlo`. Memory:
a chunk of ``size`` seeds peaks at about ``size * e1_bytes_per_seed(horizon)`` in the process simulating it;
the caller keeps :data:`PER_SEED_BYTES` per seed (two RMSE rows of 4 floats and one divergence time per
filter: 144 bytes) plus, per filter, a ``Moments`` and an ``Extrema`` of shape (samples, 4) (five float arrays,
about 3.2 MB at 20 s), whatever the number of seeds.
"""

from __future__ import annotations

from functools import partial

import numpy as np

from .errors import ConfigError
from .estimation.evaluation import filter_runs, rmse
from .experiments.common import diverged_at
from .experiments.e1_ekf_constant_noise import ASSUMED, FILTERS, scenario
from .montecarlo import DEFAULT_BUDGET, Chunk, MonteCarloResult, monte_carlo
from .streaming import Extrema, Moments

TE = 1e-3  # s, the sample time of every SPEC §5 scenario (Scenario's default)
AFTER = 1.0  # s, D24: the second window of Table 5
# Measured (tracemalloc peak of e1_chunk, 16 and 32 seeds, 1 s): 528 bytes per seed and sample (the recorded
# runs, both filters' outputs and the error arrays); 640 leaves a margin. Decision: an estimate from a
# measurement, checked by tests/test_montecarlo.py, rather than a sum over every array the filters allocate.
BYTES_PER_SEED_SAMPLE = 640
PER_SEED_BYTES = len(FILTERS) * (2 * 4 + 1) * 8  # what the caller keeps per seed: 2 RMSE rows of 4, 1 time


def samples(horizon: float) -> int:
    return int(round(horizon / TE)) + 1


def e1_bytes_per_seed(horizon: float) -> float:
    """Peak bytes one seed of :func:`e1_chunk` takes at ``horizon`` s (see BYTES_PER_SEED_SAMPLE)."""
    return float(BYTES_PER_SEED_SAMPLE * samples(horizon))


def e1_chunk(chunk: Chunk, *, horizon: float, filters: tuple[str, ...] = FILTERS) -> tuple[dict, dict]:
    """One chunk of E1 runs reduced to its metrics (module docstring); every seed owns its random stream."""
    sc = scenario(horizon, chunk.seeds)
    sim, results = filter_runs(sc, filters, Q0=ASSUMED, R0=ASSUMED)  # as E1 (Table 5), literal reading
    after = sim.t >= AFTER
    metrics = {}
    for f, r in results.items():
        err = r.states - sim.x
        metrics[f"rmse/{f}"] = rmse(err)  # (seeds, 4), D24 whole horizon
        metrics[f"rmse_after_1s/{f}"] = rmse(err, after)  # (seeds, 4), D24 after 1 s
        metrics[f"diverged_at/{f}"] = diverged_at(sim.t, r.x_hat)  # (seeds,), inf if never
        abs_err = np.abs(err)
        metrics[f"abs_error/{f}"] = Moments.of(abs_err)  # (samples, 4) mean ± std band over seeds
        metrics[f"abs_error_extrema/{f}"] = Extrema.of(abs_err)
    kept = {seed: {"t": sim.t, "x": sim.x[i], **{f: results[f].x_hat[i] for f in results}}
            for seed, i in zip(chunk.keep, chunk.keep_positions)}
    return metrics, kept


def e1_monte_carlo(seeds, *, horizon: float = 20.0, budget: float = DEFAULT_BUDGET, keep=(), jobs: int = 1,
                   size: int | None = None) -> MonteCarloResult:
    """E1's metrics over ``seeds`` in chunks, on the active backend of ``fdd_ftc.parallel`` (module docstring)."""
    if isinstance(horizon, bool) or not isinstance(horizon, (int, float)) or not np.isfinite(horizon) or horizon < AFTER:
        raise ConfigError("horizon", horizon, f"must be a finite number of seconds >= {AFTER:g} (Table 5's windows)")
    return monte_carlo(partial(e1_chunk, horizon=float(horizon)), seeds, bytes_per_seed=e1_bytes_per_seed(horizon),
                       budget=budget, keep=keep, jobs=jobs, size=size)
