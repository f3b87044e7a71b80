"""Computed-torque controller on the true state (D23): drives the plant in E1-E3, blind to faults.

    u = D(θ) (θ̈d − Kp e − Kd ė) + C(θ, θ̇) θ̇ + g(θ),   e = θ − θd,  Kp = 25, Kd = 10   (D23)

The torque is the arm's inverse dynamics (`fdd_ftc.control.ntsc.torque_for_acceleration`, one source with
the NTSC and SMC laws). Before the arm branch it was summed as matrix products ``D acc + (C θ̇) + g``; the
element-wise sum differs from that in the last bit of ``u1`` (association of the three terms).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..blocks import ControlOutput, Reference
from ..errors import ConfigError
from ..params import ArmParams
from .ntsc import torque_for_acceleration


@dataclass(frozen=True)
class ComputedTorque:
    params: ArmParams = ArmParams()
    kp: float = 25.0
    kd: float = 10.0

    def __post_init__(self) -> None:
        if not self.kp > 0:
            raise ConfigError("computed_torque.kp", self.kp, "must be > 0")
        if not self.kd > 0:
            raise ConfigError("computed_torque.kd", self.kd, "must be > 0")

    def reset(self, batch: int) -> None:  # stateless
        pass

    def __call__(self, t: float, x: np.ndarray, ref: Reference, rho_hat=None, flags=None) -> ControlOutput:
        theta_d, dtheta_d, ddtheta_d = ref
        theta, dtheta = x[..., :2], x[..., 2:]
        e, de = theta - theta_d, dtheta - dtheta_d
        acc = ddtheta_d - self.kp * e - self.kd * de
        return ControlOutput(u=torque_for_acceleration(x, acc, self.params), extras={"e": e})
