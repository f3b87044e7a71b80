"""Non-singular terminal synergetic control, NTSC (Eqs. 21-25 with D13-D15), as a batched block.

Per joint, with ``e = θ − θd`` and ``ė = θ̇ − θ̇d``:

    ψ = s = e + (1/β) sgn(ė) |ė|^{p/q}                                  (Eqs. 21-22, D13: sgn(ė))
    μ ψ̇ + ψ = 0                                                         (Eq. 23)
    ψ̇ = ė + (p/(qβ)) |ė|^{p/q−1} ë                                      (Eq. 24)
 => ë* = −(qβ/p) (|ė| + ε)^{1−p/q} (ė + ψ/μ)                            (Eq. 24 solved for ë, D14)
    u  = b(x)⁻¹ (θ̈d + ë* − dm tanh(ψ/φ) − f(x))                         (Eq. 25 with D14, D15)

``b(x)⁻¹ = D(θ)`` and ``f = −D⁻¹(C θ̇ + g)`` (Eq. 16): ``b⁻¹ (acc − f) = D acc + C θ̇ + g`` is the arm's
inverse dynamics (`fdd_ftc.arm.analytic.inverse`).

D14: the exponent ``1 − p/q`` (in (−1, 0)) is what Eq. 24 gives; ``|ė|`` is replaced by ``|ė| + ε`` in that
factor only, which bounds the gain by ``(qβ/p) ε^{1−p/q}`` at ``ė = 0``. The printed Eqs. 25/29 carry the
exponent ``1 − q/p`` instead; that form is available as ``NTSCGains(variant="printed")`` with everything
else identical (ε kept for a like-for-like comparison; with the positive exponent it only shifts the
gain by O(ε^{1−q/p}) near ``ė = 0``). The printed variant does not satisfy Eq. 23: ψ does not decay as
``e^{−t/μ}`` under it.

D15 sign: the disturbance enters as ``ë = ë* + d`` with ``|d_i| ≤ dm``. The robustness term is
*subtracted* inside the bracket (the printed ``−b⁻¹(f + dm − θ̈d + ...)`` has ``+dm`` inside a negated
bracket), so it adds ``−(p/(qβ)) |ė|^{p/q−1} dm tanh(ψ/φ)`` to ψ̇: it always opposes ψ and, for
``|ψ| ≫ φ``, dominates any disturbance within the bound. It is exactly 0 when ``dm = 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from .. import kernels
from ..blocks import ControlOutput, Reference
from ..arm.analytic import analytic_arm, inverse
from ..arm.analytic import constants as arm_constants
from ..arm.model import ArmModel
from ..arm.model import torque_for_acceleration as torque_for_acceleration_of
from ..errors import ConfigError
from ..params import ArmParams
from .gains import NTSCGains


def arm_constant_array(params: ArmParams) -> np.ndarray:
    """`fdd_ftc.arm.analytic.constants` as the (5,) array the compiled laws take."""
    return np.array(arm_constants(params))


@njit(cache=True, error_model="numpy", inline="always")
def torque_kernel(q1, q2, dq1, dq2, a1, a2, k):
    """Scalar ``D acc + C θ̇ + g`` for the compiled laws: `fdd_ftc.arm.analytic.inverse` (the one source,
    also behind :func:`torque_for_acceleration`) at the angles' ``math`` sines and cosines."""
    return inverse(dq1, dq2, a1, a2, math.cos(q1), math.cos(q2), math.sin(q2), math.cos(q1 + q2), k)


@njit(cache=True, error_model="numpy")
def _ntsc_batch(x, thd, dthd, ddthd, beta, ratio, kg, expo, eps, mu, dm, phi, k):
    """Compiled NTSC law for a batch: the same per-element arithmetic as :meth:`NTSC._numpy` (gains (B, 2))."""
    B = x.shape[0]
    u = np.empty((B, 2))
    psi = np.empty((B, 2))
    acc = np.empty(2)
    for i in range(B):
        for j in range(2):
            e = x[i, j] - thd[j]
            de = x[i, 2 + j] - dthd[j]
            ad = abs(de)
            sg = 1.0 if de > 0.0 else (-1.0 if de < 0.0 else 0.0)
            ps = e + sg * ad ** ratio[i, j] / beta[i, j]  # Eqs. 21-22 (D13)
            edd = -kg[i, j] * (ad + eps[i, j]) ** expo[i, j] * (de + ps / mu[i, j])  # Eq. 24 solved, D14
            a = ddthd[j] + edd
            if dm[i, j] != 0.0:
                a = a - dm[i, j] * math.tanh(ps / phi[i, j])  # D15
            acc[j] = a
            psi[i, j] = ps
        u[i, 0], u[i, 1] = torque_kernel(x[i, 0], x[i, 1], x[i, 2], x[i, 3], acc[0], acc[1], k)
    return u, psi


def compiled_law(kernel, cache: dict, gains, names: tuple[str, ...], x: np.ndarray, ref: Reference, consts):
    """``kernel(x, θd, θ̇d, θ̈d, *gains, consts)`` for a (B, 4) state and a (2,) reference, or None where the
    compiled path does not apply (``FDD_FTC_NO_NUMBA=1``, other shapes) and the numpy law must run."""
    if not (kernels.ENABLED and x.ndim == 2):
        return None
    theta_d, dtheta_d, ddtheta_d = (np.ascontiguousarray(r, dtype=float) for r in ref)
    if theta_d.shape != (2,):
        return None
    g = batch_gains(cache, gains, names, x.shape[0])
    return kernel(np.ascontiguousarray(x, dtype=float), theta_d, dtheta_d, ddtheta_d, *g, consts)


class CompiledLaw:
    """Block plumbing shared by the SMC and NTSC laws: per-batch gain check, the compiled law for a (B, 4)
    batch, the numpy reference ``_numpy`` otherwise. A law sets ``_KERNEL`` (``staticmethod``),
    ``_GAIN_NAMES`` (the kernel's gain arguments) and ``_EXTRA`` (the name of its surface variable)."""

    def __post_init__(self) -> None:
        if self.arm is not None and not isinstance(self.arm, ArmModel):
            raise ConfigError(f"{self.name}.arm", self.arm, "must be None (the paper's arm of params) or an ArmModel")
        object.__setattr__(self, "_k", arm_constant_array(self.params))
        object.__setattr__(self, "_cache", {})

    def reset(self, batch: int) -> None:
        self.gains.check_batch(batch)

    def _torque(self, x: np.ndarray, acc: np.ndarray) -> np.ndarray:
        """``D acc + C θ̇ + g`` of the law's arm: ``arm`` if given (any n), else the analytic arm of ``params``."""
        if self.arm is None:
            return torque_for_acceleration(x, acc, self.params)
        return torque_for_acceleration_of(self.arm, x, acc)

    def __call__(self, t: float, x: np.ndarray, ref: Reference, rho_hat=None, flags=None) -> ControlOutput:
        """The compiled law for a (B, 4) batch (`fdd_ftc.kernels`), else the numpy reference ``_numpy`` (always
        for a law over an ``arm``: the kernels are the analytic 2-DoF fast path)."""
        if self.arm is not None:
            return self._numpy(t, x, ref)
        fast = compiled_law(self._KERNEL, self._cache, self.gains, self._GAIN_NAMES, x, ref, self._k)
        if fast is None:
            return self._numpy(t, x, ref)
        return ControlOutput(u=fast[0], extras={self._EXTRA: fast[1]})


def batch_gains(cache: dict, gains, names: tuple[str, ...], batch: int) -> tuple[np.ndarray, ...]:
    """Gains broadcast to contiguous (B, 2) arrays for the compiled laws, cached per batch size."""
    if batch not in cache:
        cache.clear()
        cache[batch] = tuple(np.ascontiguousarray(np.broadcast_to(getattr(gains, n), (batch, 2)), dtype=float) for n in names)
    return cache[batch]


def torque_for_acceleration(x: np.ndarray, acc: np.ndarray, params: ArmParams) -> np.ndarray:
    """``u = b(x)⁻¹ (acc − f(x))``: the torque that gives ``θ̈ = acc`` on the nominal (fault-free,
    disturbance-free) model, shape ``(B, 2)``.

    With ``b⁻¹ = D(θ)`` and ``f = −D⁻¹(C θ̇ + g)`` this is ``D acc + C θ̇ + g``, the inverse dynamics of the
    analytic arm (`fdd_ftc.arm.analytic.inverse`, element-wise in closed form: no inverse, no stacking).
    """
    return torque_for_acceleration_of(analytic_arm(params), x, acc)


def ntsc_terms(e: np.ndarray, de: np.ndarray, g: NTSCGains) -> tuple[np.ndarray, np.ndarray]:
    """``(ψ, ë*)`` per joint for the NTSC law, arrays broadcast against ``(B, 2)`` (Eqs. 21-24, D13-D14)."""
    a = np.abs(de)
    psi = e + np.sign(de) * a**g.ratio / g.beta  # Eqs. 21-22 (D13): ψ = e + (1/β) sgn(ė)|ė|^{p/q}
    # Eq. 24 solved for ë (D14): ë* = −(qβ/p)(|ė| + ε)^{1−p/q}(ė + ψ/μ); the printed variant has 1 − q/p
    edd = -g.k * (a + g.eps) ** g.expo * (de + psi / g.mu)
    return psi, edd


@dataclass(frozen=True, eq=False)
class NTSC(CompiledLaw):
    """NTSC block (name ``ntsc``): ``(t, x, ref, ρ̂, flags) -> ControlOutput(u, {"psi": ψ})``.

    Ignores ``ρ̂`` and flags (the nominal law); wrap it in :class:`fdd_ftc.control.ftc.FaultTolerant`
    for NTSC-FTC (Eq. 29). Gains broadcast per joint and per run (:class:`NTSCGains`).
    """

    params: ArmParams = field(default_factory=ArmParams)
    gains: NTSCGains = field(default_factory=NTSCGains)
    name: str = "ntsc"
    arm: ArmModel | None = None  # any n-joint arm (numpy path); None: the analytic arm of params

    _KERNEL = staticmethod(_ntsc_batch)
    _GAIN_NAMES = ("beta", "ratio", "k", "expo", "eps", "mu", "dm", "phi")
    _EXTRA = "psi"

    def _numpy(self, t: float, x: np.ndarray, ref: Reference) -> ControlOutput:
        """Reference implementation (the definition; the compiled law is tested against it)."""
        theta_d, dtheta_d, ddtheta_d = ref
        n = x.shape[-1] // 2  # x = [θ, θ̇] (D1)
        e = x[..., :n] - theta_d
        de = x[..., n:] - dtheta_d
        g = self.gains
        psi, edd = ntsc_terms(e, de, g)
        acc = ddtheta_d + edd
        if np.any(g.dm):
            acc = acc - g.dm * np.tanh(psi / g.phi)  # D15: opposes ψ
        u = self._torque(x, acc)  # Eq. 25: u = b⁻¹ (θ̈d + ë* − dm tanh(ψ/φ) − f)
        return ControlOutput(u=u, extras={"psi": np.broadcast_to(psi, u.shape).copy()})
