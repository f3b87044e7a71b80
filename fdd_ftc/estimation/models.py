"""The estimators' process models: Euler-discretised arm (D3), plain and augmented, with analytic Jacobians.

Plain model, state ``x = [θ1, θ2, θ̇1, θ̇2]`` (D1)::

    x_{k+1} = f_d(x_k, u_k) = x_k + Te [θ̇_k, θ̈(x_k, u_k; ρ = 0)]                       (D3)

Augmented model (Eqs. 16-19), state ``X = [θ1, θ2, θ̇1, θ̇2, ρ1, ρ2]``, random-walk fault (Eq. 17)::

    X_{k+1} = [x_k + Te [θ̇_k, θ̈(x_k, u_k; ρ_k)],  ρ_k]                                 (Eqs. 18-19)

with ``θ̈ = D⁻¹ τ``, ``τ = (I − ρ) u − C(θ, θ̇) θ̇ − g(θ)`` (Eq. 16, the filter knows no disturbance).
Jacobian blocks (all batched, ``M = D⁻¹``)::

    ∂θ̈/∂θ1 = −M ∂g/∂θ1                                     (C and D depend on θ2 only)
    ∂θ̈/∂θ2 = ∂M/∂θ2 τ + M (−∂(Cθ̇)/∂θ2 − ∂g/∂θ2),   ∂M/∂θ2 = −M (∂D/∂θ2) M
            = M (−(∂D/∂θ2) θ̈ − ∂(Cθ̇)/∂θ2 − ∂g/∂θ2)
    ∂θ̈/∂θ̇  = −M ∂(Cθ̇)/∂θ̇
    ∂θ̈/∂ρ  = −M diag(u)                                     (SPEC §2: ρ observable only while u ≠ 0)
    F = I + Te ∂ẋ/∂x   (the ρ rows of the augmented F are the identity)

With ``D11 = a + 2 b cos θ2``, ``D12 = c + b cos θ2``, ``D22 = c`` and ``h = −b sin θ2`` (D2),
``C θ̇ = h [2 θ̇1 θ̇2 + θ̇2², −θ̇1²]``. Tested against central finite differences.
The element formulas are written once, :func:`fdd_ftc.kernels.ekf_step.acc_terms`, and serve numpy arrays
(this module, the filters' reference path) and the compiled filter step alike.

A model exposes ``n`` (state size), ``n_meas`` (the measurement picks the first ``n_meas`` states,
``H = [I 0]``, D4), ``augmented`` (then the last ``n_meas`` states are the fault parameters ρ, one per
actuator), optionally ``n_input`` (columns of u), and ``predict(x, u) -> (x_next, F)`` computing the next
state and the Jacobian at ``(x, u)`` in one pass, for a batch. :class:`LinearModel` satisfies the same
interface (tests); any other model with it (e.g. a 6-joint arm) runs on the filters' numpy path.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..kernels.ekf_step import acc_terms
from ..params import ArmParams
from ..plant import arm_constants


@dataclass(frozen=True)
class ArmEulerModel:
    """Euler-discretised arm (D3) for the filters; ``augmented=True`` appends ``ρ`` (Eqs. 16-19)."""

    Te: float = 1e-3
    params: ArmParams = ArmParams()
    augmented: bool = False

    def __post_init__(self) -> None:
        if isinstance(self.Te, bool) or not (isinstance(self.Te, (int, float)) and np.isfinite(self.Te) and self.Te > 0):
            raise ConfigError("filter.Te", self.Te, "sample period must be a finite number > 0 s")

    @property
    def n(self) -> int:
        return 6 if self.augmented else 4

    n_meas = 2
    n_input = 2

    def predict(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(f_d(x, u), ∂f_d/∂x)`` for a batch: x (B, n), u (B, 2) -> (B, n), (B, n, n).

        ``F = I + Te ∂ẋ/∂x``: rows θ get ``Te`` on their θ̇ column, rows θ̇ get ``Te ∂θ̈/∂(θ, θ̇, ρ)``,
        rows ρ are the identity (Eq. 17).
        """
        Te = self.Te
        B = x.shape[0]
        aug = self.augmented
        r1, r2 = (x[:, 4], x[:, 5]) if aug else (0.0, 0.0)
        q1, q2 = x[:, 0], x[:, 1]
        acc1, acc2, dq, dw, dr = acc_terms(
            x[:, 2], x[:, 3], u[:, 0], u[:, 1], r1, r2, np.sin(q1), np.cos(q1), np.sin(q2), np.cos(q2),
            np.sin(q1 + q2), np.cos(q1 + q2), self._consts,
        )
        x_next = x.copy()
        x_next[:, 0:2] += Te * x[:, 2:4]  # θ_{k+1} = θ_k + Te θ̇_k
        x_next[:, 2] += Te * acc1  # θ̇_{k+1} = θ̇_k + Te θ̈_k ; ρ_{k+1} = ρ_k (Eq. 17)
        x_next[:, 3] += Te * acc2
        F = np.repeat(self._F_base[None], B, axis=0)
        F[:, 2, 0], F[:, 2, 1], F[:, 3, 0], F[:, 3, 1] = (Te * v for v in dq)
        F[:, 2, 2], F[:, 2, 3], F[:, 3, 2], F[:, 3, 3] = (Te * dw[0] + 1.0, Te * dw[1], Te * dw[2], Te * dw[3] + 1.0)
        if aug:
            F[:, 2, 4], F[:, 2, 5], F[:, 3, 4], F[:, 3, 5] = (Te * v for v in dr)
        return x_next, F

    @functools.cached_property
    def _consts(self) -> tuple[float, float, float, float, float]:
        return arm_constants(self.params)

    @functools.cached_property
    def _F_base(self) -> np.ndarray:
        n, Te = self.n, self.Te
        F = np.eye(n)
        F[0, 2] = F[1, 3] = Te
        return F


@dataclass(frozen=True)
class LinearModel:
    """``x_{k+1} = A x_k + G u_k``, measurement the first ``n_meas`` states (for tests and checks)."""

    A: np.ndarray
    G: np.ndarray | None = None
    n_meas: int = 2
    augmented: bool = False

    @property
    def n(self) -> int:
        return int(np.asarray(self.A).shape[0])

    @property
    def n_input(self) -> int | None:
        """Columns of ``u`` the model reads (None without ``G``: u is ignored)."""
        return None if self.G is None else int(np.asarray(self.G).shape[1])

    def predict(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        A = np.asarray(self.A, dtype=float)
        x_next = x @ A.T
        if self.G is not None:
            x_next = x_next + u @ np.asarray(self.G, dtype=float).T
        return x_next, np.broadcast_to(A, (x.shape[0],) + A.shape).copy()
