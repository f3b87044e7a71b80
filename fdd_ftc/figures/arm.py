"""E8: the paper's FDD and FTC on an n-joint arm in one figure (issue 13).

Top row, one panel per faulted actuator: the true ρ_i (black), each augmented filter's ρ̂_i of one run
(seed 0 by default) and its threshold ±Th_i (Eq. 20, dashed). Bottom: the norm of the tracking error
‖θ − θd‖ of that run for each closed-loop variant (log scale, so the ideal loop's µrad and a lost arm's rad
both read), the fault intervals shaded and their onsets marked. Only the faulted actuators get a ρ̂ panel:
on six joints a panel per actuator would leave each too small to read at 800 px, and the healthy actuators'
ρ̂ are in the recording and in E8's table (false-alarm time, ρ̂ RMSE per actuator).

The ρ̂ axis is Fig. 6's (`fdd_ftc.figures.faults.RHO_YLIM`, its decision: an estimate far outside [0, 1)
says only "wrong").
"""

from __future__ import annotations

import numpy as np

from .. import style
from ..errors import ConfigError
from .canvas import decimate, figure_style, new_figure
from .control import _check_results, _fault_times, _mark_faults
from .faults import RHO_YLIM, _widest_first


def arm_fdd_ftc(t, rho_true, rho_hat: dict, thresholds: dict, loop: dict, faults, *, run: int = 0,
                seed: int | None = None, rho_ylim=RHO_YLIM, title: str | None = None):
    """The E8 figure (module docstring) from ``t`` (N,), the true ρ (N, n), ``{filter: ρ̂ (B, N, n)}``,
    ``{filter: Th (n,)}``, ``{variant: SimResult}`` (its ``error`` (B, N, n)) and the scenario's faults."""
    t = np.asarray(t, dtype=float)
    rho_true = np.asarray(rho_true, dtype=float)
    if rho_true.ndim != 2 or rho_true.shape[0] != t.size:
        raise ConfigError("rho_true", rho_true.shape, f"must have shape ({t.size}, n)")
    n = rho_true.shape[1]
    if not rho_hat:
        raise ConfigError("rho_hat", rho_hat, "needs at least one {filter: ρ̂ (B, N, n)}")
    for name, r in rho_hat.items():
        if np.shape(r)[1:] != (t.size, n) or not 0 <= run < np.shape(r)[0]:
            raise ConfigError(f"rho_hat[{name!r}]", np.shape(r), f"must have shape (B > {run}, {t.size}, {n})")
        if np.shape(thresholds.get(name, ())) != (n,):
            raise ConfigError(f"thresholds[{name!r}]", thresholds.get(name), f"must be {n} thresholds")
    first = _check_results(loop, "loop")
    if first.t.shape != t.shape:
        raise ConfigError("loop", first.t.shape, f"must share the time grid ({t.size},)")
    faulted = sorted({_fault_times(f)[0] for f in faults})
    if not faulted or not all(1 <= a <= n for a in faulted):
        raise ConfigError("faults", faults, f"needs at least one fault on an actuator in 1..{n}")
    seed = run if seed is None else seed
    names = ", ".join(style.label(k) for k in rho_hat)
    caption = title or (
        f"E8 on the {n}-joint arm (run seed {seed}). Top: fault estimates ρ̂ of {names} on the faulted actuators "
        f"{', '.join(map(str, faulted))} against the true ρ and the thresholds ±Th (dashed). Bottom: tracking error "
        f"norm ‖θ − θd‖ of each closed loop, faults shaded.")
    with figure_style():
        fig = new_figure(600, caption=caption)
        grid = fig.add_gridspec(2, len(faulted), height_ratios=[1.0, 1.1])
        for col, act in enumerate(faulted):
            ax, i = fig.add_subplot(grid[0, col]), act - 1
            for name in _widest_first({k: np.asarray(r) for k, r in rho_hat.items()}, i):  # a tighter estimate on top
                ax.plot(*decimate(t, np.asarray(rho_hat[name])[run, :, i]), color=style.mpl_color(name), lw=1.0,
                        label=f"{style.label(name)} ρ̂")
                th = float(np.asarray(thresholds[name])[i])
                if np.isfinite(th):
                    for sgn in (1, -1):
                        ax.axhline(sgn * th, color=style.mpl_color(name), lw=0.8, ls="--", alpha=0.8,
                                   label=f"±Th ({style.label(name)})" if sgn > 0 else None)
            ax.plot(t, rho_true[:, i], color=style.mpl_color("truth"), lw=1.6, drawstyle="steps-post", label="true ρ")
            ax.set_ylim(*rho_ylim)
            ax.set_title(f"actuator {act}")
            ax.set_ylabel(rf"$\rho_{{{act}}}$, $\hat{{\rho}}_{{{act}}}$ [-]")
            ax.set_xlabel("time t [s]")
            if col == 0:
                handles, labels = ax.get_legend_handles_labels()
                order = sorted(range(len(labels)), key=lambda k: labels[k] != "true ρ")  # the truth first
                fig.legend([handles[k] for k in order], [labels[k] for k in order], loc="outside upper center",
                           ncol=len(labels), fontsize=7)
        ax = fig.add_subplot(grid[1, :])
        for k, (v, r) in enumerate(loop.items()):
            e = np.linalg.norm(np.asarray(r.error)[run], axis=-1)
            st = style.method_style(v)
            # earlier lines wider: a variant that coincides with another (no flag raised) stays visible
            ax.plot(*decimate(t, e), color=style.mpl_color(v), lw=1.1 + 1.2 * (len(loop) - 1 - k), ls="--" if st.dashed else "-",
                    label=st.label)
        for act in faulted:
            _mark_faults(ax, [f for f in faults if _fault_times(f)[0] == act], act, float(t[-1]), text=True)
        ax.set_yscale("log")
        ax.set_ylabel(r"$\|\theta - \theta_d\|$ [rad]")
        ax.set_xlabel("time t [s]")
        ax.legend(loc="center right", fontsize=7)
    return fig
