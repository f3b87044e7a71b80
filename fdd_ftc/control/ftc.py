"""Fault-tolerant control: the reconfiguration of Fig. 1 and the FTC laws (Eqs. 27-29).

NTSC-FTC (Eq. 29) and SMC-FTC divide the nominal torque by the remaining actuator effectiveness:

    u = (I − ρ̃)⁻¹ b(x)⁻¹ (...)          (Eq. 29; (I − ρ̃) is diagonal, so u_i = u_nom,i / (1 − ρ̃_i))

with the reconfigured fault estimate (Fig. 1, D16)

    ρ̃_i = clip(ρ̂_i, 0, ρ_max)   while the decision flag g_ρi = 1 (Eq. 20),
    ρ̃_i = 0                      otherwise (the nominal law),           ρ_max = 0.95 (D16).

Decisions (SPEC is silent): negative ρ̂_i are clipped to 0 (an actuator is never assumed *more* effective
than nominal); a missing ρ̂ (no estimator in the loop) counts as 0; a non-finite ρ̂_i (a diverged filter —
the decision block raises the flag for it) gives ρ̃_i = 0, the nominal law: the fault's size is unknown, and
dividing by 1 − ρ_max on a guess would multiply the torque by 20, while NaN would be passed to the actuator.

:class:`TrueFault` is the "ideal FDD" of E5: it replaces ρ̂ by the true ρ(t) of the scenario and raises
flag i exactly while ρ_i(t) > 0, so the FTC law can be judged apart from the estimator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..blocks import ControlOutput, Reference
from ..errors import ConfigError
from ..params import ArmParams
from .gains import RHO_MAX_DEFAULT, NTSCGains, SMCGains
from .ntsc import NTSC
from .smc import SMC

CONTROLLER_NAMES = ("smc", "ntsc", "smc_ftc", "ntsc_ftc")


def reconfigure(rho_hat: np.ndarray | None, flags: np.ndarray | None, rho_max: float = RHO_MAX_DEFAULT,
                shape: tuple[int, ...] | None = None) -> np.ndarray:
    """ρ̃ used by the FTC law: ``clip(ρ̂, 0, ρ_max)`` where the flag is up, else 0 (Fig. 1, D16)."""
    if rho_hat is None:
        return np.zeros(shape if shape is not None else (2,))
    rho_hat = np.asarray(rho_hat, dtype=float)
    if flags is None:
        return np.zeros(np.broadcast_shapes(rho_hat.shape, shape or ()))
    # Fig. 1, D16 (minimum/maximum = clip, ~2x faster on small arrays); non-finite ρ̂ -> 0 (module docstring)
    use = np.asarray(flags, dtype=bool) & np.isfinite(rho_hat)
    used = np.where(use, np.minimum(np.maximum(rho_hat, 0.0), rho_max), 0.0)
    return used if shape is None or used.shape == tuple(shape) else np.broadcast_to(used, shape).copy()


@dataclass(frozen=True, eq=False)
class FaultTolerant:
    """FTC wrapper around a nominal controller (NTSC -> ``ntsc_ftc``, SMC -> ``smc_ftc``), Eq. 29.

    Extras: the nominal controller's (ψ or s) plus ``rho_used`` (B, 2), the ρ̃ the law applied — it
    shows the reconfiguration switching.
    """

    base: NTSC | SMC
    rho_max: float = RHO_MAX_DEFAULT

    def __post_init__(self) -> None:
        if not (np.isfinite(self.rho_max) and 0.0 <= self.rho_max < 1.0):
            raise ConfigError("ftc.rho_max", self.rho_max, "must be in [0, 1) (D16 default 0.95)")

    @property
    def name(self) -> str:
        return f"{self.base.name}_ftc"

    def reset(self, batch: int) -> None:
        self.base.reset(batch)

    def __call__(self, t: float, x: np.ndarray, ref: Reference, rho_hat=None, flags=None) -> ControlOutput:
        out = self.base(t, x, ref)
        rho_used = reconfigure(rho_hat, flags, self.rho_max, out.u.shape)
        u = out.u / (1.0 - rho_used)  # Eq. 29: u = (I − ρ̃)⁻¹ b⁻¹ (...)
        return ControlOutput(u=u, extras={**out.extras, "rho_used": rho_used})


@dataclass(frozen=True, eq=False)
class TrueFault:
    """Ideal fault diagnosis: feed the true ``ρ(t)`` and flags ``ρ_i(t) > 0`` to ``controller``.

    ``rho_of_t`` maps a scalar time to ρ (n,), e.g. ``scenario.rho``. The ρ̂ and flags given by the loop
    are ignored.
    """

    controller: FaultTolerant
    rho_of_t: Callable[[float], np.ndarray]

    @property
    def name(self) -> str:
        return self.controller.name

    def reset(self, batch: int) -> None:
        self.controller.reset(batch)

    def __call__(self, t: float, x: np.ndarray, ref: Reference, rho_hat=None, flags=None) -> ControlOutput:
        n = x.shape[-1] // 2  # actuators = joints; x = [θ, θ̇] (D1)
        rho = np.broadcast_to(np.asarray(self.rho_of_t(t), dtype=float).reshape(-1)[-n:], x[..., :n].shape)
        return self.controller(t, x, ref, rho, rho > 0)


def make_controller(
    name: str,
    params: ArmParams | None = None,
    *,
    ntsc: NTSCGains | None = None,
    smc: SMCGains | None = None,
    rho_max: float = RHO_MAX_DEFAULT,
    arm=None,
):
    """Build a controller by its SPEC §6 name: ``smc``, ``ntsc``, ``smc_ftc`` or ``ntsc_ftc``; ``arm``: any
    n-joint `fdd_ftc.arm.ArmModel` (None: the analytic arm of ``params``)."""
    params = params or ArmParams()
    if name not in CONTROLLER_NAMES:
        raise ConfigError("controller", name, f"must be one of {CONTROLLER_NAMES}")
    base = (
        NTSC(params, ntsc or NTSCGains(), arm=arm)
        if name.startswith("ntsc")
        else SMC(params, smc or SMCGains(), arm=arm)
    )
    return FaultTolerant(base, rho_max) if name.endswith("_ftc") else base
