"""F5, F11, F12, F13 (Table 2, D19) against the formulas of Yao, Liu & Lin (1999) written as plain Python loops
(issue 17: survivors of `make mutants` in these functions changed exponents, signs, indices and constants that the
optimum and a few hand values do not see). Random points in the whole box, so the F12/F13 penalties are active.
Also Table 2's rows: a noisy function is labelled so, and ``dim`` sets the row's minimum and range.
"""

import math

import numpy as np
import pytest

from fdd_ftc.optim.functions import FUNCTIONS, table2


def rosenbrock(x):
    return sum(100.0 * (x[i + 1] - x[i] ** 2) ** 2 + (x[i] - 1.0) ** 2 for i in range(len(x) - 1))


def griewank(x):
    return sum(v * v for v in x) / 4000.0 - math.prod(math.cos(v / math.sqrt(i + 1)) for i, v in enumerate(x)) + 1.0


def u(v, a, k, m):
    return k * (v - a) ** m if v > a else (k * (-v - a) ** m if v < -a else 0.0)


def penalized_1(x):
    n, y = len(x), [1.0 + (v + 1.0) / 4.0 for v in x]
    core = (10.0 * math.sin(math.pi * y[0]) ** 2
            + sum((y[i] - 1.0) ** 2 * (1.0 + 10.0 * math.sin(math.pi * y[i + 1]) ** 2) for i in range(n - 1))
            + (y[-1] - 1.0) ** 2)
    return math.pi / n * core + sum(u(v, 10.0, 100.0, 4) for v in x)


def penalized_2(x):
    n = len(x)
    core = (math.sin(3.0 * math.pi * x[0]) ** 2
            + sum((x[i] - 1.0) ** 2 * (1.0 + math.sin(3.0 * math.pi * x[i + 1]) ** 2) for i in range(n - 1))
            + (x[-1] - 1.0) ** 2 * (1.0 + math.sin(2.0 * math.pi * x[-1]) ** 2))
    return 0.1 * core + sum(u(v, 5.0, 100.0, 4) for v in x)


@pytest.mark.parametrize("name, reference", [("F5", rosenbrock), ("F11", griewank), ("F12", penalized_1),
                                             ("F13", penalized_2)])
@pytest.mark.parametrize("dim", [2, 5])
def test_function_equals_the_published_formula_at_random_points(name, reference, dim):
    f = FUNCTIONS[name]
    rng = np.random.default_rng(dim)
    # the whole box, and near the optimum, where the penalties are off and the sums dominate
    X = np.vstack([rng.uniform(f.lower, f.upper, (6, dim)), f.x_min(dim) + rng.normal(0, 0.7, (6, dim))])
    np.testing.assert_allclose(f(X), [reference(list(x)) for x in X], rtol=1e-12, atol=1e-12)


def test_table2_rows_follow_dim_and_mark_the_noisy_function():
    df = table2(dim=4).set_index("function")
    assert df.loc["F7", "type"] == "unimodal, noisy" and df.loc["F6", "type"] == "unimodal"
    assert df.loc["F8", "f_min"] == pytest.approx(FUNCTIONS["F8"].f_min(4)) and df.loc["F8", "dim"] == 4
    assert df.loc["F1", "name"] == "Sphere"
    np.testing.assert_array_equal(FUNCTIONS["F5"].x_min(4), np.ones(4))
