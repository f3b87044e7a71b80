"""The paper's 2-DoF arm in closed form, written once (SPEC D2; Eq. 38 with the fault model of Eq. 16).

With the constants of :func:`constants` (D2)::

    D11 = a + 2 b cos θ2,  D12 = D21 = c + b cos θ2,  D22 = c
    h = −b sin θ2,  C = [[h θ̇2, h (θ̇1 + θ̇2)], [−h θ̇1, 0]]
    g2 = k2 cos(θ1 + θ2),  g1 = k1 cos θ1 + g2
    a = m1 lc1² + m2 (l1² + lc2²) + I1 + I2,  b = m2 l1 lc2,  c = m2 lc2² + I2,
    k1 = (m1 lc1 + m2 l1) g0,  k2 = m2 lc2 g0

The element formulas below (``@formula``: plain arithmetic) are the one source of the arm's dynamics: the
numpy model (:class:`AnalyticArm`, `fdd_ftc.plant`), the filters' Euler model and the compiled kernels
(`fdd_ftc.kernels.plant_rk4`, `fdd_ftc.kernels.ekf_step`, `fdd_ftc.control.ntsc`) all evaluate them. They
take the sines and cosines as inputs, so each caller keeps its own ``sin``/``cos`` (``np`` on arrays,
``math`` on floats and in kernels) and none is tied to one. The matrix forms of D, C and g survive only
as test references (``tests/arm_reference.py``).

The operation order of :func:`forward` and :func:`inverse` is the plant's and the NTSC law's of before
(so their results are bit-identical); the filters' :func:`acc_terms` now takes ``θ̈`` from :func:`forward`
too (its last digits moved, see the report of the arm branch).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from ..kernels import formula
from ..params import ArmParams
from .model import ArmModel, ForwardDerivatives, JointLimits

D5_TORQUE_LIMIT = 200.0  # N·m, the actuator saturation of D5


def constants(p: ArmParams) -> tuple[float, float, float, float, float]:
    """``(a, b, c, k1, k2)`` of the module docstring (D2): computed once per parameter set."""
    a = p.m1 * p.lc1**2 + p.m2 * (p.l1**2 + p.lc2**2) + p.I1 + p.I2
    b = p.m2 * p.l1 * p.lc2
    c = p.m2 * p.lc2**2 + p.I2
    k1 = (p.m1 * p.lc1 + p.m2 * p.l1) * p.g0
    k2 = p.m2 * p.lc2 * p.g0
    return a, b, c, k1, k2


@formula
def arm_terms(c1, c2, s2, c12, k):
    """``(D11, D12, D22, h, g1, g2)`` from ``cos θ1, cos θ2, sin θ2, cos(θ1 + θ2)`` and ``k = constants``."""
    b = k[1]
    d11 = k[0] + 2.0 * b * c2
    d12 = k[2] + b * c2
    h = -b * s2
    g2 = k[4] * c12
    g1 = k[3] * c1 + g2
    return d11, d12, k[2], h, g1, g2


@formula
def coriolis_terms(h, w1, w2):
    """The non-zero products of ``C θ̇``: ``(C11 θ̇1, C12 θ̇2, −C21 θ̇1) = (h θ̇2 θ̇1, h (θ̇1 + θ̇2) θ̇2, h θ̇1 θ̇1)``."""
    return h * w2 * w1, h * (w1 + w2) * w2, h * w1 * w1


@formula
def solve(terms, w1, w2, t1, t2):
    """``θ̈ = D⁻¹ (τ − C θ̇ − g)`` given :func:`arm_terms` (``D⁻¹`` in closed form: D is 2x2)."""
    d11, d12, d22, h, g1, g2 = terms
    p11, p12, p21 = coriolis_terms(h, w1, w2)
    r1 = t1 - p11 - p12 - g1  # τ − C θ̇ − g, row 1
    r2 = t2 + p21 - g2  # row 2
    inv_det = 1.0 / (d11 * d22 - d12 * d12)
    return (d22 * r1 - d12 * r2) * inv_det, (d11 * r2 - d12 * r1) * inv_det


@formula
def forward(w1, w2, t1, t2, c1, c2, s2, c12, k):
    """``θ̈ = D⁻¹ (τ − C θ̇ − g)`` for the torque ``τ = (t1, t2)`` the joints receive ((I − ρ) u, Eq. 16)."""
    return solve(arm_terms(c1, c2, s2, c12, k), w1, w2, t1, t2)


@formula
def inverse(w1, w2, a1, a2, c1, c2, s2, c12, k):
    """``τ = D θ̈ + C θ̇ + g`` for ``θ̈ = (a1, a2)`` (the computed-torque, SMC and NTSC torque, Eq. 25)."""
    d11, d12, d22, h, g1, g2 = arm_terms(c1, c2, s2, c12, k)
    p11, p12, p21 = coriolis_terms(h, w1, w2)
    return d11 * a1 + d12 * a2 + p11 + p12 + g1, d12 * a1 + d22 * a2 - p21 + g2


@formula
def forward_derivatives(w1, w2, t1, t2, s1, c1, s2, c2, s12, c12, k):
    """:func:`forward` and its partial derivatives: ``(acc1, acc2, dq (4), dw (4), minv (3))`` with the 2x2
    blocks ``∂θ̈/∂θ``, ``∂θ̈/∂θ̇`` row-major and ``D⁻¹ = M`` as ``(M11, M12, M22)``::

        ∂θ̈/∂θ1 = −M ∂g/∂θ1                                 (D and C depend on θ2 only)
        ∂θ̈/∂θ2 = M (−(∂D/∂θ2) θ̈ − ∂(Cθ̇)/∂θ2 − ∂g/∂θ2)     (∂M/∂θ2 = −M (∂D/∂θ2) M)
        ∂θ̈/∂θ̇  = −M ∂(Cθ̇)/∂θ̇
    """
    terms = arm_terms(c1, c2, s2, c12, k)
    acc1, acc2 = solve(terms, w1, w2, t1, t2)
    d11, d12, d22 = terms[0], terms[1], terms[2]
    b, k2 = k[1], k[4]
    det = d11 * d22 - d12 * d12
    m11, m12, m22 = d22 / det, -d12 / det, d11 / det
    h = terms[3]
    # C θ̇ = h [2 θ̇1 θ̇2 + θ̇2², −θ̇1²]; ∂g/∂θ1 = [−k1 s1 − k2 s12, −k2 s12], ∂g/∂θ2 = [−k2 s12, −k2 s12]
    cv1_h = 2.0 * w1 * w2 + w2 * w2
    cv2_h = -w1 * w1
    ks12 = k2 * s12
    r1a, r2a = k[3] * s1 + ks12, ks12  # column θ1: −∂g/∂θ1
    # column θ2: ∂D11/∂θ2 = −2 b s2, ∂D12/∂θ2 = −b s2, ∂(Cθ̇)/∂θ2 = (∂h/∂θ2) [..], ∂h/∂θ2 = −b cos θ2
    bs2 = b * s2
    bc2 = b * c2
    r1b = bs2 * (2.0 * acc1 + acc2) + bc2 * cv1_h + ks12
    r2b = bs2 * acc1 + bc2 * cv2_h + ks12
    dq = (m11 * r1a + m12 * r2a, m11 * r1b + m12 * r2b, m12 * r1a + m22 * r2a, m12 * r1b + m22 * r2b)
    # ∂(Cθ̇)/∂θ̇ = h [[2 θ̇2, 2 θ̇1 + 2 θ̇2], [−2 θ̇1, 0]]
    e11, e12, e21 = 2.0 * h * w2, 2.0 * h * (w1 + w2), -2.0 * h * w1
    dw = (-(m11 * e11 + m12 * e21), -(m11 * e12), -(m12 * e11 + m22 * e21), -(m12 * e12))
    return acc1, acc2, dq, dw, (m11, m12, m22)


@formula
def acc_terms(w1, w2, u1, u2, r1, r2, s1, c1, s2, c2, s12, c12, consts):
    """The filters' model terms (`fdd_ftc.estimation.models`): ``θ̈`` for the command ``u`` under the fault
    ``r`` (0 for the plain model) and its partial derivatives, ``(acc1, acc2, dq (4), dw (4), dr (4))``,
    with ``∂θ̈/∂ρ = −M diag(u)`` (SPEC §2: ρ observable only while u ≠ 0)."""
    acc1, acc2, dq, dw, m = forward_derivatives(
        w1, w2, (1.0 - r1) * u1, (1.0 - r2) * u2, s1, c1, s2, c2, s12, c12, consts
    )
    dr = (-m[0] * u1, -m[1] * u2, -m[1] * u1, -m[2] * u2)
    return acc1, acc2, dq, dw, dr


def _trig(q):
    """``(sin θ1, cos θ1, sin θ2, cos θ2, sin(θ1 + θ2), cos(θ1 + θ2))`` of ``q`` (..., 2), numpy."""
    q1, q2 = q[..., 0], q[..., 1]
    q12 = q1 + q2
    return np.sin(q1), np.cos(q1), np.sin(q2), np.cos(q2), np.sin(q12), np.cos(q12)


@dataclass(frozen=True)
class AnalyticArm(ArmModel):
    """The 2-DoF arm of D2 as an :class:`~fdd_ftc.arm.model.ArmModel` (numpy over the formulas above).

    Limits: positions and rates unbounded, torques ``|u_i| <= 200 N·m`` (D5) unless ``limits`` says otherwise.
    """

    params: ArmParams = field(default_factory=ArmParams)
    limits: JointLimits = field(default_factory=lambda: JointLimits.of(2, tau_max=D5_TORQUE_LIMIT))
    name: str = "analytic_2dof"
    joint_names: tuple[str, ...] = ("joint1", "joint2")

    def __post_init__(self) -> None:
        if self.limits.n != 2:
            raise ConfigError("arm.limits", self.limits, "the analytic arm has 2 joints")

    @property
    def n(self) -> int:
        return 2

    @functools.cached_property
    def consts(self) -> tuple[float, float, float, float, float]:
        """:func:`constants` of ``params``."""
        return constants(self.params)

    def mass_matrix(self, q):
        q = np.asarray(q, dtype=float)
        c2 = np.cos(q[..., 1])
        d11, d12, d22, *_ = arm_terms(0.0, c2, 0.0, 0.0, self.consts)
        return _sym2(d11, d12, np.full_like(c2, d22))

    def inverse_mass_matrix(self, q):
        """``D⁻¹`` in closed form, shape (..., 2, 2)."""
        q = np.asarray(q, dtype=float)
        c2 = np.cos(q[..., 1])
        d11, d12, d22, *_ = arm_terms(0.0, c2, 0.0, 0.0, self.consts)
        det = d11 * d22 - d12**2
        return _sym2(d22 / det, -d12 / det, d11 / det)

    def mass_matrix_dot(self, q, dq):
        """``Ḋ(θ, θ̇)`` (∂D11/∂θ2 = −2 b sin θ2, ∂D12/∂θ2 = −b sin θ2), shape (..., 2, 2)."""
        b = self.consts[1]
        s2 = np.sin(np.asarray(q)[..., 1]) * np.asarray(dq)[..., 1]
        return _sym2(-2 * b * s2, -b * s2, np.zeros_like(s2))

    def forward_dynamics(self, q, dq, tau):
        q, dq, tau = (np.asarray(v, dtype=float) for v in (q, dq, tau))
        _, c1, s2, c2, _, c12 = _trig(q)
        acc1, acc2 = forward(dq[..., 0], dq[..., 1], tau[..., 0], tau[..., 1], c1, c2, s2, c12, self.consts)
        return np.stack([acc1, acc2], -1)

    def forward_dynamics_derivatives(self, q, dq, tau):
        q, dq, tau = (np.asarray(v, dtype=float) for v in (q, dq, tau))
        acc1, acc2, d_q, d_dq, m = forward_derivatives(dq[..., 0], dq[..., 1], tau[..., 0], tau[..., 1],
                                                       *_trig(q), self.consts)
        shape = np.broadcast_shapes(q.shape, dq.shape, tau.shape)
        return ForwardDerivatives(np.stack([acc1, acc2], -1), _mat2(d_q, shape), _mat2(d_dq, shape),
                                  _mat2((m[0], m[1], m[1], m[2]), shape))

    def inverse_dynamics(self, q, dq, ddq):
        q, dq, ddq = (np.asarray(v, dtype=float) for v in (q, dq, ddq))
        _, c1, s2, c2, _, c12 = _trig(q)
        u1, u2 = inverse(dq[..., 0], dq[..., 1], ddq[..., 0], ddq[..., 1], c1, c2, s2, c12, self.consts)
        u = np.empty(np.broadcast_shapes(q.shape, dq.shape, ddq.shape))
        u[..., 0] = u1
        u[..., 1] = u2
        return u

    def gravity(self, q):
        q = np.asarray(q, dtype=float)
        _, c1, _, _, _, c12 = _trig(q)
        *_, g1, g2 = arm_terms(c1, 0.0, 0.0, c12, self.consts)
        return np.stack(np.broadcast_arrays(g1, g2), -1)

    def potential_energy(self, q):
        """``V = k1 sin θ1 + k2 sin(θ1 + θ2)`` (∂V/∂θ = g, angles from the horizontal, D2)."""
        q = np.asarray(q, dtype=float)
        *_, k1, k2 = self.consts
        return k1 * np.sin(q[..., 0]) + k2 * np.sin(q[..., 0] + q[..., 1])

    def link_points_2d(self, q):
        """Base, elbow and tip in the arm's vertical plane, shape (..., 3, 2)."""
        p = self.params
        q = np.asarray(q, dtype=float)
        q1 = q[..., 0]
        q12 = q1 + q[..., 1]
        elbow = np.stack([p.l1 * np.cos(q1), p.l1 * np.sin(q1)], -1)
        tip = elbow + np.stack([p.l2 * np.cos(q12), p.l2 * np.sin(q12)], -1)
        return np.stack([np.zeros_like(elbow), elbow, tip], -2)

    def link_points(self, q):
        """:meth:`link_points_2d` in 3-D: the plane is x (horizontal) and z (up), y = 0. Shape (..., 4, 3):
        base, joint 1 (at the base), joint 2 (the elbow) and the tip."""
        pts = self.link_points_2d(q)
        out = np.zeros(pts.shape[:-2] + (4, 3))
        out[..., 2:, 0] = pts[..., 1:, 0]
        out[..., 2:, 2] = pts[..., 1:, 1]
        return out

    def urdf(self) -> str:
        """This arm as a URDF (for `fdd_ftc.arm.pinocchio_arm.PinocchioArm`): joints about ``−y`` so that a
        positive angle lifts the link from the horizontal x axis towards z (D2), gravity along −z; each
        link's mass at ``lc_i`` on its axis with inertia ``I_i`` about the joint axis (y); a massless
        ``tip`` frame at ``l2``."""
        p = self.params

        def link(name, m, lc, inertia):
            return (f'<link name="{name}"><inertial><origin xyz="{lc!r} 0 0" rpy="0 0 0"/><mass value="{m!r}"/>'
                    f'<inertia ixx="{inertia!r}" ixy="0" ixz="0" iyy="{inertia!r}" iyz="0" izz="{inertia!r}"/>'
                    f"</inertial></link>")

        def joint(name, parent, child, x):
            lim = self.limits
            i = self.joint_names.index(name)
            effort = lim.tau_max[i] if math.isfinite(lim.tau_max[i]) else 0.0
            return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
                    f'<origin xyz="{x!r} 0 0" rpy="0 0 0"/><axis xyz="0 -1 0"/>'
                    f'<limit lower="0" upper="0" effort="{effort!r}" velocity="0"/></joint>')

        return "\n".join([
            f'<?xml version="1.0"?><robot name="{self.name}">', '<link name="base_link"/>',
            link("link1", p.m1, p.lc1, p.I1), joint("joint1", "base_link", "link1", 0.0),
            link("link2", p.m2, p.lc2, p.I2), joint("joint2", "link1", "link2", p.l1),
            '<link name="tip"/>',
            f'<joint name="tip_joint" type="fixed"><parent link="link2"/><child link="tip"/>'
            f'<origin xyz="{p.l2!r} 0 0" rpy="0 0 0"/></joint>',
            "</robot>",
        ])


def _sym2(a11, a12, a22):
    return np.stack([np.stack([a11, a12], -1), np.stack([a12, a22], -1)], -2)


def _mat2(e, shape):
    """Row-major 2x2 blocks ``(e11, e12, e21, e22)`` stacked to (..., 2, 2) over the batch ``shape[:-1]``."""
    lead = shape[:-1]
    e = [np.broadcast_to(v, lead) for v in e]
    return np.stack([np.stack([e[0], e[1]], -1), np.stack([e[2], e[3]], -1)], -2)


@functools.lru_cache(maxsize=32)
def analytic_arm(params: ArmParams) -> AnalyticArm:
    """The (cached) :class:`AnalyticArm` of ``params``: what `fdd_ftc.plant`'s functions evaluate."""
    return AnalyticArm(params)
