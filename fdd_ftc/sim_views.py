"""Logging a closed-loop `SimResult` to a Recording, and the blueprint that lays it out.

Shared by the ``simulate`` command and the experiments: truth, reference, tracking errors, torques,
true ρ, the arm as 2-D line strips over time, fault events, and the divergence of a stopped run.
"""

from __future__ import annotations

import numpy as np
import rerun.blueprint as rrb

from .loop import SimResult
from .plant import link_points
from .recording import Recording

ARM_RATE_HZ = 50.0  # the arm drawing is downsampled: 50 frames/s is smooth and keeps files small


def arm_frames(result: SimResult, run: int = 0, rate_hz: float = ARM_RATE_HZ):
    """Times and (M, 3, 2) line strips of run ``run``, at about ``rate_hz``."""
    return arm_strips(result.t, result.x[run, :, :2], result.scenario.arm, result.scenario.Te, rate_hz)


def arm_strips(t: np.ndarray, theta: np.ndarray, arm, Te: float, rate_hz: float = ARM_RATE_HZ):
    """Times and (M, 3, 2) line strips of the arm at joint angles ``theta`` (N, 2), at about ``rate_hz``."""
    stride = max(1, int(round(1.0 / (rate_hz * Te))))
    idx = np.arange(0, t.size, stride)
    return t[idx], link_points(theta[idx], arm)


def fault_events(scenario) -> tuple[list[float], list[str]]:
    times, texts = [], []
    for f in scenario.faults:
        times.append(f.start)
        texts.append(f"fault onset: actuator {f.actuator} loses {100 * f.magnitude:.0f}% ({f.kind})")
        if f.end is not None:
            times.append(f.end)
            texts.append(f"fault {'ramp reaches full size' if f.kind == 'ramp' else 'ends'}: actuator {f.actuator}")
    order = np.argsort(times, kind="stable")
    return [times[i] for i in order], [texts[i] for i in order]


def log_simulation(rec: Recording, result: SimResult, controller: str, run: int = 0) -> None:
    """Log run ``run`` of ``result`` under SPEC §6 entity paths (``truth/theta1``, ``tracking/<c>/e1``...)."""
    t = result.t
    names = ("theta1", "theta2", "dtheta1", "dtheta2")
    rec.series("truth", t, result.x[run], names)
    rec.series("reference", t, result.theta_d, ("theta1", "theta2"))
    rec.series("measurement", t, result.y[run], ("theta1", "theta2"))
    rec.series(f"tracking/{controller}", t, result.error[run], ("e1", "e2"))
    rec.series(f"control/{controller}", t, result.u_applied[run], ("u1", "u2"))
    rec.series("fault/true", t, result.rho, ("rho1", "rho2"))
    t_arm, strips = arm_frames(result, run)
    rec.line_strips(f"arm/{controller}", t_arm, strips)
    times, texts = fault_events(result.scenario)
    rec.text_events("events", times, texts, level="WARN")
    if np.isfinite(result.diverged_at[run]):  # the run was stopped (fdd_ftc.loop, divergence convention)
        rec.text_events("events/divergence", [float(result.diverged_at[run])],
                        [divergence_text(result, run)], level="ERROR")


def divergence_text(result: SimResult, run: int) -> str:
    """One line naming a stopped run: its seed and the time of its first non-finite sample."""
    return (f"run {run} (seed {result.seeds[run]}) diverged at t = {result.diverged_at[run]:g} s: state, estimate or "
            "torque not finite; later samples are NaN")


def simulation_blueprint(controller: str) -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.TimeSeriesView(name="joint angles", contents=["/truth/theta1", "/truth/theta2", "/reference/**"]),
                rrb.TimeSeriesView(name="tracking error", origin=f"tracking/{controller}"),
                rrb.TimeSeriesView(name="torque", origin=f"control/{controller}"),
                rrb.TimeSeriesView(name="true fault", origin="fault/true"),
            ),
            rrb.Vertical(
                rrb.Spatial2DView(name="arm", origin="arm"),
                rrb.TextLogView(name="events", origin="events"),
                row_shares=[3, 1],
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )
