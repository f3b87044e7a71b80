"""Figs. 4 and 5: true states against the filters' estimates, and the estimation errors with their Monte Carlo band.

One row per state (θ1, θ2, θ̇1, θ̇2). Left: the true state and each filter's estimate of one run (seed 0 by
default, the paper's single run). Right: that run's error ``x̂ − x`` per filter, and the band ``±RMS_k``
(`fdd_ftc.bands.rms_band`) of the error over all runs, shaded in the filter's colour.

Decision (the brief leaves the band open): the band is drawn around 0 in the error panels, not around the
truth in the state panels: the errors are 10² - 10³ times smaller than the states, so a band around the
truth would be invisible; ``±RMS`` is the pointwise quantity whose mean square over a window is what Table
5 / 6 aggregate, so the band and the table speak of the same number. Error axes are fitted to ``t >=
fit_after`` (1 s, D24): the start-up transient from ``x̂0 = 0`` is cut at the top, as the tables' second
column excludes it. State axes are fitted to the truth and the estimates, at most twice the truth's range
beyond it (a diverging estimate leaves the axes rather than flattening the truth).
"""

from __future__ import annotations

import numpy as np

from .. import style
from ..bands import rms_band
from ..errors import ConfigError
from .canvas import decimate, decimate_band, diverged_time, figure_style, finite_limits, new_figure, shade_intervals

STATES = ("theta1", "theta2", "dtheta1", "dtheta2")


def _estimates(sim, filters: dict) -> dict[str, np.ndarray]:
    if not filters:
        raise ConfigError("filters", filters, "needs at least one {name: FilterResult}")
    out = {}
    B, N = sim.x.shape[:2]
    for name, res in filters.items():
        est = np.asarray(res.states if hasattr(res, "states") else res, dtype=float)
        if est.shape[:2] != (B, N) or est.shape[-1] < 4:
            raise ConfigError(f"filters[{name!r}]", est.shape, f"states must have shape ({B}, {N}, 4) like the SimResult's x")
        out[name] = est[..., :4]
    return out


def state_estimates(sim, filters: dict, *, run: int = 0, shaded=(), fit_after: float = 1.0, title: str | None = None,
                    bands: dict | None = None):
    """Fig. 4 / Fig. 5 from a ``SimResult`` (truth ``x``, time ``t``) and ``{filter name: FilterResult}``.

    ``shaded``: ``[(t0, t1, label), ...]`` intervals to shade (Fig. 5: the high-noise phase); ``run``: the run
    drawn as lines; the bands use every run, or are given: ``bands`` ``{filter: Band}`` (`fdd_ftc.bands.rms_band`
    over all the Monte Carlo runs, when ``sim`` holds only the runs kept whole, as E1/E2 stream their seeds).
    Returns a ``matplotlib.figure.Figure`` (save it with :func:`fdd_ftc.figures.save_figure`).
    """
    est = _estimates(sim, filters)
    t = np.asarray(sim.t, dtype=float)
    x = np.asarray(sim.x, dtype=float)
    B = x.shape[0]
    if not 0 <= run < B:
        raise ConfigError("run", run, f"must be in 0..{B - 1}")
    seed = sim.seeds[run] if getattr(sim, "seeds", None) else run
    errors = {f: e - x for f, e in est.items()}
    bands = {f: (bands or {}).get(f) or rms_band(err) for f, err in errors.items()}
    B = max(b.runs for b in bands.values())  # the runs the bands are over (every filter reads the same runs)
    fit = t >= fit_after if np.any(t >= fit_after) else np.ones_like(t, dtype=bool)
    names = ", ".join(style.label(f) for f in est)
    caption = title or (
        f"True states and {names} estimates (run seed {seed}, lines) and the estimation error with its band "
        f"±RMS over {B} runs (shaded); error axes fitted to t ≥ {fit_after:g} s (D24)."
    )
    with figure_style():
        fig = new_figure(820, caption=caption)
        axes = fig.subplots(4, 2, sharex=True)
        for j, s in enumerate(STATES):
            ax_s, ax_e = axes[j]
            truth = x[run, :, j]
            for f, e in est.items():
                st = style.method_style(f)
                ax_s.plot(*decimate(t, e[run, :, j]), color=style.mpl_color(f), lw=0.9, alpha=0.85,
                          ls="--" if st.dashed else "-", label=f"{st.label} estimate (seed {seed})")
            ax_s.plot(*decimate(t, truth), color=style.mpl_color("truth"), lw=1.4, label=style.label("truth"))
            lim = finite_limits([truth[fit], *[e[run, fit, j] for e in est.values()]])
            tl = finite_limits([truth])
            if lim and tl:
                span = tl[1] - tl[0]
                ax_s.set_ylim(max(lim[0], tl[0] - 2 * span), min(lim[1], tl[1] + 2 * span))
            ax_s.set_ylabel(style.quantity(s, tex=True))
            fitted = []
            # the widest band first, so a tighter filter stays visible on top; the band edges (the ±RMS
            # envelope) are drawn after every run's cloud of errors, which noise would otherwise hide
            order = sorted(errors, key=lambda f: -float(np.nanmean(bands[f].upper[fit, j])) if np.isfinite(bands[f].upper[fit, j]).any() else 0.0)
            for f in order:
                err = errors[f]
                ax_e.plot(*decimate(t, err[run, :, j]), color=style.mpl_color(f), lw=0.5, alpha=0.45,
                          label=f"{style.label(f)} error (seed {seed})")
                t_div = diverged_time(filters[f], run)
                if np.isfinite(t_div):
                    ax_e.axvline(t_div, color=style.mpl_color(f), lw=0.8, ls=":")
                fitted += [bands[f].upper[fit, j], bands[f].lower[fit, j], err[run, fit, j]]
            for f in order:
                c, band = style.mpl_color(f), bands[f]
                tb, lo, hi = decimate_band(t, band.lower[:, j], band.upper[:, j], max_points=800, rms=True)
                ax_e.fill_between(tb, lo, hi, color=c, alpha=0.12, lw=0)
                ax_e.plot(tb, hi, color=c, lw=1.3, label=f"{style.label(f)} ±RMS over {B} runs")
                ax_e.plot(tb, lo, color=c, lw=1.3)
            lim = finite_limits(fitted)
            if lim:
                ax_e.set_ylim(*lim)
            ax_e.axhline(0.0, color="#444444", lw=0.5)
            ax_e.set_ylabel("error " + style.quantity(s, tex=True))
            for ax in (ax_s, ax_e):
                shade_intervals(ax, shaded, (t[0], t[-1]), label_first=(j == 0 and ax is ax_s))
        for ax in axes[-1]:
            ax.set_xlabel("time t [s]")
        axes[0, 0].set_title("states: truth and estimates")
        axes[0, 1].set_title("estimation error and Monte Carlo band")
        handles = {}
        for ax in axes[0]:
            for h, lab in zip(*ax.get_legend_handles_labels()):
                handles.setdefault(lab, h)
        order = [style.label("truth")] + [lab for f in est for lab in handles if lab.startswith(style.label(f) + " ")]
        order += [lab for lab in handles if lab not in order]
        fig.legend([handles[k] for k in order], order, loc="outside upper center", ncol=min(4, len(order)))
    return fig
