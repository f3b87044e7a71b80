"""``minimize`` follows ``scipy.optimize``'s conventions (issue 12): Generator seed, Bounds, x0 / initial
population, callback(intermediate_result) stopped by StopIteration, result with status/success/population and
dict access, a scalar objective for every method (``method="de"`` included)."""

import numpy as np
import pytest
import scipy.optimize

from fdd_ftc.errors import ConfigError
from fdd_ftc.optim import METHODS, OptimizeResult, minimize

D = 4
BOUNDS = [(-5.0, 5.0)] * D
VARIANTS = [(m, None) for m in METHODS] + [("ga", "pymoo"), ("pso", "pymoo"), ("sbo", "mealpy")]
IDS = [m if lib is None else f"{m}-{lib}" for m, lib in VARIANTS]


def sphere(X):
    return np.sum((np.asarray(X) - 1.0) ** 2, axis=-1)


@pytest.mark.parametrize("method", ["sbo", "it2fsbo", "de"])
def test_generator_seed_is_the_int_seed(method):
    # scipy: rng=int and rng=default_rng(int) are the same run
    a = minimize(sphere, BOUNDS, method=method, budget=300, pop_size=10, seed=7)
    b = minimize(sphere, BOUNDS, method=method, budget=300, pop_size=10, seed=np.random.default_rng(7))
    np.testing.assert_array_equal(a.history.best, b.history.best)
    np.testing.assert_array_equal(a.x, b.x)


@pytest.mark.parametrize(("method", "library"), VARIANTS, ids=IDS)
def test_generator_seed_is_deterministic_and_advanced(method, library):
    runs = [minimize(sphere, BOUNDS, method=method, library=library, budget=200, pop_size=10,
                     seed=np.random.default_rng(11)) for _ in range(2)]
    np.testing.assert_array_equal(runs[0].history.best, runs[1].history.best)
    rng = np.random.default_rng(11)
    first = minimize(sphere, BOUNDS, method=method, library=library, budget=200, pop_size=10, seed=rng)
    second = minimize(sphere, BOUNDS, method=method, library=library, budget=200, pop_size=10, seed=rng)
    assert first.fun == runs[0].fun
    assert second.history.best[0] != first.history.best[0]  # the Generator was used, so it moved on


@pytest.mark.parametrize("method", METHODS)
def test_bounds_object_equals_pairs(method):
    lb, ub = np.array([-5.0, -1.0, 0.0, 2.0]), np.array([5.0, 1.0, 3.0, 2.5])
    a = minimize(sphere, list(zip(lb, ub)), method=method, budget=200, pop_size=10, seed=0)
    b = minimize(sphere, scipy.optimize.Bounds(lb, ub), method=method, budget=200, pop_size=10, seed=0)
    assert a.fun == b.fun
    assert np.all(b.x >= lb) and np.all(b.x <= ub)


def test_scalar_bounds_take_the_dimension_from_x0():
    res = minimize(sphere, scipy.optimize.Bounds(-2.0, 2.0), method="sbo", budget=200, pop_size=10, seed=0,
                   x0=np.zeros(3))
    assert res.x.shape == (3,) and np.all(np.abs(res.x) <= 2.0)
    one = minimize(sphere, scipy.optimize.Bounds(-2.0, 2.0), method="sbo", budget=200, pop_size=10, seed=0)
    assert one.x.shape == (1,)  # without x0 a scalar Bounds is a 1-D box, as in scipy's differential_evolution
    with pytest.raises(ConfigError) as err:
        minimize(sphere, scipy.optimize.Bounds([-2.0, -1.0], [2.0, 1.0]), budget=200, pop_size=10, x0=np.zeros(3))
    assert err.value.field == "x0"


@pytest.mark.parametrize(("method", "library"), VARIANTS, ids=IDS)
def test_x0_is_evaluated_in_the_initial_population(method, library):
    # x0 at the optimum: whatever the method does afterwards, the best evaluated point is x0 itself
    res = minimize(sphere, BOUNDS, method=method, library=library, budget=200, pop_size=10, seed=0, x0=np.ones(D))
    # scipy's DE scales its init to the unit box and back: x0 comes back to round-off (as with scipy's own x0)
    tol = 1e-14 if method == "de" else 0.0
    assert res.fun <= tol**2 * D and res.history.best[0] == res.fun
    np.testing.assert_allclose(res.x, np.ones(D), rtol=0, atol=tol)


@pytest.mark.parametrize("method", ["sbo", "it2fsbo", "de"])
def test_initial_population_replaces_the_first_rows(method):
    seen = []

    def fun(X):
        seen.append(np.array(X))
        return sphere(X)

    x0 = np.array([[0.5, 0.5, 0.5, 0.5], [-1.0, 2.0, 3.0, -4.0], [4.0, 4.0, 4.0, 4.0]])
    minimize(fun, BOUNDS, method=method, budget=100, pop_size=10, seed=2, x0=x0)
    first = seen[0]
    np.testing.assert_allclose(first[:3], x0, rtol=0, atol=1e-14 if method == "de" else 0.0)  # DE: see above
    plain = []
    minimize(lambda X: plain.append(np.array(X)) or sphere(X), BOUNDS, method=method, budget=100, pop_size=10, seed=2)
    np.testing.assert_array_equal(first[3:], plain[0][3:])  # the rest is the run without x0 (as scipy's DE)


@pytest.mark.parametrize(
    ("x0", "field"),
    [(np.zeros(3), "x0"), (np.full(D, 9.0), "x0[0]"), (np.zeros((11, D)), "x0"), (np.full(D, np.nan), "x0")],
)
def test_bad_x0_is_a_config_error(x0, field):
    with pytest.raises(ConfigError) as err:
        minimize(sphere, BOUNDS, budget=100, pop_size=10, x0=x0)
    assert err.value.field == field


@pytest.mark.parametrize(("method", "library"), VARIANTS, ids=IDS)
def test_callback_stops_on_stop_iteration(method, library):
    seen = []

    def callback(intermediate_result):
        assert isinstance(intermediate_result, OptimizeResult)
        seen.append((intermediate_result.nfev, intermediate_result.fun))
        assert intermediate_result.fun == pytest.approx(sphere(intermediate_result.x))
        if len(seen) == 2:
            raise StopIteration

    res = minimize(sphere, BOUNDS, method=method, library=library, budget=1000, pop_size=10, seed=0,
                   callback=callback)
    assert [n for n, _ in seen] == [10, 20]
    assert res.nfev <= 20 + 10  # a library may finish the batch it was evaluating, never more
    assert res.status == 99 and not res.success and "StopIteration" in res.message
    assert res.fun <= seen[-1][1]


@pytest.mark.parametrize(("method", "library"), VARIANTS, ids=IDS)
def test_result_is_a_scipy_optimize_result(method, library):
    res = minimize(sphere, BOUNDS, method=method, library=library, budget=300, pop_size=10, seed=0)
    assert isinstance(res, scipy.optimize.OptimizeResult)
    assert res["x"] is res.x and res["fun"] == res.fun
    assert {"x", "fun", "nfev", "nit", "status", "success", "message", "population",
            "population_energies"} <= set(res.keys())
    assert res.status == 0 and res.success and res.message
    assert res.population.shape == (10, D) and res.population_energies.shape == (10,)
    np.testing.assert_allclose(res.population_energies, sphere(res.population))
    assert np.all(res.population_energies >= res.fun)


@pytest.mark.parametrize(("method", "library"), VARIANTS, ids=IDS)
def test_scalar_objective(method, library):
    # scipy's own test function, one point in and one float out, as scipy.optimize.minimize takes it
    res = minimize(scipy.optimize.rosen, BOUNDS, method=method, library=library, budget=300, pop_size=10, seed=0,
                   vectorized=False)
    assert res.nfev == 300 and np.isfinite(res.fun)
    assert res.fun == scipy.optimize.rosen(res.x)
    vec = minimize(lambda X: scipy.optimize.rosen(np.asarray(X).T), BOUNDS, method=method, library=library,
                   budget=300, pop_size=10, seed=0)
    assert vec.fun == pytest.approx(res.fun, rel=1e-12)  # the same run, one call per point or per population


def test_failure_is_status_2_not_an_exception():
    res = minimize(lambda X: np.full(len(X), np.nan), BOUNDS, method="de", budget=100, pop_size=10)
    assert res.status == 2 and not res.success


def test_objective_errors_come_through_unchanged():
    def broken(X):
        raise ValueError("hardware offline")

    with pytest.raises(ValueError, match="hardware offline"):
        minimize(broken, BOUNDS, method="de", budget=100, pop_size=10)
