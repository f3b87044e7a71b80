"""Reference trajectories θd(t) with analytic derivatives (D7)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .validate import real_vector


@dataclass(frozen=True)
class Reference:
    """``θd_i(t) = offset_i + amplitude_i sin(omega_i t + phase_i)``.

    D7 default: ``θd = [sin t, cos t]`` (``cos t = sin(t + π/2)``). Any number of joints n >= 1: the
    number of amplitudes fixes n and every field must have n entries (an n-joint arm, issue 13).
    """

    amplitude: tuple[float, float] = (1.0, 1.0)
    omega: tuple[float, float] = (1.0, 1.0)
    phase: tuple[float, float] = (0.0, float(np.pi / 2))
    offset: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        a = self.amplitude
        n = len(a) if isinstance(a, (list, tuple, np.ndarray)) and np.ndim(a) == 1 and len(a) >= 1 else 2
        rule = "must be two finite numbers, one per joint" if n == 2 else f"must be {n} finite numbers, one per joint"
        for name in ("amplitude", "omega", "phase", "offset"):  # lists, tuples or numpy arrays of n reals
            v = real_vector(getattr(self, name), n, f"reference.{name}", rule)
            object.__setattr__(self, name, v)

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.amplitude)

    def sample(self, t):
        """``(θd, θ̇d, θ̈d)``: each (n,) for scalar ``t``, (N, n) for an array ``t``."""
        t = np.asarray(t, dtype=float)[..., None]
        a, w = np.array(self.amplitude), np.array(self.omega)
        arg = w * t + np.array(self.phase)
        s, c = np.sin(arg), np.cos(arg)
        return np.array(self.offset) + a * s, a * w * c, -a * w**2 * s
