"""SBO and IT2FSBO (Eqs. 30-37): bounds, elitism, determinism, convergence on F1."""

import numpy as np
import pytest

from fdd_ftc.optim import get_function, minimize
from fdd_ftc.optim.it2fs import IntervalType2FLS
from fdd_ftc.optim.sbo import SBOSearch, SBOSettings, bowerbird_fitness, roulette, run_sbo


def test_fitness_transform_eq31():
    np.testing.assert_allclose(bowerbird_fitness([0.0, 1.0, 3.0, -2.0, np.inf]), [1.0, 0.5, 0.25, 3.0, 0.0])


def test_roulette_frequencies_follow_p():
    p = np.array([0.1, 0.0, 0.6, 0.3])
    idx = roulette(p, (200_000,), np.random.default_rng(0))
    freq = np.bincount(idx, minlength=4) / idx.size
    np.testing.assert_allclose(freq, p, atol=5e-3)
    assert not np.any(idx == 1)


@pytest.mark.parametrize("fls", [None, IntervalType2FLS()], ids=["sbo", "it2fsbo"])
def test_stays_in_bounds_and_elite_never_worsens(fls):
    lower = np.array([-1.0, 2.0, -50.0, 0.0])
    upper = np.array([3.0, 2.5, -10.0, 1e-3])
    seen = []

    def objective(X):  # optimum outside the box: birds pile up on the bounds
        seen.append(X.copy())
        return np.sum((X - 100.0) ** 2, axis=1)

    states = []
    search = SBOSearch(lower, upper, pop_size=20, rng=np.random.default_rng(4), settings=SBOSettings(fls=fls))
    run_sbo(objective, search, budget=3000, observer=lambda k, pop, cost: states.append((pop.copy(), cost.copy())))
    X = np.concatenate(seen)
    assert X.shape[0] == 3000
    assert np.all(X >= lower) and np.all(X <= upper)
    elite = np.array([cost[0] for _, cost in states])
    assert np.all(np.diff(elite) <= 0.0)
    for pop, cost in states:
        assert np.all(np.diff(cost) >= 0.0)  # population kept sorted, elite first
        np.testing.assert_allclose(objective(pop), cost)
    assert elite[-1] == pytest.approx(np.min(np.sum((X - 100.0) ** 2, axis=1)))


@pytest.mark.parametrize("method", ["sbo", "it2fsbo"])
def test_f1_30d_improves_three_orders_of_magnitude(method):
    f = get_function("F1")
    res = minimize(f.objective(), f.bounds(), method=method, budget=25_000, pop_size=50, seed=0)
    assert res.nfev == 25_000
    initial_best = res.history.best[0]  # best of the initial population (first 50 evaluations)
    assert res.history.nfev[0] == 50
    assert res.fun <= initial_best * 1e-3


@pytest.mark.parametrize("method", ["sbo", "it2fsbo"])
def test_last_partial_iteration_uses_budget_exactly(method):
    calls = []

    def fun(X):
        calls.append(X.shape[0])
        return np.sum(X**2, axis=1)

    res = minimize(fun, [(-1, 1)] * 3, method=method, budget=1037, pop_size=50, seed=1)
    assert sum(calls) == 1037 == res.nfev
    assert calls[-1] == 37 and set(calls[:-1]) == {50}
    assert list(res.history.nfev[-2:]) == [1000, 1037]


def test_it2fsbo_differs_from_sbo():
    f = get_function("F9")
    a = minimize(f.objective(), f.bounds(10), method="sbo", budget=2000, seed=3)
    b = minimize(f.objective(), f.bounds(10), method="it2fsbo", budget=2000, seed=3)
    assert a.history.best[0] == b.history.best[0]  # same initial population (Eq. 30, same seed)
    assert a.fun != b.fun
