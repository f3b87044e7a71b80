"""Matrix forms of the 2-DoF arm's dynamics, written straight from SPEC D2 (not from the package's
constants or formulas): the test references the element formulas of `fdd_ftc.arm.analytic` are checked
against. Batched: ``theta``, ``dtheta`` (..., 2) -> (..., 2, 2) or (..., 2)."""

import numpy as np


def mass_matrix(theta, p):
    """``D11 = m1 lc1² + m2 (l1² + lc2² + 2 l1 lc2 cos θ2) + I1 + I2``, ``D12 = m2 (lc2² + l1 lc2 cos θ2) + I2``,
    ``D22 = m2 lc2² + I2`` (D2)."""
    c2 = np.cos(theta[..., 1])
    d11 = p.m1 * p.lc1**2 + p.m2 * (p.l1**2 + p.lc2**2 + 2 * p.l1 * p.lc2 * c2) + p.I1 + p.I2
    d12 = p.m2 * (p.lc2**2 + p.l1 * p.lc2 * c2) + p.I2
    d22 = np.full_like(c2, p.m2 * p.lc2**2 + p.I2)
    return np.stack([np.stack([d11, d12], -1), np.stack([d12, d22], -1)], -2)


def coriolis_matrix(theta, dtheta, p):
    """``C = [[h θ̇2, h (θ̇1 + θ̇2)], [−h θ̇1, 0]]``, ``h = −m2 l1 lc2 sin θ2`` (D2)."""
    h = -p.m2 * p.l1 * p.lc2 * np.sin(theta[..., 1])
    dq1, dq2 = dtheta[..., 0], dtheta[..., 1]
    return np.stack([np.stack([h * dq2, h * (dq1 + dq2)], -1), np.stack([-h * dq1, np.zeros_like(h)], -1)], -2)


def gravity_vector(theta, p):
    """``g1 = (m1 lc1 + m2 l1) g0 cos θ1 + m2 lc2 g0 cos(θ1 + θ2)``, ``g2 = m2 lc2 g0 cos(θ1 + θ2)`` (D2)."""
    c12 = np.cos(theta[..., 0] + theta[..., 1])
    g2 = p.m2 * p.lc2 * p.g0 * c12
    return np.stack([(p.m1 * p.lc1 + p.m2 * p.l1) * p.g0 * np.cos(theta[..., 0]) + g2, g2], -1)


def _mv(A, v):
    return np.einsum("...ij,...j->...i", A, v)


def joint_acceleration(x, u, p, rho=0.0, d=0.0):
    """``θ̈ = D⁻¹ ((I − ρ) u − C θ̇ − g) + d`` (Eq. 16) with a numerical inverse."""
    theta, dtheta = x[..., :2], x[..., 2:]
    rhs = (1.0 - np.asarray(rho)) * u - _mv(coriolis_matrix(theta, dtheta, p), dtheta) - gravity_vector(theta, p)
    return np.linalg.solve(mass_matrix(theta, p), rhs[..., None])[..., 0] + d


def inverse_dynamics(x, acc, p):
    """``τ = D θ̈ + C θ̇ + g``."""
    theta, dtheta = x[..., :2], x[..., 2:]
    return _mv(mass_matrix(theta, p), acc) + _mv(coriolis_matrix(theta, dtheta, p), dtheta) + gravity_vector(theta, p)


def central_jacobian(f, x, h=1e-6):
    """``∂f/∂x`` by central differences, batched: f maps (B, m) -> (B, k); returns (B, k, m)."""
    cols = []
    for j in range(x.shape[-1]):
        e = np.zeros(x.shape[-1])
        e[j] = h
        cols.append((f(x + e) - f(x - e)) / (2 * h))
    return np.stack(cols, -1)
