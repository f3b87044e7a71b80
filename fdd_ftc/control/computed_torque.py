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
from ..arm.model import ArmModel
from ..arm.model import torque_for_acceleration as torque_for_acceleration_of
from .ntsc import torque_for_acceleration


@dataclass(frozen=True)
class ComputedTorque:
    params: ArmParams = ArmParams()
    kp: float = 25.0
    kd: float = 10.0
    arm: ArmModel | None = None  # any n-joint arm; None: the analytic arm of params

    def __post_init__(self) -> None:
        if self.arm is not None and not isinstance(self.arm, ArmModel):
            raise ConfigError("computed_torque.arm", self.arm, "must be None (the paper's arm of params) or an ArmModel")
        if not self.kp > 0:
            raise ConfigError("computed_torque.kp", self.kp, "must be > 0")
        if not self.kd > 0:
            raise ConfigError("computed_torque.kd", self.kd, "must be > 0")

    def reset(self, batch: int) -> None:  # stateless
        pass

    def __call__(self, t: float, x: np.ndarray, ref: Reference, rho_hat=None, flags=None) -> ControlOutput:
        theta_d, dtheta_d, ddtheta_d = ref
        n = x.shape[-1] // 2  # x = [θ, θ̇] (D1)
        theta, dtheta = x[..., :n], x[..., n:]
        e, de = theta - theta_d, dtheta - dtheta_d
        acc = ddtheta_d - self.kp * e - self.kd * de
        u = torque_for_acceleration(x, acc, self.params) if self.arm is None else torque_for_acceleration_of(self.arm, x, acc)
        return ControlOutput(u=u, extras={"e": e})
