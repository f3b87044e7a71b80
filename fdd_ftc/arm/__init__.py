"""Arm dynamics: one interface (`ArmModel`), two implementations, the paper's algorithms over any of them.

- `fdd_ftc.arm.model`: :class:`ArmModel`, :class:`JointLimits`, the fault model of Eq. 16, inverse
  dynamics for a desired acceleration, the Euler map and its Jacobians (D3).
- `fdd_ftc.arm.analytic`: the paper's 2-DoF arm (D2), its formulas written once for numpy and the kernels.
- `fdd_ftc.arm.pinocchio_arm`: :class:`PinocchioArm`, any serial arm from a URDF or an example-robot-data
  name (``ur5``, ``panda``, ``double_pendulum``) through pinocchio; imported on first use.
- `fdd_ftc.arm.integrate`: RK4 and Euler steps; `fdd_ftc.arm.euler_model`: the filters' model.
"""

from .analytic import AnalyticArm
from .euler_model import EulerModel
from .integrate import euler_step, rk4_step
from .model import (
    ArmModel, EulerMap, ForwardDerivatives, JointLimits, euler_map, joint_acceleration, state_derivative,
    torque_for_acceleration, total_energy,
)

__all__ = [
    "AnalyticArm", "ArmModel", "EulerMap", "EulerModel", "ForwardDerivatives", "JointLimits", "PinocchioArm",
    "euler_map", "euler_step", "joint_acceleration", "load", "rk4_step", "state_derivative",
    "torque_for_acceleration", "total_energy",
]


def __getattr__(name):  # pinocchio is imported only when a PinocchioArm is asked for
    if name in ("PinocchioArm", "load"):
        from . import pinocchio_arm

        return getattr(pinocchio_arm, name)
    raise AttributeError(name)
