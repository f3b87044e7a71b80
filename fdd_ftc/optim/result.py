"""Result type of :func:`fdd_ftc.optim.minimize` and of the ask/tell interface (scipy's ``OptimizeResult``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize

__all__ = ["History", "OptimizeResult", "STATUS"]

#: ``status`` codes of :class:`OptimizeResult` (99 for a callback stop, as ``scipy.optimize.minimize``).
STATUS = {
    0: "evaluation budget used",
    1: "the library stopped by itself before the budget",
    2: "no finite cost was found",
    3: "ask/tell: stopped by the caller before the budget (or no budget)",
    99: "stopped by the callback",
}


@dataclass(frozen=True)
class History:
    """Best-so-far value per iteration.

    ``best[k]`` is the lowest value among the first ``nfev[k]`` evaluations, where ``nfev[k] = k * pop_size``
    (``k = 0``: the initial population), except the last entry, which is taken when the run stops and may hold
    a partial iteration. The same grid for every method makes convergence curves comparable.
    """

    nfev: np.ndarray  # (K,) int
    best: np.ndarray  # (K,) float

    def __len__(self) -> int:
        return int(self.nfev.size)


class OptimizeResult(scipy.optimize.OptimizeResult):
    """Outcome of one optimisation run: a ``scipy.optimize.OptimizeResult`` (a dict with attribute access).

    Keys: ``x``/``fun`` the best point and value among all evaluations actually made (recorded by the budget
    counter, not reported by the library); ``nfev`` the counted number of evaluations (never above the budget);
    ``nit = len(history) - 1`` the number of iterations after the initial population; ``history``
    (:class:`History`); ``status`` (:data:`STATUS`) and ``message`` why the run stopped; ``success`` False when
    no evaluation returned a finite cost or the callback stopped the run (scipy's convention);
    ``population`` (N, d) and ``population_energies`` (N,) the method's final population and its costs, as
    scipy's ``differential_evolution`` names them (for mealpy and pymoo the population the library held when
    the run stopped; None in the intermediate results a callback
    sees); ``method``, ``library``, ``library_version`` and ``implementation`` (class and mode) say what ran.
    """
