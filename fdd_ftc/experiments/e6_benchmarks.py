"""E6: SBO vs IT2FSBO vs GA/PSO/DE on the benchmark functions F1-F13 (Tables 2-3, SPEC "Table 3 protocol").

Every (function, algorithm, run) is one ``fdd_ftc.optim.minimize`` call with the same evaluation budget
(D20). Run ``r`` on function ``Fi`` uses the seed ``s = base_seed + r`` and derives from
``SeedSequence((s, i))`` one seed for the optimiser and one for F7's noise; every algorithm gets the same two
seeds on a run, so SBO and IT2FSBO start from the same initial population (Eq. 30).

Table 3 gives per function and algorithm the mean, std (ddof = 1), best and median of the final best value,
the Mann-Whitney U (Wilcoxon rank-sum) p-value against IT2FSBO, tie-corrected, and its Holm adjustment over
that function's comparisons with IT2FSBO (D29), and the rank of the mean on that function. A second table
averages those ranks over the functions (mean Friedman rank) with the Nemenyi post-hoc p against IT2FSBO and
the significant wins/losses of IT2FSBO; a third holds the Friedman test and Nemenyi's critical difference
(``fdd_ftc.stats``, D29). The recording holds
the median best-so-far over runs per iteration at ``table3/<F>/<algorithm>/best`` (timeline ``iteration``,
one iteration = ``pop_size`` evaluations) and ``.../log10_error`` (log10 of best minus the known minimum).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pandas as pd
import rerun.blueprint as rrb

from .. import stats
from ..optim import FUNCTIONS, METHODS, minimize, table2
from ..optim.baselines import implementation
from ..parallel import map_items
from ..recording import Recording
from ..claims import Claim, Compare, Measurement
from ..reports import Table
from .registry import ExperimentResult, RunContext, experiment
from ..contenders.registry import of_kind

REFERENCE = "it2fsbo"
ALPHA_TEST = 0.05  # significance level of the rank-sum tests, the Friedman test and the post-hoc


@dataclass(frozen=True)
class Profile:
    functions: tuple[str, ...]
    dim: int
    budget: int
    pop_size: int
    runs: dict[str, int]  # default number of runs per algorithm (``--seeds`` overrides all of them)


# Paper profile: the paper's protocol, 30 runs of every algorithm. Measured single-core cost of one
# 25,000-evaluation run in 30-D (x86_64, 2 cores): SBO ~0.07 s, IT2FSBO ~0.15 s, scipy DE ~0.14 s, mealpy GA
# ~1.5 s, mealpy PSO ~0.9 s (mealpy evaluates and bookkeeps one candidate at a time in Python); the whole
# grid is ~18 CPU-minutes, ~9 minutes with 2 jobs.
PROFILES = {
    "quick": Profile(("F1", "F7", "F9", "F10"), dim=10, budget=2_000, pop_size=50, runs=dict.fromkeys(METHODS, 3)),
    "paper": Profile(tuple(FUNCTIONS), dim=30, budget=25_000, pop_size=50, runs=dict.fromkeys(METHODS, 30)),
}


SBO_METHODS = ("sbo", "it2fsbo")
LIBRARY_METHODS = ("ga", "pso")  # the baselines a library implements (DE is scipy's; D20)


@dataclass(frozen=True)
class Task:
    function: str
    method: str
    run: int
    seed: int
    dim: int
    budget: int
    pop_size: int
    options: tuple = ()  # ((keyword, value), ...) a non-literal reading passes to minimize (fdd_ftc.readings)


def reading_options(ctx: RunContext, method: str) -> tuple:
    """What the run's reading changes for ``method``: the SBO mutation (D28) for SBO/IT2FSBO, the library of
    the GA/PSO baselines (D20, D27); nothing under the literal reading."""
    if method in SBO_METHODS:
        return tuple(ctx.reading.overrides("sbo").items())
    if method in LIBRARY_METHODS:
        return tuple(ctx.reading.overrides("baselines").items())
    return ()


def run_seeds(seed: int, function: str) -> tuple[int, int]:
    """(optimiser seed, F7 noise seed) of the run with seed ``seed`` on ``function`` ("F1" -> index 1)."""
    opt, noise = np.random.SeedSequence((int(seed), int(function[1:]))).generate_state(2)
    return int(opt), int(noise)


def run_task(task: Task) -> tuple[Task, float, np.ndarray, float]:
    """One optimisation run: final best value, best-so-far history, wall seconds."""
    f = FUNCTIONS[task.function]
    opt_seed, noise_seed = run_seeds(task.seed, task.function)
    start = time.perf_counter()
    res = minimize(
        f.objective(np.random.default_rng(noise_seed)), f.bounds(task.dim), method=task.method,
        budget=task.budget, pop_size=task.pop_size, seed=opt_seed, **dict(task.options),
    )
    return task, res.fun, res.history.best, time.perf_counter() - start


def _run_all(tasks: list[Task], ctx: RunContext) -> list[tuple[Task, float, np.ndarray, float]]:
    """Every task, spread over ``ctx.jobs`` processes one at a time; results in task order.

    Runs are kept in ``ctx.produced`` for the rest of the invocation: a task is a pure function of its fields
    (seeds included), so the readings study re-runs only the tasks a reading changes (the SBO methods under
    another mutation, GA/PSO under another library)."""
    done = ctx.produced.setdefault("e6_runs", {})
    todo = [t for t in dict.fromkeys(tasks) if t not in done]
    bar = dict(total=len(todo), desc="e6 (function, algorithm, run)", unit="run")
    for out in ctx.progress_bar(map_items(run_task, todo, ctx.jobs), **bar):
        done[out[0]] = out
    return [done[t] for t in tasks]


def summary_table(finals: pd.DataFrame, functions, methods) -> pd.DataFrame:
    """Table 3 rows: statistics of the final best per function and algorithm, p vs IT2FSBO, rank of the mean."""
    rows = []
    for fn in functions:
        on_fn = finals[finals.function == fn]
        ref = on_fn.loc[on_fn.method == REFERENCE, "final"].to_numpy()
        block = []
        for m in methods:
            v = on_fn.loc[on_fn.method == m, "final"].to_numpy()
            # tie-corrected Mann-Whitney U (identical samples, e.g. every run at F6's optimum, give p = 1)
            p = np.nan if m == REFERENCE else stats.mann_whitney(v, ref).pvalue
            block.append({
                "function": fn, "algorithm": m, "runs": v.size, "mean": v.mean(),
                "std": v.std(ddof=1) if v.size > 1 else np.nan, "best": v.min(), "median": np.median(v),
                "p_vs_it2fsbo": p, "p_holm_vs_it2fsbo": np.nan,
            })
        frame = pd.DataFrame(block)
        others = frame.algorithm != REFERENCE
        # D29: the Holm family is one function's comparisons with IT2FSBO (one function's block of Table 3)
        frame.loc[others, "p_holm_vs_it2fsbo"] = stats.holm(frame.loc[others, "p_vs_it2fsbo"].to_numpy())
        frame["rank"] = frame["mean"].rank(method="average")  # 1 = lowest mean; ties share the average rank
        rows.append(frame)
    return pd.concat(rows, ignore_index=True)


def _means(table3: pd.DataFrame, methods) -> pd.DataFrame:
    """Functions (rows) x algorithms (columns) of the mean final best: the blocks of the Friedman test."""
    return table3.pivot(index="function", columns="algorithm", values="mean").loc[:, list(methods)]


def friedman_table(table3: pd.DataFrame, methods, alpha: float = ALPHA_TEST) -> pd.DataFrame:
    """One row: the Friedman test of the algorithms' mean final best over the functions, and Nemenyi's critical
    difference of mean ranks at ``alpha`` (D29)."""
    res = stats.friedman(_means(table3, methods))
    return pd.DataFrame([{
        "functions": res.n_blocks, "algorithms": res.n_treatments, "chi2": res.statistic,
        "dof": res.n_treatments - 1, "p": res.pvalue, "alpha": alpha,
        "critical_difference": stats.critical_difference(res.n_treatments, res.n_blocks, alpha),
    }])


def rank_table(table3: pd.DataFrame, methods, alpha: float = ALPHA_TEST) -> pd.DataFrame:
    """Mean Friedman rank per algorithm, its difference to IT2FSBO's and the Nemenyi p against IT2FSBO (D29), and
    the functions where IT2FSBO is significantly better or worse (Holm-adjusted rank-sum p < ``alpha``)."""
    means = _means(table3, methods)
    fr = stats.friedman(means)
    nemenyi = stats.nemenyi(means)[REFERENCE]
    rows = []
    for m in methods:
        sub = table3[table3.algorithm == m]
        ref = table3[table3.algorithm == REFERENCE].set_index("function").loc[sub.function]
        sig = sub.p_holm_vs_it2fsbo.to_numpy() < alpha
        ref_lower = ref["mean"].to_numpy() < sub["mean"].to_numpy()
        rows.append({
            "algorithm": m,
            "mean_rank": float(fr.mean_ranks[m]),
            "rank_minus_it2fsbo": float(fr.mean_ranks[m] - fr.mean_ranks[REFERENCE]),
            "nemenyi_p_vs_it2fsbo": np.nan if m == REFERENCE else float(nemenyi[m]),
            "it2fsbo_significantly_better": int(np.sum(sig & ref_lower)) if m != REFERENCE else 0,
            "it2fsbo_significantly_worse": int(np.sum(sig & ~ref_lower)) if m != REFERENCE else 0,
        })
    return pd.DataFrame(rows)


def claims(table3: pd.DataFrame, ranks: pd.DataFrame, n_functions: int, friedman: pd.DataFrame) -> list[Claim]:
    r = ranks.set_index("algorithm")
    test = friedman.iloc[0]
    lower_mean = int(np.sum(
        table3[table3.algorithm == REFERENCE]["mean"].to_numpy() < table3[table3.algorithm == "sbo"]["mean"].to_numpy()
    ))
    c1 = Claim(
        "e6-it2fsbo-beats-sbo",
        "Table 3: IT2FSBO outperforms the basic SBO, with a lower cost on (almost) all benchmark functions",
        {"lower_mean": Measurement(lower_mean, "functions where IT2FSBO has the lower mean"),
         "wins": Measurement(int(r.loc["sbo", "it2fsbo_significantly_better"]), "functions where IT2FSBO is significantly better"),
         "losses": Measurement(int(r.loc["sbo", "it2fsbo_significantly_worse"]), "functions where SBO is significantly better"),
         "functions": Measurement(n_functions, "functions")},
        Compare("wins", ">", n_functions / 2),
        f"IT2FSBO has the lower mean on {{lower_mean:d}}/{{functions:d}} functions; Holm-adjusted rank-sum p < {ALPHA_TEST}: "
        "IT2FSBO better on {wins:d}, SBO better on {losses:d}, no significant difference on the others",
        notes="IT2FSBO must be significantly better on more than half of the functions.",
    )
    base = r.loc[["ga", "pso", "de"], "mean_rank"]
    c2 = Claim(
        "e6-it2fsbo-competitive",
        "Table 3: IT2FSBO is a reliable optimiser, competitive with GA, PSO and DE",
        {**{f"rank_{m}": Measurement(float(v), f"{m} mean Friedman rank") for m, v in r["mean_rank"].items()},
         "median_baseline": Measurement(float(np.median(base)), "the median of GA's, PSO's and DE's mean ranks"),
         "friedman_chi2": Measurement(float(test["chi2"]), "Friedman chi-square"),
         "friedman_p": Measurement(float(test["p"]), "Friedman p"),
         "cd": Measurement(float(test["critical_difference"]), "Nemenyi critical difference of mean ranks")},
        Compare(f"rank_{REFERENCE}", "<=", "median_baseline"),
        f"mean Friedman rank over {n_functions} functions (1 = best): "
        + ", ".join(f"{m} {{rank_{m}:.2f}}" for m in r.index) + "; median baseline rank {median_baseline:.2f}; "
        f"Friedman chi2 = {{friedman_chi2:.3g}}, p = {{friedman_p:.3g}}; Nemenyi critical difference {{cd:.2f}} at {ALPHA_TEST}",
    )
    return [c1, c2]


def median_curve(histories: list[np.ndarray]) -> np.ndarray:
    """Median over runs of the best-so-far per iteration (every run uses the same iteration grid).

    A run that stopped before its budget (scipy's DE stops when its whole population has one cost, e.g. all
    zeros on F6) keeps its final best for the remaining iterations: the best-so-far does not change after
    the last evaluation.
    """
    n = max(h.size for h in histories)
    padded = np.stack([np.concatenate([h, np.full(n - h.size, h[-1])]) for h in histories])
    return np.median(padded, axis=0)


def _record(ctx: RunContext, results, functions, methods, prof: Profile) -> None:
    path = ctx.rrd_path("e6")
    with Recording(path, "e6", seed=ctx.base_seed, properties=ctx.recording_properties) as rec:
        for fn in functions:
            f_min = FUNCTIONS[fn].f_min(prof.dim)
            for m in methods:
                median = median_curve([h for t, _, h, _ in results if t.function == fn and t.method == m])
                iters = np.arange(median.size)
                rec.scalars(f"table3/{fn}/{m}/best", iters, median, timeline="iteration")
                with np.errstate(divide="ignore"):
                    err = np.log10(np.maximum(median - f_min, 0.0))
                rec.scalars(f"table3/{fn}/{m}/log10_error", iters, np.where(np.isfinite(err), err, np.nan),
                            timeline="iteration")
        rec.blueprint(_blueprint(functions, methods))


def _blueprint(functions, methods) -> rrb.Blueprint:
    def grid(leaf, label):
        return rrb.Grid(
            *[rrb.TimeSeriesView(name=f"{fn} {label}", origin=f"table3/{fn}",
                                 contents=[f"/table3/{fn}/{m}/{leaf}" for m in methods]) for fn in functions],
            name=label,
        )

    return rrb.Blueprint(rrb.Tabs(grid("best", "median best"), grid("log10_error", "log10 error")),
                         collapse_panels=True)


# -- contenders (issue 16): same functions, dimension, budget, population and seeds; extra rows, never in the claims


def run_contender_task(task: Task, contender) -> tuple[Task, float, np.ndarray, float, str | None]:
    """One contender run of ``task`` (its ``method`` the contender's name) with the task's seeds, or its error."""
    from ..contenders.optimisers import run_optimiser

    f = FUNCTIONS[task.function]
    opt_seed, noise_seed = run_seeds(task.seed, task.function)
    res, error, seconds = run_optimiser(contender, f.objective(np.random.default_rng(noise_seed)), f.bounds(task.dim),
                                        budget=task.budget, pop_size=task.pop_size, seed=opt_seed)
    if res is None:
        return task, np.nan, np.array([np.nan]), seconds, error
    return task, res.fun, res.history.best, seconds, None


def _run_one_contender(item):
    task, contender = item
    return run_contender_task(task, contender)


def contender_results(ctx: RunContext, functions, prof: Profile, seeds, runs: int) -> dict:
    """``{name: [(task, final, history, seconds, error)]}`` for every optimiser contender (none in a readings study)."""
    contenders = [] if ctx.study else of_kind(ctx.contenders, "optimiser")
    items = [(Task(fn, c.name, r, seeds[r], prof.dim, prof.budget, prof.pop_size), c)
             for c in contenders for fn in functions for r in range(runs)]
    done = list(ctx.progress_bar(map_items(_run_one_contender, items, ctx.jobs), total=len(items), desc="e6 contenders", unit="run"))
    return {c.name: [d for d in done if d[0].method == c.name] for c in contenders}


def contender_tables(t3: pd.DataFrame, ranks: pd.DataFrame, finals: pd.DataFrame, cres: dict, functions, methods):
    """Table 3 and its rank table with the contenders' rows appended (computed among the paper's algorithms and all
    contenders; the paper's rows keep their values among the paper's algorithms), and the contenders' errors."""
    ok = {n: rs for n, rs in cres.items() if not any(r[4] for r in rs)}
    errors = {n: next(r[4] for r in rs if r[4]) for n, rs in cres.items() if n not in ok}
    if ok:
        more = pd.DataFrame([{"function": t.function, "method": t.method, "run": t.run, "final": v}
                             for rs in ok.values() for t, v, _, _, _ in rs])
        every, names = list(methods) + list(ok), list(ok)
        t3_all = summary_table(pd.concat([finals, more], ignore_index=True), functions, every)
        t3 = pd.concat([t3, t3_all[t3_all.algorithm.isin(list(ok))]], ignore_index=True)
        ranks = pd.concat([ranks, rank_table(t3_all, every).query("algorithm in @names")], ignore_index=True)
    if errors:
        t3 = pd.concat([t3, pd.DataFrame([{"function": "-", "algorithm": n, "contender status": e} for n, e in errors.items()])],
                       ignore_index=True)
    if cres:
        t3["contender status"] = [("ran" if a in ok else errors.get(a, "")) if a in cres else "" for a in t3.algorithm]
    return t3, ranks, ok, errors


def e6_contender_findings(finals: pd.DataFrame, ok: dict, errors: dict, functions, methods) -> list:
    """Per function, each contender's final best values against IT2FSBO's (Mann-Whitney, as Table 3), and the
    Friedman mean ranks of the means over the functions with every paper algorithm."""
    from ..contenders.report import Finding, fmt, friedman_text, status_findings
    from .. import stats

    out = []
    for name, rs in ok.items():
        means = {m: [] for m in [*methods, name]}
        better = worse = 0
        for fn in functions:
            ref = finals.loc[(finals.function == fn) & (finals.method == REFERENCE), "final"].to_numpy()
            v = np.array([val for t, val, _, _, _ in rs if t.function == fn])
            r = stats.mann_whitney(v, ref) if np.ptp(np.concatenate([v, ref])) > 0 else None
            p = np.nan if r is None else r.pvalue
            verdict = "no significant difference"
            if np.isfinite(p) and p < ALPHA_TEST:
                verdict = "better" if np.mean(v) < np.mean(ref) else "worse"
                better, worse = better + (verdict == "better"), worse + (verdict == "worse")
            out.append(Finding("e6", "e6-it2fsbo-beats-sbo", name, REFERENCE, f"final best on {fn} ({v.size} runs)", fmt(np.mean(v)),
                               fmt(np.mean(ref)), f"Mann-Whitney U (rank-sum), two-sided p = {fmt(p)}", verdict))
            for m in methods:
                means[m].append(finals.loc[(finals.function == fn) & (finals.method == m), "final"].mean())
            means[name].append(np.mean(v))
        out.append(Finding("e6", "e6-it2fsbo-beats-sbo", name, REFERENCE, f"functions where the contender is better / worse "
                           f"(p < {ALPHA_TEST})", f"{better} / {worse}", f"of {len(functions)}", "count", "summary"))
        out.append(Finding("e6", "e6-it2fsbo-competitive", name, ", ".join(methods), "mean of the final best per function", "-", "-",
                           friedman_text(means), "ranks"))
    out += status_findings("e6", "e6-it2fsbo-beats-sbo", errors)
    return out


@experiment("e6", title="benchmark functions: SBO vs IT2FSBO vs GA/PSO/DE", reproduces="Tables 2-3")
def run(ctx: RunContext) -> ExperimentResult:
    prof = PROFILES[ctx.profile]
    functions, methods = prof.functions, METHODS
    runs = {m: (ctx.seeds if ctx.seeds is not None else prof.runs[m]) for m in methods}
    seeds = ctx.seed_list(max(runs.values()))
    # Heaviest tasks first keeps both workers busy to the end.
    tasks = [
        Task(fn, m, r, seeds[r], prof.dim, prof.budget, prof.pop_size, reading_options(ctx, m))
        for m in ("ga", "pso", "de", "it2fsbo", "sbo") for fn in functions for r in range(runs[m])
    ]
    results = _run_all(tasks, ctx)
    finals = pd.DataFrame([{"function": t.function, "method": t.method, "run": t.run, "final": v}
                           for t, v, _, _ in results])

    t3 = summary_table(finals, functions, methods)
    ranks = rank_table(t3, methods)
    friedman = friedman_table(t3, methods)
    claims_ = claims(t3, ranks, len(functions), friedman)  # the paper's algorithms only: contenders never enter a claim
    cres = contender_results(ctx, functions, prof, seeds, max(runs.values()))
    findings, shown = [], methods  # shown: the recording's and figure's algorithms
    if cres:
        t3, ranks, ok, errors = contender_tables(t3, ranks, finals, cres, functions, methods)
        findings = e6_contender_findings(finals, ok, errors, functions, methods)
        results = results + [r[:4] for rs in ok.values() for r in rs]
        shown = tuple(methods) + tuple(ok)
    library = ctx.reading.overrides("baselines").get("library")  # None: each method's default library
    versions = "; ".join(f"{m} = {implementation(m, library if m in LIBRARY_METHODS else None)}" for m in methods)
    settings = (
        f"{len(functions)} functions, dimension {prof.dim}, population {prof.pop_size}, {prof.budget:,} "
        f"function evaluations per run (enforced by a counter around the objective, D20), runs per algorithm: "
        + ", ".join(f"{m} {runs[m]}" for m in methods) + "."
    )
    notes = (
        f"{settings} Implementations (library, version, class, call mode, settings): {versions}. SBO: alpha = 0.94, "
        f"mutation p = 0.05 per coordinate, sigma = 0.02 (Bmax - Bmin); IT2FSBO: alpha per bird from the D18 fuzzy "
        f"system, gamma = 1. DE's population is set by `init` (uniform). std uses ddof = 1; p_vs_it2fsbo = two-sided "
        f"Mann-Whitney U (Wilcoxon rank-sum) against IT2FSBO, tie-corrected (scipy.stats.mannwhitneyu: exact without "
        f"ties, else normal approximation); p_holm_vs_it2fsbo = Holm-adjusted over the function's "
        f"{len(methods) - 1} comparisons with IT2FSBO (D29); rank = rank of the mean among the algorithms on that function "
        f"(1 = lowest). A run stops early only if the library stops by itself (scipy's DE when its whole "
        f"population has one cost, e.g. on F6). "
        + ("" if ctx.seeds is None else f"Runs set by --seeds {ctx.seeds} for every algorithm.")
    )
    if cres:
        notes += (f" Contender rows (issue 16: {', '.join(cres)}): the same functions, budget (the same counter), population "
                  f"and seeds; their p, Holm p and rank are among the paper's algorithms and the contenders (the Holm family "
                  f"of a function then has {len(methods) - 1} + {len(cres)} comparisons), the paper's rows' among the paper's "
                  f"algorithms only; table3_friedman_test is the paper's algorithms'.")
    tables = [
        Table("table2_benchmark_functions", "Table 2: benchmark functions (Yao, Liu & Lin 1999; SPEC D19)",
              table2(prof.dim), notes=f"Dimension {prof.dim} in the {ctx.profile} profile; F7's noise is one "
              "U[0, 1) draw per evaluation from a seeded generator."),
        Table("table3_benchmark_results", "Table 3: final best value of IT2FSBO, SBO, GA, PSO and DE", t3, notes=notes),
        Table("table3_friedman_ranks", "Table 3 (summary): mean Friedman rank, Nemenyi post-hoc and rank-sum "
              "wins/losses of IT2FSBO", ranks,
              notes=f"{settings} mean_rank: rank of the mean on each function averaged over the functions "
              f"(1 = best); nemenyi_p_vs_it2fsbo: Nemenyi post-hoc after the Friedman test (scikit-posthocs), "
              f"two algorithms differ when their mean ranks differ by more than the critical difference "
              f"(table3_friedman_test); wins/losses: functions with Holm-adjusted rank-sum p < {ALPHA_TEST} (D29)."),
        Table("table3_friedman_test", "Table 3 (summary): Friedman test over the functions", friedman,
              notes=f"{settings} Friedman chi-square (scipy.stats.friedmanchisquare) of the algorithms' mean final "
              f"best, blocks = functions; critical_difference = Nemenyi's critical difference of mean ranks at "
              f"alpha (Demšar 2006; D29)."),
    ]
    _record(ctx, results, functions, shown, prof)
    from ..figures import benchmark_convergence

    curves = {(fn, m): [h for t, _, h, _ in results if t.function == fn and t.method == m] for fn in functions for m in shown}
    figures = {} if ctx.study else {"e6_table3_convergence": benchmark_convergence(curves, {fn: FUNCTIONS[fn].f_min(prof.dim) for fn in functions})}
    return ExperimentResult(tables=tables, claims=claims_, recordings=[ctx.rrd_path("e6")], seeds=seeds, figures=figures,
                            contenders=findings)
