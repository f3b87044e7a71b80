"""``minimize``'s argument checks and scalar objectives at their edges (issue 17, survivors of `make mutants` in
fdd_ftc/optim/budget.py and minimize.py): each refusal names the field, the value and the rule; a scalar objective
(vectorized=False) may return any one number (Python, numpy 0-d, a one-element array, a bool) and nothing else.
"""

import importlib
import math

import numpy as np
import pytest
import scipy.optimize

from fdd_ftc.errors import ConfigError
from fdd_ftc.optim import minimize
from fdd_ftc.optim.baselines import (BASELINE_DEFAULTS, FinalPopulation, Implementation, _own_version, fill_population,
                                     implementation, library_of, run_de, run_pymoo)
from fdd_ftc.optim.budget import _scalar
from fdd_ftc.optim.minimize import check_x0, sbo_settings
from fdd_ftc.optim.it2fs import IntervalType2FLS

LOWER, UPPER = np.array([-1.0, -2.0]), np.array([1.0, 2.0])
MINIMIZE_MODULE = importlib.import_module("fdd_ftc.optim.minimize")  # the module: fdd_ftc.optim.minimize is the function


@pytest.mark.parametrize("v, want", [(0.5, 0.5), (np.float32(0.25), 0.25), (np.array(3.0), 3.0),
                                     (np.array([[7.0]]), 7.0), (np.array([True]), 1.0), (np.array([2], np.int8), 2.0)])
def test_a_scalar_objective_may_return_any_one_number(v, want):
    out = _scalar(v)
    assert type(out) is float and out == want


@pytest.mark.parametrize("v, shape", [(np.array([1.0, 2.0]), "ndarray of shape (2,)"),
                                      ([1.0, 2.0], "list of shape (2,)"), (np.array(["a"]), "ndarray of shape (1,)"),
                                      (None, "NoneType of shape ()")])
def test_a_scalar_objective_returning_more_or_no_number_is_refused(v, shape):
    with pytest.raises(ConfigError) as err:
        _scalar(v)
    rule = "with vectorized=False fun(x) must return one number"
    assert (err.value.field, err.value.value, err.value.rule) == ("fun", shape, rule)


def test_minimize_with_a_scalar_objective_uses_the_numbers_it_returns():
    res = minimize(lambda x: np.array([float(np.sum(x**2))]), [(-1, 1)] * 2, method="sbo", budget=200, pop_size=10,
                   vectorized=False)
    assert res.fun == float(np.sum(res.x**2)) and res.nfev == 200


@pytest.mark.parametrize("x0, rule", [
    (np.zeros(3), "one point of shape (2,) or points of shape (k, 2)"),
    (np.zeros((0, 2)), "one point of shape (2,) or points of shape (k, 2)"),
    (np.zeros((1, 1, 2)), "one point of shape (2,) or points of shape (k, 2)"),
    (np.array([0.0, np.nan]), "finite values"),
])
def test_x0_of_another_shape_or_not_finite_is_refused(x0, rule):
    with pytest.raises(ConfigError) as err:
        check_x0(x0, LOWER, UPPER, pop_size=4)
    assert (err.value.field, err.value.rule) == ("x0", rule) and err.value.value is x0


def test_x0_with_more_points_than_the_population_or_outside_the_box_is_refused():
    assert check_x0(np.zeros((4, 2)), LOWER, UPPER, pop_size=4).shape == (4, 2)  # exactly pop_size is fine
    with pytest.raises(ConfigError) as err:
        check_x0(np.zeros((5, 2)), LOWER, UPPER, pop_size=4)
    assert (err.value.field, err.value.value, err.value.rule) == ("x0", "5 points", "at most pop_size (4) points")
    with pytest.raises(ConfigError) as err:
        check_x0(np.array([[0.0, 0.0], [0.5, 2.5]]), LOWER, UPPER, pop_size=4)
    assert (err.value.field, err.value.value, err.value.rule) == ("x0[1, 1]", 2.5, "inside the bounds [-2, 2]")
    with pytest.raises(ConfigError) as err:
        check_x0(np.array([-1.5, 0.0]), LOWER, UPPER, pop_size=4)
    assert (err.value.field, err.value.value) == ("x0[0]", -1.5)


def test_it2fsbo_settings_from_gamma_or_a_whole_fls_not_both():
    assert sbo_settings("it2fsbo", {}).fls == IntervalType2FLS()
    assert sbo_settings("it2fsbo", {"gamma": 2.0}).fls == IntervalType2FLS(gamma=2.0)
    fls = IntervalType2FLS(sigma_lower=0.1)
    assert sbo_settings("it2fsbo", {"fls": fls}).fls is fls
    for gamma in (0.0, -1.0, np.inf, True, "2"):
        with pytest.raises(ConfigError) as err:
            sbo_settings("it2fsbo", {"gamma": gamma})
        assert (err.value.field, err.value.value, err.value.rule) == ("gamma", gamma, "a finite value > 0")
    with pytest.raises(ConfigError) as err:
        sbo_settings("it2fsbo", {"gamma": 2.0, "fls": fls})
    assert (err.value.field, err.value.rule) == ("gamma", "give either gamma or a whole fls, not both")
    with pytest.raises(ConfigError) as err:
        sbo_settings("it2fsbo", {"fls": "type-1"})
    assert (err.value.field, err.value.value, err.value.rule) == ("fls", "type-1", "an IntervalType2FLS")
    assert sbo_settings("sbo", {}).fls is None  # basic SBO: a fixed step, no fuzzy system



# -- the evaluation books (fdd_ftc.optim.budget), by hand (issue 17: survivors of `make mutants`) --------------------

from fdd_ftc.optim.budget import BudgetedObjective, BudgetExhausted, EvaluationLog, StopRequested, UserCodeError, clean_costs
from fdd_ftc.optim.functions import FUNCTIONS


def test_the_budgeted_objective_refuses_a_population_of_the_wrong_shape():
    f = BudgetedObjective(lambda X: X.sum(axis=1), 2, 10, checkpoint=5)
    for X in (np.zeros(2), np.zeros((3, 3)), np.zeros((1, 2, 2))):
        with pytest.raises(ConfigError) as err:
            f(X)
        assert (err.value.field, err.value.value, err.value.rule) == ("X", X.shape, "a population of shape (n, 2)")
    assert f.nfev == 0


def test_the_budgeted_objective_evaluates_up_to_the_budget_then_refuses():
    f = BudgetedObjective(lambda X: X.sum(axis=1), 2, 3, checkpoint=10)
    np.testing.assert_array_equal(f([[1, 2], [3, 4]]), [3.0, 7.0])  # integer rows: evaluated as floats
    assert f.remaining == 1 and f.best_x.dtype == float and f.best_x.tolist() == [1.0, 2.0]
    out = f(np.array([[-5.0, 0.0], [-9.0, 0.0]]))  # one evaluation left: the second row is not evaluated
    assert out.dtype == float and out[0] == -5.0 and out[1] == np.inf
    assert f.nfev == 3 and f.best_f == -5.0 and f.hist_nfev == [3]
    with pytest.raises(BudgetExhausted):
        f(np.zeros((1, 2)))


def test_costs_are_floats_with_nan_as_worst_and_bad_ones_are_named():
    out = clean_costs([1, 2], 2)
    assert out.dtype == float and out.tolist() == [1.0, 2.0]
    assert clean_costs([np.nan, 0.5], 2).tolist() == [np.inf, 0.5]
    for bad, kind in ((["a", "b"], "list"), ({"x": 1}, "dict")):
        with pytest.raises(ConfigError) as err:
            clean_costs(bad, 2)
        assert (err.value.field, err.value.value, err.value.rule) == ("fun", kind, "costs must be numbers, shape (2,)")


def test_the_log_marks_every_checkpoint_and_the_budget_whatever_the_call_sizes():
    log = EvaluationLog(1, 11, checkpoint=4)
    X = np.arange(11.0)[:, None]
    values = np.array([5.0, 4.0, 6.0, 3.0, 9.0, 2.0, 8.0, 7.0, 1.0, 9.0, 0.5])
    log.record(X[:2], values[:2])  # 2 rows: no checkpoint yet
    assert log.hist_nfev == [] and log.nfev == 2
    log.record(X[2:], values[2:])  # 9 rows in one call: checkpoints at 4 and 8, then the budget, 11
    assert log.nfev == 11 and log.hist_nfev == [4, 8, 11]
    assert log.hist_best == [3.0, 2.0, 0.5] and log.best_f == 0.5 and log.best_x.tolist() == [10.0]


def test_a_tie_keeps_the_first_point_found():
    log = EvaluationLog(1, 10, checkpoint=1)  # one row per chunk: the tie is across chunks
    log.record(np.array([[1.0], [2.0]]), np.array([3.0, 3.0]))
    assert log.best_x.tolist() == [1.0] and log.hist_best == [3.0, 3.0]


def test_the_stop_and_user_error_carry_what_happened():
    assert StopRequested().by_stop_iteration is False and StopRequested(True).by_stop_iteration is True
    boom = ValueError("the objective failed")
    err = UserCodeError(boom)
    assert str(err) == "the objective failed" and err.original is boom


def test_a_start_on_the_bounds_is_inside():
    lower, upper = np.array([-1.0, 0.0]), np.array([1.0, 2.0])
    np.testing.assert_array_equal(check_x0(np.array([[-1.0, 2.0], [1.0, 0.0]]), lower, upper, 5),
                                  [[-1.0, 2.0], [1.0, 0.0]])


def test_the_fuzzy_gain_gamma_takes_any_positive_value_and_not_with_a_whole_fls():
    assert sbo_settings("it2fsbo", {"gamma": 0.5}).fls == IntervalType2FLS(gamma=0.5)
    with pytest.raises(ConfigError) as err:
        sbo_settings("it2fsbo", {"gamma": 0.0})
    assert (err.value.field, err.value.value) == ("gamma", 0.0)
    with pytest.raises(ConfigError) as err:
        sbo_settings("it2fsbo", {"gamma": 2.0, "fls": IntervalType2FLS()})
    assert (err.value.field, err.value.value, err.value.rule) == ("gamma", 2.0, "give either gamma or a whole fls, not both")


def test_a_known_minimiser_at_the_registered_or_a_given_dimension():
    f = FUNCTIONS["F1"]
    assert f.x_min().shape == (f.dim,) and f.x_min(3).tolist() == [f.x_star] * 3


@pytest.mark.filterwarnings("error")  # scipy warns when vectorized=True overrides updating="immediate"
def test_de_is_scipys_differential_evolution_with_the_documented_settings():
    """run_de against scipy called directly as its docstring says: init uniform in the box from the run's
    generator, maxiter = ceil((budget - pop) / pop), no polish, vectorised, deferred updating, tol = 0: the
    same points evaluated, in the same order, up to the budget."""
    from scipy.optimize import differential_evolution

    lower, upper = np.array([-2.0, 0.0, 1.0]), np.array([3.0, 4.0, 1.5])
    ours, theirs = [], []

    def fun(X, into):
        into.append(np.array(X))
        return ((X - 0.3) ** 2).sum(axis=1)

    budget, pop = 47, 6  # the last generation is cut by the counter
    books, final = BudgetedObjective(lambda X: fun(X, ours), 3, budget, checkpoint=pop), FinalPopulation()
    run_de(books, lower, upper, budget=budget, pop_size=pop, rng=np.random.default_rng(11), options={}, final=final)
    rng = np.random.default_rng(11)
    differential_evolution(
        lambda x: fun(np.asarray(x).T, theirs), bounds=list(zip(lower, upper)), maxiter=math.ceil((budget - pop) / pop),
        init=lower + rng.random((pop, 3)) * (upper - lower), polish=False, vectorized=True, updating="deferred",
        rng=rng, strategy="best1bin", mutation=(0.5, 1.0), recombination=0.7, tol=0.0, atol=0.0)
    ours, theirs = np.concatenate(ours), np.concatenate(theirs)
    assert books.nfev == ours.shape[0] == budget < theirs.shape[0]  # scipy's last generation overruns: the counter cuts it
    np.testing.assert_array_equal(ours, theirs[:budget])
    population, costs = final.get()
    assert population.shape == (pop, 3) and np.all((population >= lower) & (population <= upper))


def test_de_does_not_stop_on_scipys_convergence_test_before_the_budget():
    """tol = atol = 0 (BASELINE_DEFAULTS): costs that differ by a millionth of their mean would satisfy scipy's
    default tol = 0.01 at once; DE still spends the whole budget."""
    lower, upper = -np.ones(2), np.ones(2)
    books = BudgetedObjective(lambda X: 1e3 + 1e-3 * (X**2).sum(axis=1), 2, 60, checkpoint=5)
    run_de(books, lower, upper, budget=60, pop_size=5, rng=np.random.default_rng(0), options={}, final=FinalPopulation())
    assert books.nfev == 60


def test_one_candidate_at_a_time_keeps_the_same_books():
    vec = BudgetedObjective(lambda X: X.sum(axis=1), 2, 3, checkpoint=2)
    row = BudgetedObjective(lambda x: float(x.sum()), 2, 3, vectorized=False, checkpoint=2)
    for f in (vec, row):
        assert f.one([1, 2]) == 3.0  # integer candidates evaluated as floats
        assert f.best_x.dtype == float and f.best_x.tolist() == [1.0, 2.0]
        assert f.one(np.array([-1.0, 0.5])) == -0.5 and f.hist_nfev == [2] and f.hist_best == [-0.5]
        assert f.one(np.array([0.0, 0.0])) == 0.0 and f.nfev == 3 and f.hist_nfev == [2, 3]  # the budget marks
        with pytest.raises(BudgetExhausted):
            f.one(np.zeros(2))
    nan = BudgetedObjective(lambda X: np.full(X.shape[0], np.nan), 1, 5, checkpoint=5)
    assert nan.one([0.0]) == np.inf and nan.best_f == np.inf


def test_one_candidate_refuses_a_vectorised_answer_of_the_wrong_shape():
    f = BudgetedObjective(lambda X: np.zeros((1, 2)), 2, 5, checkpoint=5)
    with pytest.raises(UserCodeError) as err:
        f.one(np.zeros(2))
    inner = err.value.original
    assert isinstance(inner, ConfigError) and (inner.field, inner.value) == ("fun", (1, 2))
    assert inner.rule == "fun(X) must return shape (1,) for X (1, d) (a function of one point needs vectorized=False)"
    assert f.nfev == 0


def test_a_scalar_objective_may_answer_a_one_element_array_or_a_bool():
    assert _scalar(np.array([[2.5]])) == 2.5 and _scalar(np.array([True])) == 1.0 and _scalar(3) == 3.0
    for bad, kind in ((np.zeros(2), "ndarray of shape (2,)"), ("x", "str of shape ()"), (np.array(["a"]), "ndarray of shape (1,)")):
        with pytest.raises(ConfigError) as err:
            _scalar(bad)
        assert (err.value.field, err.value.value, err.value.rule) == (
            "fun", kind, "with vectorized=False fun(x) must return one number")


def test_de_spends_a_budget_beyond_scipys_default_generations_and_never_polishes():
    """maxiter follows the budget (scipy's default stops at 1000 generations); polish=False: a run that scipy
    ends early (every cost equal) evaluates nothing more."""
    lower, upper = -np.ones(1), np.ones(1)
    noise = np.random.default_rng(2)  # noisy costs (as F7's) are never all equal: no early stop
    long = BudgetedObjective(lambda X: X[:, 0] ** 2 + noise.random(X.shape[0]), 1, 5 * 1003, checkpoint=5)
    run_de(long, lower, upper, budget=5 * 1003, pop_size=5, rng=np.random.default_rng(1), options={}, final=FinalPopulation())
    assert long.nfev == 5 * 1003
    flat = BudgetedObjective(lambda X: np.ones(X.shape[0]), 1, 100, checkpoint=5)
    run_de(flat, lower, upper, budget=100, pop_size=5, rng=np.random.default_rng(1), options={}, final=FinalPopulation())
    assert flat.nfev < 100 and flat.nfev % 5 == 0  # whole generations only: no polishing evaluations


@pytest.mark.parametrize("method", ["ga", "pso"])
def test_pymoos_ga_and_pso_are_pymoo_called_directly(method, capsys):
    """run_pymoo against pymoo's own GA/PSO with the same seed and start: the same points evaluated, in the same
    order, up to the budget, nothing printed, and the final population read from the algorithm."""
    from pymoo.algorithms.soo.nonconvex.ga import GA
    from pymoo.algorithms.soo.nonconvex.pso import PSO
    from pymoo.core.problem import Problem
    from pymoo.optimize import minimize as pymoo_minimize

    lower, upper = np.array([-1.0, -2.0]), np.array([1.0, 2.0])
    x0 = np.array([[0.5, 0.5]])
    ours, theirs = [], []

    def fun(X, into):
        into.append(np.array(X))
        return ((X - 0.2) ** 2).sum(axis=1)

    budget, pop = 37, 6
    books, final = BudgetedObjective(lambda X: fun(X, ours), 2, budget, checkpoint=pop), FinalPopulation()
    run_pymoo(method, books, lower, upper, budget=budget, pop_size=pop, seed=5, final=final, x0=x0)

    class Direct(Problem):
        def __init__(self):
            super().__init__(n_var=2, n_obj=1, xl=lower, xu=upper)

        def _evaluate(self, x, out, *args, **kwargs):
            out["F"] = fun(x, theirs)

    start = fill_population(x0, lower, upper, pop, np.random.default_rng(5))
    algorithm = (GA if method == "ga" else PSO)(pop_size=pop, sampling=start)
    pymoo_minimize(Direct(), algorithm, termination=("n_eval", budget), seed=5, verbose=False, copy_algorithm=False)
    ours, theirs = np.concatenate(ours), np.concatenate(theirs)
    assert ours.shape[0] == books.nfev == budget and np.isin(theirs.shape[0], range(budget, budget + pop))
    np.testing.assert_array_equal(ours, theirs[:budget])
    np.testing.assert_array_equal(ours[0], x0[0])  # the start's first row is x0
    population, costs = final.get()
    assert population.shape == (pop, 2) and costs.shape == (pop,)
    assert capsys.readouterr().out == ""


def test_a_de_run_stopped_by_the_callback_still_reports_its_last_population():
    """scipy's own callback keeps DE's population each generation (run_de), so a run that the user's callback
    stops, inside scipy, still returns the population of its last generation."""
    stops = []

    def callback(intermediate_result):
        stops.append(intermediate_result.nfev)
        return intermediate_result.nfev >= 30

    res = minimize(lambda X: (X**2).sum(axis=1), [(-1.0, 1.0)] * 2, method="de", budget=200, pop_size=10, seed=3,
                   callback=callback)
    assert res.nfev == 30 and res.population is not None
    assert res.population.shape == (10, 2) and res.population_energies.shape == (10,)
    np.testing.assert_allclose(res.population_energies, (res.population**2).sum(axis=1), rtol=1e-15)


def test_a_wrong_number_of_costs_is_named_with_its_shape():
    with pytest.raises(ConfigError) as err:
        clean_costs([1.0, 2.0, 3.0], 2)
    assert (err.value.field, err.value.value, err.value.rule) == (
        "fun", (3,), "fun(X) must return shape (2,) for X with 2 rows (a function of one point needs vectorized=False)")


def test_a_scalar_objective_may_return_any_real_number():
    from fractions import Fraction

    assert _scalar(Fraction(1, 4)) == 0.25 and _scalar(np.float32(0.5)) == 0.5


def test_gamma_zero_is_refused_by_the_gamma_check_itself():
    with pytest.raises(ConfigError) as err:
        sbo_settings("it2fsbo", {"gamma": 0.0})
    assert (err.value.field, err.value.value, err.value.rule) == ("gamma", 0.0, "a finite value > 0")


def test_each_method_names_its_library_and_version():
    import fdd_ftc
    assert library_of("sbo") == ("fdd_ftc", fdd_ftc.__version__) == (implementation("it2fsbo").library,
                                                                     implementation("it2fsbo").version)
    assert library_of("ga")[0] == "mealpy" and library_of("ga", "pymoo")[0] == "pymoo" and library_of("de")[0] == "scipy"


# -- refusals, messages and the in-progress result (issue 17: `make mutants` survivors) -----------------------------

def _sphere(X):
    return (np.asarray(X) ** 2).sum(axis=-1)


BOX = [(-1.0, 1.0)] * 2


@pytest.mark.parametrize("kwargs, field, value, rule", [
    (dict(fun=3), "fun", 3, "a callable"),
    (dict(budget=9, pop_size=10), "budget", 9, "an integer >= pop_size (10)"),
    (dict(callback="every"), "callback", "every", "a callable or None"),
    (dict(vectorized="yes"), "vectorized", "yes", "True or False"),
    (dict(method="cma"), "method", "cma", "one of sbo, it2fsbo, ga, pso, de"),
    (dict(method="ga", library="scipy"), "library", "scipy", "for ga one of mealpy, pymoo"),
    (dict(bounds=[("a", 1.0)]), "bounds", [("a", 1.0)], "numbers"),
    (dict(bounds=[(0.0, 1.0, 2.0)]), "bounds", [(0.0, 1.0, 2.0)],
     "shape (d, 2): d >= 1 pairs (lower, upper), or a scipy.optimize.Bounds"),
    (dict(bounds=[(0.0, np.inf)]), "bounds", [(0.0, np.inf)], "finite values"),
    (dict(bounds=[(0.0, 1.0), (2.0, 1.0)]), "bounds[1]", (2.0, 1.0), "lower < upper"),
    (dict(x0=[0.1, 0.2, 0.3]), "x0", "3 coordinates", "as many coordinates as bounds (2)"),
    (dict(bounds=[(-1.0, 1.0)] * 3, x0=[0.1, 0.2]), "x0", "2 coordinates", "as many coordinates as bounds (3)"),
    (dict(pop_size=3, budget=50), "pop_size", 3, "an integer >= 5"),
    (dict(x0="a"), "x0", "a", "numbers"),
])
def test_argument_refusals_name_field_value_and_rule(kwargs, field, value, rule):
    call = dict(fun=_sphere, bounds=BOX, method="sbo", budget=50, pop_size=10)
    call.update(kwargs)
    with pytest.raises(ConfigError) as err:
        minimize(call.pop("fun"), call.pop("bounds"), **call)
    assert (err.value.field, err.value.value, err.value.rule) == (field, value, rule)


def test_no_pair_of_bounds_is_refused_as_a_shape():
    empty = np.zeros((0, 2))
    with pytest.raises(ConfigError) as err:
        minimize(_sphere, empty, method="sbo", budget=50, pop_size=10)
    assert (err.value.field, err.value.rule) == ("bounds", "shape (d, 2): d >= 1 pairs (lower, upper), or a "
                                                           "scipy.optimize.Bounds")
    assert err.value.value is empty


@pytest.mark.parametrize("lb, ub, field, rule", [
    (["a", "b"], [1.0, 1.0], "bounds.lb", "numbers"),
    ([0.0, 0.0], ["a", "b"], "bounds.ub", "numbers"),
    ([[0.0, 0.0]], [1.0, 1.0], "bounds", "Bounds with 1-D (or scalar) lb and ub"),  # scipy broadcasts ub to lb's (1, 2)
])
def test_a_scipy_bounds_refusal_names_the_part_at_fault(lb, ub, field, rule):
    bounds = scipy.optimize.Bounds(lb, ub)
    with pytest.raises(ConfigError) as err:
        minimize(_sphere, bounds, method="sbo", budget=50, pop_size=10)
    assert (err.value.field, err.value.rule) == (field, rule)
    want = {"bounds.lb": bounds.lb, "bounds.ub": bounds.ub, "bounds": bounds}[field]  # the value as the caller gave it
    assert err.value.value is want


def test_a_scipy_bounds_changed_after_it_was_built_is_checked_as_it_is():
    """scipy.optimize.Bounds broadcasts lb and ub when built, but its attributes can be replaced afterwards:
    check_bounds reads them as they are then."""
    def refusal(lb, ub):
        bounds = scipy.optimize.Bounds([0.0, 0.0], [1.0, 1.0])
        bounds.lb, bounds.ub = np.asarray(lb), np.asarray(ub)
        with pytest.raises(ConfigError) as err:
            minimize(_sphere, bounds, method="sbo", budget=50, pop_size=10)
        assert err.value.field == "bounds" and err.value.value is bounds
        return err.value.rule

    one_d = "Bounds with 1-D (or scalar) lb and ub"
    assert refusal([[0.0, 0.0]], [1.0, 1.0]) == refusal([0.0, 0.0], [[1.0, 1.0]]) == one_d  # either one 2-D
    assert refusal([0.0, 0.0], [1.0, 1.0, 1.0]) == "Bounds with lb and ub of the same length"
    scalar = scipy.optimize.Bounds([0.0], [1.0])
    scalar.lb, scalar.ub = np.float64(-2.0), np.float64(3.0)  # 0-d: one value for every coordinate of x0
    res = minimize(_sphere, scalar, method="sbo", budget=20, pop_size=10, x0=[0.5, 0.5, 0.5])
    assert res.x.shape == (3,) and ((-2.0 <= res.x) & (res.x <= 3.0)).all()
    assert res.population.min() >= -2.0 and res.population.max() <= 3.0


@pytest.mark.parametrize("x0", [0.5, np.zeros((1, 1, 2)), np.zeros((2, 0))])
def test_an_x0_that_is_neither_a_point_nor_points_is_refused_before_the_bounds_are_read(x0):
    with pytest.raises(ConfigError) as err:
        minimize(_sphere, BOX, method="sbo", budget=50, pop_size=10, x0=x0)
    assert (err.value.field, err.value.rule) == ("x0", "one point of shape (d,) or points of shape (k, d)")
    np.testing.assert_array_equal(err.value.value, x0)


def test_one_coordinate_is_a_problem_and_its_x0_a_point():
    res = minimize(_sphere, [(-1.0, 1.0)], method="sbo", budget=20, pop_size=10, x0=[0.25])
    assert res.x.shape == (1,) and res.fun <= 0.25**2


SEED_RULE = ("a non-negative integer or a numpy.random.Generator (None is refused: pass np.random.default_rng() for a "
             "run from fresh entropy)")


@pytest.mark.parametrize("method, library, options, field, rule", [
    ("sbo", None, {"foo": 1}, "options[foo]", "not an option of sbo; allowed: alpha, mutation, p_mutation, sigma_frac"),
    ("ga", None, {"foo": 1}, "options[foo]", "not an option of ga; allowed: crossover, k_way, mutation, "
                                             "mutation_multipoints, pc, pm, selection"),  # mealpy: GA's first library
    ("ga", "pymoo", {"pc": 0.5}, "options[pc]", "not an option of ga (pymoo); allowed: none"),
    ("sbo", "mealpy", {"alpha": 0.9}, "options[alpha]", "not an option of sbo (mealpy); allowed: none"),
])
def test_an_unknown_option_is_named_with_the_options_its_method_and_library_take(method, library, options, field, rule):
    with pytest.raises(ConfigError) as err:
        minimize(_sphere, BOX, method=method, library=library, budget=50, pop_size=10, **options)
    assert (err.value.field, err.value.value, err.value.rule) == (field, next(iter(options.values())), rule)


@pytest.mark.parametrize("seed", [None, -1, 1.5])
def test_a_seed_that_is_not_a_non_negative_integer_or_a_generator_is_refused(seed):
    with pytest.raises(ConfigError) as err:
        minimize(_sphere, BOX, method="sbo", budget=50, pop_size=10, seed=seed)
    assert (err.value.field, err.value.value, err.value.rule) == ("seed", seed, SEED_RULE)


def test_an_error_in_the_callback_reaches_the_caller_as_it_was_raised():
    def callback(result):
        raise ValueError("the callback failed")

    with pytest.raises(ValueError, match="^the callback failed$"):
        minimize(_sphere, BOX, method="sbo", budget=50, pop_size=10, callback=callback)


def test_our_own_methods_name_their_function_and_equations():
    v = _own_version()
    assert str(implementation("sbo")) == f"fdd_ftc {v} fdd_ftc.optim.sbo.run_sbo (SBO, Eqs. 30-32)"
    assert str(implementation("it2fsbo")) == (f"fdd_ftc {v} fdd_ftc.optim.sbo.run_sbo (SBO with the D18 interval "
                                              "type-2 fuzzy alpha, Eqs. 30-37)")


@pytest.mark.parametrize("method, library, name, mode, settings", [
    ("sbo", "mealpy", "SBO.OriginalSBO", 'solve(mode="swarm")', {"alpha": 0.94, "p_m": 0.05, "psw": 0.02}),  # SPEC §4
    ("ga", "mealpy", "GA.BaseGA", 'solve(mode="single")', "ga"),  # "ga": BASELINE_DEFAULTS["ga"]
    ("pso", "mealpy", "PSO.OriginalPSO", 'solve(mode="single")', "pso"),
    ("ga", "pymoo", "pymoo.algorithms.soo.nonconvex.ga.GA", "vectorised evaluation, library defaults", {}),
    ("pso", "pymoo", "pymoo.algorithms.soo.nonconvex.pso.PSO", "vectorised evaluation, library defaults", {}),
    ("de", "scipy", "scipy.optimize.differential_evolution",
     "vectorized=True, updating='deferred', population by init, polish=False", "de"),
])
def test_each_baseline_names_its_library_class_call_and_settings(method, library, name, mode, settings):
    impl = implementation(method, library)
    settings = dict(BASELINE_DEFAULTS[settings]) if isinstance(settings, str) else settings
    version = str(importlib.import_module(library).__version__)
    assert (impl.method, impl.library, impl.version, impl.name, impl.mode, impl.settings) == (
        method, library, version, name, mode, settings)


def test_implementation_refuses_a_library_that_does_not_run_the_method_and_an_unknown_method():
    with pytest.raises(ConfigError) as err:
        implementation("ga", "scipy")  # scipy runs DE only
    assert (err.value.field, err.value.value, err.value.rule) == ("library", "scipy", "for ga one of mealpy, pymoo")
    with pytest.raises(ConfigError) as err:
        implementation("cma")
    assert (err.value.field, err.value.value, err.value.rule) == ("method", "cma", "one of sbo, it2fsbo, ga, pso, de")


def test_an_implementation_reads_as_library_version_name_mode_and_any_settings():
    assert str(Implementation("ga", "mealpy", "3.0.1", "BaseGA", "single")) == "mealpy 3.0.1 BaseGA (single)"
    assert str(Implementation("sbo", "mealpy", "3.0.1", "OriginalSBO", "swarm", {"alpha": 0.94})) == \
        "mealpy 3.0.1 OriginalSBO (swarm) {'alpha': 0.94}"


def test_a_run_that_stops_between_checkpoints_closes_its_history_with_its_last_state(monkeypatch):
    monkeypatch.setattr(MINIMIZE_MODULE, "_dispatch", lambda impl, counter, *a: counter(np.array([[0.5, 0.5], [0.1, 0.2], [1.0, 0.0]])))
    res = minimize(_sphere, BOX, method="sbo", budget=40, pop_size=10)  # 3 evaluations, the first checkpoint at 10
    assert (res.status, res.nfev, res.nit) == (1, 3, 0)
    assert res.history.nfev.tolist() == [3] and res.history.best.tolist() == [pytest.approx(0.05)]
    assert res.x.tolist() == [0.1, 0.2]


def test_a_budget_of_one_population_is_allowed():
    res = minimize(_sphere, BOX, method="sbo", budget=10, pop_size=10)
    assert res.nfev == 10 and res.status == 0


def test_the_documented_defaults():
    import inspect

    params = inspect.signature(minimize).parameters
    assert (params["budget"].default, params["pop_size"].default, params["seed"].default) == (25_000, 50, 0)
    assert params["library"].default is None and params["vectorized"].default is True
    doc = minimize.__doc__
    assert "``>= 5``" in doc and "D20" in doc


def test_a_run_uses_the_documented_defaults():
    # on its own: mutmut keeps the coverage it first traced for a test, and it holds no function for the test above
    # (traced in 0.2 ms), so `make mutants` never ran this run against a mutant of a default
    plain = minimize(_sphere, BOX, method="sbo")  # the defaults as a run uses them, not only as the signature says
    explicit = minimize(_sphere, BOX, method="sbo", budget=25_000, pop_size=50, seed=0)
    assert plain.nfev == 25_000 and plain.population.shape == (50, 2)
    assert plain.x.tolist() == explicit.x.tolist() and plain.fun == explicit.fun


def test_a_generator_seed_gives_a_library_the_first_32_bit_integer_it_draws():
    from fdd_ftc.optim.minimize import as_int_seed

    assert as_int_seed(np.random.default_rng(5)) == int(np.random.default_rng(5).integers(2**32))
    assert as_int_seed(7) == 7
    a = minimize(_sphere, BOX, method="ga", budget=40, pop_size=10, seed=np.random.default_rng(5))
    b = minimize(_sphere, BOX, method="ga", budget=40, pop_size=10, seed=int(np.random.default_rng(5).integers(2**32)))
    assert a.x.tolist() == b.x.tolist() and a.fun == b.fun


@pytest.mark.parametrize("method", ["ga", "pso"])
def test_minimize_with_pymoo_runs_the_method_asked_for(method):
    seen = []
    res = minimize(lambda X: (seen.append(np.array(X)), _sphere(X))[1], BOX, method=method, library="pymoo",
                   budget=37, pop_size=6, seed=5)
    direct = []
    books = BudgetedObjective(lambda X: (direct.append(np.array(X)), _sphere(X))[1], 2, 37, checkpoint=6)
    run_pymoo(method, books, np.array([-1.0, -1.0]), np.array([1.0, 1.0]), budget=37, pop_size=6, seed=5,
              final=FinalPopulation())
    np.testing.assert_array_equal(np.concatenate(seen), np.concatenate(direct))  # the same points, the same method
    assert res.nfev == 37


def test_callbacks_see_an_in_progress_result_and_both_ways_to_stop_are_told_apart():
    seen = []
    minimize(_sphere, BOX, method="sbo", budget=30, pop_size=10, callback=lambda r: seen.append(r))
    assert [(r.status, r.message, r.success) for r in seen] == [(-1, "in progress", True)] * len(seen) and seen

    def raise_stop(r):
        raise StopIteration

    res = minimize(_sphere, BOX, method="sbo", budget=30, pop_size=10, callback=raise_stop)
    assert (res.status, res.message, res.success) == (99, "`callback` raised `StopIteration`.", False)
    res = minimize(_sphere, BOX, method="sbo", budget=30, pop_size=10, callback=lambda r: True)
    assert (res.status, res.message, res.success) == (99, "stopped by callback (it returned True)", False)


def test_a_library_that_stops_before_the_budget_is_reported_as_such():
    flat = lambda X: np.ones(len(X))  # noqa: E731 (DE's population converges at once: scipy stops by itself)
    res = minimize(flat, [(-1.0, 1.0)], method="de", budget=101, pop_size=5)
    assert res.nfev < 101 and (res.status, res.message) == (1, "scipy stopped by itself before the budget")
    one_left = minimize(flat, [(-1.0, 1.0)], method="de", budget=res.nfev + 1, pop_size=5)  # stops 1 evaluation short
    assert one_left.nfev == res.nfev and one_left.status == 1


def test_a_baselines_options_reach_its_library():
    plain = minimize(_sphere, BOX, method="ga", budget=60, pop_size=10, seed=3)
    tuned = minimize(_sphere, BOX, method="ga", budget=60, pop_size=10, seed=3, pc=0.5, pm=0.3)
    assert tuned.nfev == plain.nfev == 60 and tuned.x.tolist() != plain.x.tolist()


def test_gamma_must_be_positive():
    with pytest.raises(ConfigError) as err:
        sbo_settings("it2fsbo", {"gamma": 0.0})
    assert (err.value.field, err.value.value, err.value.rule) == ("gamma", 0.0, "a finite value > 0")


FRACTION = "a fraction of the population in (0, 1) (mealpy's GA tournament)"


@pytest.mark.parametrize("pop_size, options, field, value, rule", [
    (9, {}, "pop_size", 9, "mealpy's GA needs pop_size >= 10 (its survivor step draws a tournament of int(0.1 * "
                           "pop_size) members); or library='pymoo'"),
    (10, {"k_way": 0.1}, "options[k_way]", 0.1, "mealpy's GA draws two parents from a tournament of int(k_way * "
                                                "pop_size) members: needs k_way >= 0.2 at pop_size = 10"),
    (10, {"k_way": 1.0}, "options[k_way]", 1.0, FRACTION),
    (10, {"k_way": 0.0}, "options[k_way]", 0.0, FRACTION),  # the open interval's lower end
    (10, {"k_way": "0.5"}, "options[k_way]", "0.5", FRACTION),  # not a number: refused before any comparison
    (10, {"k_way": True}, "options[k_way]", True, FRACTION),  # a bool is not a fraction
    (10, {"selection": "roulette"}, "options[selection]", "roulette", "not 'roulette': mealpy 3's wheel gives the "
     "worst members probability 0 and redraws until the two parents differ, which never ends once all but one member "
     "tie at the worst cost; use 'tournament' (default) or 'random'"),
])
def test_mealpys_ga_is_refused_what_would_fail_inside_mealpy(pop_size, options, field, value, rule):
    with pytest.raises(ConfigError) as err:
        minimize(_sphere, BOX, method="ga", budget=60, pop_size=pop_size, **options)
    assert (err.value.field, err.value.value, err.value.rule) == (field, value, rule)
    assert type(err.value.value) is type(value)


def test_no_finite_cost_is_status_2_unless_the_callback_stopped_the_run(monkeypatch):
    """scipy's convention (`finish`): a run that found no finite cost is not a success, its status 2 whether the
    budget was used or the library stopped first, and a stop by the callback keeps its own status 99."""
    never = lambda X: np.full(len(X), np.inf)  # noqa: E731
    used = minimize(never, BOX, method="sbo", budget=40, pop_size=10)
    assert (used.status, used.success, used.message) == (2, False, "evaluation budget used; no finite cost was found")
    stopped = minimize(never, BOX, method="sbo", budget=40, pop_size=10, callback=lambda r: True)
    assert (stopped.status, stopped.success, stopped.message) == (
        99, False, "stopped by callback (it returned True); no finite cost was found")
    monkeypatch.setattr(MINIMIZE_MODULE, "_dispatch", lambda *a: None)  # a library that returns before its first evaluation
    early = minimize(never, BOX, method="sbo", budget=40, pop_size=10)
    assert (early.status, early.success, early.nfev) == (2, False, 0)
    assert early.message == "fdd_ftc stopped by itself before the budget; no finite cost was found"
    assert early.x.shape == (len(BOX),) and early.x.dtype == np.float64 and np.isnan(early.x).all()  # no point at all
    assert early.nit == 0 and early.history.nfev.dtype == np.int64 and early.history.nfev.size == 0  # nor an iteration


@pytest.mark.parametrize("pop_size, options", [(10, {}), (20, {"k_way": 0.1}), (10, {"selection": "random"})])
def test_mealpys_ga_runs_at_the_smallest_sizes_allowed(pop_size, options):
    res = minimize(_sphere, BOX, method="ga", budget=60, pop_size=pop_size, **options)
    assert res.nfev == 60 and res.status == 0


# -- the benchmark functions' refusals and the baselines' plumbing (issue 17: `make mutants` survivors) ------------

def test_benchmark_function_refusals_name_field_value_and_rule():
    from fdd_ftc.optim.functions import get_function

    with pytest.raises(ConfigError) as err:
        get_function("F99")
    assert (err.value.field, err.value.value, err.value.rule) == ("function", "F99", f"one of {', '.join(FUNCTIONS)}")
    for bad in (np.zeros((2, 2, 2)), np.zeros((3, 0))):
        with pytest.raises(ConfigError) as err:
            FUNCTIONS["F1"](bad)
        assert (err.value.field, err.value.value, err.value.rule) == ("X", bad.shape, "shape (N, d) or (d,) with d >= 1")
    for call in (lambda: FUNCTIONS["F7"](np.zeros((2, 3))), lambda: FUNCTIONS["F7"].objective()):
        with pytest.raises(ConfigError) as err:
            call()
        assert (err.value.field, err.value.value, err.value.rule) == ("rng", None, "F7 is noisy: pass a numpy Generator")


def test_benchmark_functions_take_one_coordinate_and_integers_and_any_dimension():
    f1 = FUNCTIONS["F1"]
    np.testing.assert_array_equal(f1(np.array([[2.0], [-3.0]])), [4.0, 9.0])  # d = 1 is allowed
    out = f1(np.array([[1, 2], [3, 4]]))  # integers are evaluated as floats
    assert out.dtype == np.float64 and out.tolist() == [5.0, 25.0]
    assert f1.bounds(5).shape == (5, 2) and f1.bounds().shape == (f1.dim, 2)


def test_a_scalar_objective_returning_a_one_element_array_counts_as_its_element():
    assert _scalar(2.5) == 2.5 and _scalar(np.array([1.5])) == 1.5 and _scalar(np.float32(0.25)) == 0.25
    res = minimize(lambda x: np.array([float((x ** 2).sum())]), BOX, method="sbo", budget=20, pop_size=10,
                   vectorized=False)
    assert res.nfev == 20 and res.fun == pytest.approx(float((res.x ** 2).sum()))


def test_a_wrong_cost_shape_names_its_shape_and_the_fix():
    with pytest.raises(ConfigError) as err:
        clean_costs(np.zeros((3, 1)), 3)
    assert (err.value.field, err.value.value) == ("fun", (3, 1))
    assert err.value.rule == "fun(X) must return shape (3,) for X with 3 rows (a function of one point needs vectorized=False)"


@pytest.mark.parametrize("method", ["pso", "sbo"])
def test_on_a_tie_the_first_best_point_is_kept(method):
    # every cost equal: the best point is the first one evaluated, x0 (a later equal cost never replaces it)
    res = minimize(lambda X: np.zeros(len(X)), BOX, method=method, budget=30, pop_size=10, x0=[0.3, -0.2])
    assert res.x.tolist() == [0.3, -0.2] and res.fun == 0.0


def test_fill_population_is_x0_then_uniform_points_of_the_box():
    lower, upper = np.array([0.0, 2.0]), np.array([1.0, 5.0])
    start = fill_population(np.array([[0.5, 3.0]]), lower, upper, 4, np.random.default_rng(0))
    expected = lower + np.random.default_rng(0).random((4, 2)) * (upper - lower)
    expected[0] = [0.5, 3.0]
    np.testing.assert_array_equal(start, expected)
    assert fill_population(None, lower, upper, 4, np.random.default_rng(0)) is None


def test_mealpy_runs_silently_reproducibly_and_past_its_default_epochs(capfd, caplog):
    a = minimize(_sphere, BOX, method="pso", budget=60, pop_size=10, seed=4, x0=[0.1, 0.1])
    b = minimize(_sphere, BOX, method="pso", budget=60, pop_size=10, seed=4, x0=[0.1, 0.1])
    assert a.x.tolist() == b.x.tolist()  # with x0 the rest of the start comes from the seed too
    out = capfd.readouterr()
    assert out.out == "" and out.err == ""
    assert not [r for r in caplog.records if r.name.startswith("mealpy")]  # mealpy logs every epoch unless told not to
    long = minimize(_sphere, [(-1.0, 1.0)], method="pso", budget=5 * 10_000 + 7, pop_size=5, seed=0)
    assert long.nfev == 5 * 10_000 + 7 and long.status == 0  # more than mealpy's default 10,000 epochs


@pytest.mark.parametrize("library", [None, "pymoo"])
def test_a_run_stopped_at_its_first_checkpoint_returns(library):
    res = minimize(_sphere, BOX, method="pso", library=library, budget=37, pop_size=6, callback=lambda r: True)
    assert (res.status, res.nfev) == (99, 6) and res.population is None


def test_our_own_methods_report_the_package_version():
    import fdd_ftc

    res = minimize(_sphere, BOX, method="sbo", budget=10, pop_size=10)
    assert (res.library, res.library_version) == ("fdd_ftc", str(fdd_ftc.__version__))
