"""``fdd-ftc``: list, reproduce and simulate (also ``python -m fdd_ftc``).

    fdd-ftc list
    fdd-ftc readings
    fdd-ftc reproduce ID [ID ...] | all [--profile quick|paper] [--seeds N] [--seed S] [--out DIR] [--jobs N]
                      [--reading AXIS=OPTION,...] [--gains FILE] [--scheduler local:N|tcp://HOST:PORT]
    fdd-ftc simulate SCENARIO.toml --out FILE.rrd [--seeds N]
    fdd-ftc --version

Conventions:

- every bad input (unknown experiment, invalid scenario, unreadable file, unusable ``--out``, a size that
  would not fit in memory) is refused before any work, with one line on stderr, and exit code 2;
- a failure of the machine (out of memory, a disk that fills up) is one line on stderr and exit code 1;
- Ctrl-C (SIGINT) or SIGTERM at any moment: one line on stderr and exit code 130 (SIGTERM is handled like
  SIGINT, as the brief asks, rather than the shell's 143); finished files are complete (atomic writes),
  nothing partial is left in place, and temporary files of killed runs are removed by the next run;
- ``reproduce`` runs several experiments in the registry's run order and ends with a summary on stderr
  (claims reproduced / not reproduced / not judged per experiment, runs diverged, where the files are);
  the files written are listed on stdout, one a line.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

from .errors import ConfigError, UnknownExperimentError

# the shortest run any experiment makes per seed (E7's quick profile: 1 s at Te = 1 ms): the floor of the
# memory check of --seeds, which cannot know each experiment's horizon (each simulation checks its own arrays)
MIN_RUN_SAMPLES = 1001
EXIT_FAILURE = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130  # 128 + SIGINT, the shell's code for Ctrl-C
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, what a tool killed by a closed pipe reports
_SIGNALS = ("SIGINT", "SIGTERM")


class _UsageError(Exception):
    pass


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM, raised in the main thread so that every ``finally`` and context manager runs."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signame = signal.Signals(signum).name


_pending: list[int] = []  # signals received; kept because a raise inside a callback can be swallowed


def _raise_interrupted(signum, frame):
    _pending.append(signum)
    raise Interrupted(signum)


def _check_interrupted() -> None:
    """Raise again an interrupt that arrived while Python ran a callback that swallows exceptions (a garbage
    collector callback of dask.distributed prints "Exception ignored"): an interrupted run never exits 0."""
    if _pending:
        raise Interrupted(_pending[0])


_reported = False  # the one line about an interrupt has been printed


def _interrupt_line(signame: str) -> str:
    return f"fdd-ftc: interrupted ({signame}); finished files are complete, nothing partial was left in place\n"


def _exit_quietly(signum, frame):
    """A signal while shutting down (after the work, or after the first interrupt): no traceback, exit 130."""
    if not _reported:
        os.write(2, _interrupt_line(signal.Signals(signum).name).encode())
    os._exit(EXIT_INTERRUPTED)


def _install(handler) -> dict:
    """Set ``handler`` for SIGINT and SIGTERM (main thread only); return the previous handlers."""
    previous = {}
    for name in _SIGNALS:
        sig = getattr(signal, name, None)
        if sig is not None:
            try:
                previous[sig] = signal.signal(sig, handler)
            except ValueError:  # not the main thread: leave the handlers alone
                pass
    return previous


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2 (argparse's own convention, without the usage dump)
        raise _UsageError(message)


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
    from . import __version__

    p = _Parser(prog="fdd-ftc", description="Reproduce the active FTC paper's experiments.")
    p.add_argument("--version", action="version", version=f"fdd-ftc {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sub.add_parser("list", help="list the experiments, one a line, id first")
    sub.add_parser("readings", help="list the readings of the paper's ambiguities: axes and options")

    r = sub.add_parser("reproduce", help="run experiments and write tables, claims and recordings")
    r.add_argument("experiment", nargs="+", help="experiment ids (see `fdd-ftc list`) or 'all'; run in the registry's order")
    r.add_argument("--profile", choices=("quick", "paper", "contenders"), default="paper",
                   help="quick: short runs; paper: the paper's settings; contenders: the paper's settings with the shipped "
                        "contenders (ukf, cmaes), written to reports/contenders/")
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
    r.add_argument("--log-seeds", type=_positive_int, default=1, metavar="N",
                   help="record the first N Monte Carlo runs in the .rrd files (run k > 0 under seeds/seed<s>/; default 1)")
    r.add_argument("--contender", action="append", default=[], metavar="NAME|MODULE:FACTORY",
                   help="run a method beside the paper's (repeatable): a shipped one (ukf, cmaes) or module:factory; "
                        "installed fdd_ftc.contenders entry points always run (fdd_ftc.contenders)")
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


def selected_ids(requested: list[str]) -> list[str]:
    """The requested experiment ids (``all`` = every one), each once, in the registry's run order.

    Every id is checked before anything runs, so a typo in the last id does not cost the first runs.
    """
    from .experiments import get_experiment
    from .experiments.registry import run_order

    wanted = {get_experiment(eid).id for eid in requested if eid != "all"}  # UnknownExperimentError names a bad id
    return [e.id for e in run_order() if "all" in requested or e.id in wanted]


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity where the OS tells it, else the machine's count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


# -- the end-of-run summary ------------------------------------------------------------------------------
VERDICTS = ("reproduced", "not reproduced", "not judged")


def claim_verdict(claim) -> str:
    """One of :data:`VERDICTS` for a claim (the one place the CLI reads a verdict).

    Reads ``claim.verdict`` (a string such as ``"REPRODUCED"``, or an enum whose name or value is one);
    anything but reproduced / not reproduced counts as not judged.
    """
    v = getattr(claim, "verdict", None)
    v = getattr(v, "value", getattr(v, "name", v)) if not isinstance(v, str) else v
    text = str(v).strip().lower().replace("_", " ")
    return text if text in VERDICTS[:2] else "not judged"


def diverged_runs(result) -> tuple[int, int] | None:
    """``(most diverged runs in one table row, rows with diverged runs)``, or None when no table reports it.

    Experiments report divergence per table row (column :data:`fdd_ftc.reports.DIVERGED_COL`, one row per
    case, joint and metric), not per experiment; rows of one case count the same runs again, so the summary
    gives the largest row count (a lower bound on the runs that diverged) and how many rows have any.
    """
    from .reports import DIVERGED_COL

    worst, rows, reported = 0, 0, False
    for table in getattr(result, "tables", ()):
        frame = table.frame.reset_index() if DIVERGED_COL not in table.frame.columns else table.frame
        if DIVERGED_COL not in frame.columns:
            continue
        reported = True
        counts = [int(c) for c in frame[DIVERGED_COL].tolist() if c == c and c > 0]  # c == c: not NaN
        worst, rows = max([worst, *counts]), rows + len(counts)
    return (worst, rows) if reported else None


def _diverged_text(d: tuple[int, int] | None) -> str:
    if d is None:
        return "not reported"
    return "0" if d[1] == 0 else f"up to {d[0]} (in {d[1]} table row{'s' if d[1] != 1 else ''})"


def summary_lines(rows: list[tuple[str, object, list[Path], float]], out_dir: Path) -> list[str]:
    """The summary for ``rows`` of ``(experiment id, ExperimentResult, files written, seconds)``."""
    lines = [f"fdd-ftc: summary ({len(rows)} experiment{'s' if len(rows) != 1 else ''})"]
    total = dict.fromkeys(VERDICTS, 0)
    diverging = []
    for eid, result, written, seconds in rows:
        counts = dict.fromkeys(VERDICTS, 0)
        for c in result.claims:
            counts[claim_verdict(c)] += 1
        for k in VERDICTS:
            total[k] += counts[k]
        d = diverged_runs(result)
        if d is not None and d[1]:
            diverging.append(eid)
        claims = "claims " + ", ".join(f"{counts[k]} {k}" for k in VERDICTS) if result.claims else "no claims"
        lines.append(f"  {eid}: {claims}; runs diverged: {_diverged_text(d)}; {len(written)} files; {seconds:.1f} s")
    lines.append("  total: claims " + ", ".join(f"{total[k]} {k}" for k in VERDICTS)
                 + f"; experiments with diverged runs: {', '.join(diverging) if diverging else 'none'}")
    where = ", ".join(str(out_dir / p) for p in ("tables", "claims.md", "rrd") if (out_dir / p).exists())
    lines.append(f"  files: {where or out_dir}")
    return lines


# -- commands ---------------------------------------------------------------------------------------------
def _cmd_list() -> int:
    from .experiments import all_experiments

    for exp in all_experiments():
        print(f"{exp.id}\t{exp.reproduces}\t{exp.title}")
    return 0


def _remove_stale_temps(out_dir: Path) -> None:
    """Temporary files that killed runs left in the output folder and its sub-folders (one level)."""
    from .atomic import remove_stale_temps

    if out_dir.is_dir():
        for folder in [out_dir, *(p for p in out_dir.iterdir() if p.is_dir())]:
            remove_stale_temps(folder)


def _cmd_reproduce(args) -> int:
    from .experiments import RunContext, run_experiment
    from .parallel import scheduler
    from .reports import check_output_folder, record_timing
    from .scenario import MIN_BYTES_PER_RUN_STEP
    from .validate import BYTES_PER_SEED, output_folder, require_memory

    ids = selected_ids(args.experiment)
    cores = available_cores()
    if args.jobs > cores:  # issue 9: more workers than cores only costs memory (12 on 2 cores took 3.6 GB)
        print(f"fdd-ftc: warning: --jobs {args.jobs} capped at the {cores} cores available (results do not depend on it)",
              file=sys.stderr, flush=True)
        args.jobs = cores
    out_dir = output_folder(default_out(args.profile, args.out, args.reading), "--out")
    if args.seeds is not None:  # refused before any work when even the smallest run of every seed cannot fit
        require_memory(args.seeds * (BYTES_PER_SEED + MIN_RUN_SAMPLES * MIN_BYTES_PER_RUN_STEP), "--seeds", args.seeds,
                       f"{args.seeds} runs of at least {MIN_RUN_SAMPLES} samples each", hint="use fewer seeds")
    from .contenders.registry import SHIPPED, collect

    if args.profile == "contenders":  # issue 16: the paper profile with both shipped contenders, in its own folder
        args.profile, args.contender = "paper", [*SHIPPED, *args.contender]
    ctx = RunContext(
        profile=args.profile, seeds=args.seeds, base_seed=args.seed, out_dir=out_dir, jobs=args.jobs,
        progress=not args.no_progress, gains=args.gains, reading=args.reading or "", log_seeds=args.log_seeds,
        scheduler=args.scheduler, contenders=collect(args.contender),
    )
    if "all" in args.experiment and not ctx.reading.literal:
        ids = [i for i in ids if i != "readings"]  # the study tries every reading itself, from the literal one
    check_output_folder(ctx.out_dir)  # files a run reads back are validated before anything starts
    if ctx.gains is not None:
        from .experiments.common import load_tuned_gains

        load_tuned_gains(ctx.gains)
    _remove_stale_temps(out_dir)
    with scheduler(ctx.scheduler, progress=ctx.progress):  # one backend (one Dask cluster) for every experiment
        rows = []
        for eid in ids:
            print(f"[{eid}] running ({ctx.profile} profile)...", file=sys.stderr, flush=True)
            result, written, elapsed = run_experiment(eid, ctx)
            _check_interrupted()
            record_timing(ctx.out_dir, ctx.profile, eid, elapsed, ctx.jobs, result.parts)
            print(f"[{eid}] done in {elapsed:.1f} s", file=sys.stderr, flush=True)
            for path in written:
                print(path, flush=True)
            rows.append((eid, result, written, elapsed))
    if "all" in args.experiment:  # the overview: every claim as a coloured grid, and the report page
        from .report_page import write_overview

        for path in write_overview(ctx.out_dir):
            print(path, flush=True)
    print("\n".join(summary_lines(rows, out_dir)), file=sys.stderr, flush=True)
    diverging = [eid for eid, result, _, _ in rows if (diverged_runs(result) or (0, 0))[1]]
    if diverging:  # issue 9: a diverged run never passes silently
        print(f"fdd-ftc: warning: runs diverged in {', '.join(diverging)}; their rows show 'diverged (first at t = ...)' "
              "and claims on them are NOT JUDGED", file=sys.stderr, flush=True)
    return 0


def _cmd_simulate(args) -> int:
    from .control import ComputedTorque
    from .loop import simulate
    from .recording import Recording
    from .reports import describe_seeds
    from .scenario import MIN_BYTES_PER_RUN_STEP, Scenario
    from .sim_views import log_simulation, simulation_blueprint
    from .validate import output_file

    out = output_file(args.out, "--out", suffix=".rrd")
    from .arm_scenario import names_a_robot

    if names_a_robot(args.scenario):  # [arm] robot = "..." or urdf = "...": an n-joint arm (issue 13)
        return _simulate_arm(args, out)
    scenario = Scenario.from_toml(args.scenario)
    seeds = scenario.seeds
    if args.seeds is not None:
        if args.seeds > len(seeds):  # never run fewer seeds than asked for without a word
            raise ConfigError("--seeds", args.seeds, f"the scenario lists {len(seeds)} seeds ({describe_seeds(seeds)}); "
                                                     f"ask for at most {len(seeds)}, or list more seeds in the file")
        seeds = seeds[: args.seeds]
    # x, y, u, sat(u), ρ per run and sample, and the controller's logged extras: twice the bare minimum
    scenario.require_memory(len(seeds), 2 * MIN_BYTES_PER_RUN_STEP, "the simulation")
    result = simulate(scenario, ComputedTorque(scenario.arm), seeds=seeds, progress=not args.no_progress)
    with Recording(out, f"simulate-{scenario.name}", seed=seeds[0]) as rec:
        log_simulation(rec, result, "computed_torque", run=0)
        rec.blueprint(simulation_blueprint("computed_torque"))
    _warn_diverged(result)
    print(out)
    return 0


def _simulate_arm(args, out) -> int:
    """``fdd-ftc simulate`` for a scenario of an n-joint arm: computed torque on the true state (D23)."""
    from .arm_scenario import ArmScenario
    from .arm_views import log_arm_simulation
    from .control import ComputedTorque
    from .loop import simulate
    from .recording import Recording

    scenario = ArmScenario.from_toml(args.scenario)
    seeds = scenario.seeds
    if args.seeds is not None:
        if args.seeds > len(seeds):
            raise ConfigError("--seeds", args.seeds, f"the scenario lists {len(seeds)} seeds; ask for at most {len(seeds)}")
        seeds = seeds[: args.seeds]
    result = simulate(scenario, ComputedTorque(arm=scenario.arm), seeds=seeds, progress=not args.no_progress)
    with Recording(out, f"simulate-{scenario.name}", seed=seeds[0]) as rec:
        log_arm_simulation(rec, result, "computed_torque", run=0)
    _warn_diverged(result)
    print(out)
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
    """Run the command line ``argv`` (default ``sys.argv[1:]``); return the exit code.

    SIGTERM is turned into :class:`Interrupted` (a KeyboardInterrupt) for the call, then restored.
    """
    os.environ.setdefault("RERUN_ANALYTICS", "0")  # no network at run time
    previous = _install(_raise_interrupted)
    try:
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
            print(f"fdd-ftc: error: {exc}", file=sys.stderr, flush=True)
            return EXIT_USAGE
        except BrokenPipeError:  # `fdd-ftc list | head -1`: the reader left; stop quietly as other tools do
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())  # the final flush at exit must not fail again
            return EXIT_BROKEN_PIPE
        except MemoryError:
            print("fdd-ftc: error: out of memory; use fewer seeds or a shorter horizon", file=sys.stderr, flush=True)
            return EXIT_FAILURE
        except OSError as exc:  # raised while writing or reading, after the inputs were checked (a full disk)
            where = f" {exc.filename}" if exc.filename else ""
            print(f"fdd-ftc: error: cannot access{where}: {exc.strerror or exc}", file=sys.stderr, flush=True)
            return EXIT_FAILURE
    except KeyboardInterrupt as exc:  # also raised inside an except clause above
        global _reported
        _install(_exit_quietly)
        sys.stderr.write(_interrupt_line(getattr(exc, "signame", "SIGINT")))
        sys.stderr.flush()
        _reported = True
        return EXIT_INTERRUPTED
    finally:
        for sig, handler in previous.items():
            # called from run(): the work is over, a later signal only ends the exit quietly (never re-raises
            # here, so a second Ctrl-C right after the first gives no traceback); else the caller's handler
            signal.signal(sig, _exit_quietly if handler is _raise_interrupted else handler)


def run() -> None:
    """The ``fdd-ftc`` command: :func:`main`, then exit; a signal during interpreter shutdown exits quietly."""
    _install(_raise_interrupted)  # before anything heavy is imported
    try:
        code = main()
    except KeyboardInterrupt:  # a signal in the few instructions of main's finally, before _exit_quietly is in place
        _exit_quietly(signal.SIGINT, None)
    if code == EXIT_INTERRUPTED:
        # the one line is out: further signals are ignored while the interpreter tears down (it resets a Python
        # handler to the default before its last steps, so a second Ctrl-C there would kill the process with
        # -2 instead of 130, but it leaves an ignored signal ignored). The teardown still runs (multiprocessing
        # releases its semaphores); only SIGKILL stops it now.
        _install(signal.SIG_IGN)
    sys.exit(code)


if __name__ == "__main__":
    run()
