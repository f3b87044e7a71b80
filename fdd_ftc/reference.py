"""Reference trajectories θd(t) with analytic derivatives (D7)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .validate import real_vector


@dataclass(frozen=True)
class Reference:
    """``θd_i(t) = offset_i + amplitude_i sin(omega_i t + phase_i)``.

    D7 default: ``θd = [sin t, cos t]`` (``cos t = sin(t + π/2)``).
    """

    amplitude: tuple[float, float] = (1.0, 1.0)
    omega: tuple[float, float] = (1.0, 1.0)
    phase: tuple[float, float] = (0.0, float(np.pi / 2))
    offset: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("amplitude", "omega", "phase", "offset"):  # lists, tuples or numpy arrays of two reals
            v = real_vector(getattr(self, name), 2, f"reference.{name}", "must be two finite numbers, one per joint")
            object.__setattr__(self, name, v)

    def sample(self, t):
        """``(θd, θ̇d, θ̈d)``: each (2,) for scalar ``t``, (N, 2) for an array ``t``."""
        t = np.asarray(t, dtype=float)[..., None]
        a, w = np.array(self.amplitude), np.array(self.omega)
        arg = w * t + np.array(self.phase)
        s, c = np.sin(arg), np.cos(arg)
        return np.array(self.offset) + a * s, a * w * c, -a * w**2 * s
