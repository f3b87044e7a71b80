"""The readings study: every claim of the paper re-judged under every reading that can affect it (SPEC §7).

Plan (:func:`study_plan`): each non-literal option of each axis of :mod:`fdd_ftc.readings`, one axis at a
time from the literal reading, on the experiments that axis affects; plus the cross product guard × Q̂
shape × b for E1-E3 (the combinations not already tried one at a time); plus E5 with a *working estimator*
(below). Each (reading, experiment) pair runs the experiment's own ``run`` with that reading, the profile's
seeds and ``study=True``: recorded runs are shared between readings (the filters differ, the data do not),
E6's optimisation runs are shared where a reading does not change them, and work that feeds no claim is
skipped. Every cell is therefore the same verdict ``fdd-ftc reproduce ID --reading R`` gives (a test
checks one).

Outputs:

- ``claims_matrix``: one row per (claim, reading): verdict and the deciding comparison with its numbers
  (:func:`fdd_ftc.claims.deciding`);
- ``claims_grid``: claims × readings at a glance (✔ reproduced, ✘ not reproduced, ? not judged; the
  cross product summarised as counts);
- ``claims_robustness``: per claim, **robust** (the literal verdict under every reading tried) or
  **reading-dependent** (which readings flip it, and to what);
- ``e5_working_estimator``: the rule's choice and what the loop achieves under it.

E5's working estimator: a rule fixed before any claim is judged picks, among the literal and the
one-axis filter readings, the one whose A-AEKF has the lowest mean θ̇ RMSE on fault-free closed-loop runs
of E5's scenario with seeds disjoint from E5's (``2000 + base seed + i``); E5 is then judged under that
reading with thresholds calibrated on fault-free runs (D12). E8 (the same pipeline on the UR5) is judged under
that reading too (its thresholds are D12's in every reading). The claims' own data never choose a reading.
"""

from __future__ import annotations

import sys
import tempfile
import time
from dataclasses import replace

import numpy as np
import pandas as pd

from ..claims import NOT_JUDGED, NOT_REPRODUCED, REPRODUCED, deciding
from ..readings import AXIS_BY_NAME, LITERAL, Reading, filter_cross_product, one_at_a_time
from ..reports import Table
from .registry import ExperimentResult, RunContext, experiment, get_experiment

SYMBOL = {REPRODUCED: "✔", NOT_REPRODUCED: "✘", NOT_JUDGED: "?"}
CROSS_EXPERIMENTS = ("e1", "e2", "e3")
WORKING = "working estimator"  # the column of E5 under the rule-chosen reading
WORKING_SEEDS = {"quick": 2, "paper": 4}  # fault-free selection runs (seeds 2000 + base + i)
# judged under the working estimator besides the literal reading: E5, and E8 (the same pipeline on the UR5,
# issue 13; the reading is E5's rule's choice, not one picked on the UR5)
WORKING_EXPERIMENTS = ("e5", "e8")


def study_plan() -> list[tuple[Reading, str, tuple[str, ...]]]:
    """``[(reading, kind, experiments)]``: one axis at a time, then the guard × Q̂ × b cross product."""
    plan, seen = [], set()
    for r in one_at_a_time():
        axis = AXIS_BY_NAME[r.choices[0][0]]
        plan.append((r, "one axis", tuple(axis.affects)))
        seen.add(r)
    for r in filter_cross_product():
        if not r.literal and r not in seen:
            plan.append((r, "guard × Q̂ × b", CROSS_EXPERIMENTS))
            seen.add(r)
    return plan


def _claims(ctx: RunContext, eid: str, reading: Reading, tmp: str) -> list:
    sub = replace(ctx, reading=reading, out_dir=tmp, study=True, progress=False)
    result = get_experiment(eid).run(sub)
    ctx.produced.setdefault("study_seeds", set()).update(result.seeds)
    return result.claims


# experiments whose cells run in this process: they spread their own work over ctx.jobs (E6's optimisation
# runs, E7's tuning runs) and reuse what this invocation already computed (ctx.produced["e6_runs"])
IN_PROCESS = ("e6", "e7")
_WORKER: dict = {}  # per worker process: the study's shared records and a scratch folder, across its cells


def _judge_all(ctx: RunContext, work, tmp: str) -> tuple[list[list], list[float]]:
    """The claims of every (reading, kind, experiment) of ``work``, in order, and the wall seconds each cell took.
    Cells of E1-E5 go to ``ctx.jobs`` worker processes (or the Dask cluster of ``--scheduler``) through
    :func:`_cell_worker`: each is a pure function of its inputs (profile, seeds, reading, the tuned gains), so where
    it runs changes no number (its seconds are those of its worker, the cells running ``ctx.jobs`` at a time).
    E6/E7 cells run here (module constant ``IN_PROCESS``)."""
    from ..parallel import map_items

    fields = dict(profile=ctx.profile, seeds=ctx.seeds, base_seed=ctx.base_seed, gains=ctx.gains)
    handed = {"tuned_gains": ctx.produced.get("tuned_gains")}  # E4/E5 use the gains of this invocation's tuning
    remote = [i for i, (_, _, eid) in enumerate(work) if eid not in IN_PROCESS]
    out: list = [None] * len(work)
    seconds = [0.0] * len(work)
    tasks = [(work[i][2], work[i][0].label, fields, handed) for i in remote]
    bar = dict(total=len(work), desc="readings study (reading, experiment)", unit="run")
    with ctx.progress_bar(**bar) as progress:
        for i, (claims, seeds, took) in zip(remote, map_items(_cell_worker, tasks, ctx.jobs)):
            out[i], seconds[i] = claims, took
            ctx.produced.setdefault("study_seeds", set()).update(seeds)
            progress.update(1)
        for i, (r, _, eid) in enumerate(work):
            if out[i] is None:
                start = time.perf_counter()
                out[i] = _claims(ctx, eid, r, tmp)
                seconds[i] = time.perf_counter() - start
                progress.update(1)
    return out, seconds


def _cell_worker(task) -> tuple[list, list, float]:
    """One study cell in a worker: ``(claims, seeds, wall seconds)`` of experiment ``eid`` under ``reading``."""
    start = time.perf_counter()
    eid, reading, fields, handed = task
    produced = _WORKER.setdefault(("produced", tuple(sorted(fields.items()))), {})
    for key, value in handed.items():
        if value is not None:
            produced.setdefault(key, value)
    if "tmp" not in _WORKER:
        _WORKER["tmp"] = tempfile.TemporaryDirectory(prefix="fdd-ftc-readings-worker-")
    ctx = RunContext(**fields, reading=reading, out_dir=_WORKER["tmp"].name, study=True, jobs=1, produced=produced,
                     contenders=())  # a study judges the paper's methods only (issue 16)
    result = get_experiment(eid).run(ctx)
    return result.claims, list(result.seeds), time.perf_counter() - start


def literal_claims(ctx: RunContext, eid: str, tmp: str) -> list:
    """The literal claims of ``eid``: those this invocation already judged, else judged here."""
    done = ctx.produced.get("claims", {}).get(eid)
    return list(done) if done is not None else _claims(ctx, eid, LITERAL, tmp)


def working_reading(ctx: RunContext) -> tuple[Reading, pd.DataFrame]:
    """The rule of the module docstring: the filter reading with the lowest fault-free θ̇ RMSE of the A-AEKF."""
    from ..estimation.evaluation import record_runs, rmse
    from ..estimation.run import run_filter
    from .common import E5_FILTER, E5_PROFILES, e5_filter_settings, e5_scenario

    prof = E5_PROFILES[ctx.profile]
    seeds = [2000 + ctx.base_seed + i for i in range(WORKING_SEEDS[ctx.profile])]
    sc = e5_scenario(prof["horizon"], (), seeds)
    sim = record_runs(sc, cache=ctx.records)
    after = sim.t >= prof["transient"]
    candidates = [LITERAL] + [r for r in one_at_a_time("e5") if AXIS_BY_NAME[r.choices[0][0]].target == "filter"]
    rows = []
    for r in candidates:
        with np.errstate(all="ignore"):
            res = run_filter(E5_FILTER, sim.u_applied, sim.y, t=sim.t, **e5_filter_settings(sc, r.overrides("filter")))
            err = rmse(res.states[..., 2:4] - sim.x[..., 2:4], after)  # (B, 2) θ̇ RMSE after the start-up
        value = float(np.mean(err)) if np.all(np.isfinite(err)) else np.inf  # a diverged filter is never chosen
        rows.append({"reading": r.label, "fault-free θ̇ RMSE [rad/s]": value, "runs": len(seeds)})
    frame = pd.DataFrame(rows)
    best = int(np.argmin(frame["fault-free θ̇ RMSE [rad/s]"].to_numpy()))
    frame["chosen"] = [i == best for i in range(len(rows))]
    chosen = candidates[best]
    return Reading(chosen.choices + (("thresholds", "calibrated"),)), frame


def _cell(claim, reading_label: str, kind: str, eid: str, literal_verdict: str) -> dict:
    return {"claim": claim.id, "experiment": eid, "reading": reading_label, "kind": kind, "verdict": claim.verdict,
            "flips": claim.verdict != literal_verdict, "deciding": deciding(claim.criterion, claim.measurements)}


def robustness(cells: pd.DataFrame, statements: dict) -> pd.DataFrame:
    rows = []
    for cid, g in cells.groupby("claim", sort=False):
        lit = g.loc[g.kind == "literal", "verdict"].iloc[0]
        others = g[g.kind != "literal"]
        flips = others[others.flips]
        counts = others.verdict.value_counts()
        rows.append({
            "claim": cid, "statement": statements[cid], "literal verdict": lit, "readings tried": len(others),
            "reproduced": int(counts.get(REPRODUCED, 0)), "not reproduced": int(counts.get(NOT_REPRODUCED, 0)),
            "not judged": int(counts.get(NOT_JUDGED, 0)),
            "status": "robust" if flips.empty else "reading-dependent",
            "flipped by": "; ".join(f"{r} → {v}" for r, v in zip(flips.reading, flips.verdict)) if len(flips) <= 8 else
            "; ".join(f"{r} → {v}" for r, v in zip(flips.reading[:8], flips.verdict[:8])) + f"; … {len(flips) - 8} more (claims_matrix)",
        })
    return pd.DataFrame(rows)


def verdict_frame(cells: pd.DataFrame) -> pd.DataFrame:
    """Claims x readings verdicts (NaN where a reading was not run) for the matrix figure: the literal reading,
    each one-axis reading and the working estimator (the cross product is in the tables)."""
    keep = cells[cells.kind != "guard × Q̂ × b"]
    cols = list(dict.fromkeys(keep.reading))
    return keep.pivot(index="claim", columns="reading", values="verdict").reindex(
        index=list(dict.fromkeys(keep.claim)), columns=cols)


def grid(cells: pd.DataFrame) -> pd.DataFrame:
    """Claims × readings symbols: literal, each one-axis reading, the working estimator, cross-product counts."""
    cols = ["literal"] + list(dict.fromkeys(cells.loc[cells.kind == "one axis", "reading"])) + [WORKING]
    rows = []
    for cid, g in cells.groupby("claim", sort=False):
        by = dict(zip(g.reading, g.verdict))
        row = {"claim": cid, **{c: SYMBOL[by[c]] if c in by else "" for c in cols}}
        cross = g[g.kind == "guard × Q̂ × b"].verdict.value_counts()
        row["guard × Q̂ × b"] = " ".join(f"{SYMBOL[v]}{int(cross[v])}" for v in (REPRODUCED, NOT_REPRODUCED, NOT_JUDGED) if v in cross)
        rows.append(row)
    return pd.DataFrame(rows)


@experiment("readings", title="readings study: every claim under every reading of the paper's ambiguities",
            reproduces="SPEC §7 (the claims × readings matrix)")
def run(ctx: RunContext) -> ExperimentResult:
    if not ctx.reading.literal:
        from ..errors import ConfigError

        raise ConfigError("--reading", ctx.reading.label, "the readings study tries every reading itself; run it without --reading")
    plan = study_plan()
    experiments = sorted({e for _, _, es in plan for e in es} | set(WORKING_EXPERIMENTS))
    cells, statements = [], {}
    with tempfile.TemporaryDirectory(prefix="fdd-ftc-readings-") as tmp:
        literal, parts = {}, {}
        start = time.perf_counter()
        for eid in ctx.progress_bar(experiments, desc="readings study: literal claims", unit="experiment"):
            literal[eid] = {c.id: c for c in literal_claims(ctx, eid, tmp)}
            for c in literal[eid].values():
                statements[c.id] = c.statement
                cells.append(_cell(c, "literal", "literal", eid, c.verdict))
        parts["literal claims (not run again when this invocation judged them)"] = time.perf_counter() - start
        work = [(r, kind, eid) for r, kind, es in plan for eid in es]
        judged, seconds = _judge_all(ctx, work, tmp)
        for (r, kind, eid), claims in zip(work, judged):
            for c in claims:
                cells.append(_cell(c, r.label, kind, eid, literal[eid][c.id].verdict))
        for eid in sorted({e for _, _, e in work}):
            took = [s for (_, _, e), s in zip(work, seconds) if e == eid]
            where = "in process" if eid in IN_PROCESS else f"in {ctx.jobs} worker(s)"
            parts[f"{eid}: {len(took)} cells, {where}"] = sum(took)
        start = time.perf_counter()
        chosen, selection = working_reading(ctx)
        print(f"readings study: working estimator for E5 = {chosen.label}", file=sys.stderr)
        for eid in WORKING_EXPERIMENTS:
            for c in _claims(ctx, eid, chosen, tmp):
                cells.append({**_cell(c, WORKING, "working estimator", eid, literal[eid][c.id].verdict), "reading": WORKING})
                cells[-1]["deciding"] = f"[{chosen.label}] " + cells[-1]["deciding"]
        parts["working estimator: selection runs, then " + " and ".join(WORKING_EXPERIMENTS) + " under it"] = time.perf_counter() - start
    frame = pd.DataFrame(cells)
    summary = robustness(frame, statements)
    n_rob = int((summary.status == "robust").sum())
    head = f"{n_rob} of {len(summary)} claims robust (the literal verdict under every reading tried), {len(summary) - n_rob} reading-dependent."
    tables = [
        Table("claims_robustness", "Readings study: which verdicts survive other readings of the paper", summary,
              notes=head + " Readings: one axis at a time from the literal reading on the experiments the axis affects, "
              "the guard × Q̂ shape × b cross product on E1-E3, and E5 and E8 with the working estimator (fdd_ftc.experiments."
              "readings_study). No reading is chosen by the verdict it gives."),
        Table("claims_grid", "Readings study: claims × readings (✔ reproduced, ✘ not reproduced, ? not judged)", grid(frame),
              notes="Columns: the literal reading, each one-axis reading (`fdd-ftc readings` lists them), the working "
              "estimator of E5 (claims_robustness notes), and the counts over the guard × Q̂ × b cross product for E1-E3. "
              "An empty cell: the reading cannot affect that claim's experiment, so it was not run."),
        Table("claims_matrix", "Readings study: every claim under every reading, with the deciding comparison", frame,
              notes="One row per (claim, reading). 'deciding': the comparison of the criterion that decides the verdict, "
              "with its numbers (fdd_ftc.claims.deciding). 'flips': the verdict differs from the literal one."),
        Table("e5_working_estimator", "Readings study: the working estimator chosen for E5 by a rule fixed in advance", selection,
              notes=f"Rule: the lowest mean θ̇ RMSE of the A-AEKF after the start-up on fault-free E5 runs with seeds "
              f"2000 + base seed + i (disjoint from E5's); E5 and E8 then run under the chosen reading ({chosen.label}) with "
              "thresholds calibrated on fault-free runs (D12). Its verdicts are the 'working estimator' column of claims_grid."),
    ]
    seeds = sorted(ctx.produced.get("study_seeds", set()))  # every seed a sub-run used (literal runs of this invocation
    # included: same profile, same base seed)
    from ..figures import claims_matrix

    figures = {"readings_claims_matrix": claims_matrix(verdict_frame(frame), title=(
        f"Claims x readings: {head} Columns: the literal reading, each reading of one ambiguous point, and E5 and E8 with "
        "the working estimator; blank: the reading cannot affect that claim's experiment."))}
    return ExperimentResult(tables=tables, claims=[], recordings=[], seeds=seeds, figures=figures, parts=parts,
                            inputs={"readings": f"{len(plan)} readings (one axis at a time, guard × Q̂ × b) + E5's working estimator"})
