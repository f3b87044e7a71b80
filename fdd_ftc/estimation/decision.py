"""Decision making with fixed thresholds (Eq. 20, Sec. II-A.3).

Residual ``r_ρi(t) = ρ̂i(t) − ρi,nominal`` with nominal ``ρ = 0``; flag ``g_ρi(t) = 1`` if
``|r_ρi(t)| > Th_i`` else 0. The paper's thresholds (found by trial and error): ``Th = (0.05, 0.06)``.
A residual that is not finite (a diverged filter) raises the flag: a decision block must not report a
healthy actuator on the strength of a NaN. (SPEC is silent; decided here.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

PAPER_THRESHOLDS = (0.05, 0.06)  # Th1, Th2 (Sec. III-B)


def validate_thresholds(thresholds, field: str = "decision.thresholds", n: int = 2) -> tuple[float, ...]:
    """``n`` finite thresholds > 0, one per actuator (n = 2 on the paper's arm)."""
    rule = f"must be {'two' if n == 2 else n} finite numbers > 0, one per actuator"
    try:
        th = tuple(float(v) for v in thresholds)
    except (TypeError, ValueError):
        raise ConfigError(field, thresholds, rule) from None
    if len(th) != n or not all(np.isfinite(v) and v > 0 for v in th):
        raise ConfigError(field, thresholds, rule)
    return th


def residual(rho_hat: np.ndarray, rho_nominal: float | np.ndarray = 0.0) -> np.ndarray:
    """``r_ρ = ρ̂ − ρ_nominal`` (Eq. 20; nominal ρ = 0, so r = ρ̂)."""
    return np.asarray(rho_hat, dtype=float) - rho_nominal


def threshold_flags(residuals: np.ndarray, thresholds) -> np.ndarray:
    """``g_ρi = |r_ρi| > Th_i`` over any leading axes, last axis = actuator (Eq. 20); non-finite -> flagged."""
    r = np.asarray(residuals, dtype=float)
    n = r.shape[-1] if r.ndim else 2
    return _flags(r, np.asarray(validate_thresholds(thresholds, n=n)))


def _flags(r: np.ndarray, th: np.ndarray) -> np.ndarray:
    return (np.abs(r) > th) | ~np.isfinite(r)


@dataclass(frozen=True)
class ThresholdDecision:
    """The decision block of the loop (``fdd_ftc.blocks.FaultDecision``): ``ρ̂ (B, n) -> flags (B, n)``, one
    threshold per actuator (``n_actuators``, 2 on the paper's arm)."""

    thresholds: tuple[float, ...] = PAPER_THRESHOLDS
    n_actuators: int = 2

    def __post_init__(self) -> None:
        object.__setattr__(self, "thresholds", validate_thresholds(self.thresholds, n=self.n_actuators))
        object.__setattr__(self, "_th", np.asarray(self.thresholds))  # validated once, not every sample

    def __call__(self, rho_hat: np.ndarray) -> np.ndarray:
        return _flags(residual(rho_hat), self._th)
