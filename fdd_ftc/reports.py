"""Tables and claims: what an experiment reports, and how it is written to ``reports/``.

- ``reports/tables/<name>.md`` and ``.csv``, each with a provenance header (profile, seeds, package
  versions, git commit). The CSV header lines start with ``#``: ``pandas.read_csv(path, comment="#")``.
- ``reports/claims/<experiment>.json`` per experiment, and ``reports/claims.md`` rebuilt from all of them,
  so re-running one experiment keeps the others' claims.
Every file is written atomically (`fdd_ftc.atomic`).
"""

from __future__ import annotations

import json
import math
import platform
import subprocess
from dataclasses import asdict, dataclass, field
from importlib import metadata
from pathlib import Path

import numpy as np
import pandas as pd

from .atomic import write_text_atomic
from .claims import NOT_JUDGED, NOT_REPRODUCED, REPRODUCED, VERDICTS, Claim, claim_from_json, claim_to_json
from .errors import ConfigError

TRACKED_PACKAGES = ("fdd-ftc", "numpy", "scipy", "filterpy", "rerun-sdk", "pandas", "mealpy", "scikit-learn")


@dataclass(frozen=True)
class Table:
    """A result table: ``name`` is the file stem (e.g. ``table5_rmse_constant_noise``)."""

    name: str
    title: str
    frame: pd.DataFrame
    notes: str = ""


@dataclass(frozen=True)
class Provenance:
    """Where a table came from: enough to regenerate it."""

    experiment: str
    profile: str
    seeds: tuple[int, ...]
    commit: str
    versions: dict[str, str] = field(default_factory=dict)
    inputs: dict[str, str] = field(default_factory=dict)  # every input besides code and seeds (e.g. tuned gains)
    reading: str = "literal"  # the reading of the paper's ambiguities (fdd_ftc.readings.Reading.label)

    @classmethod
    def collect(cls, experiment: str, profile: str, seeds, inputs=None, reading: str = "literal") -> "Provenance":
        return cls(experiment, profile, tuple(int(s) for s in seeds), git_commit(), package_versions(), dict(inputs or {}),
                   reading)

    def lines(self) -> list[str]:
        versions = ", ".join(f"{k} {v}" for k, v in self.versions.items())
        return [
            f"experiment: {self.experiment}",
            f"profile: {self.profile}",
            f"reading: {self.reading}",
            f"seeds: {describe_seeds(self.seeds)}",
            f"commit: {self.commit}",
            f"versions: {versions}",
            *(f"input {k}: {v}" for k, v in sorted(self.inputs.items())),
        ]


def describe_seeds(seeds) -> str:
    seeds = list(seeds)
    if not seeds:
        return "none"
    if seeds == list(range(seeds[0], seeds[0] + len(seeds))) and len(seeds) > 2:
        return f"{seeds[0]}..{seeds[-1]} ({len(seeds)} runs)"
    return ", ".join(map(str, seeds)) + f" ({len(seeds)} runs)"


def package_versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in TRACKED_PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    return out


def git_commit() -> str:
    """Short commit of the source tree, ``+dirty`` when it has uncommitted changes; ``unknown`` outside git."""
    root = Path(__file__).resolve().parent.parent
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "--short=12", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "--", "fdd_ftc"],
            cwd=root, capture_output=True, text=True, timeout=10, check=True,
        ).stdout.strip()
        return sha + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


# -- formatting ------------------------------------------------------------------------------------


def format_value(v) -> str:
    """Numbers in a fixed, readable form so the .md is stable across runs (4 significant digits)."""
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if math.isnan(v):
            return "–"
        if v == 0:
            return "0"
        if 1e-3 <= abs(v) < 1e5:
            return f"{v:.4g}"
        return f"{v:.3e}"
    return str(v).replace("|", "\\|")


def format_array(values, digits: int = 3) -> str:
    """``[a, b]`` with ``digits`` significant digits per element, for claim evidence: small and large entries
    of one array both stay readable (``np.array2string(precision=3)`` prints 4e-4 next to 0.2 as ``0.``)."""
    flat = np.asarray(values, dtype=float).ravel()
    return "[" + ", ".join("nan" if not np.isfinite(v) else f"{v:.{digits}g}" for v in flat) + "]"


def _flat(frame: pd.DataFrame) -> pd.DataFrame:
    """A meaningful index becomes columns (a plain RangeIndex is dropped)."""
    return frame.reset_index() if not isinstance(frame.index, pd.RangeIndex) else frame


DIVERGED_COL = "diverged runs"  # a table row's count of runs that diverged (the row's numbers use the others)
FIRST_DIVERGENCE_COL = "first divergence [s]"  # the earliest divergence time among them


def markdown_table(frame: pd.DataFrame) -> str:
    """The frame as a markdown table. A NaN cell reads "–" (not applicable), except in a row with diverged runs
    (:data:`DIVERGED_COL` > 0), where it reads "diverged (first at t = … s)": a diverged run never looks like n/a."""
    frame = _flat(frame)
    header = "| " + " | ".join(str(c).replace("|", "\\|") for c in frame.columns) + " |"
    rule = "|" + "|".join("---" for _ in frame.columns) + "|"
    cols = list(frame.columns)
    rows = []
    for row in frame.itertuples(index=False):
        cells = dict(zip(cols, row))
        nan_text = "–"
        if DIVERGED_COL in cells and cells[DIVERGED_COL] and cells[DIVERGED_COL] > 0:
            first = cells.get(FIRST_DIVERGENCE_COL, float("nan"))
            nan_text = f"diverged (first at t = {first:.4g} s)" if np.isfinite(first) else "diverged"
        rows.append("| " + " | ".join(_cell(v, nan_text) for v in row) + " |")
    return "\n".join([header, rule, *rows])


def _cell(v, nan_text: str) -> str:
    if isinstance(v, (float, np.floating)) and math.isnan(v):
        return nan_text
    return format_value(v)  # escapes a "|" inside the cell


def table_markdown(table: Table, prov: Provenance) -> str:
    meta = "\n".join(f"- {line}" for line in prov.lines())
    parts = [f"# {table.title}", "", meta, "", markdown_table(table.frame), ""]
    if table.notes:
        parts += [table.notes.strip(), ""]
    return "\n".join(parts)


def table_csv(table: Table, prov: Provenance) -> str:
    frame = _flat(table.frame)
    header = "".join(f"# {line}\n" for line in [f"title: {table.title}", *prov.lines()])
    return header + frame.to_csv(index=False, float_format="%.10g", lineterminator="\n")


def write_table(table: Table, out_dir: Path, prov: Provenance) -> list[Path]:
    tables = Path(out_dir) / "tables"
    return [
        write_text_atomic(tables / f"{table.name}.md", table_markdown(table, prov)),
        write_text_atomic(tables / f"{table.name}.csv", table_csv(table, prov)),
    ]


# -- claims -----------------------------------------------------------------------------------------


def write_claims(experiment: str, claims: list[Claim], out_dir: Path, prov: Provenance, *, known=None) -> list[Path]:
    """Store this experiment's claims (measurements, criterion, verdict) and rebuild ``claims.md``.

    ``claims.md`` aggregates every stored experiment of the same profile (``known``: the registered ids;
    files of other ids are ignored); each file is read back and re-judged (:func:`read_claims_file`).
    """
    out_dir = Path(out_dir)
    payload = {"provenance": asdict(prov), "claims": [claim_to_json(c) for c in claims]}
    path = write_text_atomic(out_dir / "claims" / f"{experiment}.json", json.dumps(payload, indent=2, sort_keys=True) + "\n")
    return [path, write_text_atomic(out_dir / "claims.md", claims_markdown(out_dir, prov.profile, known=known))]


def read_claims_file(path: Path) -> tuple[dict, list[Claim]]:
    """``(provenance dict, claims)`` of one stored claims file, validated: a malformed file, or a verdict that
    does not follow from the file's own measurements and criterion, is a ConfigError naming the file."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError("claims file", str(path), f"cannot be read as JSON ({exc}); remove it or choose another --out") from None
    if not isinstance(data, dict) or not isinstance(data.get("provenance"), dict) or not isinstance(data.get("claims"), list):
        raise ConfigError("claims file", str(path), "needs a 'provenance' table and a 'claims' list; remove it or choose another --out")
    prov = data["provenance"]
    for key in ("experiment", "profile", "seeds", "commit"):
        if key not in prov:
            raise ConfigError("claims file", str(path), f"provenance lacks '{key}'; remove it or choose another --out")
    if prov["experiment"] != path.stem:
        raise ConfigError("claims file", str(path), f"holds experiment {prov['experiment']!r}, not {path.stem!r}")
    claims = [claim_from_json(d, where=f"claims file {path}, claim {i}") for i, d in enumerate(data["claims"])]
    return prov, claims


def check_claims_folder(out_dir: Path) -> None:
    """Validate every stored claims file before a run computes anything (a bad file fails early, not after)."""
    for f in sorted((Path(out_dir) / "claims").glob("*.json")):
        read_claims_file(f)


def verdict_counts(claims) -> dict[str, int]:
    counts = dict.fromkeys(VERDICTS, 0)
    for c in claims:
        counts[c.verdict] += 1
    return counts


def summary_line(counts: dict[str, int]) -> str:
    total = sum(counts.values())
    return (f"{counts[REPRODUCED]} of {total} claims reproduced, {counts[NOT_REPRODUCED]} not reproduced, "
            f"{counts[NOT_JUDGED]} not judged")


def claims_markdown(out_dir: Path, profile: str, *, known=None) -> str:
    """``claims.md``: the stored claims of ``profile``'s experiments; files of other profiles are listed as stale."""
    lines = [
        "# Claims of the paper, checked",
        "",
        "Each line: the paper's claim, the evidence measured by `fdd-ftc reproduce`, and the verdict, computed from the",
        "stored measurements and criterion (`reports/claims/*.json`). NOT JUDGED: a measurement the criterion needs is",
        "missing or not finite (e.g. a diverged run). A claim that does not reproduce is reported as such; scenarios are",
        "never tuned to make one pass.",
        "",
    ]
    files = sorted((Path(out_dir) / "claims").glob("*.json"), key=lambda p: _experiment_order(p.stem))
    counts = dict.fromkeys(VERDICTS, 0)
    stale = []
    for f in files:
        if known is not None and f.stem not in known:
            continue
        prov, claims = read_claims_file(f)
        if prov["profile"] != profile:
            stale.append(f"{f.stem} (profile {prov['profile']})")
            continue
        lines += [
            f"## {prov['experiment']}",
            "",
            f"profile `{prov['profile']}`, seeds {describe_seeds(prov['seeds'])}, commit `{prov['commit']}`",
            "",
            "| id | claim | evidence | verdict |",
            "|---|---|---|---|",
        ]
        for c in claims:
            counts[c.verdict] += 1
            lines.append(f"| {c.id} | {format_value(c.statement)} | {format_value(c.evidence)} | **{c.verdict}** |")
        lines.append("")
    lines.insert(7, f"Summary: {summary_line(counts)}.\n")
    if stale:
        lines += ["Not included (stored by a run of another profile in this folder): " + ", ".join(stale) + ".", ""]
    return "\n".join(lines)


def _experiment_order(eid: str):
    return (0, int(eid[1:]), eid) if eid[1:].isdigit() else (1, 0, eid)


def summarise(values, diverged=None) -> dict[str, float]:
    """One table row's Monte Carlo summary of a metric (S,) over seeds: seed 0 (the paper's single run), mean
    and sample std over the runs with a finite value, their count, and how many runs diverged (``diverged``:
    (S,) divergence times, inf = did not) with the first time. A diverged run's value is left out of mean and
    std, never averaged in and never shown as n/a (:func:`markdown_table`)."""
    v = np.asarray(values, dtype=float).reshape(-1)
    d = np.full(v.shape, np.inf) if diverged is None else np.asarray(diverged, dtype=float).reshape(-1)
    gone = np.isfinite(d)
    keep = np.isfinite(v) & ~gone
    f = v[keep]
    return {
        "seed0": float(v[0]) if not gone[0] else float("nan"),
        "mean": float(f.mean()) if f.size else float("nan"),
        "std": float(f.std(ddof=1)) if f.size > 1 else float("nan"),
        "runs": int(f.size),
        DIVERGED_COL: int(gone.sum()),
        FIRST_DIVERGENCE_COL: float(d[gone].min()) if gone.any() else float("nan"),
    }


def read_timings_file(path: Path) -> dict[str, dict]:
    """One stored timings file, validated (``{experiment: {"seconds", "jobs", "machine"[, "parts"]}}``, ``parts``
    ``{name: seconds}``); ConfigError if not."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError("timings file", str(path), f"cannot be read as JSON ({exc}); remove it or choose another --out") from None
    ok = isinstance(data, dict) and all(
        isinstance(row, dict) and isinstance(row.get("seconds"), (int, float)) and not isinstance(row.get("seconds"), bool)
        and isinstance(row.get("jobs"), int) and isinstance(row.get("machine"), str)
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in _dict(row.get("parts", {})).values())
        for row in data.values())
    if not ok:
        raise ConfigError("timings file", str(path), "needs {experiment: {seconds, jobs, machine[, parts {name: seconds}]}}; "
                          "remove it or choose another --out")
    return data


def check_output_folder(out_dir: Path) -> None:
    """Validate every file a run reads back from ``out_dir`` (claims, timings) before anything is computed."""
    out_dir = Path(out_dir)
    check_claims_folder(out_dir)
    for f in sorted((out_dir / "timings").glob("*.json")):
        read_timings_file(f)


def _dict(value):
    return value if isinstance(value, dict) else {None: None}  # a non-dict ``parts`` fails the check above


def record_timing(out_dir: Path, profile: str, experiment: str, seconds: float, jobs: int,
                  parts: dict[str, float] | None = None) -> list[Path]:
    """Keep the wall time of the latest run of each experiment per profile, and render ``timings.md``.

    ``parts``: wall seconds of the experiment's named parts (``ExperimentResult.parts``), listed under it.
    Timings are kept apart from the tables: they depend on the machine, the tables only on code and seeds.
    """
    out_dir = Path(out_dir)
    store = out_dir / "timings" / f"{profile}.json"
    data = read_timings_file(store) if store.exists() else {}
    data[experiment] = {"seconds": round(float(seconds), 2), "jobs": int(jobs), "machine": f"{platform.machine()}, {_cores()} cores"}
    if parts:
        data[experiment]["parts"] = {name: round(float(s), 2) for name, s in parts.items()}
    written = [write_text_atomic(store, json.dumps(data, indent=2, sort_keys=True) + "\n")]
    lines = ["# Wall time of each experiment (latest run)", "", "| profile | experiment | seconds | jobs | machine |", "|---|---|---|---|---|"]
    for f in sorted((out_dir / "timings").glob("*.json")):
        for eid, row in sorted(read_timings_file(f).items()):
            lines.append(f"| {f.stem} | {eid} | {row['seconds']:.1f} | {row['jobs']} | {row['machine']} |")
            lines += [f"| {f.stem} | {eid} · {format_value(name)} | {s:.1f} | | |" for name, s in row.get("parts", {}).items()]
    written.append(write_text_atomic(out_dir / "timings.md", "\n".join(lines) + "\n"))
    return written


def _cores() -> int:
    import os

    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
