"""``<out>/tables/contenders.md``: per paper claim, how each contender compares with the paper's method (issue 16).

An experiment that ran contenders returns :class:`Finding` records (data); the runner stores them as
``<out>/contenders/<experiment>.json`` and rebuilds the markdown from every stored file, as ``claims.md`` is
rebuilt from ``claims/``. A run of an experiment without contenders removes that experiment's stored file, so
the page never speaks of tables that no longer hold the contender. With no stored file, no page: the paper
profile's outputs without contenders are the paper's.

Statistics (D33) are `fdd_ftc.stats`'s: a two-sided paired test over the seeds (``paired_test``: Wilcoxon
signed-rank from 6 pairs on, else the exact sign test) of the contender against the paper's method on the
claim's measure, and the Friedman mean ranks of every method over the seeds (or functions).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..atomic import write_text_atomic
from .. import stats

ALPHA = 0.05


@dataclass(frozen=True)
class Finding:
    """One line of the page: on ``claim``'s ``measure``, ``contender`` against ``versus`` (a paper method)."""

    experiment: str
    claim: str
    contender: str
    versus: str
    measure: str
    contender_value: str
    versus_value: str
    test: str
    verdict: str


def fmt(v) -> str:
    v = float(v)
    return "nan" if not np.isfinite(v) else f"{v:.4g}"


def finite_mean(v) -> float:
    """Mean over the finite values (the runs that did not diverge); NaN when there is none."""
    v = np.asarray(v, dtype=float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else float("nan")


def paired_verdict(contender: np.ndarray, paper: np.ndarray, *, lower_is_better: bool = True) -> tuple[str, str]:
    """``(test text, verdict)`` of the contender against the paper's method on paired samples (seeds).

    Pairs where either value is not finite (a diverged run) are left out and counted in the text; the verdict is
    "better" / "worse" at the 5 % level (two-sided), else "no significant difference"."""
    c, p = np.asarray(contender, dtype=float), np.asarray(paper, dtype=float)
    keep = np.isfinite(c) & np.isfinite(p)
    dropped = int((~keep).sum())
    note = f"; {dropped} pair(s) with a diverged run left out" if dropped else ""
    if keep.sum() == 0:
        return "no finite pair" + note, "not comparable (diverged)"
    r = stats.paired_test(c[keep], p[keep], alternative="two-sided")
    lower = r.wins  # pairs with the contender lower
    text = f"{r.test}, contender lower in {lower}/{r.n} pairs, two-sided p = {fmt(r.pvalue)}{note}"
    if not np.isfinite(r.pvalue) or r.pvalue >= ALPHA:
        return text, "no significant difference"
    better = (np.mean(c[keep]) < np.mean(p[keep])) == lower_is_better
    return text, "better" if better else "worse"


def friedman_text(samples: dict[str, np.ndarray]) -> str:
    """``"mean Friedman rank over n blocks: a 1.2, b 2.1, c 2.7 (p = ...)"``, or why it cannot be computed."""
    names = list(samples)
    data = np.column_stack([np.asarray(samples[k], dtype=float) for k in names])
    data = data[np.isfinite(data).all(axis=1)]
    if data.shape[0] < 2 or data.shape[1] < 3:
        return f"Friedman ranks not computable ({data.shape[0]} complete blocks, {data.shape[1]} methods)"
    res = stats.friedman(data, names)
    return (f"mean Friedman rank over {res.n_blocks} blocks (1 = lowest): "
            + ", ".join(f"{k} {res.mean_ranks[k]:.2f}" for k in names) + f" (Friedman p = {fmt(res.pvalue)})")


def status_findings(experiment: str, claim: str, statuses: dict[str, str]) -> list[Finding]:
    """A contender that failed or diverged: its own line, the error or the divergence as the verdict."""
    return [Finding(experiment, claim, name, "-", "run status", "-", "-", "-", text) for name, text in statuses.items()]


def candidate_findings(experiment: str, claims, name: str, versus: str, measure: str) -> list[Finding]:
    """A paper claim judged with the contender as its candidate (the ROC claims of E3 and E5): the claim's verdict,
    its evidence (cut at 300 characters) and "better" / "not better" / "not judged" (a diverged or missing number)."""
    said = {"REPRODUCED": "better", "NOT REPRODUCED": "not better"}
    return [Finding(experiment, c.id, name, versus, measure, c.verdict, "-",
                    c.evidence if len(c.evidence) <= 300 else c.evidence[:299] + "…", said.get(c.verdict, "not judged"))
            for c in claims]


def store(out_dir: Path, experiment: str, findings: list[Finding], provenance: dict) -> list[Path]:
    """Write (or, without findings, remove) ``contenders/<experiment>.json`` and rebuild ``tables/contenders.md``."""
    out_dir = Path(out_dir)
    path = out_dir / "contenders" / f"{experiment}.json"
    written = []
    if findings:
        payload = {"provenance": provenance, "findings": [asdict(f) for f in findings]}
        written.append(write_text_atomic(path, json.dumps(payload, indent=2, sort_keys=True) + "\n"))
    elif path.exists():
        path.unlink()
    page = out_dir / "tables" / "contenders.md"
    stored = sorted((out_dir / "contenders").glob("*.json")) if (out_dir / "contenders").is_dir() else []
    if stored:
        written.append(write_text_atomic(page, render(stored)))
    elif page.exists():
        page.unlink()
    return written


def _cell(s: str) -> str:
    return str(s).replace("|", "\\|").replace("\n", " ")


def render(paths) -> str:
    lines = ["# Contenders against the paper's methods", "",
             "Per paper claim: the contender against the paper's method on the same seeds and data, on the claim's "
             "measure. Tests from `fdd_ftc.stats` (two-sided paired test over seeds; Friedman mean ranks). "
             f"Verdict at the {ALPHA:g} level; 'better' means a lower error or cost.", ""]
    for p in paths:
        data = json.loads(Path(p).read_text(encoding="utf-8"))
        prov = data.get("provenance", {})
        eid = Path(p).stem
        lines += [f"## {eid}", "", "Profile " + str(prov.get("profile", "?")) + ", seeds " + str(prov.get("seeds", "?"))
                  + ", commit " + str(prov.get("commit", "?")) + ".", "",
                  "| claim | contender | versus | measure | contender value | versus value | test | verdict |",
                  "| --- | --- | --- | --- | --- | --- | --- | --- |"]
        for f in data["findings"]:
            lines.append("| " + " | ".join(_cell(f[k]) for k in ("claim", "contender", "versus", "measure", "contender_value",
                                                                  "versus_value", "test", "verdict")) + " |")
        lines.append("")
    return "\n".join(lines)
