"""E7: tuning the NTSC gains with IT2FSBO and with basic SBO on the same budget (Fig. 3, SPEC D21).

Each optimiser runs from several seeds; every cost evaluation is one batched closed-loop simulation of
the whole population (`fdd_ftc.tuning.NTSCTuningProblem`). Reported: the tuned gains and cost of each run,
mean ± std per optimiser, a one-sided paired comparison over the seeds (the same seed gives both
optimisers the same random stream), and the median convergence curves (``iteration`` timeline).

The best IT2FSBO gains over all seeds are handed to E4 and E5 of the same invocation (`reproduce all` runs
E7 first for that reason) and written, with their provenance, to ``<out>/tuned_gains.json``, which a later
run uses only when asked to (``--gains FILE``).

Claim judged (Sec. II-C, Fig. 3): tuning with IT2FSBO gives a lower controller cost than basic SBO.
Criterion, fixed before the runs: IT2FSBO's final cost is lower than SBO's in more seeds than not and
a one-sided paired test supports it at the 5 % level: Wilcoxon signed-rank with 6 or more seeds, else the
exact sign test (which needs at least 5 seeds, all lower, to reach 5 %; the quick profile cannot).
"""

from __future__ import annotations

import json
import sys

import numpy as np
import pandas as pd
import rerun.blueprint as rrb

from .. import stats
from ..atomic import write_text_atomic
from ..claims import AllOf, Claim, Compare, Measurement
from ..recording import Recording
from ..reports import Table, summarise
from ..tuning import P_Q_PAIRS
from .common import ALPHA, TUNING_METHODS as METHODS, TUNING_PROFILES as PROFILES, best_gains_payload, tuning_runs
from .registry import ExperimentResult, RunContext, experiment
from ..contenders.registry import of_kind


def paired_test(ours: np.ndarray, theirs: np.ndarray) -> dict:
    """One-sided paired comparison ``ours < theirs`` over seeds (see the module docstring): ``stats.paired_test``
    (signed-rank from 6 seeds, else the exact sign test). A seed whose tuning never found a finite cost leaves
    nothing to rank: p is NaN and the claim is not judged."""
    ours, theirs = np.asarray(ours, dtype=float), np.asarray(theirs, dtype=float)
    wins, n = int(np.sum(ours < theirs)), ours.size
    if not (np.all(np.isfinite(ours)) and np.all(np.isfinite(theirs))):
        return {"wins": wins, "n": n, "p": float("nan"), "test": "no test (a non-finite cost)"}
    res = stats.paired_test(ours, theirs, alternative="less")
    return {"wins": res.wins, "n": res.n, "p": res.pvalue, "test": res.test}


def e7_claims(cost: dict, default_cost: float, budget: int) -> list[Claim]:
    t = paired_test(cost["it2fsbo"], cost["sbo"])
    return [Claim(
        "e7-it2fsbo-beats-sbo", "Tuning the NTSC with IT2FSBO gives a lower controller cost than with basic SBO (Fig. 3)",
        {"it2fsbo_mean": Measurement(cost["it2fsbo"].mean(), "IT2FSBO mean final cost"),
         "sbo_mean": Measurement(cost["sbo"].mean(), "SBO mean final cost"),
         "wins": Measurement(t["wins"], "seeds where IT2FSBO ends lower"), "n": Measurement(t["n"], "seeds"),
         "half": Measurement(t["n"] / 2, "half the seeds"), "p": Measurement(t["p"], f"one-sided p ({t['test']})")},
        AllOf((Compare("wins", ">", "half"), Compare("p", "<", ALPHA))),
        f"final cost IT2FSBO mean {{it2fsbo_mean:.4g}} vs SBO {{sbo_mean:.4g}} ({{n:d}} seeds, budget {budget}); lower in "
        f"{{wins:d}}/{{n:d}} seeds, {t['test']} one-sided p = {{p}}",
    ), Claim(
        "e7-tuning-improves", "Tuning improves on the untuned gains (Sec. II-D step 3)",
        {"it2fsbo_best": Measurement(cost["it2fsbo"].min(), "best IT2FSBO cost"), "sbo_best": Measurement(cost["sbo"].min(), "best SBO cost"),
         "default": Measurement(default_cost, "cost of SPEC's default gains")},
        AllOf((Compare("it2fsbo_best", "<", "default"), Compare("sbo_best", "<", "default"))),
        "best IT2FSBO cost {it2fsbo_best:.4g}, best SBO {sbo_best:.4g}, SPEC defaults {default:.4g}",
    )]


# -- contenders (issue 16): the same problem, bounds, budget, population and seeds; extra rows, never in the claims


def _contender_run(item, *, problem, prof):
    from ..contenders.optimisers import run_optimiser

    contender, seed = item
    return run_optimiser(contender, problem, problem.bounds, budget=prof["budget"], pop_size=prof["pop_size"], seed=seed)


def contender_runs(ctx: RunContext, seeds, problem, prof) -> dict:
    """``{name: [(OptimizeResult or None, error or None, seconds)]}`` per seed, for every optimiser contender."""
    from functools import partial

    from ..parallel import map_items

    contenders = [] if ctx.study else of_kind(ctx.contenders, "optimiser")
    items = [(c, seed) for c in contenders for seed in seeds]
    done = list(map_items(partial(_contender_run, problem=problem, prof=prof), items, ctx.jobs))
    return {c.name: [d for (cc, _), d in zip(items, done) if cc is c] for c in contenders}


def e7_contender_findings(cost: dict, cres: dict) -> list:
    """Each contender's final cost over the seeds against IT2FSBO's and SBO's (paired: the same seeds), and the
    Friedman mean ranks over the seeds."""
    from ..contenders.report import Finding, fmt, friedman_text, paired_verdict, status_findings

    out = []
    for name, rs in cres.items():
        errors = [e for _, e, _ in rs if e]
        if errors:
            out += status_findings("e7", "e7-it2fsbo-beats-sbo", {name: errors[0]})
            continue
        c = np.array([r.fun for r, _, _ in rs])
        for m in ("it2fsbo", "sbo"):
            test, verdict = paired_verdict(c, cost[m])
            out.append(Finding("e7", "e7-it2fsbo-beats-sbo", name, m, "final tuning cost", fmt(c.mean()), fmt(cost[m].mean()),
                               test, verdict))
        out.append(Finding("e7", "e7-it2fsbo-beats-sbo", name, ", ".join(METHODS), "final tuning cost", "-", "-",
                           friedman_text({**{m: cost[m] for m in METHODS}, name: c}), "ranks"))
    return out


@experiment("e7", title="NTSC tuning: IT2FSBO vs SBO on the same budget", reproduces="Fig. 3 (Sec. II-D)",
            feeds=("e4", "e5"))
def run(ctx: RunContext) -> ExperimentResult:
    prof = PROFILES[ctx.profile]
    print(f"e7: {2 * len(ctx.seed_list(prof['runs']))} tuning runs of {prof['budget']} evaluations on {ctx.jobs} process(es)",
          file=sys.stderr)
    seeds, problem, results = tuning_runs(ctx, ctx.reading.overrides("sbo"))

    # reference: the untuned SPEC §3 defaults (β = 5, μ = 0.05, p/q = 5/3 -> κ index of (5, 3))
    default_z = np.array([5.0, 5.0, 0.05, 0.05, *([P_Q_PAIRS.index((5, 3)) + 0.5] * 2)])
    default_cost = float(problem(default_z[None])[0])

    rows = []
    for method in METHODS:
        for seed, res in zip(seeds, results[method]):
            g = problem.decode(res.x)
            rows.append({
                "optimiser": method, "seed": seed, "cost": res.fun, "evaluations": res.nfev,
                "beta1": g.beta[0, 0], "beta2": g.beta[0, 1], "mu1": g.mu[0, 0], "mu2": g.mu[0, 1],
                "p1": int(g.p[0, 0]), "q1": int(g.q[0, 0]), "p2": int(g.p[0, 1]), "q2": int(g.q[0, 1]),
            })
    runs_table = Table(
        "e7_tuned_gains", "E7: NTSC gains tuned by SBO and IT2FSBO (D21), one row per optimiser seed",
        pd.DataFrame(rows),
        notes=(f"Cost = ITAE + 1e-4 ∫u² dt on a {prof['horizon']} s fault-free, noise-free run (D21); "
               f"population {prof['pop_size']}, budget {prof['budget']} evaluations per run (enforced by a counter); "
               "p_j/q_j = the exponent pair of joint j. "
               f"SPEC §3 default gains (β = 5, μ = 0.05, p/q = 5/3) cost {default_cost:.4g}."),
    )
    cres = contender_runs(ctx, seeds, problem, prof)
    for name, rs in cres.items():
        for seed, (res, error, _) in zip(seeds, rs):
            if res is None:
                rows.append({"optimiser": name, "seed": seed, "contender status": error})
                continue
            g = problem.decode(res.x)
            rows.append({
                "optimiser": name, "seed": seed, "cost": res.fun, "evaluations": res.nfev,
                "beta1": g.beta[0, 0], "beta2": g.beta[0, 1], "mu1": g.mu[0, 0], "mu2": g.mu[0, 1],
                "p1": int(g.p[0, 0]), "q1": int(g.q[0, 0]), "p2": int(g.p[0, 1]), "q2": int(g.q[0, 1]),
                "contender status": "ran"})
    if cres:
        runs_table = Table(runs_table.name, runs_table.title, pd.DataFrame(rows), notes=runs_table.notes + (
            f" Contender rows (issue 16: {', '.join(cres)}): the same problem, budget (the same counter), population and seeds."))
    cost = {m: np.array([r.fun for r in results[m]]) for m in METHODS}
    ccost = {n: np.array([r.fun for r, _, _ in rs]) for n, rs in cres.items() if all(r is not None for r, _, _ in rs)}
    summary = pd.DataFrame([
        {"optimiser": m, **summarise(cost[m]), "best": cost[m].min(), "median": np.median(cost[m])}
        for m in METHODS
    ] + [{"optimiser": "SPEC defaults (untuned)", **summarise([default_cost]), "best": default_cost, "median": default_cost}]
      + [{"optimiser": n, **summarise(v), "best": v.min(), "median": np.median(v)} for n, v in ccost.items()])
    summary_table = Table("e7_tuning_cost", "E7: final tuning cost per optimiser (same budget)", summary)
    claims = e7_claims(cost, default_cost, prof["budget"])
    findings = e7_contender_findings(cost, cres)

    # tuned gains for E4/E5: the best IT2FSBO run over all seeds, handed on in memory and written with its provenance
    tuned = best_gains_payload(ctx, seeds, problem, results)
    if not ctx.reading.overrides("sbo"):
        # E4/E5 always use gains from the literal optimiser (docs/decisions.md, Readings); another SBO reading is judged here only
        ctx.produced["tuned_gains"] = tuned

    path = ctx.rrd_path("e7")
    with Recording(path, "e7", seed=seeds[0], properties=ctx.recording_properties) as rec:
        for method in METHODS:
            n_iter = min(len(r.history) for r in results[method])  # same nfev grid for every run (History)
            curves = np.array([r.history.best[:n_iter] for r in results[method]])
            iters = np.arange(curves.shape[1])
            rec.scalars(f"e7/{method}/median_best", iters, np.median(curves, axis=0), timeline="iteration")
            for seed, curve in zip(seeds, curves):
                rec.scalars(f"e7/{method}/seed{seed}", iters, curve, timeline="iteration")
        for name, rs in cres.items():
            if name not in ccost:
                continue
            n_iter = min(len(r.history) for r, _, _ in rs)
            curves = np.array([r.history.best[:n_iter] for r, _, _ in rs])
            rec.scalars(f"e7/{name}/median_best", np.arange(n_iter), np.median(curves, axis=0), timeline="iteration")
        rec.blueprint(rrb.Blueprint(rrb.Horizontal(
            rrb.TimeSeriesView(name="median best cost", contents=["/e7/sbo/median_best", "/e7/it2fsbo/median_best",
                                                                  *(f"/e7/{n}/median_best" for n in ccost)]),
            rrb.TimeSeriesView(name="every run", origin="/e7"),
        ), collapse_panels=True))
    gains_path = write_text_atomic(ctx.out_dir / "tuned_gains.json", json.dumps(tuned, indent=2, sort_keys=True) + "\n")
    from ..figures import tuning_convergence

    figures = {} if ctx.study else {"e7_fig3_tuning_convergence": tuning_convergence({**results, **{n: [r for r, _, _ in cres[n]] for n in ccost}}, reference={"SPEC §3 default gains (untuned)": default_cost})}
    return ExperimentResult(tables=[runs_table, summary_table], claims=claims, recordings=[path, gains_path], seeds=seeds,
                            figures=figures, contenders=findings)
