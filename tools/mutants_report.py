"""Write the outcome of `make mutants` to a Markdown report (reports/mutants.md), per module.

Reads mutmut's own result files of each group that has run (mutants/<group>/mutants/: the ``.meta`` file of each
mutated source; on a fresh clone, those saved in reports/mutants/<group>.json, tools/mutants_results.py), the wall
time of each run (wall_times.jsonl there, written by tools/mutmut_run.py) and the mutants judged equivalent
(tools/mutants_equivalent.toml). An equivalent mutant is matched by its function and its change (the removed and
added source lines), not by mutmut's number, so an entry survives edits elsewhere in the function; an entry that
matches no surviving mutant is reported as stale, and a mutant counts as equivalent only while it survives.

Counted as detected: killed, timeout (the mutant made the tests run past mutmut's CPU limit), segfault
(killed by that limit, or SIGSEGV) and abort (SIGABRT, exit code -6, which mutmut 3.8.1 files as "suspicious"): a
mutant that hands a compiled kernel a step count or offset past its arrays makes it write out of bounds (numba does
not check bounds), and glibc aborts the tests' process or it segfaults (D34). Not detected: survived and "no tests"
(no selected test calls the function). The kill rate is detected / (mutants judged - equivalent).
"""

from __future__ import annotations

import collections
import difflib
import functools
import os
import sys
import tomllib
from pathlib import Path

import libcst as cst
from mutmut import configuration
from mutmut.mutation.data import SourceFileMutationData
from mutmut.mutation.diff_apply import get_diff_for_mutant, read_mutant_function, read_original_function
from mutmut.mutation.file_mutation import mutate_file_contents
from mutmut.stats import status_by_exit_code
from mutmut.utils.file_utils import walk_mutatable_files

sys.path.insert(0, str(Path(__file__).parent))
import mutants_results  # noqa: E402  (the results kept in reports/mutants/)
from mutmut_run import GROUPS_ROOT, WALL_LOG, _skip_node_and_children, file_mutation, groups  # noqa: E402  (pyproject's groups)

EQUIVALENT_FILE = Path("tools/mutants_equivalent.toml")
DETECTED = ("killed", "timeout", "segfault", "abort")
SIGABRT = -6  # a crashed test process: detected (module docstring); mutmut's own table has no entry
UNDETECTED = ("survived", "no tests")
TARGET = 95.0  # % of the non-equivalent mutants (issue 17)
ROUND_OFF = "round-off only"  # how an equivalent entry's reason starts when the outputs agree to round-off, not bit for bit


def change_of(diff: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The removed and added lines of a mutant's diff, stripped (the key an equivalent entry is matched by)."""
    body = [line for line in diff.splitlines() if not line.startswith(("---", "+++", "@@"))]
    return (tuple(line[1:].strip() for line in body if line.startswith("-")),
            tuple(line[1:].strip() for line in body if line.startswith("+")))


def _cell(lines: tuple[str, ...]) -> str:
    return " / ".join(lines).replace("|", "\\|")  # a pipe would end the table cell


def _args(args: list[str]) -> str:
    named = [a for a in args if "__mutmut_" in a]  # a re-run of named mutants (e.g. the survivors, after new tests)
    rest = " ".join(a for a in args if a not in named)
    return f"{rest} <{len(named)} named mutants>" if named else rest


def function_of(mutant: str) -> str:
    return mutant.rsplit("__mutmut_", 1)[0]


def load_equivalents(path: Path = EQUIVALENT_FILE) -> list[dict]:
    if not path.exists():
        return []
    entries = tomllib.loads(path.read_text(encoding="utf-8")).get("equivalent", [])
    for e in entries:
        missing = {"function", "removed", "added", "reason"} - set(e)
        if missing:
            raise SystemExit(f"{path}: entry {e.get('function', '?')} lacks {sorted(missing)}")
    return entries


def equivalent_index(equivalents: list[dict]) -> dict[tuple, int]:
    """(function, removed lines, added lines) -> the first entry of ``equivalents`` that argues that change."""
    index = {}
    for i, e in enumerate(equivalents):
        index.setdefault((e["function"], tuple(e["removed"]), tuple(e["added"])), i)
    return index


def change_key(mutant: str, diff: str) -> tuple:
    """A survivor's key in :func:`equivalent_index`: its function and the lines its diff removes and adds."""
    return (function_of(mutant), *change_of(diff))


def collect(group: str, modules: list[str]) -> dict[str, dict[str, str]]:
    """module path -> {mutant name: status} for every mutated file of a group (cwd: its directory)."""
    configuration.reset_config()
    configuration.config().only_mutate = list(modules)
    out = {}
    for path in walk_mutatable_files():
        data = SourceFileMutationData(path=path)
        data.load()
        if data.exit_code_by_key:
            out[str(path)] = {k: "abort" if v == SIGABRT else status_by_exit_code[v]
                              for k, v in data.exit_code_by_key.items()}
    return out


@functools.cache
def _mutated_source(module: str) -> str:
    """The module with all its mutants, as mutmut writes it (its njit kernels mutated too: tools/mutmut_run.py)."""
    file_mutation.MutationVisitor._skip_node_and_children = _skip_node_and_children
    return mutate_file_contents(module, Path(module).read_text(encoding="utf-8")).code


@functools.cache
def _mutated_module(module: str):
    return cst.parse_module(_mutated_source(module))  # parsed once: get_diff_for_mutant(source=) parses per call


def _diff(name: str, module: str) -> str:
    """A mutant's diff, from mutmut's mutated file, or, where results were restored without it, written again
    (as get_diff_for_mutant does, on the module parsed once)."""
    if (Path("mutants") / module).exists():
        return get_diff_for_mutant(name, path=module)
    tree = _mutated_module(module)
    orig, mutant = (cst.Module([f]).code.strip().split("\n")
                    for f in (read_original_function(tree, name), read_mutant_function(tree, name)))
    return "\n".join(difflib.unified_diff(orig, mutant, fromfile=module, tofile=module, lineterm=""))


def gather(only: str | None = None) -> tuple[dict, dict, list]:
    """Over the groups that have run (mutants/<group>/mutants/; ``only``: that one): statuses and diffs per module,
    wall times."""
    root = Path.cwd()
    by_module, diffs, walls = {}, {}, []
    for group, spec in groups().items():
        if only is not None and group != only:
            continue
        work = root / GROUPS_ROOT / group
        mutants_results.restore(group, root)  # a fresh clone: the results saved in reports/mutants/<group>.json
        if not (work / "mutants").is_dir():
            continue
        os.chdir(work)
        try:
            found = collect(group, spec["modules"])
            for module, statuses in found.items():
                by_module[module] = statuses
                for name, status in statuses.items():
                    if status in UNDETECTED:
                        diffs[name] = _diff(name, module)
            walls += mutants_results.read_wall_times(WALL_LOG)
        finally:
            os.chdir(root)
    return by_module, diffs, walls


def main(out: str) -> int:
    by_module, diffs, walls = gather()
    if not by_module:
        print("tools/mutants_report.py: no group has run (run `make mutants` first)", file=sys.stderr)
        return 1
    equivalents = load_equivalents()
    index = equivalent_index(equivalents)
    used = [False] * len(equivalents)
    rows, survivors, totals = [], [], collections.Counter()
    for module, statuses in sorted(by_module.items()):
        count = collections.Counter(statuses.values())
        equivalent = 0
        for name, status in sorted(statuses.items()):
            if status not in UNDETECTED:
                continue
            removed, added = change_of(diffs[name])
            hit = index.get(change_key(name, diffs[name]))
            if hit is not None:
                used[hit] = True
                equivalent += 1
                survivors.append((module, name, status, removed, added, equivalents[hit]["reason"]))
            else:
                survivors.append((module, name, status, removed, added, None))
        detected = sum(count[s] for s in DETECTED)
        undetected = sum(count[s] for s in UNDETECTED)
        unjudged = len(statuses) - detected - undetected
        judged = detected + undetected - equivalent
        rate = f"{100 * detected / judged:.1f} %" if judged else "n/a (nothing judged)"
        crashed = count["timeout"] + count["segfault"] + count["abort"]
        rows.append(f"| `{module}` | {len(statuses)} | {count['killed']} | {crashed} "
                    f"| {count['survived']} | {count['no tests']} | {equivalent} | {unjudged} | {rate} |")
        totals.update(mutants=len(statuses), detected=detected, undetected=undetected, equivalent=equivalent,
                      unjudged=unjudged, killed=count["killed"], timeout=crashed,
                      survived=count["survived"], notests=count["no tests"])
    judged = totals["detected"] + totals["undetected"] - totals["equivalent"]
    rate = 100 * totals["detected"] / judged if judged else float("nan")
    # listed as equivalent but only to round-off (the reason says so): the strict rate counts them as misses
    roundoff = sum(1 for *_, reason in survivors if reason and reason.startswith(ROUND_OFF))
    strict = 100 * totals["detected"] / (judged + roundoff) if judged + roundoff else float("nan")
    lines = [
        "# Mutation testing (`make mutants`)", "",
        "Generated by tools/mutants_report.py from the last `make mutants` run(s) (mutmut 3.8.1; kernels run as "
        "Python under NUMBA_DISABLE_JIT=1, groups without kernels compiled where marked, decision D34). Detected = killed + timeout (the column counts timeouts and crashed test processes, SIGSEGV or SIGABRT); the kill rate is over the "
        "mutants judged, equivalent ones (tools/mutants_equivalent.toml, with reasons below) left out.", "",
        f"- mutants: {totals['mutants']}; killed {totals['killed']}, timeout {totals['timeout']}, "
        f"survived {totals['survived']}, no tests {totals['notests']}, equivalent {totals['equivalent']} "
        f"(of the survivors), not judged yet {totals['unjudged']}",
        f"- kill rate of the non-equivalent judged mutants: "
        + (f"{rate:.1f} % ({totals['detected']}/{judged}; target {TARGET:.0f} %)" if judged else "no mutant judged"),
        f"- of the equivalent, {roundoff} are equivalent to round-off only (reason \"{ROUND_OFF}...\"); counted as "
        f"missed, the kill rate is {strict:.1f} % ({totals['detected']}/{judged + roundoff})",
        "- modules fully judged: " + (", ".join(f"`{m}`" for m, s in sorted(by_module.items())
                                               if all(v != "not checked" for v in s.values())) or "none"),
        "- modules with mutants not judged yet: " + (", ".join(f"`{m}`" for m, s in sorted(by_module.items())
                                                            if any(v == "not checked" for v in s.values())) or "none"),
        "- groups that have not run (no mutant of theirs judged, none counted above): "
        + (", ".join(f"`{g}` ({', '.join(f'`{m}`' for m in spec['modules'])})" for g, spec in groups().items()
                     if not (GROUPS_ROOT / g / "mutants").is_dir()) or "none"),
        "", "## Runs (wall time)", "",
        *([f"- group `{w['group']}` (`mutmut run {_args(w['args'])}`{', compiled' if w.get('jit') else ''}): "
            f"{w['seconds'] / 60:.1f} min, {'stopped by hand' if w.get('stopped') else 'finished'} {w['finished']}"
           for w in walls]
          or ["- no wall time recorded"]),
        f"- total: {sum(w['seconds'] for w in walls) / 60:.1f} min" if walls else "",
        "", "## Per module", "",
        "| module | mutants | killed | timeout or crash | survived | no tests | equivalent | not judged | kill rate |",
        "|---|---|---|---|---|---|---|---|---|", *rows, "",
        "## Surviving mutants", "",
        "`mutmut show NAME` prints a mutant's diff. Equivalent: no input of the function's contract can tell it "
        "from the original (reason given).", "",
        "| mutant | status | change (removed -> added) | equivalent because |", "|---|---|---|---|",
        *[f"| `{name}` | {status} | `{_cell(r)}` -> `{_cell(a)}` | {reason or '**not equivalent: to kill**'} |"
          for _, name, status, r, a, reason in survivors],
        "",
    ]
    stale = [e for e, u in zip(equivalents, used) if not u]
    if stale:
        lines += ["## Stale equivalent entries (match no surviving mutant of this run)", "",
                  *[f"- `{e['function']}`: `{' / '.join(e['removed'])}` -> `{' / '.join(e['added'])}`" for e in stale], ""]
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    Path(out).write_text("\n".join(lines), encoding="utf-8")
    print(f"{out}: kill rate {rate:.1f} % ({totals['detected']}/{judged}), {totals['equivalent']} equivalent, "
          f"{totals['unjudged']} not judged")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "reports/mutants.md"))
