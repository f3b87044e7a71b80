"""The 2-DoF arm (Eq. 38 with the fault model of Eq. 16) and its discretisations (D3): the plant block.

The formulas live once in `fdd_ftc.arm.analytic`; the functions here are the arm of ``p: ArmParams``
through the generic algorithms of `fdd_ftc.arm` (kept under their names for the code that calls them).
Every function takes a leading batch axis: ``x`` is ``(..., 4)`` with the D1 order
``[θ1, θ2, θ̇1, θ̇2]``, ``u`` and ``rho`` are ``(..., 2)``, and matrices come back as ``(..., 2, 2)``.

    D(θ) θ̈ + C(θ, θ̇) θ̇ + g(θ) = (I − ρ) u + D(θ) d(t)          (Eq. 38, Eq. 16)
    θ̈ = f(x) + b(x) (I − ρ) u + d(t),  f = −D⁻¹ (C θ̇ + g),  b = D⁻¹
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from . import kernels
from .arm import integrate
from .arm import model as arm_model
from .arm.analytic import analytic_arm
from .arm.analytic import constants as arm_constants
from .errors import ConfigError
from .params import ArmParams

INTEGRATORS = ("rk4", "euler")

__all__ = [
    "INTEGRATORS", "Plant", "arm_constants", "drift", "euler_step", "gravity_vector", "inverse_mass_matrix", "joint_acceleration",
    "link_points", "mass_matrix", "mass_matrix_dot", "potential_energy", "rk4_step", "state_derivative",
    "total_energy",
]


def mass_matrix(theta: np.ndarray, p: ArmParams) -> np.ndarray:
    """Inertia matrix ``D(θ)``, shape ``(..., 2, 2)`` (D2)."""
    return analytic_arm(p).mass_matrix(theta)


def mass_matrix_dot(theta: np.ndarray, dtheta: np.ndarray, p: ArmParams) -> np.ndarray:
    """Time derivative ``Ḋ(θ, θ̇)``, shape ``(..., 2, 2)``."""
    return analytic_arm(p).mass_matrix_dot(theta, dtheta)


def inverse_mass_matrix(theta: np.ndarray, p: ArmParams) -> np.ndarray:
    """``b(x) = D(θ)⁻¹`` in closed form (D is 2x2 and positive definite)."""
    return analytic_arm(p).inverse_mass_matrix(theta)


def gravity_vector(theta: np.ndarray, p: ArmParams) -> np.ndarray:
    """Gravity torque ``g(θ)``, shape ``(..., 2)`` (D2); angles measured from the horizontal."""
    return analytic_arm(p).gravity(theta)


def potential_energy(theta: np.ndarray, p: ArmParams) -> np.ndarray:
    """``V(θ)`` with ``∂V/∂θ = g(θ)``."""
    return analytic_arm(p).potential_energy(theta)


def total_energy(x: np.ndarray, p: ArmParams) -> np.ndarray:
    """Kinetic plus potential energy, shape ``(...)``."""
    return arm_model.total_energy(analytic_arm(p), x)


def drift(x: np.ndarray, p: ArmParams) -> np.ndarray:
    """``f(x) = −D⁻¹ (C θ̇ + g)``, shape ``(..., 2)`` (Eq. 16): the acceleration under zero torque."""
    return arm_model.joint_acceleration(analytic_arm(p), x, np.zeros(np.shape(x)[:-1] + (2,)))


def joint_acceleration(
    x: np.ndarray,
    u: np.ndarray,
    p: ArmParams,
    rho: np.ndarray | float = 0.0,
    d: np.ndarray | float = 0.0,
) -> np.ndarray:
    """``θ̈ = f(x) + b(x) (I − ρ) u + d = D⁻¹ ((I − ρ) u − C θ̇ − g) + d`` (Eq. 16), element-wise
    (`fdd_ftc.arm.analytic.forward`; no 2x2 matrices are formed): the simulator's hot path."""
    return arm_model.joint_acceleration(analytic_arm(p), x, u, rho, d)


def state_derivative(
    x: np.ndarray, u: np.ndarray, p: ArmParams, rho: np.ndarray | float = 0.0, d: np.ndarray | float = 0.0
) -> np.ndarray:
    """``ẋ = [θ̇, θ̈]``, shape ``(..., 4)``."""
    return arm_model.state_derivative(analytic_arm(p), x, u, rho, d)


def euler_step(
    x: np.ndarray, u: np.ndarray, dt: float, p: ArmParams, rho: np.ndarray | float = 0.0, d: np.ndarray | float = 0.0
) -> np.ndarray:
    """``x_{k+1} = x_k + Te ẋ(x_k, u_k)``: the estimators' model (D3)."""
    return integrate.euler_step(analytic_arm(p), x, u, dt, rho, d)


def rk4_step(
    x: np.ndarray,
    u: np.ndarray,
    t: float,
    dt: float,
    p: ArmParams,
    rho: np.ndarray | float = 0.0,
    disturbance=None,
) -> np.ndarray:
    """Classical RK4 over one sample with ``u`` and ``ρ`` held (zero-order hold, D3); ``disturbance`` is
    ``None`` or a callable ``t -> d(t)`` evaluated at the RK4 stage times (`fdd_ftc.arm.integrate`)."""
    return integrate.rk4_step(analytic_arm(p), x, u, t, dt, rho, disturbance)


def link_points(theta: np.ndarray, p: ArmParams) -> np.ndarray:
    """Base, elbow and tip positions in the plane, shape ``(..., 3, 2)``: the arm as a line strip."""
    return analytic_arm(p).link_points_2d(theta)


def _as_batch(a, shape) -> np.ndarray:
    """``a`` as a C-contiguous float64 array of ``shape`` (no copy when it already is one)."""
    if isinstance(a, np.ndarray) and a.shape == shape and a.dtype == np.float64 and a.flags.c_contiguous:
        return a
    return np.ascontiguousarray(np.broadcast_to(np.asarray(a, dtype=np.float64), shape))


@dataclass(frozen=True)
class Plant:
    """The true plant block: input torque command and true ρ, output the next state.

    D5 saturation ``|u_i| <= u_max`` acts on the torque the plant receives (``None`` disables it).
    D6 disturbance ``d(t) = dm [sin 2t, cos 2t]``. D3 integrator: ``"rk4"`` (default) or ``"euler"``.
    Process noise is not part of this block: the loop adds it to the velocity states once per sample (D4).
    """

    params: ArmParams = ArmParams()
    u_max: float | None = 200.0
    disturbance_amplitude: float = 0.0
    integrator: str = "rk4"

    def __post_init__(self) -> None:
        if self.u_max is not None and not (np.isfinite(self.u_max) and self.u_max > 0):
            raise ConfigError("plant.u_max", self.u_max, "must be > 0 (or omitted for no saturation)")
        if not (np.isfinite(self.disturbance_amplitude) and self.disturbance_amplitude >= 0):
            raise ConfigError("plant.disturbance_amplitude", self.disturbance_amplitude, "must be >= 0")
        if self.integrator not in INTEGRATORS:
            raise ConfigError("plant.integrator", self.integrator, f"must be one of {INTEGRATORS}")

    def saturate(self, u: np.ndarray) -> np.ndarray:
        return u if self.u_max is None else np.clip(u, -self.u_max, self.u_max)

    def disturbance(self, t):
        """``d(t) = dm [sin 2t, cos 2t]`` (D6); works on scalar or array ``t``."""
        t = np.asarray(t, dtype=float)
        return self.disturbance_amplitude * np.stack([np.sin(2 * t), np.cos(2 * t)], -1)

    def step(self, x: np.ndarray, u: np.ndarray, t: float, dt: float, rho: np.ndarray | float = 0.0) -> np.ndarray:
        """Advance ``x`` by one sample under the torque command ``u``, saturated here (D5), and the true
        fault ``ρ``; see :meth:`advance`."""
        return self.advance(x, self.saturate(u), t, dt, rho)

    def advance(self, x: np.ndarray, u: np.ndarray, t: float, dt: float, rho: np.ndarray | float = 0.0) -> np.ndarray:
        """Advance ``x`` by one sample under an already saturated torque ``u`` and the true fault ``ρ``.

        A batch ``x`` of shape (B, 4) with RK4 runs the compiled kernel (`fdd_ftc.kernels.plant_rk4`);
        anything else, or ``FDD_FTC_NO_NUMBA=1``, the numpy reference `rk4_step`.
        """
        if self.integrator == "rk4" and x.ndim == 2 and kernels.ENABLED:
            from .kernels.plant_rk4 import rk4_batch

            shape = x.shape[:1] + (2,)
            return rk4_batch(_as_batch(x, x.shape), _as_batch(u, shape), _as_batch(rho, shape), float(t), float(dt),
                             self._kernel_constants, float(self.disturbance_amplitude))
        dist = self.disturbance if self.disturbance_amplitude > 0 else None
        if self.integrator == "rk4":
            return rk4_step(x, u, t, dt, self.params, rho, dist)
        return euler_step(x, u, dt, self.params, rho, 0.0 if dist is None else dist(t))

    def sample_step(self, x: np.ndarray, u: np.ndarray, t: float, dt: float, rho: np.ndarray, w: np.ndarray,
                    x_out: np.ndarray, ua_out: np.ndarray) -> None:
        """One sample of the closed loop for a batch, into ``x_out`` (B, 4) and ``ua_out`` (B, 2): the applied
        torque ``ua = sat(u)`` (D5), the step of :meth:`advance` under ``ua`` and the true ``ρ`` (2,) held
        (D3), then the process-noise increment ``w`` (B, 2) added to the velocities (D4).

        RK4 runs the compiled `fdd_ftc.kernels.plant_rk4.sample_step_batch`; otherwise (or with
        ``FDD_FTC_NO_NUMBA=1``) :meth:`saturate`, :meth:`advance` and ``+ w``, the reference it is tested against.
        """
        if self.integrator == "rk4" and kernels.ENABLED:
            from .kernels.plant_rk4 import sample_step_batch

            shape = x.shape[:1] + (2,)
            u_max = np.inf if self.u_max is None else float(self.u_max)
            sample_step_batch(x, _as_batch(u, shape), u_max, _as_batch(rho, (2,)), t, dt,
                              self._kernel_constants, float(self.disturbance_amplitude), _as_batch(w, shape), x_out, ua_out)
            return
        ua_out[...] = self.saturate(u)
        x_out[...] = self.advance(x, ua_out, t, dt, rho)
        x_out[:, 2:] += w

    @functools.cached_property
    def _kernel_constants(self) -> np.ndarray:
        return np.array(arm_constants(self.params))
