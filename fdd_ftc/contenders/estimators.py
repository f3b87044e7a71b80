"""Estimator contenders inside E1-E3: run them on the experiment's recorded runs, add their rows, judge them.

Every function here is a no-op (empty result) without estimator contenders, so the experiments' tables stay the
paper's byte for byte (tests/test_contenders.py checks a quick E1 against one without the hook).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..estimation.evaluation import STATE_LABELS, STATES, rmse
from ..reports import Table
from .outcome import EstimatorRun, run_estimator
from .protocols import EstimationProblem
from .registry import of_kind
from .report import Finding, finite_mean, friedman_text, fmt, paired_verdict, status_findings


def estimator_runs(ctx, experiment: str, sim, scenario, *, Q0, R0, P0=1.0, fault: bool = False) -> dict[str, EstimatorRun]:
    """``{name: EstimatorRun}`` of every estimator contender on ``sim``'s recorded runs (the paper's filters' data)."""
    contenders = of_kind(ctx.contenders, "estimator")
    if not contenders or ctx.study:  # the readings study judges the paper's methods under readings only
        return {}
    problem = EstimationProblem(sim.u_applied, sim.y, sim.t, scenario.Te, scenario.arm, Q0=Q0, R0=R0, P0=P0, fault=fault,
                                experiment=experiment, jobs=ctx.jobs)
    return {c.name: run_estimator(c, problem) for c in contenders}


def usable(runs: dict[str, EstimatorRun]) -> dict[str, EstimatorRun]:
    return {k: r for k, r in runs.items() if r.ok}


def with_status_rows(table: Table, runs: dict[str, EstimatorRun], column: str = "filter") -> Table:
    """``table`` plus a ``contender status`` column ("ran", "diverged at t = ...", or the error) and, for a contender
    that produced nothing, one row naming it with its error (its other cells empty)."""
    if not runs:
        return table
    df = table.frame.copy()
    df["contender status"] = [runs[f].status if f in runs else "" for f in df[column]]
    failed = [{column: name, "contender status": r.status} for name, r in runs.items() if not r.ok]
    if failed:
        df = pd.concat([df, pd.DataFrame(failed)], ignore_index=True)
    # no wall seconds here: a table is a function of the code and the seeds (the same seed, the same bytes)
    return Table(table.name, table.title, df, notes=table.notes + " Contender rows: " + "; ".join(
        f"{n}: {r.status}" for n, r in runs.items()) + ".")


def rmse_findings(experiment: str, claim_of_window: dict, t, x_true, windows: dict, paper: dict, runs) -> list[Finding]:
    """Per window (claim) and state: each contender's RMSE over the seeds against each paper filter (paired), and
    the Friedman mean ranks of all filters. ``paper``: the paper's filters' name -> states (B, N, 4)."""
    out = []
    for name, r in runs.items():
        if not r.ok:
            out += status_findings(experiment, ", ".join(claim_of_window.values()), {name: r.status})
            continue
        for w, mask in windows.items():
            with np.errstate(invalid="ignore", over="ignore"):
                values = {f: rmse(est - x_true, mask) for f, est in {**paper, name: r.states}.items()}
            for j, s in enumerate(STATES):
                for f in paper:
                    test, verdict = paired_verdict(values[name][:, j], values[f][:, j])
                    out.append(Finding(experiment, claim_of_window[w], name, f, f"RMSE {STATE_LABELS[s]}, {w}",
                                       fmt(finite_mean(values[name][:, j])), fmt(finite_mean(values[f][:, j])), test, verdict))
                out.append(Finding(experiment, claim_of_window[w], name, ", ".join(paper), f"RMSE {STATE_LABELS[s]}, {w}",
                                   "-", "-", friedman_text({f: v[:, j] for f, v in values.items()}), "ranks"))
        if np.isfinite(r.diverged_at).any():
            out += status_findings(experiment, ", ".join(claim_of_window.values()), {name: r.status})
    return out


def log_contenders(rec, t, x_true, runs, *, run: int = 0, stride: int = 1) -> None:
    """``<contender>/estimate/<state>``, ``<contender>/error/<state>`` (and ``fdd/<contender>/rho<i>``) of one run."""
    sl = slice(None, None, stride)
    for name, r in usable(runs).items():
        rec.series(f"{name}/estimate", t[sl], r.states[run, sl], STATES)
        rec.series(f"{name}/error", t[sl], r.states[run, sl] - x_true[run, sl], STATES)
        if r.rho_hat is not None:
            rec.series(f"fdd/{name}", t[sl], r.rho_hat[run, sl], ("rho1", "rho2"))
