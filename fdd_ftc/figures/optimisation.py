"""Optimiser convergence: the NTSC tuning cost (E7, "Fig. 3" of the brief) and Table 3's benchmark curves (E6).

Best-so-far curves (`fdd_ftc.optim.History`) are step functions of the evaluation count; runs of one method
share the grid ``nfev[k] = k * pop_size`` (the last entry may be a partial iteration). A run that stopped
early is held at its final value (`fdd_ftc.bands.stack_histories`): the best-so-far cannot change after the
last evaluation.

Note: the paper's Fig. 3 is the flowchart of NTSC-IT2FSBO; the figure drawn here is the tuning cost of that
algorithm against SBO (E7), which is what the paper's claim about Fig. 3 is about.
"""

from __future__ import annotations

import math

import numpy as np

from .. import style
from ..bands import quantile_band, stack_histories
from ..errors import ConfigError
from .canvas import figure_style, new_figure

ERROR_FLOOR = 1e-12  # Table 3 curves: best − f_min at or below this (the minimum reached) is drawn at the floor


def _history(h):
    """``(nfev, best)`` of a History, an OptimizeResult (its ``.history``) or a bare best-so-far array."""
    h = getattr(h, "history", h)
    if hasattr(h, "best"):
        return np.asarray(h.nfev, dtype=float), np.asarray(h.best, dtype=float)
    best = np.asarray(h, dtype=float).reshape(-1)
    return np.arange(best.size, dtype=float), best


def tuning_convergence(histories: dict, *, reference: dict | None = None, log_y: bool | None = None, title: str | None = None):
    """Median best cost over evaluations with the interquartile band, per method (E7: IT2FSBO vs SBO).

    ``histories``: ``{method: [History | OptimizeResult, ...]}`` (one entry per run); ``reference``:
    optional ``{label: cost}`` drawn as horizontal lines (e.g. the untuned gains); ``log_y``: default log
    when the curves span more than a decade.
    """
    if not histories or any(len(v) == 0 for v in histories.values()):
        raise ConfigError("histories", {k: len(v) for k, v in histories.items()}, "needs at least one run per method")
    curves = {}
    for m, runs in histories.items():
        pairs = [_history(h) for h in runs]
        longest = max(pairs, key=lambda p: p[0].size)[0]
        for nf, _ in pairs:
            if not np.array_equal(nf[:-1], longest[: nf.size - 1]):
                raise ConfigError(f"histories[{m!r}]", nf.size, "every run of a method must share the evaluation grid nfev")
        curves[m] = (longest, quantile_band(stack_histories([b for _, b in pairs])))
    n_runs = {m: len(v) for m, v in histories.items()}
    runs_txt = ", ".join(f"{style.label(m)} {n}" for m, n in n_runs.items())
    caption = title or (f"NTSC tuning cost (D21) over evaluations: median best-so-far (line) and interquartile range "
                        f"(shaded) over the runs ({runs_txt}).")
    vals = np.concatenate([np.r_[b.lower, b.upper] for _, b in curves.values()])
    vals = vals[np.isfinite(vals) & (vals > 0)]
    if log_y is None:
        log_y = bool(vals.size and vals.max() / vals.min() > 10)
    with figure_style():
        fig = new_figure(420, caption=caption)
        ax = fig.subplots()
        for m, (nf, b) in curves.items():
            c = style.mpl_color(m)
            ax.fill_between(nf, b.lower, b.upper, step="post", color=c, alpha=0.2, lw=0,
                            label=f"{style.label(m)} interquartile range ({n_runs[m]} runs)")
            ax.plot(nf, b.center, color=c, lw=1.8, drawstyle="steps-post", label=f"{style.label(m)} median")
        for lab, cost in (reference or {}).items():
            ax.axhline(float(cost), color=style.mpl_color("reference"), lw=1.0, ls="--", label=lab)
        if log_y:
            ax.set_yscale("log")
        ax.set_xlabel("cost evaluations")
        ax.set_ylabel("best cost J = ITAE + 1e-4 ∫u² dt")
        ax.set_xlim(0, max(nf[-1] for nf, _ in curves.values()))
        ax.legend(loc="best", ncol=1)
    return fig


def benchmark_convergence(curves: dict, f_min: dict, *, evals_per_iteration: int | None = None, ncols: int = 4,
                          title: str | None = None):
    """Table 3's median convergence curves, one small panel per function, every algorithm, log scale.

    ``curves``: ``{(function, algorithm): [best-so-far array, ...]}`` on one iteration grid per function;
    ``f_min``: ``{function: known minimum}``; the panels show the median over runs of ``best − f_min``
    (values <= ``ERROR_FLOOR`` drawn at the floor). ``evals_per_iteration`` (the population) labels the x axis
    in evaluations instead of iterations.
    """
    if not curves:
        raise ConfigError("curves", curves, "needs {(function, algorithm): [best-so-far arrays]}")
    functions = list(dict.fromkeys(f for f, _ in curves))
    algorithms = list(dict.fromkeys(a for _, a in curves))
    missing = [f for f in functions if f not in f_min]
    if missing:
        raise ConfigError("f_min", sorted(f_min), f"needs the known minimum of {missing}")
    rows = math.ceil(len(functions) / ncols)
    scale = 1 if evals_per_iteration is None else int(evals_per_iteration)
    runs = sorted({len(v) for v in curves.values()})
    caption = title or (
        f"Median over runs ({'/'.join(map(str, runs))} per algorithm) of the best-so-far error best − f_min per "
        f"{'evaluation' if evals_per_iteration else 'iteration'}, every benchmark function (Table 3), log scale; "
        f"errors <= {ERROR_FLOOR:g} are drawn at {ERROR_FLOOR:g}."
    )
    with figure_style():
        fig = new_figure(80 + 165 * rows, caption=caption)
        axes = np.atleast_1d(fig.subplots(rows, ncols, squeeze=False)).reshape(-1)
        for ax, fn in zip(axes, functions):
            for a in algorithms:
                if (fn, a) not in curves:
                    continue
                med = np.median(stack_histories(curves[(fn, a)], field=f"curves[{fn!r}, {a!r}]"), axis=0)
                err = np.maximum(med - float(f_min[fn]), ERROR_FLOOR)
                ax.plot(np.arange(err.size) * scale, err, color=style.mpl_color(a), lw=1.2, label=style.label(a))
            ax.set_yscale("log")
            ax.set_title(fn, fontsize=8.5, pad=2)
            ax.tick_params(labelsize=7)
        for ax in axes[len(functions):]:
            ax.set_visible(False)
        for ax in axes[: len(functions)]:
            if ax.get_subplotspec().is_first_col():
                ax.set_ylabel("best − f_min", fontsize=7.5)
            if ax.get_subplotspec().is_last_row() or ax is axes[len(functions) - 1] or \
                    not axes[min(len(axes) - 1, list(axes).index(ax) + ncols)].get_visible():
                ax.set_xlabel("evaluations" if evals_per_iteration else "iteration", fontsize=7.5)
        h, lab = axes[0].get_legend_handles_labels()
        fig.legend(h, lab, loc="outside upper center", ncol=len(lab))
    return fig
