"""Steps 2-5 of one SBO / IT2FSBO iteration (``propose``) at the cases the by-hand iteration does not reach.

tests/test_optim_sbo_by_hand.py works one iteration out with the elite at the origin, fitnesses summing to 2 and
only the upper bound clipping. Here, with scripted draws again (tests/scripted_rng.py): an elite away from the
origin (Eq. 32's ``(x_j + x_elite) / 2``), fitnesses summing to less than 1 and an infinite cost (Eq. 31), the
lower bound clipping (step 5), ``p_mutation = 0`` with a uniform draw of exactly 0, the degenerate population
where every cost is infinite, and IT2FSBO's In1 when the elite's cost is not 0 (D17).
"""

import numpy as np

from fdd_ftc.optim.it2fs import IntervalType2FLS
from fdd_ftc.optim.sbo import SBOSettings, propose
from scripted_rng import ScriptedRNG

LOWER, UPPER = np.array([-3.0, -3.0]), np.array([3.0, 3.0])
# sorted population, elite (2, -2) first; the last bird's cost is infinite (fitness 0)
POP = np.array([[2.0, -2.0], [-1.0, 3.0], [0.0, 1.0]])
COST = np.array([1.0, 3.0, np.inf])
# Eq. 31: fit = (1/2, 1/4, 0), sum 3/4 < 1; P = (2/3, 1/3, 0); cumulative (2/3, 1, 1): the third bird is never a target
P = np.array([2.0, 1.0, 0.0]) / 3.0
U_ROULETTE = [[0.5, 0.9], [0.7, 0.1], [0.999, 0.6]]  # targets [[0, 1], [1, 0], [1, 0]]
TARGET = [[0, 1], [1, 0], [1, 0]]


def eq32(pop, prob, alpha, target):
    """Eq. 32 coordinate by coordinate: x_ik + alpha_i / (1 + P_j) ((x_jk + x_elite,k) / 2 - x_ik)."""
    out = np.empty((len(target), pop.shape[1]))
    for i, row in enumerate(target):
        for k, j in enumerate(row):
            out[i, k] = pop[i, k] + alpha[i] / (1.0 + prob[j]) * ((pop[j, k] + pop[0, k]) / 2.0 - pop[i, k])
    return out


def test_eq31_32_with_an_elite_off_the_origin_and_fitness_summing_below_one():
    settings = SBOSettings(alpha=0.9, p_mutation=0.5, sigma_frac=0.5)  # sigma = 0.5 * 6 = 3 per coordinate
    u_mutate = [[0.9, 0.9], [0.9, 0.9], [0.1, 0.9]]  # only bird 2's first coordinate mutates
    normals = [[5.0, 5.0], [5.0, 5.0], [-2.0, 5.0]]  # noise -6: 0 + ... - 6 is below the lower bound -3
    rng = ScriptedRNG(("u", U_ROULETTE), ("u", u_mutate), ("n", normals))
    p = propose(POP, COST, np.zeros(3), 3, lower=LOWER, upper=UPPER, sigma=np.array([3.0, 3.0]),
                settings=settings, rng=rng)
    assert not rng.draws
    np.testing.assert_allclose(p.prob, P, rtol=1e-15)  # fit / sum fit, although the sum is below 1
    np.testing.assert_array_equal(p.elite, [2.0, -2.0])
    np.testing.assert_array_equal(p.target, TARGET)  # the infinite-cost bird is never drawn
    moved = eq32(POP, P, np.full(3, 0.9), TARGET)
    # by hand, bird 0: coordinate 0 aims at (2 + 2) / 2 = 2, where it already is: stays 2; coordinate 1 aims at
    # (3 - 2) / 2 = 0.5: -2 + 0.9 / (4/3) (0.5 + 2) = -0.3125
    np.testing.assert_allclose(moved[0], [2.0, -0.3125], rtol=1e-15)
    np.testing.assert_allclose(p.moved, moved, rtol=1e-14)
    # step 5: bird 2's first coordinate gets the noise -6 and is clipped to the lower bound; all else as moved
    expected = moved.copy()
    expected[2, 0] = -3.0
    assert moved[2, 0] - 6.0 < -3.0
    np.testing.assert_allclose(p.child, expected, rtol=1e-14)


def test_p_mutation_zero_never_mutates_even_on_a_zero_draw():
    # Generator.random draws from [0, 1): "mutate with probability p_m" is u < p_m, so p_m = 0 never mutates
    settings = SBOSettings(alpha=0.9, p_mutation=0.0, sigma_frac=0.5)
    rng = ScriptedRNG(("u", U_ROULETTE), ("u", np.zeros((3, 2))), ("n", np.full((3, 2), 1.0)))
    p = propose(POP, COST, np.zeros(3), 3, lower=LOWER, upper=UPPER, sigma=np.array([3.0, 3.0]),
                settings=settings, rng=rng)
    assert not p.mutate.any()
    np.testing.assert_array_equal(p.child, p.moved)


def test_every_cost_infinite_gives_a_uniform_roulette_and_finite_children():
    # Eq. 31's P = fit / sum fit is 0 / 0 here: the module docstring's decision is a uniform roulette
    pop = np.array([[1.0, 1.0], [-1.0, 2.0], [0.5, -2.0], [2.0, 0.0]])
    p = propose(pop, np.full(4, np.inf), np.zeros(4), 4, lower=LOWER, upper=UPPER, sigma=np.array([0.1, 0.1]),
                settings=SBOSettings(), rng=np.random.default_rng(0))
    np.testing.assert_array_equal(p.prob, np.full(4, 0.25))
    assert np.all(np.isfinite(p.child))
    np.testing.assert_allclose(p.lam, 0.94 / 1.25, rtol=1e-15)  # alpha / (1 + 1/4) for every target


def test_it2fsbo_in1_is_the_distance_to_the_elite_cost_when_that_is_not_zero():
    # D17: In1_i = |f_i - f_elite| / max, In2_i = |change_i| / max; the elite's cost is 2 here, not 0
    fls = IntervalType2FLS()
    pop = np.array([[0.0, 0.0], [1.0, 1.0], [-1.0, 2.0], [2.0, -2.0]])
    cost = np.array([2.0, 3.0, 5.0, 8.0])
    change = np.array([0.0, -1.0, 0.5, 0.0])
    p = propose(pop, cost, change, 4, lower=LOWER, upper=UPPER, sigma=np.zeros(2),
                settings=SBOSettings(fls=fls), rng=np.random.default_rng(1))
    in1 = np.array([0.0, 1.0, 3.0, 6.0]) / 6.0
    in2 = np.array([0.0, 1.0, 0.5, 0.0])
    np.testing.assert_allclose(p.alpha, fls(in1, in2), rtol=1e-15)
    np.testing.assert_allclose(p.moved, eq32(pop, p.prob, p.alpha, p.target), rtol=1e-14)
