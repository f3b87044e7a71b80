"""Optimiser contenders inside E6-E7: the same objective, bounds, budget, population size and seeds as the paper's
methods, and the same books (D20): the evaluation counter around the objective
(`fdd_ftc.optim.budget.BudgetedObjective`) evaluates at most ``budget`` points, ends the run when the contender
asks for more, and is what the result is read from (best point, nfev, best-so-far history on the ``pop_size``
grid), so a contender cannot report a point it did not evaluate or spend more than the others.
"""

from __future__ import annotations

import time

import numpy as np

from ..optim.baselines import Implementation
from ..optim.budget import BudgetedObjective, BudgetExhausted, UserCodeError
from ..optim.minimize import build_result
from .outcome import error_text


def implementation_of(contender) -> Implementation:
    version = getattr(contender, "version", "") or "-"
    return Implementation(contender.name, "contender", str(version), f"{type(contender).__module__}.{type(contender).__qualname__}",
                          "minimize(fun, bounds, budget=, pop_size=, seed=)")


def run_optimiser(contender, fun, bounds, *, budget: int, pop_size: int, seed: int):
    """``(OptimizeResult or None, error text or None, seconds)`` of one contender run (module docstring).

    The objective's own errors are re-raised (they are not the contender's); anything else the contender raises
    is its row's error text. A run that stops before the budget is kept, with ``status`` 3 and its nfev."""
    bounds = np.asarray(bounds, dtype=float)
    log = BudgetedObjective(fun, bounds.shape[0], int(budget), vectorized=True, checkpoint=int(pop_size))
    start = time.perf_counter()
    status, message = 0, "evaluation budget used"
    try:
        contender.minimize(log, bounds.copy(), budget=int(budget), pop_size=int(pop_size), seed=int(seed))
    except BudgetExhausted:  # the counter ended the run at the budget (D20)
        pass
    except UserCodeError as err:
        raise err.original
    except Exception as exc:
        return None, error_text(exc), time.perf_counter() - start
    seconds = time.perf_counter() - start
    if log.nfev == 0:
        return None, "error: the contender evaluated nothing", seconds
    if log.nfev < budget:
        status, message = 3, f"stopped by the contender after {log.nfev} of {budget} evaluations"
    log.finish()
    res = build_result(log, implementation_of(contender), status=status, message=message, success=bool(np.isfinite(log.best_f)))
    return res, None, seconds
