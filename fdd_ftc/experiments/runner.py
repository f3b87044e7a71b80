"""Run a registered experiment and write what it reports, all or nothing.

The experiment computes everything first; only then are its tables, claims and figures written, each
atomically, so a failure or an interrupt never leaves a half-written report. Figures go to
``<out>/figures/<name>.png`` (`fdd_ftc.figures.save_figure`: deterministic bytes, <= 300 kB).
"""

from __future__ import annotations

import time
from pathlib import Path

from ..reports import Provenance, check_output_folder, write_claims, write_table
from .registry import ExperimentResult, RunContext, all_experiments, get_experiment


def run_experiment(eid: str, ctx: RunContext) -> tuple[ExperimentResult, list[Path], float]:
    """Run experiment ``eid``; return its result, the files written and the wall time in seconds."""
    exp = get_experiment(eid)
    check_output_folder(ctx.out_dir)  # files read back later (claims, timings) fail now, not after the computing
    start = time.perf_counter()
    result = exp.run(ctx)
    elapsed = time.perf_counter() - start
    ctx.produced.setdefault("claims", {})[eid] = list(result.claims)  # the readings study's literal column
    prov = Provenance.collect(eid, ctx.profile, result.seeds, result.inputs, reading=ctx.reading.label)
    written: list[Path] = []
    for table in result.tables:
        written += write_table(table, ctx.out_dir, prov)
    if result.claims:
        written += write_claims(eid, result.claims, ctx.out_dir, prov, known={e.id for e in all_experiments()})
    written += write_figures(result.figures, ctx.out_dir)
    if ctx.contenders or result.contenders or (ctx.out_dir / "contenders" / f"{eid}.json").exists():
        from dataclasses import asdict

        from ..contenders.report import store

        written += store(ctx.out_dir, eid, result.contenders, asdict(prov))  # tables/contenders.md (issue 16)
    return result, written + list(result.recordings), elapsed


def write_figures(figures: dict, out_dir: Path) -> list[Path]:
    """Save ``{name: Figure}`` as ``<out_dir>/figures/<name>.png``, in name order; return the paths."""
    if not figures:
        return []
    from ..figures import save_figure

    return [save_figure(figures[name], Path(out_dir) / "figures" / f"{name}.png") for name in sorted(figures)]
