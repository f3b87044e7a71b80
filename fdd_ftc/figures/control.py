"""E4 and E5: closed-loop tracking errors and torques.

Tracking errors are drawn as ``max |e_j|`` per ``envelope_bin`` (20 ms) on a log axis
(`fdd_ftc.figures.canvas.envelope`): errors span 10⁻⁵ rad (NTSC after convergence) to 1 rad (a loop lost
to a fault) in one figure, and ``|e|`` itself dips to 0 at every zero crossing, which on a log axis is a
solid smear. The envelope is an upper bound a reader can read levels off. Torques are the applied
(saturated) torques, min/max-decimated so chattering shows as a thick band; E4's zoom row shows the raw
samples of a short window, where SMC's switching is visible sample by sample.

Fault onsets and ends (``Fault`` of `fdd_ftc.scenario` or ``FaultEvent`` of `fdd_ftc.estimation.fdd_metrics`)
are dashed vertical lines labelled with ρ; the fault of actuator i is shaded in joint i's column.
"""

from __future__ import annotations

import numpy as np

from .. import style
from ..errors import ConfigError
from .canvas import decimate, envelope, figure_style, new_figure

ENVELOPE_BIN = 0.02  # s


def _check_results(results: dict, field: str):
    if not results:
        raise ConfigError(field, results, "needs at least one {name: SimResult}")
    first = next(iter(results.values()))
    for name, r in results.items():
        if r.t.shape != first.t.shape:
            raise ConfigError(f"{field}[{name!r}]", r.t.shape, f"every result must share the time grid {first.t.shape}")
    return first


def _fault_times(f) -> tuple[int, float, float | None, float]:
    start = getattr(f, "start", getattr(f, "onset", None))
    if start is None:
        raise ConfigError("faults", repr(f), "each fault needs actuator, magnitude and start (or onset)")
    return int(f.actuator), float(start), (None if f.end is None else float(f.end)), float(f.magnitude)


def _mark_faults(ax, faults, joint: int | None, t_end: float, *, text: bool = False) -> None:
    for f in faults:
        act, start, end, mag = _fault_times(f)
        if joint is not None and act == joint:
            ax.axvspan(start, t_end if end is None else min(end, t_end), color="#999999", alpha=0.14, lw=0)
        for tt in (start, end):
            if tt is not None and tt <= t_end:
                ax.axvline(tt, color="#555555", lw=0.7, ls="--")
        if text and start <= t_end:
            ax.annotate(f"ρ{act} = {mag:g}", (start, 1.0), xycoords=("data", "axes fraction"), xytext=(2, -2),
                        textcoords="offset points", ha="left", va="top", fontsize=7, color="#333333")


def _seed(result, run: int):
    return result.seeds[run] if getattr(result, "seeds", None) else run


def controller_comparison(results: dict, *, run: int = 0, zoom=None, u_ref=None, envelope_bin: float = ENVELOPE_BIN,
                          title: str | None = None):
    """E4 from ``{controller: SimResult}`` (one case, one time grid): tracking error, torque, torque zoom.

    ``zoom``: ``(t0, t1)`` of the zoom row (default 0.1 s from the middle of the horizon); ``u_ref``: optional
    (N, 2) torque that tracks θd exactly, drawn dashed in the zoom (the smooth part every law must have).
    """
    first = _check_results(results, "results")
    t = np.asarray(first.t, dtype=float)
    if zoom is None:
        z0 = float(t[t.size // 2])
        zoom = (z0, z0 + 0.1)
    z0, z1 = (float(v) for v in zoom)
    if not (t[0] <= z0 < z1 <= t[-1] + 1e-12):
        raise ConfigError("zoom", zoom, f"must be an interval (t0, t1) inside [{t[0]:g}, {t[-1]:g}] s")
    faults = tuple(getattr(first.scenario, "faults", ()) or ())
    seed = _seed(first, run)
    names = " vs ".join(style.label(c) for c in results)
    caption = title or (
        f"{names} (run seed {seed}): tracking error max |e| per {envelope_bin * 1e3:g} ms (log scale), applied torque, "
        f"and the torque on [{z0:g}, {z1:g}] s sample by sample (chattering)"
        + (", fault onsets dashed" if faults else "") + "."
    )
    zmask = (t >= z0) & (t <= z1)
    with figure_style():
        fig = new_figure(720, caption=caption)
        axes = fig.subplots(3, 2, height_ratios=[1.1, 1.0, 1.0])
        for j in range(2):
            ax_e, ax_u, ax_z = axes[:, j]
            for c, r in results.items():
                col, st = style.mpl_color(c), style.method_style(c)
                ls = "--" if st.dashed else "-"
                te, pe = envelope(t, r.error[run, :, j], envelope_bin)
                ax_e.plot(te, pe, color=col, lw=1.1, ls=ls, label=st.label, drawstyle="steps-post")
                ax_u.plot(*decimate(t, r.u_applied[run, :, j]), color=col, lw=0.7, ls=ls, alpha=0.9)
                ax_z.plot(t[zmask], r.u_applied[run, zmask, j], color=col, lw=0.9, ls=ls, marker=".", ms=1.5)
            if u_ref is not None:
                ur = np.asarray(u_ref, dtype=float)
                ax_z.plot(t[zmask], ur[zmask, j], color=style.mpl_color("u_ref"), lw=1.0, ls="--", label=style.label("u_ref"))
            ax_e.set_yscale("log")
            ax_u.axvspan(z0, z1, color="#f0c000", alpha=0.35, lw=0)
            for ax in (ax_e, ax_u):
                _mark_faults(ax, faults, j + 1, t[-1], text=(ax is ax_e))
                ax.set_xlim(t[0], t[-1])
            ax_e.set_title(f"joint {j + 1}")
            ax_e.set_ylabel(rf"max $|e_{j + 1}|$ [rad]")
            ax_u.set_ylabel(rf"$u_{j + 1}$ [N m]")
            ax_z.set_ylabel(rf"$u_{j + 1}$ [N m], zoom")
            ax_u.set_xlabel("time t [s]")
            ax_z.set_xlabel(f"time t [s] (zoom: highlighted window)")
        handles = {}
        for ax in (axes[0, 0], axes[2, 0]):
            for h, lab in zip(*ax.get_legend_handles_labels()):
                handles.setdefault(lab, h)
        fig.legend(list(handles.values()), list(handles), loc="outside upper center", ncol=min(5, len(handles)))
    return fig


def active_ftc(results: dict, faults=None, *, run: int = 0, envelope_bin: float = ENVELOPE_BIN, u_max: float | None = None,
               title: str | None = None):
    """E5 from ``{variant: SimResult}``: tracking errors of every variant, then each variant's torques.

    ``faults`` default to the first result's ``scenario.faults``; ``u_max`` (default the scenario's) draws the
    saturation limits.
    """
    first = _check_results(results, "results")
    t = np.asarray(first.t, dtype=float)
    faults = tuple(first.scenario.faults if faults is None else faults)
    if u_max is None:
        u_max = getattr(first.scenario, "u_max", None)
    seed = _seed(first, run)
    V = len(results)
    caption = title or (
        f"Closed-loop active FTC, every variant (run seed {seed}): tracking error max |e| per {envelope_bin * 1e3:g} ms "
        f"(log scale) and the applied torques; fault onsets and ends dashed, each actuator's fault shaded in its joint's column."
    )
    with figure_style():
        fig = new_figure(300 + 88 * V, caption=caption)
        axes = fig.subplots(1 + V, 2, sharex=True, height_ratios=[2.6] + [1.0] * V)
        for j in range(2):
            ax_e = axes[0, j]
            for v, r in results.items():
                st = style.method_style(v)
                te, pe = envelope(t, r.error[run, :, j], envelope_bin)
                ax_e.plot(te, pe, color=style.mpl_color(v), lw=1.1, ls="--" if st.dashed else "-", label=st.label,
                          drawstyle="steps-post")
            ax_e.set_yscale("log")
            ax_e.set_ylabel(rf"max $|e_{j + 1}|$ [rad]")
            ax_e.set_title(f"joint {j + 1}")
            _mark_faults(ax_e, faults, j + 1, t[-1], text=True)
            for row, (v, r) in enumerate(results.items(), start=1):
                ax = axes[row, j]
                ax.plot(*decimate(t, r.u_applied[run, :, j]), color=style.mpl_color(v), lw=0.7)
                if u_max is not None and np.isfinite(u_max):
                    for s in (1, -1):
                        ax.axhline(s * u_max, color="#777777", lw=0.6, ls=":")
                    ax.set_ylim(-1.15 * u_max, 1.15 * u_max)
                _mark_faults(ax, faults, j + 1, t[-1])
                ax.set_ylabel(rf"$u_{j + 1}$ [N m]", fontsize=7)
                ax.text(0.005, 0.95, style.label(v), transform=ax.transAxes, ha="left", va="top", fontsize=7,
                        color=style.mpl_color(v), bbox=dict(facecolor="white", alpha=0.7, lw=0, pad=1))
            axes[-1, j].set_xlabel("time t [s]")
            axes[0, j].set_xlim(t[0], t[-1])
        h, lab = axes[0, 0].get_legend_handles_labels()
        fig.legend(h, lab, loc="outside upper center", ncol=min(3, len(lab)))
    return fig
