"""Conventional sliding mode control, SMC (SPEC §3 baseline), as a batched block.

Per joint, with ``e = θ − θd`` and ``ė = θ̇ − θ̇d``:

    s = ė + λ e
    u = b(x)⁻¹ (θ̈d − λ ė − k sgn(s) − f(x))          (SPEC §3; b⁻¹ = D(θ), f = drift)

On the nominal model this gives ``ṡ = −k sgn(s)``: a finite-time reaching phase, then the discontinuous
term switches every sample around ``s = 0`` (chattering), which the chattering index of
:mod:`fdd_ftc.control.metrics` measures. ``sgn(0) = 0`` (numpy's sign).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from ..blocks import ControlOutput, Reference
from ..params import ArmParams
from .gains import SMCGains
from ..arm.model import ArmModel
from .ntsc import CompiledLaw, torque_kernel


@njit(cache=True, error_model="numpy")
def _smc_batch(x, thd, dthd, ddthd, lam, kk, k):
    """Compiled SMC law for a batch: the same per-element arithmetic as :meth:`SMC._numpy` (gains (B, 2))."""
    B = x.shape[0]
    u = np.empty((B, 2))
    s = np.empty((B, 2))
    acc = np.empty(2)
    for i in range(B):
        for j in range(2):
            e = x[i, j] - thd[j]
            de = x[i, 2 + j] - dthd[j]
            sj = de + lam[i, j] * e
            sg = 1.0 if sj > 0.0 else (-1.0 if sj < 0.0 else 0.0)
            acc[j] = ddthd[j] - lam[i, j] * de - kk[i, j] * sg
            s[i, j] = sj
        u[i, 0], u[i, 1] = torque_kernel(x[i, 0], x[i, 1], x[i, 2], x[i, 3], acc[0], acc[1], k)
    return u, s


@dataclass(frozen=True, eq=False)
class SMC(CompiledLaw):
    """SMC block (name ``smc``): ``(t, x, ref, ρ̂, flags) -> ControlOutput(u, {"s": s})``.

    Ignores ``ρ̂`` and flags; wrap it in :class:`fdd_ftc.control.ftc.FaultTolerant` for SMC-FTC.
    """

    params: ArmParams = field(default_factory=ArmParams)
    gains: SMCGains = field(default_factory=SMCGains)
    name: str = "smc"
    arm: ArmModel | None = None  # any n-joint arm (numpy path); None: the analytic arm of params

    _KERNEL = staticmethod(_smc_batch)
    _GAIN_NAMES = ("lam", "k")
    _EXTRA = "s"

    def _numpy(self, t: float, x: np.ndarray, ref: Reference) -> ControlOutput:
        """Reference implementation (the definition; the compiled law is tested against it)."""
        theta_d, dtheta_d, ddtheta_d = ref
        n = x.shape[-1] // 2  # x = [θ, θ̇] (D1)
        e = x[..., :n] - theta_d
        de = x[..., n:] - dtheta_d
        g = self.gains
        s = de + g.lam * e  # sliding variable
        acc = ddtheta_d - g.lam * de - g.k * np.sign(s)
        u = self._torque(x, acc)  # u = b⁻¹ (θ̈d − λė − k sgn(s) − f)
        return ControlOutput(u=u, extras={"s": np.broadcast_to(s, u.shape).copy()})
