"""``SBOSearch``'s ask / tell protocol and ``run_sbo``'s loop on it, checked directly (not through ``minimize``).

``minimize`` wraps the objective in a budget counter that cuts every batch to the budget and converts the costs,
so a slip in the search's own bookkeeping (the ``limit`` of step 7, the NaN rule, the stable sorts, the x0 rows,
the float64 costs) would not show through it. These tests drive the search itself.
"""

import warnings

import numpy as np
import pytest

from fdd_ftc.errors import ConfigError
from fdd_ftc.optim.it2fs import IntervalType2FLS
from fdd_ftc.optim.sbo import SBOSearch, SBOSettings, merge, run_sbo

D = 3


def search(pop_size=4, seed=0, **kw):
    return SBOSearch(np.full(D, -2.0), np.full(D, 2.0), pop_size=pop_size, rng=np.random.default_rng(seed), **kw)


def sphere(X):
    return np.sum(X**2, axis=1)


def test_nothing_is_sorted_before_the_first_tell():
    s = search()
    assert not s.initialised and s.pop is None and s.cost is None
    X = s.ask()
    np.testing.assert_array_equal(s.ask(), X)  # a second ask before tell: the same pending rows
    s.tell(sphere(X))
    assert s.initialised and s.cost.shape == (4,)


def test_x0_replaces_only_the_first_rows_of_the_eq30_draw():
    plain = search().ask()
    one = search(x0=[0.5, -0.5, 1]).ask()  # one point, 1-D, integers among its entries
    np.testing.assert_array_equal(one[0], [0.5, -0.5, 1.0])
    np.testing.assert_array_equal(one[1:], plain[1:])  # d = 3 rows would be 0..2 if the row count came from d
    two = search(x0=np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])).ask()
    np.testing.assert_array_equal(two[:2], [[0, 0, 0], [1, 1, 1]])
    np.testing.assert_array_equal(two[2:], plain[2:])


def told(pop_size=4, seed=0, **kw):
    s = search(pop_size, seed, **kw)
    s.tell(sphere(s.ask()))
    return s


@pytest.mark.parametrize("limit", [1, 3])
def test_ask_limit_gives_children_of_the_best_birds_only(limit):
    s = told(settings=SBOSettings(p_mutation=0.0))  # no mutation: each child is its Eq. 32 position, clipped
    X = s.ask(limit)
    assert X.shape == (limit, D)
    p = s.last
    parents = s.pop[:limit]  # the best `limit` birds (population sorted)
    aim = 0.5 * (s.pop[p.target, np.arange(D)] + s.pop[0])
    np.testing.assert_allclose(X, np.clip(parents + p.lam * (aim - parents), -2.0, 2.0), rtol=1e-14)
    s.tell(sphere(X))
    assert s.nfev == 4 + limit and s.iteration == 1


def test_ask_limit_beyond_the_population_is_the_population():
    assert told().ask(100).shape == (4, D)


def test_ask_limit_below_one_is_a_config_error():
    s = told()
    with pytest.raises(ConfigError) as err:
        s.ask(0)
    assert str(err.value) == "limit = 0: at least 1 evaluation"
    assert (err.value.field, err.value.value) == ("limit", 0)


def test_tell_without_a_pending_ask_is_a_config_error():
    s = told()
    with pytest.raises(ConfigError) as err:
        s.tell(np.zeros(4))
    assert str(err.value) == "tell = 'no pending rows': call ask() first"


def test_tell_with_the_wrong_number_of_costs_is_a_config_error():
    s = search()  # 4 pending rows of d = 3: the message must say (4,), not the row length
    s.ask()
    with pytest.raises(ConfigError) as err:
        s.tell(np.zeros(3))
    assert str(err.value) == "costs = (3,): one cost per asked row, shape (4,)"
    assert err.value.field == "costs"


def test_nan_costs_count_as_infinite():
    s = search()
    s.tell(np.array([np.nan, 1.0, 2.0, 0.5]))
    np.testing.assert_array_equal(s.cost, [0.5, 1.0, 2.0, np.inf])


def tie_costs(n, seed):
    """n costs on a coarse grid (many ties; n > 16, so an unstable sort does reorder them)."""
    return np.random.default_rng(seed).integers(0, 3, n).astype(float)


def test_initial_sort_keeps_the_row_order_on_ties():
    s = search(pop_size=40)
    X = s.ask()
    costs = tie_costs(40, 0)
    s.tell(costs)
    order = sorted(range(40), key=lambda i: costs[i])  # Python's sort is stable
    np.testing.assert_array_equal(s.pop, X[order])


def test_merge_keeps_old_birds_first_on_ties():
    n = 20
    cost = np.sort(tie_costs(n, 1))
    child_cost = tie_costs(n, 2)
    pop = np.arange(n, dtype=float)[:, None]
    child = -1.0 - np.arange(n, dtype=float)[:, None]  # child of bird i is -1 - i
    new_pop, new_cost, _ = merge(pop, cost, child, child_cost)
    merged = np.concatenate([cost, child_cost])
    keep = sorted(range(2 * n), key=lambda i: merged[i])[:n]
    np.testing.assert_array_equal(new_pop, np.concatenate([pop, child])[keep])
    np.testing.assert_array_equal(new_cost, merged[keep])


def test_merge_of_infinite_costs_is_silent():
    # a diverged bird (cost +inf) and its diverged child: inf - inf is NaN, deliberately without a warning
    pop, child = np.array([[0.0], [1.0]]), np.array([[2.0], [3.0]])
    with warnings.catch_warnings(), np.errstate(all="warn"):
        warnings.simplefilter("error")
        new_pop, new_cost, change = merge(pop, np.array([0.0, np.inf]), child, np.array([1.0, np.inf]))
    np.testing.assert_array_equal(new_pop, [[0.0], [2.0]])
    np.testing.assert_array_equal(new_cost, [0.0, 1.0])
    np.testing.assert_array_equal(change, [0.0, 1.0])


def test_float32_costs_give_the_same_search_as_their_float64_values():
    # the search works in float64 whatever the objective returns: IT2FSBO's inputs are cost differences, which
    # float32 arithmetic would round differently
    def run(dtype):
        s = search(pop_size=6, seed=3, settings=SBOSettings(fls=IntervalType2FLS()))
        run_sbo(lambda X: (1e3 * sphere(X) + 0.1).astype(np.float32).astype(dtype), s, budget=30)
        return s

    a, b = run(np.float32), run(np.float64)
    assert a.cost.dtype == np.float64
    np.testing.assert_array_equal(a.pop, b.pop)
    np.testing.assert_array_equal(a.cost, b.cost)


def test_run_sbo_spends_exactly_the_budget_and_numbers_the_iterations():
    calls, seen = [], []

    def objective(X):
        calls.append(len(X))
        return sphere(X)

    s = run_sbo(objective, search(pop_size=5), budget=17, observer=lambda k, pop, cost: seen.append(k))
    assert calls == [5, 5, 5, 2]  # the last iteration only for the best 2 birds (step 7)
    assert s.nfev == 17 and s.iteration == 3
    assert seen == [0, 1, 2, 3]


def test_asked_children_are_clipped_to_both_bounds():
    # the optimum lies below the box and the mutation is wide: children overshoot the lower bound and are clipped
    s = search(pop_size=10, seed=5, settings=SBOSettings(p_mutation=0.5, sigma_frac=1.0))
    asked = []

    def objective(X):
        asked.append(X)
        return np.sum((X + 100.0) ** 2, axis=1)

    run_sbo(objective, s, budget=200)
    X = np.concatenate(asked[1:])  # the children
    assert np.all(X >= -2.0) and np.all(X <= 2.0)
    assert np.any(X == -2.0)  # some did overshoot and were clipped
    moved = s.last.moved
    np.testing.assert_array_equal(s.last.child[~s.last.mutate], np.clip(moved, -2.0, 2.0)[~s.last.mutate])
