"""`mutmut` (pinned 3.8.1, make mutants) that also mutates the package's numba kernels.

mutmut 3 skips every decorated function (its trampolines are copies of the function, and a decorator runs at
definition time), so the ``@njit(...)`` kernels -- the arithmetic the paper's tables come from -- would get no
mutant at all. Under ``NUMBA_DISABLE_JIT=1`` (set here for every group but a ``jit = true`` one, see
:func:`compiled`) ``njit(...)`` returns the Python function
unchanged, so a kernel's trampoline and its mutated copies are plain Python functions like any other, and the
decorator is harmless. This wrapper lifts the skip for functions whose only decorators are ``njit``/``njit(...)``
and runs mutmut's own command line; the decorator's arguments are still never mutated (mutmut skips
``Decorator`` nodes), and ``# pragma: no mutate`` still applies. mutmut forks its workers, so the patch reaches
them.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import sys
import time
import tomllib
from pathlib import Path

import libcst as cst
from mutmut.mutation import file_mutation

_original_skip = file_mutation.MutationVisitor._skip_node_and_children


def _is_njit(decorator: cst.Decorator) -> bool:
    d = decorator.decorator
    name = d.func if isinstance(d, cst.Call) else d
    return isinstance(name, cst.Name) and name.value == "njit"


def _skip_node_and_children(self, node: cst.CSTNode) -> bool:
    if isinstance(node, cst.FunctionDef) and node.decorators and all(map(_is_njit, node.decorators)):
        # judged as the same function without its decorator (pragmas, never-mutate names); its children as usual
        return _original_skip(self, node.with_changes(decorators=[])) or _pragma_skipped(self, node)
    return _original_skip(self, node)


def _pragma_skipped(self, node: cst.FunctionDef) -> bool:
    position = self.get_metadata(file_mutation.PositionProvider, node, None)
    if position and position.start.line in self._ignored_node_lines:
        self.ignored_functions.add(node.name.value)
        return True
    return False


GROUPS_ROOT = Path("mutants")  # gitignored; one mutmut working directory per group: mutants/<group>/
LINKED = ("fdd_ftc", "tests", "docs", "README.md", "benchmarks", "pyproject.toml")


def groups(pyproject: Path = Path("pyproject.toml")) -> dict[str, dict]:
    """The module groups of [tool.fdd_ftc.mutants] (pyproject.toml): each its modules and its test selection."""
    table = tomllib.loads(pyproject.read_text(encoding="utf-8"))["tool"]["fdd_ftc"]["mutants"]
    return {name: g for name, g in table.items() if isinstance(g, dict)}


def link_sources(name: str, root: Path) -> Path:
    """mutants/<name>/ with the project's sources, tests and configuration linked in (mutmut runs there)."""
    work = root / GROUPS_ROOT / name
    work.mkdir(parents=True, exist_ok=True)
    for entry in LINKED:
        link = work / entry
        if not link.exists():
            link.symlink_to(root / entry)
    return work


def _enter_group(name: str) -> None:
    """chdir to mutants/<name>/ (the sources linked in) and point mutmut's config at the group's files and tests."""
    from mutmut import configuration

    table = groups()
    if name not in table:
        raise SystemExit(f"tools/mutmut_run.py: --group must be one of {sorted(table)}, not {name!r}")
    work = link_sources(name, Path.cwd())
    os.chdir(work)
    configuration.reset_config()
    cfg = configuration.config()
    cfg.only_mutate = list(table[name]["modules"])
    cfg.pytest_add_cli_args_test_selection = [*table[name]["tests"], *cfg.pytest_add_cli_args_test_selection]


WALL_LOG = Path("mutants") / "wall_times.jsonl"  # one line per `run` of a group, read by tools/mutants_report.py


KERNEL_MARKERS = ("@njit", "njit(", "@formula")  # a module with a kernel, or a formula kernels inline


def compiled(name: str, spec: dict) -> bool:
    """Does group ``name`` run with the JIT on (``jit = true``)? Only a group without kernels may: a kernel's
    mutants exist only as Python (module docstring); the others' tests run faster compiled, and as `make test` runs
    them. Refuses a ``jit`` group whose modules hold a kernel (it would go unmutated)."""
    if not spec.get("jit", False):
        return False
    for pattern in spec["modules"]:
        for path in sorted(Path().glob(pattern)):
            if any(m in path.read_text(encoding="utf-8") for m in KERNEL_MARKERS):
                raise SystemExit(f"tools/mutmut_run.py: group {name} has jit = true, but {path} holds a kernel")
    return True


def _fast_tests_first() -> None:
    """Run a mutant's tests fastest first (mutmut passes them in set order): pytest stops at the first failure,
    so a killed mutant is judged sooner; a survivor runs them all either way, and no verdict changes."""
    from mutmut.runners.harness import PytestRunner
    from mutmut.state import state

    original = PytestRunner._pytest_args_regular_run

    def ordered(self, tests):
        durations = state().duration_by_test
        return original(self, sorted(tests, key=lambda t: (durations.get(t, 0.0), t)) if tests else tests)

    PytestRunner._pytest_args_regular_run = ordered


UNDETECTED_CODES = (0, 33)  # mutmut's exit codes of a survived and a no-tests mutant


PARKED = 34  # mutmut's "skipped": a mutant with any result is passed over by `run`
PARKED_LIST = "parked.json"  # mutants/<group>/parked.json: what a rejudge parked (mutmut refuses extra meta keys)


def _metas(group: str, home: Path):
    for meta in sorted((home / GROUPS_ROOT / group / "mutants").rglob("*.meta")):
        yield meta, json.loads(meta.read_text(encoding="utf-8"))


def _parked_list(group: str, home: Path) -> Path:
    return home / GROUPS_ROOT / group / PARKED_LIST


def reset_undetected(group: str, home: Path) -> tuple[int, int]:
    """Forget the survived and no-tests results of ``group`` (mutants/<group>/mutants/**.meta), so that the next
    ``run`` judges exactly those again, with the tests added since (mutmut collects the new tests' coverage
    itself), and keeps every other result, the survivors argued equivalent included. The mutants not judged yet
    are parked meanwhile (marked skipped, listed in mutants/<group>/parked.json; :func:`unpark`), so the
    rejudging does not also start on them.
    (``mutmut run NAME...`` would forget the rest of the group.) Returns (reset, parked)."""
    unpark(group, home)  # what a rejudge stopped without its clean-up left parked is parked again below
    equivalent = _argued_equivalent(group)
    reset, parked = 0, {}
    for meta, data in _metas(group, home):
        codes = data["exit_code_by_key"]
        for key, code in codes.items():
            if code in UNDETECTED_CODES and key not in equivalent:
                codes[key] = None
                reset += 1
            elif code is None:
                codes[key] = PARKED
                parked.setdefault(str(meta), []).append(key)
        meta.write_text(json.dumps(data, indent=4), encoding="utf-8")
    _parked_list(group, home).write_text(json.dumps(parked, indent=1), encoding="utf-8")
    return reset, sum(map(len, parked.values()))


def _argued_equivalent(group: str) -> set[str]:
    """The survivors of ``group`` that tools/mutants_equivalent.toml argues equivalent, matched as the report
    matches them: each survives every test by its reason, so judging it again would cost a whole test selection."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from mutants_report import change_key, equivalent_index, gather, load_equivalents

    index = equivalent_index(load_equivalents())
    _, diffs, _ = gather(only=group)
    return {name for name, diff in diffs.items() if change_key(name, diff) in index}


def unpark(group: str, home: Path) -> int:
    """Give the mutants :func:`reset_undetected` parked back their "not judged yet" state."""
    listed = _parked_list(group, home)
    if not listed.exists():
        return 0
    n = 0
    for path, keys in json.loads(listed.read_text(encoding="utf-8")).items():
        meta = Path(path)
        if not meta.exists():
            continue
        data = json.loads(meta.read_text(encoding="utf-8"))
        for key in keys:
            if data["exit_code_by_key"].get(key) == PARKED:
                data["exit_code_by_key"][key] = None
                n += 1
        meta.write_text(json.dumps(data, indent=4), encoding="utf-8")
    listed.unlink()
    return n


def main(argv: list[str]) -> int:
    if argv[:1] != ["--group"] or len(argv) < 3:
        print("usage: tools/mutmut_run.py --group NAME [--fresh] MUTMUT-ARGS... | --group NAME rejudge "
              "[MUTMUT-RUN-ARGS...]", file=sys.stderr)
        return 2
    group, argv = argv[1], argv[2:]
    fresh = argv[:1] == ["--fresh"]  # a clean run: the group's earlier results, here and saved, are not used
    argv = argv[1:] if fresh else argv
    # a job started in the background (`make mutants &`, nohup) inherits SIGINT ignored; restored, `kill -INT PID`
    # stops a run as Ctrl-C does: mutmut stops its workers, keeps every result so far, and the wall line is written
    # (marked stopped: mutmut itself catches the KeyboardInterrupt)
    interrupted = []

    def interrupt(signum, frame):
        interrupted.append(True)
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, interrupt)
    rejudge, home = argv[0] == "rejudge", Path.cwd()
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import mutants_results  # noqa: PLC0415  (tools/mutants_results.py: the results kept in reports/mutants/)

    if fresh:
        shutil.rmtree(home / GROUPS_ROOT / group / "mutants", ignore_errors=True)
    elif mutants_results.restore(group, home):
        print(f"tools/mutmut_run.py: {group}'s results restored from {mutants_results.saved_path(group, home)}")
    if rejudge:  # the survivors again, after new tests: `run` on just those
        reset, parked = reset_undetected(group, home)
        print(f"tools/mutmut_run.py: {reset} survived or untested mutants of {group} to judge again "
              f"({parked} not judged yet left for a later run)")
        argv = ["run", *argv[1:]]
    elif argv[:1] == ["run"]:
        unpark(group, home)  # what a stopped rejudge left parked is judged by a plain run
    jit = compiled(group, groups().get(group, {"modules": []}))
    # set before mutmut imports the package (numba reads it once); the forked workers inherit it
    os.environ["NUMBA_DISABLE_JIT"] = "0" if jit else "1"
    _enter_group(group)
    _fast_tests_first()
    if not jit:  # compiled, a kernel's trampoline would be compiled by numba, which cannot call mutmut's dispatch
        file_mutation.MutationVisitor._skip_node_and_children = _skip_node_and_children
    from mutmut.__main__ import cli

    start = time.monotonic()
    try:
        cli.main(args=argv, prog_name="mutmut", standalone_mode=False)
    finally:
        if rejudge:
            unpark(group, home)
        if argv[:1] == ["run"]:
            WALL_LOG.parent.mkdir(exist_ok=True)
            with WALL_LOG.open("a", encoding="utf-8") as f:
                f.write(json.dumps({"group": group, "args": argv[1:], "jit": jit, "seconds": round(time.monotonic() - start, 1),
                                    "finished": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                                    **({"stopped": "Ctrl-C / kill -INT"} if interrupted else {})}) + "\n")
            mutants_results.save(group, home)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
