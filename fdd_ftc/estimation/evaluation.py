"""Shared pieces of the estimation experiments E1-E3: recorded runs, RMSE tables, paired tests, logging.

- :func:`record_runs`: the closed loop of SPEC §5 (computed torque on the true state, D23), one batch of
  seeds; the filters then read its saturated torque and measurements (both filters, the same data).
- :func:`rmse`, :func:`rmse_table`: per-state RMSE over time windows (D24: whole horizon and after 1 s),
  with the seed-0 value (the paper's single run) and the Monte Carlo mean and std.
- :func:`paired_lower`: is filter B's metric lower than filter A's over the seeds? One-sided Wilcoxon
  signed-rank test on the paired differences; with fewer than 6 seeds (where no Wilcoxon p can reach
  0.05) it demands B lower in every seed instead.
- :func:`log_estimates`: SPEC §6 entity paths ``truth/theta1``, ``<filter>/estimate/theta1``,
  ``<filter>/error/theta1``, ``<filter>/innovation/y1``, ``<filter>/q_hat/theta1``, ``<filter>/r_hat/y1``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import rerun.blueprint as rrb

from .. import stats
from ..reports import Table, summarise

STATES = ("theta1", "theta2", "dtheta1", "dtheta2")
STATE_LABELS = {"theta1": "θ1 [rad]", "theta2": "θ2 [rad]", "dtheta1": "θ̇1 [rad/s]", "dtheta2": "θ̇2 [rad/s]"}
AUG_STATES = STATES + ("rho1", "rho2")
MEAS = ("y1", "y2")
MIN_SEEDS_FOR_TEST = 6  # the smallest n at which a one-sided Wilcoxon signed-rank p can be < 0.05 (1/2^6)
ALPHA = 0.05


def record_runs(scenario, *, progress: bool = False, cache: dict | None = None):
    """Closed loop with the computed-torque controller on the true state (D23), no estimator in the loop.

    ``cache``: a dict keyed by the (frozen, hashable) scenario; a scenario recorded before is returned from
    it instead of simulated again (the readings study filters the same runs under many readings).
    """
    from ..control import ComputedTorque
    from ..loop import simulate

    if cache is not None and scenario in cache:
        return cache[scenario]
    sim = simulate(scenario, ComputedTorque(scenario.arm), progress=progress)
    if cache is not None:
        cache[scenario] = sim
    return sim


def filter_runs(scenario, filters, *, progress: bool = False, cache: dict | None = None, **settings):
    """Record the scenario's runs (:func:`record_runs`, through ``cache`` if given) and run each named
    filter on them offline.

    Returns ``(sim, {name: FilterRun})``; ``settings`` go to every :func:`~fdd_ftc.estimation.run_filter`
    call (``Q0``, ``R0``, ...), with the scenario's ``Te`` and arm parameters.
    """
    from .run import run_filter

    sim = record_runs(scenario, progress=progress, cache=cache)
    settings = {"params": scenario.arm, **settings}
    results = {f: run_filter(f, sim.u_applied, sim.y, Te=scenario.Te, t=sim.t, **settings) for f in filters}
    return sim, results


def rmse(err: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Root-mean-square over the time axis of ``err`` (B, N, k), on the samples where ``mask`` (N,) holds."""
    err = np.asarray(err, dtype=float)
    if mask is not None:
        err = err[:, np.asarray(mask, dtype=bool)]
    return np.sqrt(np.mean(err**2, axis=1))


def paired_lower(a: np.ndarray, b: np.ndarray) -> dict:
    """Is ``b`` lower than ``a`` over paired seeds? ``{"wins", "n", "p", "lower"}`` (see module docstring)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    n = a.size
    finite = np.isfinite(a) & np.isfinite(b)
    wins = int(np.sum((b < a) | (np.isinf(a) & np.isfinite(b))))
    # signed-rank test of a - b > 0 on the pairs where both are finite; NaN when every difference is zero
    p = stats.wilcoxon(a[finite], b[finite], alternative="greater").pvalue if np.any(finite) else float("nan")
    if n < MIN_SEEDS_FOR_TEST:
        lower = wins == n
    else:
        lower = bool(np.isfinite(p) and p < ALPHA and np.nanmean(b) < np.nanmean(a)) or wins == n
    return {"wins": wins, "n": n, "p": p, "lower": bool(lower)}


def fmt(v: float) -> str:
    return "nan" if not np.isfinite(v) else f"{v:.3g}"


STATE_UNITS = {"theta1": ("θ1", "rad"), "theta2": ("θ2", "rad"), "dtheta1": ("θ̇1", "rad/s"), "dtheta2": ("θ̇2", "rad/s")}


def rmse_values(x_true, estimates: dict, windows: dict) -> dict:
    """``{window: {filter: (B, 4) per-state RMSE}}`` of each estimate (B, N, 4) over each window (D24)."""
    with np.errstate(invalid="ignore", over="ignore"):
        return {w: {f: rmse(est - x_true, mask) for f, est in estimates.items()} for w, mask in windows.items()}


def rmse_table(name: str, title: str, values: dict, *, baseline: str, candidate: str, notes: str = "",
               diverged: dict | None = None) -> tuple[Table, dict]:
    """Long table of per-state RMSE per window and filter: seed 0, mean, std over the runs that did not diverge,
    their count, the diverged runs, and on the candidate's rows the paired comparison with the baseline.

    ``values``: window label -> filter name -> (B, 4) per-seed RMSE (:func:`rmse_values`, or the same numbers
    streamed over seed chunks); ``diverged``: filter name -> (B,) divergence times (inf: did not). Returns the
    table and ``{(window, state): paired_lower(baseline, candidate)}``.
    """
    rows, comparisons = [], {}
    diverged = diverged or {}
    for wlabel, per_filter in values.items():
        for j, s in enumerate(STATES):
            cmp = paired_lower(per_filter[baseline][:, j], per_filter[candidate][:, j])
            comparisons[(wlabel, s)] = {**cmp, "a": per_filter[baseline][:, j], "b": per_filter[candidate][:, j]}
            for f, v in per_filter.items():
                row = {"window": wlabel, "state": STATE_UNITS[s][0], "unit": STATE_UNITS[s][1], "filter": f,
                       **{("RMSE " + k if k in ("seed0", "mean", "std") else k): x
                          for k, x in summarise(v[:, j], diverged.get(f)).items()}}
                row[f"{candidate} lower (seeds)"] = cmp["wins"] if f == candidate else np.nan
                row["Wilcoxon p (one-sided)"] = cmp["p"] if f == candidate else np.nan
                rows.append(row)
    return Table(name, title, pd.DataFrame(rows), notes=notes), comparisons


def stride_for(n: int, max_points: int = 5000) -> int:
    return max(1, int(np.ceil(n / max_points)))


def log_estimates(rec, t, x_true, y, results: dict, *, run: int = 0, stride: int = 1) -> None:
    """Log run ``run``: truth, measurements and, per filter, estimates, errors, innovations, Q̂/R̂ diagonals."""
    sl = slice(None, None, stride)
    ts = t[sl]
    rec.series("truth", ts, x_true[run, sl], STATES)
    rec.series("measurement", ts, y[run, sl], ("theta1", "theta2"))
    for name, res in results.items():
        n = res.x_hat.shape[-1]
        names = AUG_STATES[:n]
        rec.series(f"{name}/estimate", ts, res.states[run, sl], STATES)
        rec.series(f"{name}/error", ts, res.states[run, sl] - x_true[run, sl], STATES)
        rec.series(f"{name}/innovation", ts, res.innovation[run, sl], MEAS)
        rec.series(f"{name}/q_hat", ts, res.q_hat_diag[run, sl], names)
        rec.series(f"{name}/r_hat", ts, res.r_hat_diag[run, sl], MEAS)
        rec.series(f"{name}/p", ts, res.p_diag[run, sl], names)
        if res.guard_q.any() or res.guard_r.any():
            rec.series(f"{name}/guard_count", ts, np.stack([np.cumsum(res.guard_r[run])[sl], np.cumsum(res.guard_q[run])[sl]], -1),
                       ("r", "q"))


def states_grid(filters, *, name: str = "states and errors (Fig. 4 layout)") -> rrb.Grid:
    """Fig. 4/5 layout: one row per state, estimate (truth and filters) left and error right."""
    views = []
    for s in STATES:
        views.append(rrb.TimeSeriesView(name=STATE_LABELS[s], contents=[f"/truth/{s}", *[f"/{f}/estimate/{s}" for f in filters]]))
        views.append(rrb.TimeSeriesView(name=f"error {STATE_LABELS[s]}", contents=[f"/{f}/error/{s}" for f in filters]))
    return rrb.Grid(*views, grid_columns=2, name=name)


def noise_grid(adaptive: str, *, with_true: bool = True, name: str = "noise estimates") -> rrb.Grid:
    """Q̂, R̂ diagonals of the adaptive filter against the true noise, and the innovations."""
    views = [
        rrb.TimeSeriesView(name="R̂ diagonal vs true R", contents=[f"/{adaptive}/r_hat/**", *(["/noise/true/R/**"] if with_true else [])]),
        rrb.TimeSeriesView(name="Q̂ diagonal vs true Q (velocities)", contents=[f"/{adaptive}/q_hat/**", *(["/noise/true/Q/**"] if with_true else [])]),
        rrb.TimeSeriesView(name="innovations", contents=["/*/innovation/**"]),
        rrb.TimeSeriesView(name="Eq. 15 guard uses (cumulative)", contents=[f"/{adaptive}/guard_count/**"]),
    ]
    return rrb.Grid(*views, grid_columns=2, name=name)


def log_true_noise(rec, t, noise, *, stride: int = 1) -> None:
    """The true Q (velocity diagonal) and R (encoder diagonal) per sample (D4) under ``noise/true``."""
    ts = t[::stride]
    Q = noise.Q(ts)
    R = noise.R(ts)
    rec.series("noise/true/Q", ts, np.stack([Q[:, 0, 0], Q[:, 1, 1]], -1), ("dtheta1", "dtheta2"))
    rec.series("noise/true/R", ts, np.stack([R[:, 0, 0], R[:, 1, 1]], -1), MEAS)


SENSITIVITY_SEEDS = 5  # runs of the Monte Carlo batch used by the (paper-profile) sensitivity tables


def run_variants(sim, variants: dict, *, Te: float, runs: int = SENSITIVITY_SEEDS) -> dict:
    """Run each variant ``label -> (filter name, settings)`` on the first ``runs`` recorded runs."""
    from .run import run_filter

    sl = slice(0, min(runs, sim.y.shape[0]))
    return {label: run_filter(name, sim.u_applied[sl], sim.y[sl], Te=Te, t=sim.t, **settings)
            for label, (name, settings) in variants.items()}


def state_sensitivity_table(name: str, title: str, sim, results: dict, *, after: float = 1.0, notes: str = "") -> Table:
    """RMSE after ``after`` s per state (mean over the runs used) and guard use, one row per variant."""
    mask = sim.t >= after
    rows = []
    for label, res in results.items():
        B = res.x_hat.shape[0]
        with np.errstate(invalid="ignore", over="ignore"):
            r = rmse(res.states - sim.x[:B], mask)
        row = {"variant": label, "runs": B}
        for j, s in enumerate(STATES):
            row[f"RMSE {STATE_LABELS[s]} after {after:g} s"] = float(np.mean(r[:, j]))
        N = res.guard_r.shape[1] - 1
        row["guard share R̂"] = float(res.guard_r.sum(axis=1).mean() / N)
        row["guard share Q̂"] = float(res.guard_q.sum(axis=1).mean() / N)
        rows.append(row)
    return Table(name, title, pd.DataFrame(rows), notes=notes)
