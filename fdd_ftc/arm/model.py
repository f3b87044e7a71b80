"""The arm-dynamics interface: one model object, the paper's algorithms as functions over it (pinocchio-like).

An :class:`ArmModel` describes a serial arm of ``n`` joints and provides the rigid-body primitives, every
one batched over any leading axes (``q``, ``dq``, ``tau`` of shape ``(..., n)``)::

    mass_matrix(q)                         D(θ)                                  (..., n, n)
    forward_dynamics(q, dq, tau)           D⁻¹ (τ − C(θ, θ̇) θ̇ − g(θ))          (ABA)  (..., n)
    forward_dynamics_derivatives(...)      θ̈, ∂θ̈/∂θ, ∂θ̈/∂θ̇, ∂θ̈/∂τ = D⁻¹        (ABA derivatives)
    inverse_dynamics(q, dq, ddq)           D θ̈ + C θ̇ + g                       (RNEA)  (..., n)
    potential_energy(q), link_points(q)    V(θ) with ∂V/∂θ = g(θ); joint origins and tip in 3-D
    limits                                 position, velocity and torque bounds per joint

The functions below are the paper's model on top of them, for any arm; the state is ``x = [θ, θ̇]`` (D1
order generalised: all angles, then all rates), ``u`` and ``ρ`` have ``n`` entries:

    θ̈ = D⁻¹ ((I − ρ) u − C θ̇ − g) + d                                 (Eq. 16 / Eq. 38)
    x_{k+1} = x_k + Te [θ̇_k, θ̈_k],  F = ∂x_{k+1}/∂x = I + Te ∂ẋ/∂x      (D3, Euler map of the filters)
    ∂x_{k+1}/∂ρ = Te [0; −D⁻¹ diag(u)]                                 (the ρ columns, Eqs. 17-19)
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..errors import ConfigError


@dataclass(frozen=True)
class JointLimits:
    """Per-joint bounds, each a tuple of ``n`` floats; ``inf`` means unbounded.

    ``q_min <= q_max`` (rad), ``dq_max > 0`` (rad/s), ``tau_max > 0`` (N·m, the actuator saturation of D5).
    """

    q_min: tuple[float, ...]
    q_max: tuple[float, ...]
    dq_max: tuple[float, ...]
    tau_max: tuple[float, ...]

    def __post_init__(self) -> None:
        n = len(self.q_min)
        for name in ("q_min", "q_max", "dq_max", "tau_max"):
            v = getattr(self, name)
            if len(v) != n or not all(isinstance(e, float) and not math.isnan(e) for e in v):
                raise ConfigError(f"arm.limits.{name}", v, f"must be {n} floats (inf for unbounded), not NaN")
        if any(lo > hi for lo, hi in zip(self.q_min, self.q_max)):
            raise ConfigError("arm.limits.q_min", self.q_min, f"must be <= q_max = {self.q_max}")
        for name in ("dq_max", "tau_max"):
            if not all(e > 0 for e in getattr(self, name)):
                raise ConfigError(f"arm.limits.{name}", getattr(self, name), "must be > 0 (inf for unbounded)")

    @classmethod
    def of(cls, n: int, q_min=-math.inf, q_max=math.inf, dq_max=math.inf, tau_max=math.inf) -> "JointLimits":
        """Limits of ``n`` joints from scalars or length-``n`` sequences (broadcast)."""
        def row(v):
            return tuple(float(e) for e in np.broadcast_to(np.asarray(v, dtype=float), (n,)))
        return cls(row(q_min), row(q_max), row(dq_max), row(tau_max))

    @property
    def n(self) -> int:
        return len(self.q_min)


class ForwardDerivatives(NamedTuple):
    """ABA and its analytic derivatives at ``(θ, θ̇, τ)``: shapes (..., n) and three (..., n, n)."""

    ddq: np.ndarray
    d_q: np.ndarray  # ∂θ̈/∂θ
    d_dq: np.ndarray  # ∂θ̈/∂θ̇
    minv: np.ndarray  # ∂θ̈/∂τ = D⁻¹


class ArmModel(abc.ABC):
    """A serial arm of ``n`` joints (module docstring). Implementations: `fdd_ftc.arm.analytic.AnalyticArm`
    (the paper's 2-DoF arm, closed form) and `fdd_ftc.arm.pinocchio_arm.PinocchioArm` (any URDF).
    Every method takes arrays with any leading (batch) axes and returns the same leading axes."""

    name: str
    joint_names: tuple[str, ...]
    limits: JointLimits

    @property
    @abc.abstractmethod
    def n(self) -> int:
        """Number of joints (and of actuators)."""

    @abc.abstractmethod
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """``D(θ)``, symmetric positive definite, shape (..., n, n)."""

    @abc.abstractmethod
    def forward_dynamics(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """``θ̈ = D⁻¹ (τ − C θ̇ − g)`` for the torque ``τ`` the joints receive, shape (..., n)."""

    @abc.abstractmethod
    def forward_dynamics_derivatives(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> ForwardDerivatives:
        """``θ̈`` with ``∂θ̈/∂θ``, ``∂θ̈/∂θ̇`` and ``∂θ̈/∂τ = D⁻¹``."""

    @abc.abstractmethod
    def inverse_dynamics(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """``τ = D θ̈ + C θ̇ + g``, shape (..., n)."""

    @abc.abstractmethod
    def potential_energy(self, q: np.ndarray) -> np.ndarray:
        """``V(θ)`` with ``∂V/∂θ = g(θ)``, shape (...)."""

    @abc.abstractmethod
    def link_points(self, q: np.ndarray) -> np.ndarray:
        """Base, every joint origin and the tip in 3-D (z up), shape (..., n + 2, 3): the arm as a line strip."""

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """``g(θ)``: the torque that holds the arm at rest, shape (..., n)."""
        z = np.zeros_like(np.asarray(q, dtype=float))
        return self.inverse_dynamics(q, z, z)

    def kinetic_energy(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """``½ θ̇ᵀ D θ̇``, shape (...)."""
        return 0.5 * np.einsum("...i,...ij,...j->...", dq, self.mass_matrix(q), dq)


def split(arm: ArmModel, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(θ, θ̇)`` of a state ``x`` of shape (..., 2n), with a clear error for a wrong size."""
    x = np.asarray(x)
    n = arm.n
    if x.shape[-1:] != (2 * n,):
        raise ConfigError("x", x.shape, f"state must have last axis 2n = {2 * n} ([θ, θ̇], D1)")
    return x[..., :n], x[..., n:]


def joint_acceleration(arm: ArmModel, x, u, rho=0.0, d=0.0) -> np.ndarray:
    """``θ̈ = D⁻¹ ((I − ρ) u − C θ̇ − g) + d`` (Eq. 16 with Eq. 38), shape (..., n)."""
    q, dq = split(arm, x)
    return arm.forward_dynamics(q, dq, (1.0 - np.asarray(rho)) * u) + d


def state_derivative(arm: ArmModel, x, u, rho=0.0, d=0.0) -> np.ndarray:
    """``ẋ = [θ̇, θ̈]``, shape (..., 2n)."""
    return np.concatenate([split(arm, x)[1], joint_acceleration(arm, x, u, rho, d)], axis=-1)


def torque_for_acceleration(arm: ArmModel, x, acc) -> np.ndarray:
    """The torque giving ``θ̈ = acc`` on the nominal model (ρ = 0, d = 0): ``D acc + C θ̇ + g`` (what
    computed torque, SMC and NTSC command, Eq. 25)."""
    q, dq = split(arm, x)
    return arm.inverse_dynamics(q, dq, acc)


def total_energy(arm: ArmModel, x) -> np.ndarray:
    """Kinetic plus potential energy, shape (...)."""
    q, dq = split(arm, x)
    return arm.kinetic_energy(q, dq) + arm.potential_energy(q)


class EulerMap(NamedTuple):
    """One Euler step of the filters' model and its Jacobians (D3): ``x_next`` (..., 2n),
    ``F_x = ∂x_next/∂x`` (..., 2n, 2n), ``F_rho = ∂x_next/∂ρ`` (..., 2n, n)."""

    x_next: np.ndarray
    F_x: np.ndarray
    F_rho: np.ndarray


def euler_map(arm: ArmModel, x, u, Te: float, rho=0.0) -> EulerMap:
    """``x_{k+1} = x_k + Te [θ̇, θ̈(x_k, u_k; ρ)]`` and its Jacobians (D3, Eqs. 16-19; no disturbance:
    the filters do not know it)::

        F_x   = I + Te [[0, I], [∂θ̈/∂θ, ∂θ̈/∂θ̇]]
        F_rho = Te [[0], [−D⁻¹ diag(u)]]          (∂τ/∂ρ_j = −u_j e_j)
    """
    q, dq = split(arm, x)
    u = np.asarray(u, dtype=float)
    fd = arm.forward_dynamics_derivatives(q, dq, (1.0 - np.asarray(rho)) * u)
    n = arm.n
    x_next = np.concatenate([q + Te * dq, dq + Te * fd.ddq], axis=-1)
    lead = fd.ddq.shape[:-1]
    F = np.zeros(lead + (2 * n, 2 * n))
    eye = np.eye(n)
    F[..., :n, :n] = eye
    F[..., :n, n:] = Te * eye
    F[..., n:, :n] = Te * fd.d_q
    F[..., n:, n:] = Te * fd.d_dq + eye
    F_rho = np.zeros(lead + (2 * n, n))
    F_rho[..., n:, :] = Te * -(fd.minv * np.broadcast_to(u, lead + (n,))[..., None, :])
    return EulerMap(x_next, F, F_rho)
