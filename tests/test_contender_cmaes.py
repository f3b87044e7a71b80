"""Issue 16: the shipped CMA-ES contender and the books every optimiser contender is kept by (D20)."""

import numpy as np
import pytest

from fdd_ftc.contenders.cma import CMAESContender
from fdd_ftc.contenders.optimisers import run_optimiser


class Counted:
    """An objective that counts the rows it is asked to evaluate (independently of the project's counter)."""

    def __init__(self, f):
        self.f, self.rows = f, 0

    def __call__(self, X):
        self.rows += X.shape[0]
        return self.f(X)


def sphere(X):
    return np.sum(X**2, axis=1)


@pytest.mark.parametrize("budget, pop", [(100, 10), (103, 10), (37, 6)])
@pytest.mark.parametrize("f", [sphere, lambda X: np.zeros(X.shape[0])], ids=["sphere", "flat (restarts)"])
def test_cmaes_spends_exactly_the_budget(budget, pop, f):
    obj = Counted(f)
    res, error, _ = run_optimiser(CMAESContender(), obj, np.tile([-5.0, 5.0], (4, 1)), budget=budget, pop_size=pop, seed=0)
    assert error is None
    assert obj.rows == budget and res.nfev == budget and res.status == 0
    assert res.history.nfev[-1] == budget and np.all(np.diff(res.history.nfev) > 0)


def test_cmaes_converges_and_is_deterministic():
    bounds = np.tile([-100.0, 100.0], (5, 1))
    a, _, _ = run_optimiser(CMAESContender(), sphere, bounds, budget=3000, pop_size=20, seed=7)
    b, _, _ = run_optimiser(CMAESContender(), sphere, bounds, budget=3000, pop_size=20, seed=7)
    c, _, _ = run_optimiser(CMAESContender(), sphere, bounds, budget=3000, pop_size=20, seed=8)
    assert a.fun < 1e-6  # 5-D sphere from a random start in [-100, 100]^5
    assert a.fun == b.fun and np.array_equal(a.x, b.x) and a.fun != c.fun
    assert np.all((a.x >= -100) & (a.x <= 100))


class Greedy:
    """Asks for twice its budget in one call, then claims an optimum it never evaluated."""

    name, kind = "greedy", "optimiser"

    def minimize(self, fun, bounds, *, budget, pop_size, seed):
        fun(np.zeros((2 * budget, bounds.shape[0])) + 1.0)
        fun(np.zeros((1, bounds.shape[0])))
        return np.zeros(bounds.shape[0]), 0.0


class Broken:
    name, kind = "broken", "optimiser"

    def minimize(self, fun, bounds, *, budget, pop_size, seed):
        fun(np.ones((pop_size, bounds.shape[0])))
        raise ValueError("deliberately broken")


def test_the_counter_not_the_contender_keeps_the_books():
    obj = Counted(sphere)
    res, error, _ = run_optimiser(Greedy(), obj, np.tile([-1.0, 1.0], (3, 1)), budget=50, pop_size=10, seed=0)
    assert error is None and obj.rows == 50 and res.nfev == 50
    assert res.fun == 3.0  # the best point it did evaluate, not the 0 it claimed


def test_a_broken_optimiser_is_an_error_text():
    res, error, _ = run_optimiser(Broken(), sphere, np.tile([-1.0, 1.0], (3, 1)), budget=50, pop_size=10, seed=0)
    assert res is None and error == "error: ValueError: deliberately broken"
