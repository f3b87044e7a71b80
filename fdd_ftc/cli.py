"""``fdd-ftc``: list, reproduce and simulate.

    fdd-ftc list
    fdd-ftc reproduce e1|...|all [--profile quick|paper] [--seeds N] [--seed S] [--out DIR] [--jobs N]
                     [--scheduler local:N|tcp://HOST:PORT]
    fdd-ftc simulate SCENARIO.toml --out FILE.rrd [--seeds N]

Bad input (unknown experiment, invalid scenario, unreadable file) gives one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .errors import ConfigError, UnknownExperimentError

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2 (argparse's own convention, without the usage dump)
        raise _UsageError(message)


class _UsageError(Exception):
    pass


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} must be >= 1")
    return value


def _non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value} must be >= 0")
    return value


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="fdd-ftc", description="Reproduce the active FTC paper's experiments.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sub.add_parser("list", help="list the experiments, one a line, id first")
    sub.add_parser("readings", help="list the readings of the paper's ambiguities: axes and options")

    r = sub.add_parser("reproduce", help="run experiments and write tables, claims and recordings")
    r.add_argument("experiment", help="an experiment id (see `fdd-ftc list`) or 'all'")
    r.add_argument("--profile", choices=("quick", "paper"), default="paper", help="quick: short runs; paper: the paper's settings")
    r.add_argument("--seeds", type=_positive_int, default=None, help="number of Monte Carlo seeds/runs (default: the profile's)")
    r.add_argument("--seed", type=_non_negative_int, default=0, help="first seed (default 0)")
    r.add_argument("--out", type=Path, default=None,
                   help="output folder (default: reports/ for the paper profile, reports/<profile>/ otherwise, so a "
                        "short run never overwrites the committed paper results)")
    r.add_argument("--jobs", type=_positive_int, default=1, help="local worker processes, at most the number of cores "
                                                                 "(results do not depend on it)")
    r.add_argument("--scheduler", default=os.environ.get("FDD_FTC_SCHEDULER") or None,
                   help="run the tasks on Dask instead of --jobs local processes: local:N starts N local Dask workers, "
                        "tcp://HOST:PORT uses a running Dask scheduler (default: $FDD_FTC_SCHEDULER; results do not "
                        "depend on it; needs fdd-ftc[dask])")
    r.add_argument("--reading", default=None, metavar="AXIS=OPTION[,...]",
                   help="run under another reading of the paper's ambiguities (fdd_ftc.readings; `fdd-ftc readings` lists "
                        "them); default: the literal reading")
    r.add_argument("--gains", type=Path, default=None,
                   help="NTSC gains for e4/e5 from this file (as e7 writes tuned_gains.json); default: the gains e7 "
                        "tunes in this invocation (run first when not asked for)")
    r.add_argument("--no-progress", action="store_true", help="no progress bars on stderr")

    s = sub.add_parser("simulate", help="simulate a scenario file (computed torque on the true state) to an .rrd")
    s.add_argument("scenario", type=Path, help="scenario TOML file")
    s.add_argument("--out", type=Path, required=True, help="the .rrd file to write")
    s.add_argument("--seeds", type=_positive_int, default=None, help="simulate the first N of the scenario's seeds")
    s.add_argument("--no-progress", action="store_true")
    return p


def default_out(profile: str, out: Path | None, reading: str | None = None) -> Path:
    """``--out`` if given; else ``reports`` for the paper profile and ``reports/<profile>`` for the others; a
    non-literal reading writes ``reports/readings/<profile>/<reading>`` (never over the literal reports)."""
    if out is not None:
        return out
    from .readings import Reading

    r = Reading.parse(reading)
    if not r.literal:
        return Path("reports") / "readings" / profile / r.label.replace("=", "-").replace(",", "+")
    return Path("reports") if profile == "paper" else Path("reports") / profile


def _cmd_readings() -> int:
    from .readings import AXES

    for ax in AXES:
        print(f"{ax.name}\t{ax.question} (affects {', '.join(ax.affects)})")
        for o in ax.options:
            print(f"  {ax.name}={o.name}{'  [literal]' if o.literal else ''}\t{o.source}")
    return 0


def _cmd_list() -> int:
    from .experiments import all_experiments

    for exp in all_experiments():
        print(f"{exp.id}\t{exp.reproduces}\t{exp.title}")
    return 0


def _cmd_reproduce(args) -> int:
    from .experiments import RunContext, get_experiment, run_experiment
    from .experiments.registry import run_order
    from .parallel import cap_jobs, scheduler
    from .reports import check_output_folder, record_timing

    ids = [e.id for e in run_order()] if args.experiment == "all" else [get_experiment(args.experiment).id]
    ctx = RunContext(
        profile=args.profile, seeds=args.seeds, base_seed=args.seed, out_dir=default_out(args.profile, args.out, args.reading),
        jobs=cap_jobs(args.jobs),
        progress=not args.no_progress, gains=args.gains, reading=args.reading or "", scheduler=args.scheduler,
    )
    if args.experiment == "all" and not ctx.reading.literal:
        ids = [i for i in ids if i != "readings"]  # the study tries every reading itself, from the literal one
    check_output_folder(ctx.out_dir)  # files a run reads back are validated before anything starts
    if ctx.gains is not None:
        from .experiments.common import load_tuned_gains

        load_tuned_gains(ctx.gains)
    with scheduler(ctx.scheduler, progress=ctx.progress):  # one backend (and one Dask cluster) for every experiment
        for eid in ids:
            print(f"[{eid}] running ({ctx.profile} profile)...", file=sys.stderr, flush=True)
            _, written, elapsed = run_experiment(eid, ctx)
            record_timing(ctx.out_dir, ctx.profile, eid, elapsed, ctx.jobs)
            print(f"[{eid}] done in {elapsed:.1f} s", file=sys.stderr, flush=True)
            for path in written:
                print(path)
    return 0


def _cmd_simulate(args) -> int:
    from .control import ComputedTorque
    from .loop import simulate
    from .recording import Recording
    from .scenario import Scenario
    from .sim_views import log_simulation, simulation_blueprint

    scenario = Scenario.from_toml(args.scenario)
    seeds = scenario.seeds if args.seeds is None else scenario.seeds[: args.seeds]
    result = simulate(scenario, ComputedTorque(scenario.arm), seeds=seeds, progress=not args.no_progress)
    with Recording(args.out, f"simulate-{scenario.name}", seed=seeds[0]) as rec:
        log_simulation(rec, result, "computed_torque", run=0)
        rec.blueprint(simulation_blueprint("computed_torque"))
    _warn_diverged(result)
    print(args.out)
    return 0


MAX_DIVERGENCE_LINES = 5  # more diverged runs than this: one summary line


def _warn_diverged(result) -> None:
    """One warning line on stderr per diverged run, or one summary line when there are many."""
    from .sim_views import divergence_text

    runs = [int(i) for i in result.diverged.nonzero()[0]]
    if len(runs) > MAX_DIVERGENCE_LINES:
        first = min(runs, key=lambda i: result.diverged_at[i])
        print(f"fdd-ftc: warning: {len(runs)} of {len(result.seeds)} runs diverged (first: seed {result.seeds[first]} at "
              f"t = {result.diverged_at[first]:g} s); their samples after that are NaN", file=sys.stderr)
        return
    for i in runs:
        print(f"fdd-ftc: warning: {divergence_text(result, i)}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("RERUN_ANALYTICS", "0")  # no network at run time
    try:
        args = build_parser().parse_args(argv)
        if args.command == "list":
            return _cmd_list()
        if args.command == "readings":
            return _cmd_readings()
        if args.command == "reproduce":
            return _cmd_reproduce(args)
        return _cmd_simulate(args)
    except (_UsageError, ConfigError, UnknownExperimentError) as exc:
        print(f"fdd-ftc: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("fdd-ftc: interrupted; no partial table or recording was left in place", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
