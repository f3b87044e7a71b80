"""The 2-DoF arm: dynamics (Eq. 38 with the fault model of Eq. 16) and its discretisations (D3).

Every function takes a leading batch axis: ``x`` is ``(..., 4)`` with the D1 order
``[θ1, θ2, θ̇1, θ̇2]``, ``u`` and ``rho`` are ``(..., 2)``, and matrices come back as ``(..., 2, 2)``.
The 2x2 mass matrix is inverted in closed form, so one call handles any number of arms.

    D(θ) θ̈ + C(θ, θ̇) θ̇ + g(θ) = (I − ρ) u + D(θ) d(t)          (Eq. 38, Eq. 16)
    θ̈ = f(x) + b(x) (I − ρ) u + d(t),  f = −D⁻¹ (C θ̇ + g),  b = D⁻¹
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from . import kernels
from .errors import ConfigError
from .params import ArmParams

INTEGRATORS = ("rk4", "euler")


def arm_constants(p: ArmParams) -> tuple[float, float, float, float, float]:
    """``(a, b, c, k1, k2)`` (D2): ``D11 = a + 2 b cos θ2``, ``D12 = c + b cos θ2``, ``D22 = c``,
    ``h = −b sin θ2``, ``g1 = k1 cos θ1 + g2``, ``g2 = k2 cos(θ1 + θ2)``. The one place these are computed:
    the plant, the filters' model, the control laws and the compiled kernels all take them from here."""
    a = p.m1 * p.lc1**2 + p.m2 * (p.l1**2 + p.lc2**2) + p.I1 + p.I2
    b = p.m2 * p.l1 * p.lc2
    c = p.m2 * p.lc2**2 + p.I2
    k1 = (p.m1 * p.lc1 + p.m2 * p.l1) * p.g0
    k2 = p.m2 * p.lc2 * p.g0
    return a, b, c, k1, k2


def mass_matrix(theta: np.ndarray, p: ArmParams) -> np.ndarray:
    """Inertia matrix ``D(θ)``, shape ``(..., 2, 2)`` (D2)."""
    a, b, c, _, _ = arm_constants(p)
    c2 = np.cos(theta[..., 1])
    d11 = a + 2 * b * c2
    d12 = c + b * c2
    d22 = np.full_like(c2, c)
    return np.stack([np.stack([d11, d12], -1), np.stack([d12, d22], -1)], -2)


def mass_matrix_dot(theta: np.ndarray, dtheta: np.ndarray, p: ArmParams) -> np.ndarray:
    """Time derivative ``Ḋ(θ, θ̇)``, shape ``(..., 2, 2)``."""
    b = arm_constants(p)[1]
    s2 = np.sin(theta[..., 1]) * dtheta[..., 1]
    z = np.zeros_like(s2)
    return np.stack([np.stack([-2 * b * s2, -b * s2], -1), np.stack([-b * s2, z], -1)], -2)


def coriolis_matrix(theta: np.ndarray, dtheta: np.ndarray, p: ArmParams) -> np.ndarray:
    """Centripetal/Coriolis matrix ``C(θ, θ̇)``, with ``h = −m2 l1 lc2 sin θ2`` (D2)."""
    b = arm_constants(p)[1]
    h = -b * np.sin(theta[..., 1])
    dq1, dq2 = dtheta[..., 0], dtheta[..., 1]
    return np.stack(
        [np.stack([h * dq2, h * (dq1 + dq2)], -1), np.stack([-h * dq1, np.zeros_like(h)], -1)], -2
    )


def gravity_vector(theta: np.ndarray, p: ArmParams) -> np.ndarray:
    """Gravity torque ``g(θ)``, shape ``(..., 2)`` (D2); angles measured from the horizontal."""
    *_, k1, k2 = arm_constants(p)
    c12 = np.cos(theta[..., 0] + theta[..., 1])
    g2 = k2 * c12
    g1 = k1 * np.cos(theta[..., 0]) + g2
    return np.stack([g1, g2], -1)


def potential_energy(theta: np.ndarray, p: ArmParams) -> np.ndarray:
    """``V(θ)`` with ``∂V/∂θ = g(θ)``."""
    *_, k1, k2 = arm_constants(p)
    return k1 * np.sin(theta[..., 0]) + k2 * np.sin(theta[..., 0] + theta[..., 1])


def total_energy(x: np.ndarray, p: ArmParams) -> np.ndarray:
    """Kinetic plus potential energy, shape ``(...)``."""
    theta, dtheta = x[..., :2], x[..., 2:]
    kinetic = 0.5 * np.einsum("...i,...ij,...j->...", dtheta, mass_matrix(theta, p), dtheta)
    return kinetic + potential_energy(theta, p)


def inverse_mass_matrix(theta: np.ndarray, p: ArmParams) -> np.ndarray:
    """``b(x) = D(θ)⁻¹`` in closed form (D is 2x2 and positive definite)."""
    a, b, c, _, _ = arm_constants(p)
    c2 = np.cos(theta[..., 1])
    d11 = a + 2 * b * c2
    d12 = c + b * c2
    det = d11 * c - d12**2
    inv11, inv12, inv22 = c / det, -d12 / det, d11 / det
    return np.stack([np.stack([inv11, inv12], -1), np.stack([inv12, inv22], -1)], -2)


def drift(x: np.ndarray, p: ArmParams) -> np.ndarray:
    """``f(x) = −D⁻¹ (C θ̇ + g)``, shape ``(..., 2)`` (Eq. 16)."""
    theta, dtheta = x[..., :2], x[..., 2:]
    rhs = np.einsum("...ij,...j->...i", coriolis_matrix(theta, dtheta, p), dtheta) + gravity_vector(theta, p)
    return -np.einsum("...ij,...j->...i", inverse_mass_matrix(theta, p), rhs)


def joint_acceleration(
    x: np.ndarray,
    u: np.ndarray,
    p: ArmParams,
    rho: np.ndarray | float = 0.0,
    d: np.ndarray | float = 0.0,
) -> np.ndarray:
    """``θ̈ = f(x) + b(x) (I − ρ) u + d = D⁻¹ ((I − ρ) u − C θ̇ − g) + d`` (Eq. 16).

    Written out per element (no 2x2 matrices are formed): this is the simulator's hot path.
    `joint_acceleration_reference` is the same quantity from the matrix functions above; the tests
    keep the two equal.
    """
    a, b, c, k1, k2 = arm_constants(p)
    q1, q2, dq1, dq2 = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    c2, s2 = np.cos(q2), np.sin(q2)
    cos12 = np.cos(q1 + q2)
    d11 = a + 2 * b * c2
    d12 = c + b * c2
    h = -b * s2
    g2 = k2 * cos12
    g1 = k1 * np.cos(q1) + g2
    u_eff = (1.0 - np.asarray(rho)) * u
    r1 = u_eff[..., 0] - h * dq2 * dq1 - h * (dq1 + dq2) * dq2 - g1  # τ − C θ̇ − g, row 1
    r2 = u_eff[..., 1] + h * dq1 * dq1 - g2  # row 2
    inv_det = 1.0 / (d11 * c - d12 * d12)
    return np.stack([(c * r1 - d12 * r2) * inv_det, (d11 * r2 - d12 * r1) * inv_det], -1) + d


def joint_acceleration_reference(
    x: np.ndarray, u: np.ndarray, p: ArmParams, rho: np.ndarray | float = 0.0, d: np.ndarray | float = 0.0
) -> np.ndarray:
    """The matrix form of `joint_acceleration`, kept as the reference the fused version is tested against."""
    theta, dtheta = x[..., :2], x[..., 2:]
    u_eff = (1.0 - np.asarray(rho)) * u
    rhs = u_eff - np.einsum("...ij,...j->...i", coriolis_matrix(theta, dtheta, p), dtheta) - gravity_vector(theta, p)
    return np.einsum("...ij,...j->...i", inverse_mass_matrix(theta, p), rhs) + d


def state_derivative(
    x: np.ndarray, u: np.ndarray, p: ArmParams, rho: np.ndarray | float = 0.0, d: np.ndarray | float = 0.0
) -> np.ndarray:
    """``ẋ = [θ̇, θ̈]``, shape ``(..., 4)``."""
    return np.concatenate([x[..., 2:], joint_acceleration(x, u, p, rho, d)], axis=-1)


def euler_step(
    x: np.ndarray, u: np.ndarray, dt: float, p: ArmParams, rho: np.ndarray | float = 0.0, d: np.ndarray | float = 0.0
) -> np.ndarray:
    """``x_{k+1} = x_k + Te ẋ(x_k, u_k)``: the estimators' model (D3)."""
    return x + dt * state_derivative(x, u, p, rho, d)


def rk4_step(
    x: np.ndarray,
    u: np.ndarray,
    t: float,
    dt: float,
    p: ArmParams,
    rho: np.ndarray | float = 0.0,
    disturbance=None,
) -> np.ndarray:
    """Classical RK4 over one sample with ``u`` and ``ρ`` held (zero-order hold, D3).

    ``disturbance`` is ``None`` or a callable ``t -> d(t)`` evaluated at the RK4 stage times.
    """

    def d_at(s: float):
        return 0.0 if disturbance is None else disturbance(s)

    k1 = state_derivative(x, u, p, rho, d_at(t))
    k2 = state_derivative(x + 0.5 * dt * k1, u, p, rho, d_at(t + 0.5 * dt))
    k3 = state_derivative(x + 0.5 * dt * k2, u, p, rho, d_at(t + 0.5 * dt))
    k4 = state_derivative(x + dt * k3, u, p, rho, d_at(t + dt))
    return x + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)


def link_points(theta: np.ndarray, p: ArmParams) -> np.ndarray:
    """Base, elbow and tip positions in the plane, shape ``(..., 3, 2)``: the arm as a line strip."""
    q1 = theta[..., 0]
    q12 = q1 + theta[..., 1]
    elbow = np.stack([p.l1 * np.cos(q1), p.l1 * np.sin(q1)], -1)
    tip = elbow + np.stack([p.l2 * np.cos(q12), p.l2 * np.sin(q12)], -1)
    return np.stack([np.zeros_like(elbow), elbow, tip], -2)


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
