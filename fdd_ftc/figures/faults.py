"""Fig. 6: the fault estimates ρ̂ of the augmented filters against the true ρ, the thresholds and the flags.

One column per actuator. Top: the true ρ_i (black), each filter's ρ̂_i of one run (seed 0 by default) as a
line and its mean ± std over all runs shaded (`fdd_ftc.bands.mean_std_band`), the thresholds ±Th_i
(Eq. 20) dashed. Bottom: the flags g_ρi of that run as bars, one lane per filter, over the true fault
interval (shaded), so a reader sees the detection time, a missed or a false alarm at once.

Decision: the ρ̂ axis is fixed to ``rho_ylim`` = (−0.4, 1.2) by default: ρ is a loss of effectiveness in
[0, 1), and an estimate far outside says only "wrong", which a diverging filter would otherwise stretch
into a flat line for everyone else.
"""

from __future__ import annotations

import numpy as np

from .. import style
from ..bands import mean_std_band
from ..errors import ConfigError
from .canvas import decimate, decimate_band, figure_style, new_figure

RHO_YLIM = (-0.4, 1.2)  # the ρ̂ axis of Fig. 6 and of the e3 recording's ρ views (module docstring)


def _intervals(t: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    """Maximal runs of True in ``mask`` as ``(start, end)`` times (end = the first sample after, or the last time)."""
    m = np.asarray(mask, dtype=bool)
    if not m.any():
        return []
    d = np.diff(np.concatenate([[0], m.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return [(float(t[a]), float(t[b] if b < t.size else t[-1])) for a, b in zip(starts, ends)]


def _per_filter_thresholds(thresholds, names) -> dict[str, tuple[float, float]]:
    if isinstance(thresholds, dict):
        missing = [n for n in names if n not in thresholds]
        if missing:
            raise ConfigError("thresholds", sorted(thresholds), f"needs an entry for every filter; missing {missing}")
        return {n: tuple(float(v) for v in thresholds[n]) for n in names}
    th = tuple(float(v) for v in thresholds)
    if len(th) != 2:
        raise ConfigError("thresholds", thresholds, "must be two numbers (Th1, Th2) or {filter: (Th1, Th2)}")
    return {n: th for n in names}


def _widest_first(est: dict, i: int) -> list[str]:
    def spread(name):
        v = est[name][:, :, i]
        v = v[np.isfinite(v)]
        return float(np.subtract(*np.percentile(v, [75, 25]))) if v.size else 0.0

    return sorted(est, key=lambda n: -spread(n))


def fault_estimates(t, rho_true, rho_hat: dict, thresholds, flags: dict | None = None, *, run: int = 0,
                    seed: int | None = None, rho_ylim=RHO_YLIM, title: str | None = None):
    """Fig. 6 from ``t`` (N,), the true ρ (N, 2), ``{filter: ρ̂ (B, N, 2)}``, thresholds and optional flags.

    ``thresholds``: ``(Th1, Th2)`` for all filters or ``{filter: (Th1, Th2)}`` (an infinite one is not
    drawn); ``flags``: ``{filter: (B, N, 2) bool}`` (Eq. 20), drawn for run ``run`` (the run's seed in the
    labels is ``seed``, default ``run``).
    """
    t = np.asarray(t, dtype=float)
    rho_true = np.asarray(rho_true, dtype=float)
    if rho_true.shape != (t.size, 2):
        raise ConfigError("rho_true", rho_true.shape, f"must have shape ({t.size}, 2)")
    if not rho_hat:
        raise ConfigError("rho_hat", rho_hat, "needs at least one {filter: ρ̂ (B, N, 2)}")
    est = {}
    for name, r in rho_hat.items():
        r = np.asarray(r, dtype=float)
        if r.ndim == 2:
            r = r[None]
        if r.shape[1:] != (t.size, 2):
            raise ConfigError(f"rho_hat[{name!r}]", r.shape, f"must have shape (B, {t.size}, 2)")
        if not 0 <= run < r.shape[0]:
            raise ConfigError("run", run, f"must be in 0..{r.shape[0] - 1}")
        est[name] = r
    flags = flags or {}
    ths = _per_filter_thresholds(thresholds, list(est))
    seed = run if seed is None else seed
    B = max(r.shape[0] for r in est.values())
    names = ", ".join(style.label(n) for n in est)
    caption = title or (
        f"Fault estimates ρ̂ of {names} (run seed {seed}, lines; mean ± std over {B} runs, shaded) against the true ρ, "
        f"the thresholds ±Th (dashed) and the flags g_ρ (Eq. 20) of run seed {seed}."
    )
    with figure_style():
        n_lanes = max(1, len(est))
        fig = new_figure(560 + 22 * n_lanes, caption=caption)
        axes = fig.subplots(2, 2, sharex=True, height_ratios=[3.2, 0.5 + 0.35 * n_lanes])
        for i in range(2):
            ax, axf = axes[0, i], axes[1, i]
            for name in _widest_first(est, i):  # a tighter estimate stays visible on top
                r, c = est[name], style.mpl_color(name)
                band = mean_std_band(r[:, :, i])
                if r.shape[0] > 1:
                    tb, lo, hi = decimate_band(t, band.lower, band.upper, max_points=800)
                    ax.fill_between(tb, lo, hi, color=c, alpha=0.18, lw=0, label=f"{style.label(name)} mean ± std over {r.shape[0]} runs")
                ax.plot(*decimate(t, r[run, :, i]), color=c, lw=1.0, label=f"{style.label(name)} ρ̂ (seed {seed})")
            drawn = set()
            for name in est:
                th = ths[name][i]
                if np.isfinite(th) and th not in drawn:
                    drawn.add(th)
                    lab = "threshold ±Th" + ("" if len(set(ths[n][i] for n in est)) == 1 else f" ({style.label(name)})")
                    for sgn in (1, -1):
                        ax.axhline(sgn * th, color=style.mpl_color("threshold"), lw=0.9, ls="--", label=lab if sgn > 0 else None)
            ax.plot(t, rho_true[:, i], color=style.mpl_color("truth"), lw=1.6, drawstyle="steps-post", label="true ρ")
            ax.set_ylim(*rho_ylim)
            ax.set_title(f"actuator {i + 1}")
            ax.set_ylabel(rf"$\rho_{i + 1}$, $\hat{{\rho}}_{i + 1}$ [-]")
            # flags: one lane per filter, the true fault interval shaded behind
            for a, b in _intervals(t, rho_true[:, i] > 0):
                axf.axvspan(a, b, color="#999999", alpha=0.18, lw=0)
            for lane, name in enumerate(est):
                fl = flags.get(name)
                if fl is None:
                    continue
                fl = np.asarray(fl, dtype=bool)
                fl = fl[None] if fl.ndim == 2 else fl
                spans = [(a, b - a) for a, b in _intervals(t, fl[run, :, i])]
                axf.broken_barh(spans, (lane - 0.35, 0.7), color=style.mpl_color(name))
            axf.set_yticks(range(len(est)), [style.label(n) for n in est])
            axf.set_ylim(-0.6, len(est) - 0.4)
            axf.grid(False, axis="y")
            axf.set_xlabel("time t [s]")
            axf.set_title(f"flags g_ρ{i + 1} (seed {seed}); grey: true fault", fontsize=8)
        handles = {}
        for h, lab in zip(*axes[0, 0].get_legend_handles_labels()):
            handles.setdefault(lab, h)
        fig.legend(list(handles.values()), list(handles), loc="outside upper center", ncol=3)
    return fig
