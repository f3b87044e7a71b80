"""fdd-ftc: active fault-tolerant control of a 2-DoF manipulator, reproduced and benchmarked, and carried to any
serial arm (`ArmScenario`: a URDF or an example-robot-data robot through pinocchio).

Blocks (see `fdd_ftc.blocks`): plant (`fdd_ftc.plant`), sensor and loop (`fdd_ftc.loop.simulate`),
estimators (`fdd_ftc.estimation`), controllers (`fdd_ftc.control`), optimisers (`fdd_ftc.optim`).
Equation numbers refer to the paper (docs/equations.md), D-numbers to the decisions in docs/decisions.md.

The names below are imported on first use (PEP 562), so ``import fdd_ftc`` stays cheap: the ``fdd-ftc``
command installs its interrupt handlers before numpy and the rest load (Ctrl-C during start-up is one line).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from .errors import ConfigError

__version__ = "0.1.0"

_LAZY = {
    "SimResult": "loop", "simulate": "loop", "ArmParams": "params", "Plant": "plant", "Reference": "reference",
    "Fault": "scenario", "NoiseSchedule": "scenario", "NoiseSegment": "scenario", "Scenario": "scenario",
    "ArmScenario": "arm_scenario",
}
__all__ = ["ConfigError", *sorted(_LAZY)]

if TYPE_CHECKING:  # pragma: no cover
    from .arm_scenario import ArmScenario
    from .loop import SimResult, simulate
    from .params import ArmParams
    from .plant import Plant
    from .reference import Reference
    from .scenario import Fault, NoiseSchedule, NoiseSegment, Scenario


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value  # later look-ups skip this function
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
