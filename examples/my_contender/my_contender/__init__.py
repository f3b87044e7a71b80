"""A minimal estimator contender for fdd-ftc (copy this package and replace ``estimate``).

The estimate is the simplest observer there is: the measured angles, and their backward difference over one
sample as the velocities (a dropout keeps the last estimate). It needs no model; the experiments compare it with
the EKF and the A-EKF on the same recorded runs (E1-E3) and write how it fares in ``tables/contenders.md``.
"""

from __future__ import annotations

import numpy as np


class FiniteDifference:
    name = "my_contender"  # its rows, recordings and report sections are filed under this name
    kind = "estimator"  # or "controller", "optimiser" (fdd_ftc.contenders.protocols)

    def estimate(self, problem) -> np.ndarray:
        """``problem.u`` (B, N, 2), ``problem.y`` (B, N, 2), ``problem.Te``...: return x̂ (B, N, 4)."""
        y = np.array(problem.y, dtype=float)
        B, N, _ = y.shape
        for k in range(1, N):  # a dropout (NaN) repeats the last measurement
            y[:, k] = np.where(np.isfinite(y[:, k]), y[:, k], y[:, k - 1])
        x = np.zeros((B, N, 4))
        x[:, 1:, :2] = y[:, 1:]  # x̂0 = 0 as the paper's filters start
        x[:, 2:, 2:] = (y[:, 2:] - y[:, 1:-1]) / problem.Te
        return x


def make():
    """The entry point's factory: one contender (or a list of them)."""
    return FiniteDifference()
