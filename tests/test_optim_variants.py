"""Variants of the optimisers (issue 10): the SBO mutation reading (D28) and the library of the GA/PSO baselines,
both as ``minimize`` arguments and as the readings axes ``sbo_mutation`` and ``baselines``; every library
baseline checked for strength on F1 (30-D)."""

import numpy as np
import pytest

from fdd_ftc.errors import ConfigError
from fdd_ftc.optim import get_function, minimize
from fdd_ftc.optim.sbo import MUTATIONS
from fdd_ftc.readings import Reading

D = 6
BOUNDS = [(-5.0, 5.0)] * D


def sphere(X):
    return np.sum((np.asarray(X) - 1.0) ** 2, axis=1)


@pytest.mark.parametrize("method", ["sbo", "it2fsbo"])
def test_default_mutation_is_additive(method):
    a = minimize(sphere, BOUNDS, method=method, budget=600, pop_size=20, seed=3)
    b = minimize(sphere, BOUNDS, method=method, budget=600, pop_size=20, seed=3, mutation="additive")
    np.testing.assert_array_equal(a.history.best, b.history.best)
    np.testing.assert_array_equal(a.x, b.x)


@pytest.mark.parametrize("method", ["sbo", "it2fsbo"])
def test_replace_mutation_is_another_run_from_the_same_start(method):
    a = minimize(sphere, BOUNDS, method=method, budget=600, pop_size=20, seed=3, mutation="additive")
    b = minimize(sphere, BOUNDS, method=method, budget=600, pop_size=20, seed=3, mutation="replace")
    c = minimize(sphere, BOUNDS, method=method, budget=600, pop_size=20, seed=3, mutation="replace")
    assert a.history.best[0] == b.history.best[0]  # same initial population (Eq. 30)
    assert a.fun != b.fun  # the mutated coordinates differ
    np.testing.assert_array_equal(b.history.best, c.history.best)  # deterministic


def test_no_mutation_makes_the_readings_equal():
    # with p_mutation = 0 no coordinate mutates: both readings are the same Eq. 32 run (same random draws, D28)
    a = minimize(sphere, BOUNDS, method="sbo", budget=400, pop_size=20, seed=1, p_mutation=0.0, mutation="additive")
    b = minimize(sphere, BOUNDS, method="sbo", budget=400, pop_size=20, seed=1, p_mutation=0.0, mutation="replace")
    np.testing.assert_array_equal(a.history.best, b.history.best)
    np.testing.assert_array_equal(a.x, b.x)


@pytest.mark.parametrize("option", [o for o in MUTATIONS])
def test_readings_axis_sbo_mutation_feeds_minimize(option):
    overrides = Reading.parse(f"sbo_mutation={option}").settings("sbo")
    assert overrides == {"mutation": option}
    by_reading = minimize(sphere, BOUNDS, method="it2fsbo", budget=300, pop_size=20, seed=0, **overrides)
    direct = minimize(sphere, BOUNDS, method="it2fsbo", budget=300, pop_size=20, seed=0, mutation=option)
    assert by_reading.fun == direct.fun


@pytest.mark.parametrize("method", ["ga", "pso"])
def test_pymoo_baselines_budget_seed_and_reading(method):
    calls = []

    def fun(X):
        calls.append(len(X))
        return sphere(X)

    lib = Reading.parse("baselines=pymoo").settings("baselines")["library"]
    np.random.seed(1)  # pymoo must not read numpy's global state: the seed alone decides the run
    a = minimize(fun, BOUNDS, method=method, budget=733, pop_size=20, seed=4, library=lib)
    assert sum(calls) == a.nfev == 733
    np.random.seed(2)
    b = minimize(sphere, BOUNDS, method=method, budget=733, pop_size=20, seed=4, library="pymoo")
    np.testing.assert_array_equal(a.history.best, b.history.best)
    c = minimize(sphere, BOUNDS, method=method, budget=733, pop_size=20, seed=5, library="pymoo")
    assert c.fun != a.fun
    import pymoo

    assert (a.library, a.library_version) == ("pymoo", pymoo.__version__)
    assert "pymoo" in a.implementation and a.population.shape == (20, D)
    np.testing.assert_allclose(a.population_energies, sphere(a.population))


def test_mealpy_stays_the_default_library():
    a = minimize(sphere, BOUNDS, method="ga", budget=300, pop_size=20, seed=0)
    b = minimize(sphere, BOUNDS, method="ga", budget=300, pop_size=20, seed=0, library="mealpy")
    assert a.library == "mealpy" and a.fun == b.fun


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"method": "sbo", "mutation": "swap"}, "mutation"),
        ({"method": "it2fsbo", "mutation": None}, "mutation"),
        ({"method": "ga", "library": "deap"}, "library"),
        ({"method": "de", "library": "pymoo"}, "library"),
        ({"method": "it2fsbo", "library": "mealpy"}, "library"),
        ({"method": "ga", "library": "pymoo", "pc": 0.9}, "options[pc]"),
    ],
)
def test_unknown_variants_raise_config_error(kwargs, field):
    with pytest.raises(ConfigError) as err:
        minimize(sphere, BOUNDS, budget=200, pop_size=20, **kwargs)
    assert err.value.field == field


@pytest.mark.parametrize(
    ("method", "library"),
    [("ga", "mealpy"), ("pso", "mealpy"), ("de", None), ("sbo", "mealpy"), ("ga", "pymoo"), ("pso", "pymoo")],
)
def test_every_library_baseline_optimises(method, library):
    # issue 10: a peer that does not move (mealpy's OriginalSBO in mode="single") must fail here rather than
    # flatter IT2FSBO in Table 3. Measured (seed 0): every peer improves on its initial best by > 6000x.
    f = get_function("F1")
    res = minimize(f.objective(), f.bounds(30), method=method, library=library, budget=25_000, pop_size=50, seed=0)
    assert res.nfev == 25_000
    assert res.fun <= res.history.best[0] * 1e-3
