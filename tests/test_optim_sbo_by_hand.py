"""One SBO / IT2FSBO iteration worked out by hand against Eqs. 30-32 and steps 5-6 (issue 17).

A scripted generator hands ``SBOSearch`` chosen uniforms and normals (in the order ``propose`` documents:
the Eq. 30 draw, then per iteration the roulette's uniforms, the mutation's uniforms, the normals), so every
target, step size, mutation and merge below is arithmetic on a 4-bird, 2-D population that a reader can check
on paper. The numbers are chosen so that the usual slips change them: ``alpha / (1 - P_j)`` for Eq. 32's
``alpha / (1 + P_j)``, a roulette on ``1 - P``, the mutation added before the update, the merge keeping the
child on a tie, the elite not being the best bird.
"""

import numpy as np
import pytest

from fdd_ftc.optim.it2fs import IntervalType2FLS
from fdd_ftc.optim.sbo import SBOSearch, SBOSettings, run_sbo
from scripted_rng import ScriptedRNG


LOWER, UPPER = np.array([-4.0, -4.0]), np.array([4.0, 4.0])
# Eq. 30: x = lower + U (upper - lower); these U give the birds A=(1,1), B=(0,0), C=(2,-1), D=(-2,3)
U0 = [[0.625, 0.625], [0.5, 0.5], [0.75, 0.375], [0.25, 0.875]]
COST0 = [1.0, 0.0, 3.0, 3.0]  # f(A), f(B), f(C), f(D): sorted (stable) B, A, C, D
# Eq. 31: fit = 1/(1+f) = (1, 1/2, 1/4, 1/4), P = fit / 2 = (1/2, 1/4, 1/8, 1/8); cumulative (1/2, 3/4, 7/8, 1)
U_ROULETTE = [[0.1, 0.6], [0.8, 0.9], [0.3, 0.7], [0.76, 0.2]]  # targets j: [[0, 1], [2, 3], [0, 1], [2, 0]]
U_MUTATE = [[0.9, 0.9], [0.9, 0.1], [0.9, 0.2], [0.3, 0.9]]  # p_m = 0.5: coordinates (1,1), (2,1), (3,0) mutate
NORMALS = [[7.0, 7.0], [7.0, 0.5], [7.0, -1.0], [2.0, 7.0]]  # sigma = 0.25 * 8 = 2: noise +1, -2, +4 (7: unused)


def first_iteration(mutation, *, alpha=0.9, fls=None, extra=()):
    rng = ScriptedRNG(("u", U0), ("u", U_ROULETTE), ("u", U_MUTATE), ("n", NORMALS), *extra)
    settings = SBOSettings(alpha=alpha, p_mutation=0.5, sigma_frac=0.25, mutation=mutation, fls=fls)
    search = SBOSearch(LOWER, UPPER, pop_size=4, rng=rng, settings=settings)
    initial = search.ask()
    np.testing.assert_array_equal(initial, [[1, 1], [0, 0], [2, -1], [-2, 3]])  # Eq. 30
    search.tell(np.array(COST0))
    np.testing.assert_array_equal(search.pop, [[0, 0], [1, 1], [2, -1], [-2, 3]])  # sorted, elite first
    return search, rng


def test_eq31_probabilities_targets_and_eq32_step():
    search, _ = first_iteration("additive")
    child = search.ask()
    p = search.last
    np.testing.assert_allclose(p.prob, [0.5, 0.25, 0.125, 0.125], rtol=1e-15)  # Eq. 31
    np.testing.assert_array_equal(p.elite, [0.0, 0.0])  # step 3: the best bird
    np.testing.assert_array_equal(p.target, [[0, 1], [2, 3], [0, 1], [2, 0]])  # roulette on P (not 1 - P)
    # Eq. 32: lambda = alpha / (1 + P_j) = 0.9/1.5, 0.9/1.25, 0.9/1.125 = 0.6, 0.72, 0.8
    np.testing.assert_allclose(p.lam, [[0.6, 0.72], [0.8, 0.8], [0.6, 0.72], [0.8, 0.6]], rtol=1e-15)
    # Eq. 32: x_ik + lambda ((x_jk + x_elite,k) / 2 - x_ik), e.g. bird 2: 2 + 0.6 ((0 + 0)/2 - 2) = 0.8,
    # -1 + 0.72 ((1 + 0)/2 + 1) = 0.08; bird 3: -2 + 0.8 ((2 + 0)/2 + 2) = 0.4, 3 + 0.6 ((0 + 0)/2 - 3) = 1.2
    np.testing.assert_allclose(p.moved, [[0.0, 0.36], [1.0, 1.4], [0.8, 0.08], [0.4, 1.2]], rtol=1e-14)
    np.testing.assert_array_equal(p.mutate, [[False, False], [False, True], [False, True], [True, False]])
    np.testing.assert_array_equal(child, p.child)


@pytest.mark.parametrize(
    ("mutation", "expected"),
    [
        # additive (D28 default): the updated coordinate plus the noise: 1.4 + 1, 0.08 - 2, 0.4 + 4 -> clipped to 4
        ("additive", [[0.0, 0.36], [1.0, 2.4], [0.8, -1.92], [4.0, 1.2]]),
        # replace (Moosavi & Bardsiri, mealpy): the old coordinate plus the noise: 1 + 1, -1 - 2, -2 + 4
        ("replace", [[0.0, 0.36], [1.0, 2.0], [0.8, -3.0], [2.0, 1.2]]),
    ],
)
def test_step5_mutation_and_clip(mutation, expected):
    search, rng = first_iteration(mutation)
    np.testing.assert_allclose(search.ask(), expected, rtol=1e-14, atol=1e-15)
    assert not rng.draws  # exactly the documented draws, no more


def test_step6_merge_keeps_the_best_n_old_first_on_ties():
    search, _ = first_iteration("additive")
    child = search.ask()
    # children's costs: child 0 ties bird A (cost 1); the others are worse than every old bird
    search.tell(np.array([1.0, 5.0, 5.0, 5.0]))
    np.testing.assert_allclose(search.pop, [[0, 0], [1, 1], child[0], [2, -1]])  # B, A, child of B, C
    np.testing.assert_array_equal(search.cost, [0.0, 1.0, 1.0, 3.0])
    np.testing.assert_array_equal(search.change, [0.0, 0.0, 1.0, 0.0])  # D17 In2: f(child) - f(parent) = 1 - 0
    assert search.iteration == 1 and search.nfev == 8


def test_step6_a_better_child_takes_the_elite_place():
    search, _ = first_iteration("additive")
    child = search.ask()
    search.tell(np.array([4.0, 4.0, -1.0, 4.0]))  # child of C beats everything
    np.testing.assert_allclose(search.pop, [child[2], [0, 0], [1, 1], [2, -1]])
    np.testing.assert_array_equal(search.change, [-4.0, 0.0, 0.0, 0.0])  # -1 - f(C) = -1 - 3


def test_it2fsbo_alpha_per_bird_from_the_d17_inputs():
    # second iteration of IT2FSBO after the merge above: costs (0, 1, 1, 3), changes (0, 0, 1, 0)
    fls = IntervalType2FLS()
    u_r2 = [[0.1, 0.5], [0.6, 0.95], [0.05, 0.7], [0.9, 0.3]]
    extra = (("u", u_r2), ("u", np.ones((4, 2))), ("n", np.zeros((4, 2))))  # no mutation in iteration 2
    search, rng = first_iteration("additive", fls=fls, extra=extra)
    first = search.last
    search.ask()
    # at the first iteration In1 = |f - f_elite| / max = (0, 1/3, 1, 1), In2 = 0 (no previous iteration, D17)
    np.testing.assert_allclose(search.last.alpha, fls(np.array([0, 1 / 3, 1, 1]), np.zeros(4)), rtol=1e-15)
    assert first is None
    search.tell(np.array([1.0, 5.0, 5.0, 5.0]))
    pop = search.pop.copy()
    child = search.ask()
    p = search.last
    assert not rng.draws
    # In1 = (0, 1, 1, 3) / 3, In2 = |(0, 0, 1, 0)| / 1; Eq. 36 alpha per bird
    alpha = fls(np.array([0.0, 1 / 3, 1 / 3, 1.0]), np.array([0.0, 0.0, 1.0, 0.0]))
    np.testing.assert_allclose(p.alpha, alpha, rtol=1e-15)
    assert len(set(np.round(alpha, 12))) > 1  # the birds do get different step sizes
    # Eq. 31: fit (1, 1/2, 1/2, 1/4), sum 9/4: P = (4/9, 2/9, 2/9, 1/9), cumulative (4/9, 6/9, 8/9, 1)
    P = np.array([4, 2, 2, 1]) / 9
    np.testing.assert_allclose(p.prob, P, rtol=1e-15)
    target = np.array([[0, 1], [1, 3], [0, 2], [3, 0]])
    np.testing.assert_array_equal(p.target, target)
    # Eq. 32, coordinate by coordinate
    expected = np.empty((4, 2))
    for i in range(4):
        for k in range(2):
            lam = alpha[i] / (1.0 + P[target[i, k]])
            expected[i, k] = pop[i, k] + lam * ((pop[target[i, k], k] + pop[0, k]) / 2 - pop[i, k])
    np.testing.assert_allclose(child, expected, rtol=1e-13, atol=1e-15)


def test_roulette_as_run_sbo_draws_it():
    # the targets that run_sbo's iterations actually use follow P: birds with higher P are drawn more often,
    # in proportion (a roulette on 1 - P, or on the costs, fails this)
    rng = np.random.default_rng(0)
    d = 4000
    search = SBOSearch(np.full(d, -1.0), np.full(d, 1.0), pop_size=5, rng=rng)
    checks = []

    def objective(X):  # costs spread so that P differs strongly between birds
        return np.sum(X**2, axis=1) * np.array([0.0, 0.002, 0.01, 0.05, 0.2])[: len(X)]

    def observer(k, pop, cost):
        p = search.last
        if p is None:
            return
        freq = np.bincount(p.target.ravel(), minlength=5) / p.target.size
        checks.append((p.prob, freq))

    run_sbo(objective, search, budget=5 * 6, observer=observer)
    assert len(checks) == 5
    assert max(np.ptp(prob) for prob, _ in checks) > 0.1  # the P do differ
    for prob, freq in checks:
        np.testing.assert_allclose(freq, prob, atol=0.015)  # 20000 draws per iteration: sd < 0.004
        for a in range(5):  # higher P (by a clear margin), more often
            for b in range(5):
                if prob[a] > prob[b] + 0.05:
                    assert freq[a] > freq[b]
