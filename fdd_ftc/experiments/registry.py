"""Experiment registry: each experiment is a function ``run(ctx) -> ExperimentResult``.

Experiments register themselves with the ``@experiment`` decorator in a module of this package
(``fdd_ftc/experiments/<id>_<slug>.py``); every module here is imported on first use, so adding an
experiment needs no edit elsewhere. `fdd_ftc.experiments.runner.run_experiment` runs one and writes
its tables and claims; the experiment writes its own recordings through `fdd_ftc.recording`.
"""

from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from ..errors import ConfigError, UnknownExperimentError
from ..parallel import parse_scheduler
from ..progress import progress_bar
from ..readings import LITERAL, Reading
from ..claims import Claim
from ..reports import Table

PROFILES = ("quick", "paper")


@dataclass(frozen=True)
class RunContext:
    """What the user asked for: profile, number of seeds, base seed, output folder, jobs, progress, scheduler.

    ``scheduler`` names where the maps over independent tasks run (``fdd_ftc.parallel.scheduler``: None = ``jobs``
    local processes, ``local:N``, ``tcp://HOST:PORT``); the caller enters it once, results never depend on it.
    """

    profile: str = "quick"
    seeds: int | None = None  # override of the profile's number of Monte Carlo seeds / runs
    base_seed: int = 0
    out_dir: Path = Path("reports")
    jobs: int = 1
    progress: bool = False
    reading: Reading = LITERAL  # --reading axis=option,...: the paper's ambiguities (fdd_ftc.readings)
    log_seeds: int = 1  # --log-seeds N: the recordings hold the first N Monte Carlo runs (`fdd_ftc.recording.logged_runs`)
    gains: Path | None = None  # --gains FILE: the NTSC gains E4/E5 use (else E7's, tuned in this invocation)
    study: bool = False  # a run inside the readings study: claims are what counts; recorded runs are shared
    # (ctx.records) and work that feeds no claim (reference cross-checks, sensitivity tables) is skipped
    produced: dict = field(default_factory=dict, compare=False, repr=False)  # what earlier experiments of this
    # invocation hand on (E7's tuned gains); never read back from files an earlier run left in out_dir
    scheduler: str | None = None  # --scheduler: where the maps run (fdd_ftc.parallel.scheduler); never changes results
    # methods run beside the paper's (issue 16, `fdd_ftc.contenders`); None: every installed or registered one
    contenders: tuple | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if self.profile not in PROFILES:
            raise ConfigError("profile", self.profile, f"must be one of {PROFILES}")
        if self.seeds is not None and (not isinstance(self.seeds, int) or self.seeds < 1):
            raise ConfigError("seeds", self.seeds, "must be an integer >= 1")
        if not isinstance(self.base_seed, int) or self.base_seed < 0:
            raise ConfigError("seed", self.base_seed, "must be an integer >= 0")
        if not isinstance(self.jobs, int) or self.jobs < 1:
            raise ConfigError("jobs", self.jobs, "must be an integer >= 1")
        if isinstance(self.log_seeds, bool) or not isinstance(self.log_seeds, int) or self.log_seeds < 1:
            raise ConfigError("log_seeds", self.log_seeds, "must be an integer >= 1 (the number of runs to record)")
        parse_scheduler(self.scheduler)  # a clear error for a malformed scheduler, before anything runs
        from ..contenders.registry import collect
        from ..contenders.protocols import check_contender

        cs = collect() if self.contenders is None else tuple(check_contender(c) for c in self.contenders)
        object.__setattr__(self, "contenders", cs)
        object.__setattr__(self, "out_dir", Path(self.out_dir))
        if self.gains is not None:
            object.__setattr__(self, "gains", Path(self.gains))
        if self.reading is None or isinstance(self.reading, str):
            object.__setattr__(self, "reading", Reading.parse(self.reading))
        if not isinstance(self.reading, Reading):
            raise ConfigError("reading", self.reading, "must be a fdd_ftc.readings.Reading or its text form axis=option,...")

    @property
    def quick(self) -> bool:
        return self.profile == "quick"

    def seed_list(self, default_count: int) -> list[int]:
        """Seeds ``base_seed, base_seed + 1, ...``: ``--seeds`` many, else the profile's default."""
        n = self.seeds if self.seeds is not None else default_count
        return list(range(self.base_seed, self.base_seed + n))

    @property
    def records(self) -> dict | None:
        """The cache of recorded runs a study shares between readings (None outside a study: nothing kept)."""
        return self.produced.setdefault("records", {}) if self.study else None

    @property
    def recording_properties(self) -> dict:
        """What every recording names as its ``fdd_ftc`` property: profile, reading, base seed."""
        return {"profile": self.profile, "reading": self.reading.label, "base_seed": self.base_seed}

    def rrd_path(self, name: str) -> Path:
        return self.out_dir / "rrd" / f"{name}.rrd"

    def progress_bar(self, iterable=None, total=None, desc: str = "", unit: str = "it"):
        return progress_bar(iterable, total=total, desc=desc, enabled=self.progress, unit=unit)


@dataclass
class ExperimentResult:
    tables: list[Table] = field(default_factory=list)
    claims: list[Claim] = field(default_factory=list)
    recordings: list[Path] = field(default_factory=list)
    seeds: list[int] = field(default_factory=list)  # the Monte Carlo seeds used, for the provenance header
    inputs: dict[str, str] = field(default_factory=dict)  # inputs besides code and seeds (e.g. where gains came from)
    # {file stem: matplotlib Figure} (`fdd_ftc.figures`); the runner writes each as <out>/figures/<stem>.png, the
    # stem starting with the experiment id so the report page (`fdd_ftc.report_page`) files it under its experiment
    figures: dict = field(default_factory=dict)
    # {part: wall seconds} of a long experiment's named parts (the readings study: per experiment its cells took);
    # machine-dependent, so written to the timings only (`fdd_ftc.reports.record_timing`), never to a table
    parts: dict[str, float] = field(default_factory=dict)
    # `fdd_ftc.contenders.report.Finding`s: per paper claim, how each contender compares (empty without contenders)
    contenders: list = field(default_factory=list)


@dataclass(frozen=True)
class Experiment:
    id: str
    title: str
    reproduces: str
    run: Callable[[RunContext], ExperimentResult]
    feeds: tuple[str, ...] = ()  # experiments that read this one's outputs: `reproduce all` runs it before them


_REGISTRY: dict[str, Experiment] = {}
_LOADED = False


def experiment(id: str, *, title: str, reproduces: str, feeds: tuple[str, ...] = ()):
    """Register ``run(ctx) -> ExperimentResult`` under ``id``; ``feeds`` names the experiments that use its output."""

    def register(fn: Callable[[RunContext], ExperimentResult]):
        if id in _REGISTRY and _REGISTRY[id].run is not fn:
            raise RuntimeError(f"experiment {id!r} registered twice")
        _REGISTRY[id] = Experiment(id, title, reproduces, fn, tuple(feeds))
        return fn

    return register


def _load_all() -> None:
    global _LOADED
    if _LOADED:
        return
    package = importlib.import_module(__package__)
    for info in pkgutil.iter_modules(package.__path__):
        if info.name not in ("registry", "runner", "preload"):  # preload: the fork server's import of them all (D40)
            importlib.import_module(f"{__package__}.{info.name}")
    _LOADED = True


def _order(eid: str):
    return (eid[0], int(eid[1:])) if eid[1:].isdigit() else (eid, 0)


def all_experiments() -> list[Experiment]:
    _load_all()
    return [_REGISTRY[k] for k in sorted(_REGISTRY, key=_order)]


def run_order() -> list[Experiment]:
    """All experiments in id order, except that an experiment runs before those it ``feeds``."""
    pending = all_experiments()
    done: list[Experiment] = []
    while pending:
        for e in pending:
            if not any(e.id in f.feeds for f in pending if f is not e):  # nothing still pending feeds e
                done.append(e)
                pending.remove(e)
                break
        else:
            raise RuntimeError(f"experiments feed each other in a cycle: {[e.id for e in pending]}")
    return done


def get_experiment(eid: str) -> Experiment:
    _load_all()
    try:
        return _REGISTRY[eid]
    except KeyError:
        known = ", ".join(e.id for e in all_experiments())
        raise UnknownExperimentError(f"unknown experiment {eid!r}; known: {known}") from None
