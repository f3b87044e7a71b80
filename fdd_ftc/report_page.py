"""The report page: ``<out>/README.md``, one page a git host renders, built from what the experiments wrote.

For each experiment, in id order: its figures (``figures/<experiment>_*.png``, captions read from the PNG's
``Description`` entry, `fdd_ftc.figures.save_figure`), its claims with verdicts (``claims/<experiment>.json``)
and its tables (``tables/*.md``, assigned by the ``experiment:`` line of their provenance header; a table of
at most ``INLINE_ROWS`` rows is shown inline, every table is linked). Figures not named for an experiment
(``figures/claims_summary.png`` ...) go to the top, with the count of verdicts.

Claims files are read by `fdd_ftc.reports.read_claims_file` (validated, the verdict re-derived from the stored
measurements and criterion): ``REPRODUCED`` / ``NOT REPRODUCED`` / ``NOT JUDGED``.

Every link is relative to the page and points to a file that exists; the page depends only on the files
(sorted, no time stamps), so the same outputs give the same page.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import quote

from .atomic import write_text_atomic
from .style import VERDICT_SYMBOLS, VERDICTS

INLINE_ROWS = 20
PAGE_NAME = "README.md"
_EID = re.compile(r"^(e\d+)(?:_|$)")


@dataclass
class Section:
    experiment: str
    figures: list[tuple[str, str]] = field(default_factory=list)  # (relative path, caption)
    tables: list[dict] = field(default_factory=list)  # {"path", "title", "rows", "table"}
    claims: list[dict] = field(default_factory=list)  # {"id", "statement", "evidence", "verdict"}
    provenance: dict = field(default_factory=dict)


def _order(eid: str):
    m = re.match(r"^e(\d+)$", eid)
    return (0, int(m.group(1)), "") if m else (1, 0, eid)


def read_claims(path: Path) -> tuple[str, dict, list[dict]]:
    """``(experiment, provenance, claims)`` of one claims file, read and re-judged by
    `fdd_ftc.reports.read_claims_file` (one reader for every claims file; a malformed file is a ConfigError)."""
    from .reports import read_claims_file

    prov, claims = read_claims_file(Path(path))
    rows = [{"id": c.id, "statement": c.statement, "evidence": c.evidence, "verdict": c.verdict} for c in claims]
    return str(prov["experiment"]), prov, rows


def claim_rows(out_dir: str | Path) -> list[tuple[str, str, str]]:
    """``(experiment, claim id, verdict)`` of every claims file under ``out_dir/claims``, in experiment order:
    the input of `fdd_ftc.figures.claims_summary`."""
    rows = []
    for f in sorted((Path(out_dir) / "claims").glob("*.json")):
        eid, _, claims = read_claims(f)
        rows += [(eid, c["id"], c["verdict"]) for c in claims]
    return sorted(rows, key=lambda r: _order(r[0]))  # stable: claim order kept within an experiment


def _table_info(path: Path) -> dict:
    lines = path.read_text(encoding="utf-8").splitlines()
    title = next((ln[2:].strip() for ln in lines if ln.startswith("# ")), path.stem)
    meta = {}
    for ln in lines:
        m = re.match(r"^- (\w+): (.*)$", ln)
        if m:
            meta.setdefault(m.group(1), m.group(2))
    table = []
    for ln in lines:
        if ln.startswith("|"):
            table.append(ln)
        elif table:
            break
    return {"title": title, "meta": meta, "table": table, "rows": max(0, len(table) - 2)}


def _caption(path: Path) -> str:
    try:
        from PIL import Image

        with Image.open(path) as img:
            return str(img.info.get("Description", "")).strip()
    except Exception:  # an unreadable PNG is still linked, under its file name
        return ""


def collect(out_dir: str | Path) -> tuple[list[Section], list[tuple[str, str]]]:
    """The sections per experiment and the overview figures (not named for an experiment)."""
    out = Path(out_dir)
    sections: dict[str, Section] = {}
    sec = lambda eid: sections.setdefault(eid, Section(eid))
    for f in sorted((out / "claims").glob("*.json")):
        eid, prov, claims = read_claims(f)
        s = sec(eid)
        s.claims, s.provenance = claims, prov
    for f in sorted((out / "tables").glob("*.md")):
        info = _table_info(f)
        eid = info["meta"].get("experiment") or (_EID.match(f.stem).group(1) if _EID.match(f.stem) else "other")
        sec(eid).tables.append({"path": f.relative_to(out).as_posix(), **info})
    overview = []
    for f in sorted((out / "figures").glob("*.png")):
        rel, cap = f.relative_to(out).as_posix(), _caption(f)
        m = _EID.match(f.stem)
        (sec(m.group(1)).figures if m else overview).append((rel, cap))
    return [sections[k] for k in sorted(sections, key=_order)], overview


def _cell(text: str) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


def _link(rel: str) -> str:
    return quote(rel, safe="/._-")


def _verdict(v: str) -> str:
    return f"{VERDICT_SYMBOLS[v]} **{v}**"


def build_report_page(out_dir: str | Path, *, titles: dict[str, tuple[str, str]] | None = None) -> str:
    """The page as markdown. ``titles``: ``{experiment: (title, what it reproduces)}``, default the registry's."""
    out = Path(out_dir)
    if titles is None:
        from .experiments import all_experiments

        titles = {e.id: (e.title, e.reproduces) for e in all_experiments()}
    sections, overview = collect(out)
    rows = [c["verdict"] for s in sections for c in s.claims]
    counts = {v: rows.count(v) for v in VERDICTS}
    profiles = sorted({str(s.provenance.get("profile")) for s in sections if s.provenance.get("profile")} |
                      {t["meta"]["profile"] for s in sections for t in s.tables if "profile" in t["meta"]})
    lines = [
        "# Results of the reproduction",
        "",
        f"Generated by `fdd-ftc reproduce` from the files in this folder (profile {', '.join(f'`{p}`' for p in profiles) or 'unknown'}). "
        "Each experiment below shows its figures, the paper's claims it checks with the verdict, and its tables.",
        "",
        f"**Claims:** {counts['REPRODUCED']} of {len(rows)} reproduced, {counts['NOT REPRODUCED']} not reproduced, "
        f"{counts['NOT JUDGED']} not judged.",
        "",
    ]
    for rel, cap in overview:
        lines += [f"![{Path(rel).stem}]({_link(rel)})", ""] + ([f"*{_cell(cap)}*", ""] if cap else [])
    extras = [name for name in ("claims.md", "timings.md") if (out / name).exists()]
    if extras:
        lines += ["Also: " + ", ".join(f"[{n}]({_link(n)})" for n in extras) + ".", ""]
    lines += ["## Contents", ""]
    for s in sections:
        title, what = titles.get(s.experiment, ("", ""))
        anchor = s.experiment
        lines.append(f"- [{s.experiment}: {title or 'outputs'}](#{anchor})" + (f" ({what})" if what else ""))
    lines.append("")
    for s in sections:
        title, what = titles.get(s.experiment, ("", ""))
        lines += [f'<a id="{s.experiment}"></a>', "", f"## {s.experiment}: {title or 'outputs'}" + (f" ({what})" if what else ""), ""]
        prov = s.provenance
        if prov:
            seeds = prov.get("seeds") or []
            lines += [f"Profile `{prov.get('profile', '?')}`, {len(seeds)} seed(s), commit `{prov.get('commit', '?')}`.", ""]
        rrd = out / "rrd" / f"{s.experiment}.rrd"
        if rrd.exists():
            lines += [f"Recording: `rrd/{s.experiment}.rrd` (open with `rerun`; not committed, `make reproduce` writes it).", ""]
        for rel, cap in s.figures:
            lines += [f"![{Path(rel).stem}]({_link(rel)})", ""] + ([f"*{_cell(cap)}*", ""] if cap else [])
        if s.claims:
            lines += ["| claim | statement | verdict |", "|---|---|---|"]
            lines += [f"| {_cell(c['id'])} | {_cell(c['statement'])} | {_verdict(c['verdict'])} |" for c in s.claims]
            lines += ["", "<details><summary>evidence</summary>", ""]
            lines += [f"- **{_cell(c['id'])}**: {_cell(c['evidence'])}" for c in s.claims]
            lines += ["", "</details>", ""]
        for tb in sorted(s.tables, key=lambda tb: (not Path(tb["path"]).stem.startswith("table"), tb["path"])):
            lines.append(f"**[{_cell(tb['title'])}]({_link(tb['path'])})** ({tb['rows']} rows)")
            lines.append("")
            if 0 < tb["rows"] <= INLINE_ROWS:
                lines += [*tb["table"], ""]
    return "\n".join(lines).rstrip() + "\n"


def write_report_page(out_dir: str | Path, *, titles: dict | None = None) -> Path:
    """Write ``<out_dir>/README.md`` atomically; return its path."""
    return write_text_atomic(Path(out_dir) / PAGE_NAME, build_report_page(out_dir, titles=titles))


OVERVIEW_FIGURE = "claims_summary"


def write_overview(out_dir: str | Path) -> list[Path]:
    """After ``reproduce all``: ``figures/claims_summary.png`` (`fdd_ftc.figures.claims_summary`, when there are
    claims) and the report page ``README.md``; return the paths written."""
    from .figures import claims_summary, save_figure

    out = Path(out_dir)
    written = []
    rows = claim_rows(out)
    if rows:
        written.append(save_figure(claims_summary(rows), out / "figures" / f"{OVERVIEW_FIGURE}.png"))
    written.append(write_report_page(out))
    return written
