"""Compiled RK4 step of the arm for a batch: the same arithmetic as `fdd_ftc.plant.rk4_step`
(classical RK4, zero-order hold on u and ρ, D3; disturbance ``dm [sin 2t, cos 2t]``, D6), one loop over
runs instead of ~150 numpy calls. The acceleration is `fdd_ftc.arm.analytic.forward`, the formula the numpy
reference evaluates; the two agree to round-off (only ``math`` vs ``np`` sines and cosines differ; tests).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..arm.analytic import forward


@njit(cache=True, error_model="numpy", fastmath=False, inline="always")
def _acc(q1, q2, dq1, dq2, tau1, tau2, k):
    # θ̈ = D⁻¹ (τ − C θ̇ − g) (Eq. 16): the one source `fdd_ftc.arm.analytic.forward`, k = its constants (D2)
    return forward(dq1, dq2, tau1, tau2, math.cos(q1), math.cos(q2), math.sin(q2), math.cos(q1 + q2), k)


@njit(cache=True, error_model="numpy", fastmath=False, inline="always")
def _rk4_one(q1, q2, w1, w2, t1, t2, dt, h2, d0a, d0b, dha, dhb, d1a, d1b, k):
    """One arm's RK4 step under the held effective torque (t1, t2) and the stage disturbances."""
    a1, a2 = _acc(q1, q2, w1, w2, t1, t2, k)
    k1 = (w1, w2, a1 + d0a, a2 + d0b)
    b1, b2 = _acc(q1 + h2 * k1[0], q2 + h2 * k1[1], w1 + h2 * k1[2], w2 + h2 * k1[3], t1, t2, k)
    k2 = (w1 + h2 * k1[2], w2 + h2 * k1[3], b1 + dha, b2 + dhb)
    c1, c2 = _acc(q1 + h2 * k2[0], q2 + h2 * k2[1], w1 + h2 * k2[2], w2 + h2 * k2[3], t1, t2, k)
    k3 = (w1 + h2 * k2[2], w2 + h2 * k2[3], c1 + dha, c2 + dhb)
    e1, e2 = _acc(q1 + dt * k3[0], q2 + dt * k3[1], w1 + dt * k3[2], w2 + dt * k3[3], t1, t2, k)
    k4 = (w1 + dt * k3[2], w2 + dt * k3[3], e1 + d1a, e2 + d1b)
    s = dt / 6.0
    return (q1 + s * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
            q2 + s * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
            w1 + s * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
            w2 + s * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]))


@njit(cache=True, error_model="numpy", fastmath=False, inline="always")
def _stage_disturbance(t, dt, dm):
    """``d(t) = dm [sin 2t, cos 2t]`` at the stage times t, t + dt/2, t + dt (D6)."""
    h2 = 0.5 * dt
    return (dm * math.sin(2.0 * t), dm * math.cos(2.0 * t), dm * math.sin(2.0 * (t + h2)),
            dm * math.cos(2.0 * (t + h2)), dm * math.sin(2.0 * (t + dt)), dm * math.cos(2.0 * (t + dt)))


@njit(cache=True, error_model="numpy", fastmath=False)
def rk4_batch(x, u, rho, t, dt, k, dm):
    """``x`` (B,4), ``u`` (B,2) saturated torque, ``rho`` (B,2) -> next state (B,4)."""
    B = x.shape[0]
    out = np.empty_like(x)
    h2 = 0.5 * dt
    d0a, d0b, dha, dhb, d1a, d1b = _stage_disturbance(t, dt, dm)
    for i in range(B):
        t1 = (1.0 - rho[i, 0]) * u[i, 0]
        t2 = (1.0 - rho[i, 1]) * u[i, 1]
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = _rk4_one(
            x[i, 0], x[i, 1], x[i, 2], x[i, 3], t1, t2, dt, h2, d0a, d0b, dha, dhb, d1a, d1b, k)
    return out


@njit(cache=True, error_model="numpy", fastmath=False)
def sample_step_batch(x, u, u_max, rho, t, dt, k, dm, w, x_out, ua_out):
    """One closed-loop sample of the plant, written into ``x_out`` (B,4) and ``ua_out`` (B,2):
    ``ua = sat(u)`` (D5; NaN stays NaN), RK4 of ``x`` under ``ua`` and the true ``rho`` (2,) held (D3),
    then ``w`` (B,2) added to the velocities (D4). The same arithmetic as ``Plant.saturate``, `rk4_batch`
    and ``x[:, 2:] += w``."""
    B = x.shape[0]
    h2 = 0.5 * dt
    d0a, d0b, dha, dhb, d1a, d1b = _stage_disturbance(t, dt, dm)
    for i in range(B):
        for j in range(2):
            v = u[i, j]
            if v > u_max:
                v = u_max
            elif v < -u_max:
                v = -u_max
            ua_out[i, j] = v
        t1 = (1.0 - rho[0]) * ua_out[i, 0]
        t2 = (1.0 - rho[1]) * ua_out[i, 1]
        q1, q2, w1, w2 = _rk4_one(x[i, 0], x[i, 1], x[i, 2], x[i, 3], t1, t2, dt, h2, d0a, d0b, dha, dhb, d1a, d1b, k)
        x_out[i, 0] = q1
        x_out[i, 1] = q2
        x_out[i, 2] = w1 + w[i, 0]
        x_out[i, 3] = w2 + w[i, 1]
