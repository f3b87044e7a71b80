"""E1 and E2's Monte Carlo in bounded memory: the filters run on chunks of seeds (``fdd_ftc.montecarlo``).

Each chunk records its runs (the closed loop of SPEC §5, D23), runs the filters on them offline
(``estimation.evaluation.filter_runs``) and reduces them to what the tables, claims, figure and recording need:

- per seed and filter: the per-state RMSE over each window (D24, and E2's noise phases), the divergence time
  (``common.diverged_at``) and the noise metrics of ``common.noise_metrics``; per seed and window: the RMS of the
  true state (E2's normalised RMSE). Concatenated in seed order, so every table and test computed from them equals
  the one computed on one batch bit for bit (each seed owns its random stream; tests/test_experiment_chunks.py);
- streamed: each filter's per-sample squared error (``streaming.SquareSums``), the ±RMS band of the recording and
  of Figs. 4/5 (``bands.rms_band_of_sums``);
- kept whole: the first ``keep`` seeds (seed 0 for the recording, the figure's lines and E1's filterpy check,
  ``--log-seeds`` runs, the paper profile's sensitivity runs), as one batch (``FilterMonteCarlo.sim`` and
  ``.results``).

Decision D38: an estimator contender (issue 16) reads every recorded run, so with one every seed is kept whole
(memory then grows with the seeds, as before); the paper's filters' numbers are the streamed ones either way.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, replace
from functools import partial

import numpy as np

from ..bands import rms_band_of_sums
from ..estimation.evaluation import filter_runs, rmse_values
from ..loop import concat_results
from ..montecarlo import monte_carlo
from ..streaming import SquareSums
from .common import diverged_at, noise_metrics

TE = 1e-3  # s, the sample time of every SPEC §5 scenario (Scenario's default)
# Measured (tracemalloc peak of montecarlo_e1.e1_chunk, 16 and 32 seeds, 1 s): 528 bytes per seed and sample for
# the recorded runs, two filters' outputs and the error arrays; 640 leaves a margin. Decision: an estimate from a
# measurement, checked by tests/test_montecarlo.py, rather than a sum over every array the filters allocate.
BYTES_PER_SEED_SAMPLE = 640


def samples(horizon: float, Te: float = TE) -> int:
    return int(round(horizon / Te)) + 1


@dataclass(frozen=True)
class FilterMonteCarlo:
    """The reduced Monte Carlo of E1/E2 (module docstring); per-seed arrays have a first axis over ``seeds``."""

    seeds: tuple[int, ...]
    t: np.ndarray
    rmse: dict  # window -> filter -> (B, 4)
    signal: dict  # window -> (B, 4) RMS of the true state
    diverged: dict  # filter -> (B,) divergence time, inf if never
    noise: dict  # filter -> common.noise_metrics (per seed)
    bands: dict  # filter -> bands.Band, ±RMS error over all seeds
    rho_hat: dict  # filter -> (B, N, 2) every seed's fault estimate (asked for with rho_hat=True; E3's ROC), else {}
    sim: object  # SimResult of the kept seeds (the first ones, in seed order)
    results: dict  # filter -> FilterResult of the kept seeds
    chunk_size: int
    chunks: int


def filter_chunk(chunk, *, scenario, filters, settings: dict, windows, rho_hat: bool = False, progress: bool = False,
                 cache=None):
    """One chunk of ``scenario``'s seeds: ``(metrics, kept)`` for ``fdd_ftc.montecarlo`` (module docstring).

    ``windows``: a module-level function ``t -> {label: mask}`` (the RMSE windows); ``rho_hat``: return every
    seed's ρ̂ of each (augmented) filter too.
    """
    sim, results = filter_runs(scenario.with_(seeds=chunk.seeds), filters, progress=progress, cache=cache, **settings)
    wins = windows(sim.t)
    metrics = {}
    for w, per_filter in rmse_values(sim.x, {f: r.states for f, r in results.items()}, wins).items():
        metrics.update({("rmse", w, f): v for f, v in per_filter.items()})
        metrics[("signal", w)] = np.sqrt(np.mean(sim.x[:, wins[w]] ** 2, axis=1))
    for f, r in results.items():
        metrics[("diverged", f)] = diverged_at(sim.t, r.x_hat)
        metrics.update({("noise", k, f): v for k, v in noise_metrics(r).items()})
        metrics[("err_sq", f)] = SquareSums.of(np.asarray(r.states)[..., :4] - np.asarray(sim.x))
        if rho_hat:
            metrics[("rho_hat", f)] = r.rho_hat.copy()  # a copy: the view would hold the whole packed x_hat
    kept = {seed: (copy.deepcopy(sim.run(i)), {f: _run_of(r, i) for f, r in results.items()})
            for seed, i in zip(chunk.keep, chunk.keep_positions)}  # copies: a view would hold the whole chunk
    return metrics, kept


_PER_RUN = ("x_hat", "p_diag", "q_hat_diag", "r_hat_diag", "innovation", "nis", "guard_r", "guard_q", "Q_final",
            "R_final", "diverged_at")  # the FilterResult fields with a leading run axis


def _run_of(res, i: int):
    """Run ``i`` of a FilterResult as a batch of one, copied."""
    return replace(res, **{k: getattr(res, k)[i : i + 1].copy() for k in _PER_RUN})


def _join(parts: list):
    """FilterResults of the same filter and samples joined along the run axis."""
    if len(parts) == 1:
        return parts[0]
    return replace(parts[0], **{k: np.concatenate([getattr(p, k) for p in parts]) for k in _PER_RUN})


def filter_monte_carlo(ctx, scenario, filters, settings: dict, windows, *, keep: int, keep_all: bool = False,
                       rho_hat: bool = False, budget: float | None = None, size: int | None = None) -> FilterMonteCarlo:
    """E1/E2's Monte Carlo over ``scenario.seeds`` in chunks on the active backend (module docstring).

    ``keep``: how many of the first seeds come back whole; ``keep_all``: every seed (an estimator contender reads
    them, D38). The readings study (``ctx.study``) runs its chunks in this process, through its cache of recorded
    runs (``ctx.records``). ``budget``/``size``: as ``montecarlo.monte_carlo`` (results do not depend on them).
    """
    seeds = tuple(scenario.seeds)
    kept_seeds = seeds if keep_all else seeds[: max(1, keep)]
    fn = partial(filter_chunk, scenario=scenario, filters=tuple(filters), settings=dict(settings), windows=windows,
                 rho_hat=rho_hat, progress=ctx.progress, cache=ctx.records)
    extra = {} if budget is None else {"budget": budget}
    n = samples(scenario.horizon, scenario.Te)
    held = 8.0 * 2 * len(filters) * n if rho_hat else 0.0  # every seed's ρ̂ (2 actuators) of each filter (D38, D41)
    mc = monte_carlo(fn, seeds, bytes_per_seed=float(BYTES_PER_SEED_SAMPLE * n), keep=kept_seeds, jobs=ctx.jobs,
                     size=size, in_process=ctx.study, held_bytes_per_seed=held, **extra)
    m = mc.metrics
    runs = [mc.kept[s] for s in kept_seeds]
    sim = concat_results([r[0] for r in runs])
    results = {f: _join([r[1][f] for r in runs]) for f in filters}
    rmse, signal = {}, {}
    for key in m:
        if key[0] == "rmse":
            rmse.setdefault(key[1], {})[key[2]] = m[key]
        elif key[0] == "signal":
            signal[key[1]] = m[key]
    return FilterMonteCarlo(
        seeds=seeds, t=sim.t, rmse=rmse, signal=signal,
        diverged={f: m[("diverged", f)] for f in filters},
        noise={f: {k[1]: m[k] for k in m if k[0] == "noise" and k[2] == f} for f in filters},
        bands={f: rms_band_of_sums(*mc.reduced[("err_sq", f)].sums, len(seeds)) for f in filters},
        rho_hat={f: m[("rho_hat", f)] for f in filters if ("rho_hat", f) in m},
        sim=sim, results=results, chunk_size=mc.chunk_size, chunks=mc.chunks,
    )


def has_estimator_contenders(ctx) -> bool:
    """Will ``contenders.estimators.estimator_runs`` run a contender? Then every run is kept whole (D38)."""
    from ..contenders.registry import of_kind

    return bool(of_kind(ctx.contenders, "estimator")) and not ctx.study


def with_contender_rmse(values: dict, x_true, estimates: dict, windows: dict) -> dict:
    """The streamed ``{window: {filter: (B, 4)}}`` RMSE with the contenders' (from their whole runs) after the
    paper's filters in each window."""
    if not estimates:
        return values
    theirs = rmse_values(x_true, estimates, windows)
    return {w: {**values[w], **theirs[w]} for w in windows}
