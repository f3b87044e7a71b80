"""The claims at a glance: the verdict of every claim as a coloured grid, and the claims x readings matrix.

Verdicts are ``REPRODUCED`` / ``NOT REPRODUCED`` / ``NOT JUDGED`` (`fdd_ftc.style.VERDICTS`); each cell carries
the verdict's symbol (✓ ✗ –) as well as its colour, so the grid reads without colour vision and in print.
"""

from __future__ import annotations

import textwrap
from collections import Counter

import numpy as np
import pandas as pd
from matplotlib.patches import Patch, Rectangle

from .. import style
from ..errors import ConfigError
from .canvas import WIDTH_PX, figure_style, new_figure


def _check_verdict(v, where: str) -> str:
    v = str(v).strip().upper()
    if v not in style.VERDICTS:
        raise ConfigError(where, v, f"must be one of {style.VERDICTS}")
    return v


def _legend(fig, counts: Counter, loc: str = "outside upper center") -> None:
    handles = [Patch(facecolor=style.hex_color(style.VERDICT_COLORS[v]), edgecolor="#555555", lw=0.5,
                     label=f"{style.VERDICT_SYMBOLS[v]} {v} ({counts.get(v, 0)})") for v in style.VERDICTS]
    fig.legend(handles=handles, loc=loc, ncol=3)


def claims_summary(claims, *, title: str | None = None):
    """One row per experiment, one cell per claim (its id without the experiment prefix), coloured by verdict.

    ``claims``: an iterable of ``(experiment, claim id, verdict)``.
    """
    rows: dict[str, list[tuple[str, str]]] = {}
    for i, item in enumerate(claims):
        try:
            exp, cid, verdict = item
        except (TypeError, ValueError):
            raise ConfigError(f"claims[{i}]", item, "must be (experiment, claim id, verdict)") from None
        rows.setdefault(str(exp), []).append((str(cid), _check_verdict(verdict, f"claims[{i}].verdict")))
    if not rows:
        raise ConfigError("claims", [], "needs at least one (experiment, claim id, verdict)")
    counts = Counter(v for cells in rows.values() for _, v in cells)
    ncol = max(len(c) for c in rows.values())
    cell_w = (WIDTH_PX - 90) / ncol  # px
    chars = max(8, int(cell_w / 6.2))  # about 6 px per character at 7.5 pt
    total = sum(counts.values())
    caption = title or (f"Verdicts of the paper's claims, one row per experiment: {counts.get('REPRODUCED', 0)} of "
                        f"{total} reproduced, {counts.get('NOT REPRODUCED', 0)} not reproduced, "
                        f"{counts.get('NOT JUDGED', 0)} not judged.")
    with figure_style():
        fig = new_figure(90 + 46 * len(rows), caption=caption)
        ax = fig.subplots()
        for r, (exp, cells) in enumerate(rows.items()):
            for c, (cid, v) in enumerate(cells):
                short = cid[len(exp) + 1 :] if cid.lower().startswith(exp.lower() + "-") else cid
                ax.add_patch(Rectangle((c + 0.03, r + 0.06), 0.94, 0.88, facecolor=style.hex_color(style.VERDICT_COLORS[v]),
                                       edgecolor="#555555", lw=0.5))
                text = "\n".join(textwrap.wrap(short, chars, break_on_hyphens=True)[:2])
                ax.text(c + 0.5, r + 0.5, f"{style.VERDICT_SYMBOLS[v]} {text}", ha="center", va="center", fontsize=7.5)
        ax.set_xlim(0, ncol)
        ax.set_ylim(len(rows), 0)
        ax.set_yticks(np.arange(len(rows)) + 0.5, list(rows))
        ax.set_xticks([])
        ax.grid(False)
        for side in ("left", "bottom"):
            ax.spines[side].set_visible(False)
        ax.tick_params(length=0)
        _legend(fig, counts)
    return fig


def claims_matrix(verdicts: pd.DataFrame, numbers: pd.DataFrame | None = None, *, title: str | None = None):
    """The claims x readings matrix: rows claim ids, columns reading names, cells coloured by verdict.

    ``numbers``: optional frame of the same shape with a short deciding number (or text) per cell, printed in it.
    A missing cell (NaN) is drawn blank.
    """
    if not isinstance(verdicts, pd.DataFrame) or verdicts.empty:
        raise ConfigError("verdicts", type(verdicts).__name__, "must be a non-empty DataFrame (claims x readings)")
    if numbers is not None and (list(numbers.index) != list(verdicts.index) or list(numbers.columns) != list(verdicts.columns)):
        raise ConfigError("numbers", numbers.shape, f"must have the verdicts' index and columns {verdicts.shape}")
    n_rows, n_cols = verdicts.shape
    head_h = 6.0 * max(len(str(c)) for c in verdicts.columns) * 0.75 + 30  # rotated reading names
    height = int(min(2400, 70 + head_h + 22 * n_rows))
    counts: Counter = Counter()
    caption = title or (f"Claims x readings: the verdict of each claim ({n_rows}) under each reading of the paper "
                        f"({n_cols}); the first column is the literal reading" + (", cells give the deciding number." if numbers is not None else "."))
    with figure_style():
        fig = new_figure(height, caption=caption)
        ax = fig.subplots()
        for r, cid in enumerate(verdicts.index):
            for c, col in enumerate(verdicts.columns):
                raw = verdicts.iat[r, c]
                if raw is None or (isinstance(raw, float) and np.isnan(raw)):
                    continue
                v = _check_verdict(raw, f"verdicts[{cid!r}, {col!r}]")
                counts[v] += 1
                ax.add_patch(Rectangle((c, r), 1, 1, facecolor=style.hex_color(style.VERDICT_COLORS[v]), edgecolor="white", lw=1.0))
                text = style.VERDICT_SYMBOLS[v]
                if numbers is not None:
                    num = numbers.iat[r, c]
                    if not (num is None or (isinstance(num, float) and np.isnan(num))):
                        text += " " + (f"{num:.3g}" if isinstance(num, (float, np.floating)) else str(num))
                ax.text(c + 0.5, r + 0.5, text, ha="center", va="center", fontsize=7 if n_cols <= 12 else 6)
        ax.set_xlim(0, n_cols)
        ax.set_ylim(n_rows, 0)
        ax.set_xticks(np.arange(n_cols) + 0.5, [str(c) for c in verdicts.columns], rotation=60, ha="left", fontsize=7)
        ax.xaxis.tick_top()
        ax.set_yticks(np.arange(n_rows) + 0.5, [str(i) for i in verdicts.index], fontsize=7)
        ax.grid(False)
        ax.tick_params(length=0)
        for side in ax.spines.values():
            side.set_visible(False)
        _legend(fig, counts, "outside lower center")
    return fig
