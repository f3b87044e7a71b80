"""A group's `make mutants` results kept in the repository (reports/mutants/<group>.json), so that a fresh clone
rebuilds reports/mutants.md and a stopped or partial run goes on where it stopped.

mutmut keeps its results in mutants/<group>/mutants/**.meta, beside the mutated sources, all gitignored. After every
run `tools/mutmut_run.py` saves each mutated file's function hashes and exit codes, and the run's wall times, here
(:func:`save`). Before a run without ``--fresh``, a rejudge or a report, a group whose working directory holds no
results gets them back (:func:`restore`). mutmut then keeps the result of every mutant whose function is unchanged
(it compares the hashes when it writes the mutants again) and judges the rest, as it does in a directory it kept.

Layout: one line per mutated function, its mutants' exit codes in mutmut's numbering (1, 2, ...; null: not judged).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

RESULTS_ROOT = Path("reports/mutants")
FORMAT = 1
_NAME = re.compile(r"^(?P<function>.+)__mutmut_(?P<number>[0-9]+)$")


def _work(group: str, home: Path) -> Path:
    from mutmut_run import GROUPS_ROOT  # noqa: PLC0415  (tools/ is on sys.path wherever this runs)

    return home / GROUPS_ROOT / group / "mutants"


def _wall_log(group: str, home: Path) -> Path:
    from mutmut_run import GROUPS_ROOT, WALL_LOG  # noqa: PLC0415  (WALL_LOG: relative to the group's directory)

    return home / GROUPS_ROOT / group / WALL_LOG


def read_wall_times(log: Path) -> list[dict]:
    """The lines of a group's wall-time log (tools/mutmut_run.py writes one per run), none if it has no log."""
    if not log.exists():
        return []
    return [json.loads(line) for line in log.read_text(encoding="utf-8").splitlines() if line.strip()]


def saved_path(group: str, home: Path) -> Path:
    return home / RESULTS_ROOT / f"{group}.json"


def _encode(codes: dict[str, int | None]) -> dict[str, list[int | None]]:
    by_function: dict[str, dict[int, int | None]] = {}
    for key, code in codes.items():
        m = _NAME.match(key)
        if m is None:
            raise ValueError(f"not a mutmut mutant name: {key!r}")
        by_function.setdefault(m["function"], {})[int(m["number"])] = code
    for f, numbered in by_function.items():  # mutmut numbers a function's mutants 1..N; a gap would decode as a mutant
        if sorted(numbered) != list(range(1, len(numbered) + 1)):
            raise ValueError(f"{f}: mutants numbered {sorted(numbered)}, not 1..{len(numbered)}")
    return {f: [numbered[i] for i in range(1, len(numbered) + 1)] for f, numbered in sorted(by_function.items())}


def _decode(functions: dict[str, list[int | None]]) -> dict[str, int | None]:
    return {f"{f}__mutmut_{i}": code for f, codes in functions.items() for i, code in enumerate(codes, start=1)}


def save(group: str, home: Path) -> Path:
    """Write reports/mutants/<group>.json from the group's mutmut directory and its wall-time log."""
    work, wall_log = _work(group, home), _wall_log(group, home)
    from mutmut_run import _metas  # noqa: PLC0415  (the group's .meta files, read)

    files = {meta.relative_to(work).as_posix().removesuffix(".meta"): {
        "hashes": data.get("hash_by_function_name", {}), "exit_codes": _encode(data["exit_code_by_key"])}
        for meta, data in _metas(group, home)}
    walls = read_wall_times(wall_log)
    out = saved_path(group, home)
    out.parent.mkdir(parents=True, exist_ok=True)
    lines = ["{", f'"format": {FORMAT},', f'"group": {json.dumps(group)},',
             '"wall_times": [' + ",\n  ".join(json.dumps(w, sort_keys=True) for w in walls) + "],", '"files": {']
    for i, (path, entry) in enumerate(files.items()):
        body = ",\n    ".join(f"{json.dumps(f)}: {json.dumps(c, separators=(',', ':'))}"
                              for f, c in entry["exit_codes"].items())
        lines.append(f"  {json.dumps(path)}: {{\"hashes\": {json.dumps(entry['hashes'], sort_keys=True)},\n"
                     f"   \"exit_codes\": {{\n    {body}}}}}" + ("," if i < len(files) - 1 else ""))
    lines += ["}", "}"]
    out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return out


def restore(group: str, home: Path) -> bool:
    """Put a group's saved results back into mutants/<group>/mutants/ if that holds none; True if it did."""
    work, saved = _work(group, home), saved_path(group, home)
    if not saved.exists() or (work.is_dir() and any(work.rglob("*.meta"))):
        return False
    from mutmut_run import link_sources  # noqa: PLC0415

    link_sources(group, home)  # mutmut and the report read the group's sources through mutants/<group>/
    table = json.loads(saved.read_text(encoding="utf-8"))
    if table.get("format") != FORMAT:
        raise SystemExit(f"{saved}: format {table.get('format')!r}, this tool reads {FORMAT}")
    for path, entry in table["files"].items():
        meta = work / f"{path}.meta"
        meta.parent.mkdir(parents=True, exist_ok=True)
        meta.write_text(json.dumps({  # the keys mutmut 3.8.1's SourceFileMutationData.load requires
            "exit_code_by_key": _decode(entry["exit_codes"]), "hash_by_function_name": entry["hashes"],
            "type_check_error_by_key": {}, "durations_by_key": {}, "estimated_durations_by_key": {}}, indent=4),
            encoding="utf-8")
    _wall_log(group, home).write_text("".join(json.dumps(w) + "\n" for w in table["wall_times"]), encoding="utf-8")
    return True
