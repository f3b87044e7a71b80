"""Evaluation bookkeeping that enforces the budget for every method (D20), independently of any library's count.

:class:`EvaluationLog` records what was evaluated (count, best point, the :class:`~fdd_ftc.optim.result.History`
grid, checkpoint callbacks); :class:`BudgetedObjective` is that log wrapped around the user's function, as
``minimize`` hands it to a method. The ask/tell interface feeds the same log with the costs it is told, so
both paths keep the same books.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from fdd_ftc.errors import ConfigError

__all__ = ["BudgetExhausted", "StopRequested", "UserCodeError", "EvaluationLog", "BudgetedObjective"]


class BudgetExhausted(Exception):
    """Raised when a method asks for an evaluation after the budget is spent (caught by ``minimize``)."""


class StopRequested(Exception):
    """Raised when the user callback returns True or raises StopIteration (caught by ``minimize``).

    ``by_stop_iteration`` tells which (scipy reports the two the same way, with different messages).
    """

    def __init__(self, by_stop_iteration: bool = False):
        super().__init__()
        self.by_stop_iteration = by_stop_iteration


class UserCodeError(Exception):
    """The objective or the callback raised (or returned something unusable) inside a library's loop.

    Carried through the library untouched (scipy's DE turns a TypeError or ValueError from the objective into
    its own RuntimeError) and re-raised as it was by ``minimize``.
    """

    def __init__(self, original: BaseException):
        super().__init__(str(original))
        self.original = original


def clean_costs(values, n: int) -> np.ndarray:
    """Costs as a float array of shape ``(n,)`` with NaN turned into +inf (worse than everything)."""
    try:
        values = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError("fun", type(values).__name__, f"costs must be numbers, shape ({n},)") from None
    if values.shape != (n,):
        raise ConfigError("fun", values.shape, f"fun(X) must return shape ({n},) for X with {n} rows (a function "
                          "of one point needs vectorized=False)")
    return np.where(np.isnan(values), np.inf, values)


class EvaluationLog:
    """Count, best point and best-so-far grid of one run, fed with evaluated batches.

    :meth:`record` takes rows ``X`` (n, d) and their costs; it keeps the best evaluated point and, after
    every ``checkpoint`` evaluations (the :class:`History` grid) and at ``budget``, appends the best-so-far
    and calls ``on_checkpoint(nfev, best_f, best_x)``; if that returns True (or raises StopIteration),
    :class:`StopRequested` is raised, after every row of the batch has been counted.
    """

    def __init__(
        self,
        dim: int,
        budget: int,
        *,
        checkpoint: int,
        on_checkpoint: Callable[[int, float, np.ndarray], object] | None = None,
    ):
        self.dim = dim
        self.budget = budget
        self.checkpoint = checkpoint
        self.on_checkpoint = on_checkpoint
        self.nfev = 0
        self.best_f = np.inf
        self.best_x: np.ndarray | None = None
        self.hist_nfev: list[int] = []
        self.hist_best: list[float] = []

    @property
    def remaining(self) -> int:
        return self.budget - self.nfev

    def record(self, X: np.ndarray, values: np.ndarray) -> None:
        # Walk the call in checkpoint-sized chunks so the history grid is exact for any call size; every
        # evaluated row is counted before the callback may stop the run.
        reached = []
        start = 0
        while start < values.size:
            stop = min(values.size, start + self.checkpoint - self.nfev % self.checkpoint)
            i = start + int(np.argmin(values[start:stop]))
            if values[i] < self.best_f or self.best_x is None:
                self.best_f, self.best_x = float(values[i]), X[i].copy()
            self.nfev += stop - start
            start = stop
            if self.nfev % self.checkpoint == 0 or self.nfev == self.budget:
                reached.append(self._mark())
        self._checkpoints(reached)

    def record_one(self, x: np.ndarray, v: float) -> None:
        """:meth:`record` for a single row (the per-candidate libraries' fast path)."""
        self.nfev += 1
        if v < self.best_f or self.best_x is None:
            self.best_f, self.best_x = v, x.copy()
        if self.nfev % self.checkpoint == 0 or self.nfev == self.budget:
            self._checkpoints([self._mark()])

    def _mark(self) -> tuple[int, float, np.ndarray | None]:
        self.hist_nfev.append(self.nfev)
        self.hist_best.append(self.best_f)
        return self.nfev, self.best_f, self.best_x

    def _checkpoints(self, reached) -> None:
        if self.on_checkpoint is None:
            return
        for state in reached:
            try:
                stop = bool(self.on_checkpoint(*state))
            except StopIteration:  # scipy's convention for callback(intermediate_result)
                raise StopRequested(by_stop_iteration=True) from None
            except Exception as err:
                raise UserCodeError(err) from err
            if stop:
                raise StopRequested

    def finish(self) -> None:
        """Close the history with the final state if the run stopped between checkpoints."""
        if self.nfev and (not self.hist_nfev or self.hist_nfev[-1] != self.nfev):
            self._mark()


class BudgetedObjective(EvaluationLog):
    """Wraps ``fun`` so that at most ``budget`` rows are ever evaluated.

    Call with a population ``X`` of shape ``(n, d)``; returns ``(n,)`` values. If the call would overrun
    the budget only the first ``remaining`` rows are evaluated and the others get ``+inf`` (so a library
    finishing a generation never sees them as good); a call with no budget left raises
    :class:`BudgetExhausted`. NaN values count as ``+inf`` (worse than everything). Bookkeeping as in
    :class:`EvaluationLog`.
    """

    def __init__(
        self,
        fun: Callable[[np.ndarray], np.ndarray],
        dim: int,
        budget: int,
        *,
        vectorized: bool = True,
        checkpoint: int,
        on_checkpoint: Callable[[int, float, np.ndarray], object] | None = None,
    ):
        super().__init__(dim, budget, checkpoint=checkpoint, on_checkpoint=on_checkpoint)
        self.fun = fun
        self.vectorized = vectorized

    def __call__(self, X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[1] != self.dim:
            raise ConfigError("X", X.shape, f"a population of shape (n, {self.dim})")
        if self.remaining <= 0:
            raise BudgetExhausted
        n_eval = min(X.shape[0], self.remaining)
        out = np.full(X.shape[0], np.inf)
        out[:n_eval] = self._evaluate(X[:n_eval])
        self.record(X[:n_eval], out[:n_eval])
        return out

    def _evaluate(self, X: np.ndarray) -> np.ndarray:
        try:
            if self.vectorized:
                return clean_costs(self.fun(X), X.shape[0])
            return clean_costs([_scalar(self.fun(row)) for row in X], X.shape[0])
        except Exception as err:
            raise UserCodeError(err) from err

    def one(self, x: np.ndarray) -> float:
        """Fast path for libraries that evaluate one candidate ``x`` of shape ``(d,)`` at a time."""
        if self.nfev >= self.budget:
            raise BudgetExhausted
        x = np.asarray(x, dtype=float)
        try:
            if self.vectorized:
                out = self.fun(x[None, :])
                if np.shape(out) != (1,):
                    raise ConfigError("fun", np.shape(out), "fun(X) must return shape (1,) for X (1, d) (a function "
                                      "of one point needs vectorized=False)")
                v = float(out[0])
            else:
                v = _scalar(self.fun(x))
        except Exception as err:
            raise UserCodeError(err) from err
        if v != v:  # NaN counts as +inf
            v = np.inf
        self.record_one(x, v)
        return v


def _scalar(v) -> float:
    """A scalar objective's value as a float; a one-element array counts as its element (as in scipy)."""
    try:
        return float(v)
    except (TypeError, ValueError):
        a = np.asarray(v)
        if a.size == 1 and (np.issubdtype(a.dtype, np.number) or a.dtype == bool):
            return float(a.reshape(-1)[0])
        raise ConfigError("fun", f"{type(v).__name__} of shape {np.shape(v)}",
                          "with vectorized=False fun(x) must return one number") from None
