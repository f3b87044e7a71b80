"""docs/decisions.md and docs/equations.md stay in step with the code that cites them.

- every SPEC decision the code cites (``D14``) has an anchor ``## D14`` in docs/decisions.md, and the
  decisions there are numbered D1..Dn without a gap;
- every equation the code cites (``Eq. 15``, ``Eqs. 16-19``, ``Eqs. 25 and 29``) has an entry ``### Eq. N``
  in docs/equations.md (implemented, or listed there as not implemented), as do Algorithms 1 and 2;
- every code location the two documents name (`` `fdd_ftc/x.py:Class.method` ``) exists;
- every in-document link (``#d14``, ``decisions.md#eq-15``) points at a heading that exists.
"""

import ast
import re
from functools import lru_cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
DECISIONS = DOCS / "decisions.md"
EQUATIONS = DOCS / "equations.md"
# where decisions and equations are cited: the package, its tests, benchmarks and reproduce scripts
SOURCES = [p for d in ("fdd_ftc", "tests", "benchmarks", "reproduce") for p in sorted((ROOT / d).rglob("*"))
           if p.suffix in (".py", ".toml") and p.name != "test_docs.py"]
PAPER_EQUATIONS = 38  # the paper numbers its equations 1..38
D_CITATION = re.compile(r"(?<![\w∂])D(\d+)\b(?!\s*=)")  # not `D11 = ...` / `∂D11` (inertia-matrix entries)
NOQA = re.compile(r"noqa:\s*[A-Z]\d+(\s*,\s*[A-Z]\d+)*")  # linter codes such as pydocstyle's D401
EQ_CITATION = re.compile(r"\bEqs?\.\s*\(?(\d+)\)?((?:\s*(?:-|–|/|,|and)\s*\d+\b)*)")
CODE_REF = re.compile(r"`((?:fdd_ftc|tests|benchmarks|reproduce)/[\w/]+\.py)(?::([\w.]+))?`((?:,\s+`[\w.]+`)*)")


def _text(path: Path) -> str:
    return path.read_text(encoding="utf-8")


def _headings(path: Path, level: str) -> list[str]:
    return re.findall(rf"^{level} (.+?)\s*$", _text(path), flags=re.M)


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def _cited_decisions() -> dict[int, list[str]]:
    where: dict[int, list[str]] = {}
    for path in SOURCES:
        for lineno, line in enumerate(_text(path).splitlines(), 1):
            for m in D_CITATION.finditer(NOQA.sub("", line)):
                where.setdefault(int(m.group(1)), []).append(f"{path.relative_to(ROOT)}:{lineno}")
    return where


def _equation_numbers(first: str, rest: str) -> list[int]:
    """``("16", "-19")`` -> 16..19; ``("25", " and 29")`` -> 25, 29; ``("25", "/29")`` -> 25, 29."""
    numbers, previous = [int(first)], int(first)
    for sep, num in re.findall(r"\s*(-|–|/|,|and)\s*(\d+)", rest):
        n = int(num)
        numbers.extend(range(previous + 1, n + 1) if sep in "-–" else [n])
        previous = n
    return numbers


def _cited_equations() -> dict[int, list[str]]:
    where: dict[int, list[str]] = {}
    for path in SOURCES:
        for lineno, line in enumerate(_text(path).splitlines(), 1):
            for m in EQ_CITATION.finditer(line):
                for n in _equation_numbers(m.group(1), m.group(2)):
                    where.setdefault(n, []).append(f"{path.relative_to(ROOT)}:{lineno}")
    return where


def _decision_anchors() -> list[int]:
    return [int(h[1:]) for h in _headings(DECISIONS, "##") if re.fullmatch(r"D\d+", h)]


def _equation_entries() -> dict[str, str]:
    """``{"Eq. 15": section text}`` for every ``### Eq. N`` / ``### Algorithm N`` of equations.md."""
    parts = re.split(r"^### (.+?)\s*$", _text(EQUATIONS), flags=re.M)
    return {title: body for title, body in zip(parts[1::2], parts[2::2])}


def test_the_citation_patterns_find_and_skip_what_they_should():
    assert [m.group(1) for m in D_CITATION.finditer("(D13-D15) D14: ... D11 = a + 2b, ∂D12/∂θ2")] == ["13", "15", "14"]
    assert not D_CITATION.findall(NOQA.sub("", "def f():  # noqa: D401 - hook"))
    found = [_equation_numbers(m.group(1), m.group(2)) for m in EQ_CITATION.finditer(
        "Eq. 15 guard; Eqs. 16-19, fixed; Eqs. 25 and 29; Eqs. 25/29 carry; Eq. 38, Eq. 16; Eq. (20)")]
    assert found == [[15], [16, 17, 18, 19], [25, 29], [25, 29], [38], [16], [20]]


def test_the_code_cites_decisions_and_equations():
    # the scan must see the citations, else the tests below would pass on nothing
    assert {2, 14, 26} <= set(_cited_decisions())
    assert {15, 20, 29} <= set(_cited_equations())


def test_every_cited_decision_has_an_anchor():
    anchors = set(_decision_anchors())
    missing = {f"D{d}": where[:3] for d, where in sorted(_cited_decisions().items()) if d not in anchors}
    assert not missing, f"decisions cited in the code without a '## D<n>' section in docs/decisions.md: {missing}"


def test_decisions_are_numbered_without_gaps_and_once_each():
    anchors = _decision_anchors()
    assert anchors == list(range(1, len(anchors) + 1)), anchors
    assert len(anchors) >= max(_cited_decisions())


def test_every_cited_equation_has_an_entry():
    entries = _equation_entries()
    missing = {f"Eq. {n}": where[:3] for n, where in sorted(_cited_equations().items()) if f"Eq. {n}" not in entries}
    assert not missing, f"equations cited in the code without a '### Eq. N' entry in docs/equations.md: {missing}"


def test_every_paper_equation_and_both_algorithms_have_an_entry():
    entries = _equation_entries()
    for title in [f"Eq. {n}" for n in range(1, PAPER_EQUATIONS + 1)] + ["Algorithm 1", "Algorithm 2"]:
        assert title in entries, title
    # an entry either names the code that implements it or says it is not implemented
    for title, body in entries.items():
        assert "Code:" in body or "*Not implemented*" in body, title


@lru_cache(maxsize=None)
def _defined_names(path: Path) -> dict[str, set[str]]:
    """``{top-level name: names defined in its body}`` (functions, classes, assignments) of a Python file."""
    tree = ast.parse(_text(path))

    def names(nodes):
        out = {}
        for node in nodes:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                out[node.name] = set(names(node.body)) if isinstance(node, ast.ClassDef) else set()
            elif isinstance(node, ast.Assign):
                for t in node.targets:
                    for n in ast.walk(t):
                        if isinstance(n, ast.Name):
                            out[n.id] = set()
            elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                out[node.target.id] = set()
        return out

    return names(tree.body)


def _code_references():
    for doc in (DECISIONS, EQUATIONS):
        for m in CODE_REF.finditer(_text(doc)):
            path, first, more = m.group(1), m.group(2), m.group(3)
            names = ([first] if first else []) + re.findall(r"`([\w.]+)`", more or "")
            yield doc.name, path, names


def test_the_documents_name_code_that_exists():
    refs = list(_code_references())
    assert len(refs) > 50  # the pattern finds the references
    bad = []
    for doc, path, names in refs:
        file = ROOT / path
        if not file.is_file():
            bad.append(f"{doc}: {path} does not exist")
            continue
        defined = _defined_names(file)
        for name in names:
            head, *rest = name.split(".")
            if head not in defined or (rest and rest[0] not in defined[head]):
                bad.append(f"{doc}: {path}:{name} is not defined there")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("doc", [DECISIONS, EQUATIONS], ids=lambda p: p.name)
def test_links_between_the_documents_resolve(doc):
    anchors = {p.name: {_slug(h) for lvl in ("#", "##", "###") for h in _headings(p, lvl)} for p in (DECISIONS, EQUATIONS)}
    links = re.findall(r"\]\(([\w.]*)#([\w-]+)\)", _text(doc))
    assert links
    broken = [f"{target or doc.name}#{anchor}" for target, anchor in links if anchor not in anchors[target or doc.name]]
    assert not broken, broken


def test_readme_points_to_both_documents():
    readme = _text(ROOT / "README.md")
    for target in ("docs/decisions.md", "docs/equations.md"):
        assert f"]({target})" in readme, target
