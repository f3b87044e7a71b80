"""``minimize``'s argument checks and scalar objectives at their edges (issue 17, survivors of `make mutants` in
fdd_ftc/optim/budget.py and minimize.py): each refusal names the field, the value and the rule; a scalar objective
(vectorized=False) may return any one number (Python, numpy 0-d, a one-element array, a bool) and nothing else.
"""

import numpy as np
import pytest

from fdd_ftc.errors import ConfigError
from fdd_ftc.optim import minimize
from fdd_ftc.optim.budget import _scalar
from fdd_ftc.optim.minimize import check_x0, sbo_settings
from fdd_ftc.optim.it2fs import IntervalType2FLS

LOWER, UPPER = np.array([-1.0, -2.0]), np.array([1.0, 2.0])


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

