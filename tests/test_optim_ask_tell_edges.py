"""The ask/tell run's refusals and results at their edges (issue 17, survivors of `make mutants` in
fdd_ftc/optim/ask_tell.py): each refusal names the field, the value and the rule; the defaults are minimize's;
a run stopped early says so.
"""

import numpy as np
import pytest

from fdd_ftc.errors import ConfigError
from fdd_ftc.optim import minimize
from fdd_ftc.optim.ask_tell import ask_tell

BOUNDS = [(-1.0, 1.0)] * 3


def sphere(X):
    return np.sum(np.asarray(X) ** 2, axis=1)


def _refusal(call):
    with pytest.raises(ConfigError) as err:
        call()
    return err.value.field, err.value.value, err.value.rule


def test_ask_tell_refuses_other_methods_and_a_budget_below_the_population():
    assert _refusal(lambda: ask_tell("ga", BOUNDS)) == ("method", "ga", "ask/tell runs one of sbo, it2fsbo")
    field, value, rule = _refusal(lambda: ask_tell("nelder", BOUNDS))  # unknown everywhere: minimize's own message
    assert (field, value) == ("method", "nelder") and "sbo" in rule
    assert _refusal(lambda: ask_tell("sbo", BOUNDS, pop_size=10, budget=9)) == (
        "budget", 9, "None or an integer >= pop_size (10)")


def test_the_defaults_are_minimizes():
    opt = ask_tell("it2fsbo", BOUNDS, budget=100)
    assert opt.budget == 100 and opt.ask().shape == (50, 3)  # pop_size 50, as minimize's default


def test_ask_tell_refuses_calls_out_of_order():
    opt = ask_tell("sbo", BOUNDS, pop_size=5, budget=10, seed=1)
    assert _refusal(opt.result) == ("result", "nothing told", "tell() at least the initial population first")
    told_early = _refusal(lambda: opt.tell(np.zeros((5, 3)), np.zeros(5)))
    assert told_early == ("tell", "no pending candidates", "call ask() first")
    X = opt.ask()
    changed = _refusal(lambda: opt.tell(X[:3], np.zeros(3)))
    assert changed == ("X", (3, 3), "the 5 rows the last ask() returned, unchanged")
    opt.tell(X.tolist(), sphere(X))  # a list of the same numbers is the same rows
    X = opt.ask()
    opt.tell(X, sphere(X))
    assert opt.done
    assert _refusal(opt.ask) == ("budget", 10, "spent: no evaluation is left (call result())")


def test_result_says_whether_the_budget_was_used_and_matches_minimize():
    opt = ask_tell("it2fsbo", BOUNDS, pop_size=6, budget=30, seed=2)
    X = opt.ask()
    opt.tell(X, sphere(X))
    early = opt.result()
    assert (early.status, early.message) == (3, "stopped by the caller before the budget")
    while not opt.done:
        X = opt.ask()
        opt.tell(X, sphere(X))
    res = opt.result()
    want = minimize(sphere, BOUNDS, method="it2fsbo", pop_size=6, budget=30, seed=2)
    assert (res.status, res.message) == (want.status, want.message) == (0, "evaluation budget used")
    assert res.fun == want.fun and np.array_equal(res.x, want.x) and res.nfev == 30


def test_ask_tell_starts_from_seed_0():
    plain, zero = ask_tell("sbo", [(-1.0, 1.0)] * 2, pop_size=5), ask_tell("sbo", [(-1.0, 1.0)] * 2, pop_size=5, seed=0)
    one = ask_tell("sbo", [(-1.0, 1.0)] * 2, pop_size=5, seed=1)
    first = plain.ask()
    np.testing.assert_array_equal(first, zero.ask())
    assert not np.array_equal(first, one.ask())
