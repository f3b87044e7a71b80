"""Threshold calibration from fault-free runs (Sec. II-A.3, Sec. II-D step 4; D12).

Simulate fault-free closed-loop runs over a grid of noise statistics and disturbances, run the filter on
the recorded ``u, y``, take per actuator the maximum ``|r_ρi| = |ρ̂i|`` after the start-up transient
(D12: the first 2 s are excluded) over all runs, and set::

    Th_i = margin · max_runs max_{t >= startup} |ρ̂i(t)|        (margin default 1.2, i.e. 20 % head-room)

The margin is our choice (SPEC only says "with a margin"): the maximum over a finite set of runs
underestimates the maximum over unseen fault-free runs, so the threshold gets 20 % head-room; a test
checks that a held-out seed at an unseen disturbance level stays below it. A filter whose residual is not
finite (diverged) in some run cannot be calibrated: its threshold is reported as infinite.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from .fdd_metrics import DEFAULT_STARTUP

DEFAULT_MARGIN = 1.2


@dataclass(frozen=True)
class Condition:
    """One fault-free calibration case: true Q (velocities) and R (encoders) per sample (D4), dm (D6)."""

    Q: float
    R: float
    dm: float = 0.0

    @property
    def label(self) -> str:
        return f"Q={self.Q:g}, R={self.R:g}, dm={self.dm:g}"


def calibration_grid(quick: bool = False) -> list[Condition]:
    """D12 grid around E3's noise (Q = 1e-7, R = 1e-3): noise levels x disturbance amplitudes."""
    if quick:
        return [Condition(1e-7, 1e-3, 0.0), Condition(1e-6, 1e-4, 0.1)]
    return [Condition(q, r, dm) for q in (1e-7, 1e-5) for r in (1e-4, 1e-3) for dm in (0.0, 0.1)]


@dataclass(frozen=True)
class Calibration:
    """Calibrated thresholds of one filter: ``thresholds`` (2,), from ``max_residual`` (2,) times ``margin``."""

    filter: str
    thresholds: tuple[float, float]
    max_residual: tuple[float, float]
    per_run_max: np.ndarray = field(repr=False)  # (B, 2)
    margin: float = DEFAULT_MARGIN
    startup: float = DEFAULT_STARTUP
    conditions: tuple[str, ...] = ()

    @property
    def valid(self) -> bool:
        return all(np.isfinite(self.thresholds))


def max_abs_residual(t: np.ndarray, rho_hat: np.ndarray, *, startup: float = DEFAULT_STARTUP) -> np.ndarray:
    """(B, 2): ``max_{t >= startup} |ρ̂i|`` per run; ``inf`` where the residual is not finite."""
    t = np.asarray(t, dtype=float)
    r = np.abs(np.asarray(rho_hat, dtype=float)[:, t >= startup])
    if r.shape[1] == 0:
        raise ConfigError("startup", startup, f"leaves no samples: the runs end at {t[-1]} s")
    r = np.where(np.isfinite(r), r, np.inf)
    return r.max(axis=1)


def thresholds_from_residuals(
    t, rho_hat, *, name: str = "", startup: float = DEFAULT_STARTUP, margin: float = DEFAULT_MARGIN, conditions=()
) -> Calibration:
    """Eq. 20 thresholds from fault-free residuals ρ̂ (B, N, 2): ``margin · max over runs and t >= startup``."""
    if not (np.isfinite(margin) and margin >= 1.0):
        raise ConfigError("calibration.margin", margin, "must be a finite number >= 1")
    per_run = max_abs_residual(t, rho_hat, startup=startup)
    mx = per_run.max(axis=0)
    return Calibration(
        filter=name, thresholds=tuple(float(v) for v in margin * mx), max_residual=tuple(float(v) for v in mx),
        per_run_max=per_run, margin=float(margin), startup=float(startup), conditions=tuple(conditions),
    )


def record_fault_free(base_scenario, conditions, seeds, *, progress: bool = False, cache: dict | None = None):
    """Fault-free closed-loop runs (computed torque on the true state, D23) for every condition and seed.

    Returns ``(t, u, y, labels)``: ``u`` (saturated torque) and ``y`` (B, N+1, 2) stacked condition-major,
    ``labels`` (B,) the condition of each run. One ``simulate`` call per condition (batched over seeds).
    """
    from ..scenario import NoiseSchedule, NoiseSegment
    from .evaluation import record_runs

    us, ys, labels = [], [], []
    t = None
    for c in conditions:
        sc = base_scenario.with_(
            name=f"{base_scenario.name}-calibration", faults=(), disturbance=c.dm,
            noise=NoiseSchedule((NoiseSegment(0.0, Q=c.Q, R=c.R),)), seeds=tuple(seeds),
        )
        res = record_runs(sc, progress=progress, cache=cache)
        t = res.t
        us.append(res.u_applied)
        ys.append(res.y)
        labels += [c.label] * len(seeds)
    return t, np.concatenate(us), np.concatenate(ys), labels


def calibrate(filters, t, u, y, *, Te: float, startup: float = DEFAULT_STARTUP, margin: float = DEFAULT_MARGIN,
              conditions=(), **filter_settings) -> dict[str, Calibration]:
    """Run each (augmented) filter over the fault-free ``u, y`` and calibrate its thresholds."""
    from .run import run_filter

    out = {}
    for name in filters:
        res = run_filter(name, u, y, Te=Te, t=t, **filter_settings)
        if res.rho_hat is None:
            raise ConfigError("filters", name, "calibration needs an augmented filter (aekf or a_aekf)")
        out[name] = thresholds_from_residuals(t, res.rho_hat, name=name, startup=startup, margin=margin, conditions=conditions)
    return out
