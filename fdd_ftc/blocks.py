"""The block interfaces of the closed loop (Drake-style: explicit inputs and outputs).

    plant --x--> sensor --y--> estimator --x̂, ρ̂--> decision --flags--> controller --u--> plant
      ^                                                                                  |
      +------------------------------ process noise w (on the velocities) <--------------+

Each block holds its own batched state (leading axis B = runs) and is reset before a simulation.
Blocks never read each other's internals; `fdd_ftc.loop.simulate` wires them in one place.
The random blocks (sensor, process noise) are reset with the seeds of the batch, one run per seed, and
draw every random number from streams derived from those seeds (`fdd_ftc.noise`, `fdd_ftc.sensor`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

Reference = tuple[np.ndarray, np.ndarray, np.ndarray]  # (θd, θ̇d, θ̈d), each (n,): n = 2 on the paper's arm


@dataclass
class ControlOutput:
    """Controller output: torque ``u`` (B, n) and diagnostics (each (B, k)), e.g. ``{"psi": ...}``."""

    u: np.ndarray
    extras: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass
class EstimateOutput:
    """Estimator output: state estimate (B, 2n), fault estimate (B, n) or None, diagnostics (each (B, k))."""

    x_hat: np.ndarray
    rho_hat: np.ndarray | None = None
    extras: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass
class SensorOutput:
    """Sensor output: measurement ``y`` (B, n) — NaN where a sample is lost — and diagnostics (each (B, k))."""

    y: np.ndarray
    extras: dict[str, np.ndarray] = field(default_factory=dict)


@runtime_checkable
class Sensor(Protocol):
    def reset(self, seeds: tuple[int, ...]) -> None: ...

    def __call__(self, t: float, x: np.ndarray) -> SensorOutput:
        """The measurement of the true state ``x`` (B, 2n) at sample ``t``; called once per sample, in order."""
        ...


@runtime_checkable
class ProcessNoiseSource(Protocol):
    def reset(self, seeds: tuple[int, ...]) -> None: ...

    def __call__(self, t: float) -> np.ndarray:
        """The increment (B, n) added to the joint velocities after the plant step from ``t`` (D4)."""
        ...


@runtime_checkable
class Controller(Protocol):
    def reset(self, batch: int) -> None: ...

    def __call__(
        self, t: float, x: np.ndarray, ref: Reference, rho_hat: np.ndarray, flags: np.ndarray
    ) -> ControlOutput: ...


@runtime_checkable
class Estimator(Protocol):
    def reset(self, batch: int) -> None: ...

    def __call__(self, u_prev: np.ndarray, y: np.ndarray) -> EstimateOutput:
        """Predict with ``u_prev`` and update with ``y``; the first call after reset returns x̂0 unchanged."""
        ...


@runtime_checkable
class FaultDecision(Protocol):
    def __call__(self, rho_hat: np.ndarray) -> np.ndarray: ...
