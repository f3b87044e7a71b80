"""Eq. 31's fitness transform and the roulette wheel at their edges (the by-hand tests use interior values).

``bowerbird_fitness`` between 0 and 1 (where the two branches of Eq. 31 differ most) and on float32 input;
``roulette`` with weights that do not sum to 1, with zero weights (a uniform draw on the very edge of a bin must
not land on a zero-weight index), with every weight zero (uniform), and with subnormal weights, where
``u * total`` rounds up to ``total`` and only the final guard keeps the index in range.
"""

import numpy as np
import pytest

from fdd_ftc.optim.sbo import bowerbird_fitness, roulette
from scripted_rng import ScriptedRNG


def test_eq31_between_zero_and_one_and_below_zero():
    f = np.array([0.0, 0.25, 0.5, 0.999, -0.5, -0.0])
    np.testing.assert_allclose(bowerbird_fitness(f), [1.0, 0.8, 2 / 3, 1 / 1.999, 1.5, 1.0], rtol=1e-15)


def test_eq31_on_float32_costs_is_computed_in_float64():
    f = np.array([0.3, 7.1, -2.2, 1e-3], dtype=np.float32)
    fit = bowerbird_fitness(f)
    assert fit.dtype == np.float64
    np.testing.assert_array_equal(fit, bowerbird_fitness(f.astype(np.float64)))


def test_roulette_on_weights_not_summing_to_one():
    # weights (1, 3), total 4: u = 0.2 -> 0.8 < 1 -> index 0; u = 0.3 -> 1.2 -> index 1
    rng = ScriptedRNG(("u", [0.2, 0.3, 0.24, 0.26]))
    np.testing.assert_array_equal(roulette(np.array([1.0, 3.0]), (4,), rng), [0, 1, 0, 1])


def test_roulette_draw_on_a_bin_edge_goes_past_zero_weights():
    # the index is the first j with u * total < cumsum[j] (strictly): u = 0 skips the zero weights in front,
    # and u = 1/2 on the edge cumsum[1] = 1/2 belongs to the next bin
    p = np.array([0.0, 0.5, 0.0, 0.5])
    rng = ScriptedRNG(("u", [0.0, 0.5, 0.25, 0.75]))
    np.testing.assert_array_equal(roulette(p, (4,), rng), [1, 3, 1, 3])


def test_roulette_leading_zero_weights_are_never_drawn():
    p = np.array([0.0, 0.0, 2.0])  # cumsum (0, 0, 2): the total is the last entry, not the second
    idx = roulette(p, (1000,), np.random.default_rng(0))
    assert np.all(idx == 2)


def test_roulette_with_every_weight_zero_is_uniform():
    idx = roulette(np.zeros(4), (40_000,), np.random.default_rng(1))
    assert idx.shape == (40_000,)
    np.testing.assert_allclose(np.bincount(idx, minlength=4) / idx.size, 0.25, atol=0.01)  # sd 0.002


@pytest.mark.parametrize("weights", [[1e-310, 2e-310], [0.0, 3e-310, 0.0, 5e-310]])
def test_roulette_stays_in_range_when_u_times_total_rounds_to_total(weights):
    # with a subnormal total, the largest uniform below 1 times the total rounds to the total itself
    p = np.array(weights)
    u = np.nextafter(1.0, 0.0)
    assert u * p.sum() == p.sum()
    idx = roulette(p, (2,), ScriptedRNG(("u", [u, 0.0])))
    assert np.all((0 <= idx) & (idx < p.size))
    assert idx[0] == p.size - 1 and p[idx[1]] > 0.0
