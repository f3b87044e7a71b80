"""Ask/tell for SBO and IT2FSBO (issue 12): the same run as ``minimize`` for the same seed and options."""

import numpy as np
import pytest

from fdd_ftc.errors import ConfigError
from fdd_ftc.optim import ask_tell, get_function, minimize

D = 5
BOUNDS = [(-3.0, 3.0)] * D


def sphere(X):
    return np.sum((np.asarray(X) - 0.5) ** 2, axis=1)


def drive(opt, fun):
    """The caller's loop: the objective is called here, outside the optimiser."""
    while not opt.done:
        X = opt.ask()
        opt.tell(X, fun(X))
    return opt.result()


def assert_same_run(a, b):
    assert a.fun == b.fun and a.nfev == b.nfev and a.nit == b.nit and a.status == b.status
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.history.nfev, b.history.nfev)
    np.testing.assert_array_equal(a.history.best, b.history.best)
    np.testing.assert_array_equal(a.population, b.population)
    np.testing.assert_array_equal(a.population_energies, b.population_energies)


@pytest.mark.parametrize("method", ["sbo", "it2fsbo"])
@pytest.mark.parametrize(
    "kwargs",
    [
        {"budget": 1000, "pop_size": 20, "seed": 0},
        {"budget": 1037, "pop_size": 50, "seed": 3},  # a last, partial iteration
        {"budget": 600, "pop_size": 20, "seed": 1, "mutation": "replace"},
        {"budget": 600, "pop_size": 20, "seed": 2, "p_mutation": 0.2, "sigma_frac": 0.1},
        {"budget": 400, "pop_size": 10, "seed": 4, "x0": np.zeros((2, D))},
    ],
    ids=["plain", "partial", "replace", "options", "x0"],
)
def test_ask_tell_is_minimize(method, kwargs):
    f = get_function("F9").objective()  # Rastrigin: a multimodal path, sensitive to any difference in draws
    ref = minimize(f, BOUNDS, method=method, **kwargs)
    res = drive(ask_tell(method, BOUNDS, **kwargs), f)
    assert_same_run(ref, res)


@pytest.mark.parametrize("method", ["sbo", "it2fsbo"])
def test_ask_tell_with_a_generator_seed(method):
    ref = minimize(sphere, BOUNDS, method=method, budget=300, pop_size=10, seed=np.random.default_rng(5))
    res = drive(ask_tell(method, BOUNDS, budget=300, pop_size=10, seed=np.random.default_rng(5)), sphere)
    assert_same_run(ref, res)


def test_it2fsbo_gamma_option_is_passed_on():
    ref = minimize(sphere, BOUNDS, method="it2fsbo", budget=300, pop_size=10, seed=0, gamma=2.0)
    res = drive(ask_tell("it2fsbo", BOUNDS, budget=300, pop_size=10, seed=0, gamma=2.0), sphere)
    assert_same_run(ref, res)
    other = minimize(sphere, BOUNDS, method="it2fsbo", budget=300, pop_size=10, seed=0)
    assert other.fun != res.fun


def test_candidates_one_at_a_time_like_a_hardware_loop():
    # the caller evaluates each candidate separately (e.g. one experiment per row) and tells them together
    opt = ask_tell("it2fsbo", BOUNDS, budget=200, pop_size=10, seed=0)
    while not opt.done:
        X = opt.ask()
        opt.tell(X, [float(sphere(x[None, :])[0]) for x in X])
    assert_same_run(minimize(sphere, BOUNDS, method="it2fsbo", budget=200, pop_size=10, seed=0), opt.result())


def test_without_budget_the_caller_stops():
    opt = ask_tell("sbo", BOUNDS, pop_size=10, seed=0)
    for _ in range(30):
        X = opt.ask()
        assert X.shape == (10, D) and np.all(X >= -3.0) and np.all(X <= 3.0)
        opt.tell(X, sphere(X))
    res = opt.result()
    assert res.nfev == 300 and not opt.done
    assert res.status == 3 and res.success  # stopped by the caller, a finite cost found
    pop, cost = opt.population
    np.testing.assert_array_equal(cost, np.sort(cost))
    np.testing.assert_allclose(cost, sphere(pop))
    # stopping early is the same run as minimize with that budget, so far
    ref = minimize(sphere, BOUNDS, method="sbo", budget=300, pop_size=10, seed=0)
    assert res.fun == ref.fun and np.array_equal(res.history.best, ref.history.best)


def test_ask_twice_returns_the_same_rows_and_tell_checks_them():
    opt = ask_tell("sbo", BOUNDS, budget=100, pop_size=10, seed=0)
    X = opt.ask()
    np.testing.assert_array_equal(opt.ask(), X)
    with pytest.raises(ConfigError) as err:
        opt.tell(X[::-1], sphere(X))
    assert err.value.field == "X"
    with pytest.raises(ConfigError) as err:
        opt.tell(X, sphere(X)[:3])
    assert err.value.field == "fun"
    opt.tell(X, sphere(X))
    with pytest.raises(ConfigError) as err:
        opt.tell(X, sphere(X))
    assert err.value.field == "tell"


def test_nan_costs_count_as_worst():
    opt = ask_tell("it2fsbo", BOUNDS, budget=200, pop_size=10, seed=0)
    while not opt.done:
        X = opt.ask()
        f = sphere(X)
        f[X[:, 0] > 0] = np.nan
        opt.tell(X, f)
    res = opt.result()
    assert np.isfinite(res.fun) and res.x[0] <= 0


@pytest.mark.parametrize(
    ("args", "kwargs", "field"),
    [
        (("ga", BOUNDS), {}, "method"),
        (("nope", BOUNDS), {}, "method"),
        (("sbo", BOUNDS), {"pop_size": 2}, "pop_size"),
        (("sbo", BOUNDS), {"budget": 5, "pop_size": 10}, "budget"),
        (("sbo", BOUNDS), {"seed": -2}, "seed"),
        (("sbo", [(1.0, 0.0)]), {}, "bounds[0]"),
        (("sbo", BOUNDS), {"mutation": "swap"}, "mutation"),
        (("sbo", BOUNDS), {"gamma": 1.0}, "options[gamma]"),
    ],
)
def test_bad_arguments_are_config_errors(args, kwargs, field):
    with pytest.raises(ConfigError) as err:
        ask_tell(*args, **kwargs)
    assert err.value.field == field


def test_spent_budget_and_empty_result_are_config_errors():
    opt = ask_tell("sbo", BOUNDS, budget=10, pop_size=10, seed=0)
    with pytest.raises(ConfigError):
        opt.result()  # nothing told yet
    X = opt.ask()
    opt.tell(X, sphere(X))
    assert opt.done and opt.result().status == 0
    with pytest.raises(ConfigError) as err:
        opt.ask()
    assert err.value.field == "budget"
