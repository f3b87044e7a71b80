"""Contenders: your own estimator, controller or optimiser beside the paper's methods (issue 16).

    from fdd_ftc.contenders import register
    register(MyFilter())                     # or "my_pkg.module:factory", or a shipped name: "ukf", "cmaes"
    # then fdd_ftc.experiments.run_experiment("e1", RunContext(profile="quick")) shows it in E1's tables

On the command line: ``fdd-ftc reproduce e1 e3 e6 --contender ukf --contender cmaes``; from an installed package:
an entry point in the group ``fdd_ftc.contenders`` (see ``examples/my_contender``). The protocols are in
:mod:`fdd_ftc.contenders.protocols`; the comparison page is ``<out>/tables/contenders.md``.
"""

from .protocols import (
    KINDS, ControllerContender, EstimationProblem, EstimatorContender, OptimiserContender, check_contender,
)
from .registry import GROUP, SHIPPED, clear, collect, register, resolve, unregister

__all__ = [
    "GROUP", "KINDS", "SHIPPED", "ControllerContender", "EstimationProblem", "EstimatorContender", "OptimiserContender",
    "check_contender", "clear", "collect", "register", "resolve", "unregister",
]
