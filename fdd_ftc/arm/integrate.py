"""One sample of the state ``x = [θ, θ̇]`` (2n) of any `ArmModel`, with ``u`` and ``ρ`` held (zero-order
hold, D3): classical RK4 (the true plant) and explicit Euler (the estimators' model)."""

from __future__ import annotations

import numpy as np

from .model import ArmModel, state_derivative


def euler_step(arm: ArmModel, x, u, dt: float, rho=0.0, d=0.0) -> np.ndarray:
    """``x_{k+1} = x_k + Te ẋ(x_k, u_k)`` (D3)."""
    return x + dt * state_derivative(arm, x, u, rho, d)


def rk4_step(arm: ArmModel, x, u, t: float, dt: float, rho=0.0, disturbance=None) -> np.ndarray:
    """Classical RK4 over ``[t, t + dt]``; ``disturbance`` is ``None`` or a callable ``t -> d(t)`` (D6)
    evaluated at the stage times ``t``, ``t + dt/2``, ``t + dt``."""

    def d_at(s: float):
        return 0.0 if disturbance is None else disturbance(s)

    k1 = state_derivative(arm, x, u, rho, d_at(t))
    k2 = state_derivative(arm, x + 0.5 * dt * k1, u, rho, d_at(t + 0.5 * dt))
    k3 = state_derivative(arm, x + 0.5 * dt * k2, u, rho, d_at(t + 0.5 * dt))
    k4 = state_derivative(arm, x + dt * k3, u, rho, d_at(t + dt))
    return x + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
