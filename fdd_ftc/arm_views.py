"""Recordings of n-joint runs (a `fdd_ftc.loop.SimResult` of an `ArmScenario`): the arm in 3-D and the per-joint series.

Entity paths follow SPEC §6 with one leaf per joint: ``truth/theta<i>``, ``reference/theta<i>``,
``tracking/<controller>/e<i>``, ``control/<controller>/u<i>``, ``fault/true/rho<i>``, and ``arm/<controller>``,
the base, every joint origin and the tip from the arm's forward kinematics as a 3-D line strip at 50 Hz.
"""

from __future__ import annotations

import numpy as np

LOG_HZ = 50.0  # the arm drawings' rate


def arm_frames_3d(arm, t: np.ndarray, q: np.ndarray, Te: float, hz: float = LOG_HZ) -> tuple[np.ndarray, np.ndarray]:
    """``(times, strips)``: joint angles ``q`` (N, n) downsampled to ``hz`` and drawn as (M, n + 2, 3) strips;
    a non-finite sample (a stopped run) is drawn at the last finite configuration's place, not as NaN."""
    stride = max(1, int(round(1.0 / (hz * Te))))
    qs = np.asarray(q, dtype=float)[::stride]
    ok = np.isfinite(qs).all(axis=1)
    if not ok.any():
        return t[:0], np.zeros((0, arm.n + 2, 3))
    last = np.maximum.accumulate(np.where(ok, np.arange(len(qs)), 0))
    return t[::stride], arm.link_points(qs[last])


def log_arm_simulation(rec, result, controller: str, run: int = 0) -> None:
    """Run ``run`` of ``result`` under the entity paths of the module docstring."""
    n, t = result.scenario.n, result.t
    th, dth = [f"theta{i + 1}" for i in range(n)], [f"dtheta{i + 1}" for i in range(n)]
    rec.series("truth", t, result.x[run], th + dth)
    rec.series("reference", t, result.theta_d, th)
    rec.series("measurement", t, result.y[run], th)
    rec.series(f"tracking/{controller}", t, result.error[run], [f"e{i + 1}" for i in range(n)])
    rec.series(f"control/{controller}", t, result.u_applied[run], [f"u{i + 1}" for i in range(n)])
    rec.series("fault/true", t, result.rho, [f"rho{i + 1}" for i in range(n)])
    for name, q in ((controller, result.x[run, :, :n]), ("reference", result.theta_d)):
        rec.line_strips_3d(f"arm/{name}", *arm_frames_3d(result.scenario.arm, t, q, result.scenario.Te))
    if np.isfinite(result.diverged_at[run]):
        rec.text_events("events/divergence", [float(result.diverged_at[run])],
                        [f"run {run} (seed {result.seeds[run]}) diverged at t = {result.diverged_at[run]:g} s"], level="ERROR")
