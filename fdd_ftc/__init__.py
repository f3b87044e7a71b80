"""fdd-ftc: active fault-tolerant control of a 2-DoF manipulator, reproduced and benchmarked.

Blocks (see `fdd_ftc.blocks`): plant (`fdd_ftc.plant`), sensor and loop (`fdd_ftc.loop.simulate`),
estimators (`fdd_ftc.estimation`), controllers (`fdd_ftc.control`), optimisers (`fdd_ftc.optim`).
Equation numbers refer to the paper (docs/equations.md), D-numbers to the decisions in docs/decisions.md.
"""

from .errors import ConfigError
from .loop import SimResult, simulate
from .params import ArmParams
from .plant import Plant
from .reference import Reference
from .scenario import Fault, NoiseSchedule, NoiseSegment, Scenario

__version__ = "0.1.0"
__all__ = [
    "ArmParams", "ConfigError", "Fault", "NoiseSchedule", "NoiseSegment", "Plant", "Reference", "Scenario",
    "SimResult", "simulate",
]
