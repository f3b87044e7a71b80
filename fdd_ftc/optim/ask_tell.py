"""Ask/tell interface for SBO and IT2FSBO (as in pymoo and nevergrad), for objectives that are not a Python
function: a hardware loop, a remote simulation, a batch queue.

    opt = ask_tell("it2fsbo", bounds, pop_size=20, seed=0, budget=400)
    while not opt.done:
        X = opt.ask()            # (m, d) candidates
        opt.tell(X, costs_of(X)) # their m costs, measured however the caller likes
    res = opt.result()           # the same OptimizeResult as minimize(...)

It drives the same :class:`~fdd_ftc.optim.sbo.SBOSearch` that ``minimize`` runs through
:func:`~fdd_ftc.optim.sbo.run_sbo`, and keeps its books in the same
:class:`~fdd_ftc.optim.budget.EvaluationLog`: with a budget, the same seed and options give the result of
``minimize`` bit for bit.
"""

from __future__ import annotations

import sys

import numpy as np

from fdd_ftc.errors import ConfigError
from fdd_ftc.optim.baselines import FinalPopulation, implementation
from fdd_ftc.optim.budget import EvaluationLog, clean_costs
from fdd_ftc.optim.minimize import (
    _check_options,
    _is_int,
    as_generator,
    check_bounds_and_x0,
    check_method,
    check_pop_size,
    check_seed,
    finish,
    sbo_settings,
)
from fdd_ftc.optim.result import OptimizeResult
from fdd_ftc.optim.sbo import SBOSearch

__all__ = ["AskTell", "ask_tell", "ASK_TELL_METHODS"]

ASK_TELL_METHODS = ("sbo", "it2fsbo")


class AskTell:
    """One SBO / IT2FSBO run driven by the caller: :meth:`ask`, :meth:`tell`, :meth:`result`."""

    def __init__(self, search: SBOSearch, log: EvaluationLog, impl, budget: int | None):
        self._search = search
        self._log = log
        self._impl = impl
        self.budget = budget
        self._asked: np.ndarray | None = None

    @property
    def nfev(self) -> int:
        """Evaluations told so far."""
        return self._log.nfev

    @property
    def done(self) -> bool:
        """True once the budget is spent (never, without a budget)."""
        return self._log.remaining <= 0

    @property
    def population(self) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The current population and its costs, best first (None before the initial population is told)."""
        return self._search.pop, self._search.cost

    def ask(self) -> np.ndarray:
        """The next candidates, shape ``(m, d)``: the initial population first, then one iteration's children
        (fewer than ``pop_size`` only in a last iteration that the budget cuts). Asking again before
        :meth:`tell` returns the same rows."""
        if self.done:
            raise ConfigError("budget", self.budget, "spent: no evaluation is left (call result())")
        self._asked = self._search.ask(self._log.remaining)
        return self._asked.copy()

    def tell(self, X: np.ndarray, f) -> None:
        """The costs ``f`` (shape ``(m,)``; NaN counts as +inf) of the candidates ``X`` the last :meth:`ask`
        returned (checked: the rows must be those, in that order)."""
        if self._asked is None:
            raise ConfigError("tell", "no pending candidates", "call ask() first")
        X = np.asarray(X, dtype=float)
        if X.shape != self._asked.shape or not np.array_equal(X, self._asked):
            raise ConfigError("X", X.shape, f"the {self._asked.shape[0]} rows the last ask() returned, unchanged")
        values = clean_costs(f, X.shape[0])
        asked, self._asked = self._asked, None
        self._log.record(asked, values)
        self._search.tell(values)

    def result(self) -> OptimizeResult:
        """The run so far as an :class:`OptimizeResult` (``status`` 0 once the budget is spent, 3 before)."""
        if self._log.nfev == 0:
            raise ConfigError("result", "nothing told", "tell() at least the initial population first")
        self._log.finish()
        status, message = (0, "evaluation budget used") if self.done else (3, "stopped by the caller before the budget")
        final = FinalPopulation()
        final.read = lambda: (self._search.pop, self._search.cost)
        return finish(self._log, self._impl, status, message, final)


def ask_tell(
    method: str,
    bounds,
    *,
    pop_size: int = 50,
    seed: int | np.random.Generator = 0,
    budget: int | None = None,
    x0: np.ndarray | None = None,
    **options,
) -> AskTell:
    """Start an ask/tell run of ``"sbo"`` or ``"it2fsbo"``; arguments and options as in
    :func:`~fdd_ftc.optim.minimize` (``budget=None``: no limit, the caller decides when to stop)."""
    if method not in ASK_TELL_METHODS:
        check_method(method)  # the clear error for an unknown method
        raise ConfigError("method", method, f"ask/tell runs one of {', '.join(ASK_TELL_METHODS)}")
    check_pop_size(pop_size)
    if budget is not None and (not _is_int(budget) or budget < pop_size):
        raise ConfigError("budget", budget, f"None or an integer >= pop_size ({pop_size})")
    impl = implementation(method)
    _check_options(impl, options)
    seed = check_seed(seed)
    lower, upper, x0 = check_bounds_and_x0(bounds, x0, pop_size)
    search = SBOSearch(lower, upper, pop_size=pop_size, rng=as_generator(seed), settings=sbo_settings(method, options),
                       x0=x0)
    log = EvaluationLog(lower.size, sys.maxsize if budget is None else int(budget), checkpoint=int(pop_size))
    return AskTell(search, log, impl, budget)
