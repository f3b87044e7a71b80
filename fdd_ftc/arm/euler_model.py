"""The filters' process model for any `ArmModel`: the Euler map (D3), plain (2n states) or augmented with
the actuator faults as a random walk (3n states, Eq. 17), with its Jacobian.

Plain, ``x = [θ, θ̇]``::          x_{k+1} = x_k + Te [θ̇_k, θ̈(x_k, u_k; ρ = 0)]
Augmented, ``X = [θ, θ̇, ρ]``::   X_{k+1} = [x_k + Te [θ̇_k, θ̈(x_k, u_k; ρ_k)], ρ_k]        (Eqs. 17-19)

``F = ∂X_{k+1}/∂X`` from `fdd_ftc.arm.model.euler_map` (its ρ columns ``Te [0; −D⁻¹ diag(u)]``, the ρ rows
the identity). The interface is the one the filters use (`fdd_ftc.estimation.models`): ``n``, ``n_meas``
(the measurement picks the ``n_meas`` first states, the joint angles: ``H = [I 0]``, D4), ``augmented``
and ``predict(x, u) -> (x_next, F)``. On `AnalyticArm` it gives the same numbers as
`fdd_ftc.estimation.models.ArmEulerModel` (tests).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from .model import ArmModel, euler_map


@dataclass(frozen=True)
class EulerModel:
    """Euler-discretised ``arm`` (D3) for the filters; ``augmented=True`` appends ``ρ`` (Eqs. 16-19)."""

    arm: ArmModel
    Te: float = 1e-3
    augmented: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.arm, ArmModel):
            raise ConfigError("filter.arm", self.arm, "must be an ArmModel (fdd_ftc.arm)")
        if not (isinstance(self.Te, (int, float)) and np.isfinite(self.Te) and self.Te > 0):
            raise ConfigError("filter.Te", self.Te, "sample period must be a finite number > 0 s")

    @property
    def n(self) -> int:
        return (3 if self.augmented else 2) * self.arm.n

    @property
    def n_meas(self) -> int:
        return self.arm.n

    def predict(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(X_{k+1}, F)`` for a batch: x (B, n), u (B, arm.n) -> (B, n), (B, n, n)."""
        m = self.arm.n
        if x.shape[-1:] != (self.n,):
            raise ConfigError("x", x.shape, f"filter state must have last axis {self.n}")
        if not self.augmented:
            em = euler_map(self.arm, x, u, self.Te)
            return em.x_next, em.F_x
        rho = x[..., 2 * m:]
        em = euler_map(self.arm, x[..., : 2 * m], u, self.Te, rho)
        x_next = np.concatenate([em.x_next, rho], axis=-1)
        F = np.zeros(x.shape[:-1] + (3 * m, 3 * m))
        F[..., : 2 * m, : 2 * m] = em.F_x
        F[..., : 2 * m, 2 * m:] = em.F_rho
        F[..., 2 * m:, 2 * m:] = np.eye(m)  # ρ_{k+1} = ρ_k (Eq. 17)
        return x_next, F
