"""Satin bowerbird optimiser, SBO (Eqs. 30-32; Moosavi & Bardsiri 2017), and IT2FSBO (SBO + Eqs. 33-37).

One iteration is two functions: :func:`propose` (steps 2-5: Eq. 31 probabilities, the elite, the Eq. 32
update with roulette targets, the mutation, the clip) and :func:`merge` (step 6). :class:`SBOSearch` holds
the state of one run and drives them through ``ask()`` / ``tell(costs)``; :func:`run_sbo` is the loop
``ask -> objective -> tell`` on it, and :func:`fdd_ftc.optim.ask_tell` hands the same object to a caller
whose objective is not a Python function. There is no other copy of the algorithm.

Population-vectorised: one iteration is a handful of array operations on the ``(N, d)`` population; there is
no Python loop over birds or dimensions.

Decisions where SPEC section 4 is silent:

* The population is kept sorted by cost (best first), so the elite (step 3) is row 0. Sorting is stable and the
  elitist merge (step 6) lists the old birds before the new ones, so ties keep the older bird.
* Roulette selection (Eq. 32) draws a target j independently per bird *and per coordinate*, as in Moosavi &
  Bardsiri's MATLAB code (and mealpy's ``OriginalSBO``): ``searchsorted`` of uniform draws on the cumulative P.
* Mutation (step 5, D28), option ``mutation``: ``"additive"`` (the default, this project's reading of the
  paper's text) adds ``N(0, sigma^2)`` to the coordinate *after* the Eq. 32 update; ``"replace"`` (the original
  algorithm: Moosavi & Bardsiri's MATLAB code and mealpy's ``OriginalSBO``) makes the mutated coordinate the
  bird's *old* coordinate plus ``sigma N(0, 1)``. Either way the bird is then clipped to the bounds. The same
  random numbers are drawn in both readings, so they differ only where a coordinate mutates.
* Budget (step 7): when fewer than N evaluations are left, only the best ``remaining`` birds produce a child in
  the last iteration, so the budget is used exactly.
* IT2FSBO inputs (Sec. II-C.1, D17): ``In1_i = |f_i - f_elite|`` and ``In2_i = |f_i^k - f_i^{k-1}|``, each divided by
  its population maximum. ``f_i^k - f_i^{k-1}`` follows the bird through the elitist merge: a child that entered
  the population carries ``f(child) - f(parent)`` (it is its parent's next position), a bird that survived
  unchanged carries 0 (its cost did not change). At the first iteration there is no previous one: In2 = 0.
* Infinite or NaN costs (NaN is turned into +inf) get fitness 0 in Eq. 31 and are never chosen as targets; if
  every cost is infinite the roulette is uniform.
* Initial population (Eq. 30) with ``x0``: the uniform draw is made for the whole population and its first
  rows are then replaced by the given points (as scipy's ``differential_evolution`` does with ``x0``), so the
  rest of the population is the same as without ``x0``.
"""

from __future__ import annotations

import numbers
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from fdd_ftc.errors import ConfigError
from fdd_ftc.optim.it2fs import IntervalType2FLS, normalised_magnitude

__all__ = [
    "MUTATIONS",
    "Proposal",
    "SBOSearch",
    "SBOSettings",
    "bowerbird_fitness",
    "merge",
    "propose",
    "roulette",
    "run_sbo",
]

MUTATIONS = ("additive", "replace")  # D28 readings of step 5


def bowerbird_fitness(f: np.ndarray) -> np.ndarray:
    """Eq. 31 fitness transform: ``1 / (1 + f)`` if ``f >= 0``, else ``1 + |f|`` (0 for an infinite cost)."""
    f = np.asarray(f, dtype=float)
    with np.errstate(divide="ignore", over="ignore"):
        fit = np.where(f >= 0.0, 1.0 / (1.0 + np.abs(f)), 1.0 + np.abs(f))
    return np.where(np.isfinite(f), fit, 0.0)


def roulette(p: np.ndarray, shape: tuple[int, ...], rng: np.random.Generator) -> np.ndarray:
    """Roulette-wheel indices drawn with probabilities ``p`` (any non-negative weights), array of ``shape``.

    One uniform draw ``u`` per index: the index is the first ``j`` with ``u * sum(p) < cumsum(p)[j]``.
    """
    cum = np.cumsum(p)
    if not cum[-1] > 0.0:
        return rng.integers(0, p.size, size=shape)
    idx = np.searchsorted(cum, rng.random(shape) * cum[-1], side="right")
    return np.minimum(idx, p.size - 1)  # guards the u * total == total round-off case


@dataclass(frozen=True)
class SBOSettings:
    """Settings of SBO / IT2FSBO, validated on construction.

    ``alpha`` is the greatest step size of basic SBO (Eq. 32; ignored when ``fls`` sets it per bird, IT2FSBO);
    ``p_mutation`` the per-coordinate mutation probability and ``sigma_frac`` the mutation's standard deviation
    as a fraction of the box width (step 5); ``mutation`` the D28 reading (module docstring).
    """

    alpha: float = 0.94
    p_mutation: float = 0.05
    sigma_frac: float = 0.02
    mutation: str = "additive"
    fls: IntervalType2FLS | None = None

    def __post_init__(self):
        rules = {
            "alpha": (lambda v: v > 0.0, "a finite value > 0"),
            "p_mutation": (lambda v: 0.0 <= v <= 1.0, "a probability in [0, 1]"),
            "sigma_frac": (lambda v: v >= 0.0, "a finite value >= 0"),
        }
        for name, (ok, rule) in rules.items():
            v = getattr(self, name)
            if not (isinstance(v, numbers.Real) and not isinstance(v, bool) and np.isfinite(v) and ok(v)):
                raise ConfigError(name, v, rule)
        if self.mutation not in MUTATIONS:
            raise ConfigError("mutation", self.mutation, f"one of {', '.join(MUTATIONS)} (D28)")
        if self.fls is not None and not isinstance(self.fls, IntervalType2FLS):
            raise ConfigError("fls", self.fls, "an IntervalType2FLS")


@dataclass(frozen=True)
class Proposal:
    """One iteration's proposal (steps 2-5) for the first ``m`` birds of the sorted population.

    ``prob`` (N,) Eq. 31 probabilities; ``alpha`` (N,) step size per bird; ``elite`` (d,) the best bird
    (step 3); ``target`` (m, d) the roulette's j per bird and coordinate; ``lam`` (m, d) Eq. 32's
    ``alpha_i / (1 + P_j)``; ``moved`` (m, d) the Eq. 32 positions; ``mutate`` (m, d) the coordinates that
    mutate (step 5); ``child`` (m, d) the positions to evaluate (mutated and clipped).
    """

    prob: np.ndarray
    alpha: np.ndarray
    elite: np.ndarray
    target: np.ndarray
    lam: np.ndarray
    moved: np.ndarray
    mutate: np.ndarray
    child: np.ndarray


def propose(
    pop: np.ndarray,
    cost: np.ndarray,
    change: np.ndarray,
    m: int,
    *,
    lower: np.ndarray,
    upper: np.ndarray,
    sigma: np.ndarray,
    settings: SBOSettings,
    rng: np.random.Generator,
) -> Proposal:
    """Steps 2-5 of one SBO / IT2FSBO iteration on the population ``pop`` (N, d) sorted by ``cost`` (best first).

    ``change`` (N,) is each bird's last cost change (IT2FSBO's In2, D17); ``m <= N`` birds (the best) get a
    child; ``sigma`` (d,) is the mutation's standard deviation per coordinate. Random draws, in this order:
    the roulette's uniforms (m, d), the mutation's uniforms (m, d), the mutation's normals (m, d).
    """
    n, d = pop.shape
    fit = bowerbird_fitness(cost)  # Eq. 31
    total = fit.sum()
    prob = fit / total if total > 0.0 else np.full(n, 1.0 / n)  # Eq. 31: P_i = fit_i / sum fit
    elite = pop[0]  # step 3: the best bird (population sorted)
    if settings.fls is not None:  # Eqs. 33-37 with D17 inputs: per-bird alpha
        alpha = settings.fls(normalised_magnitude(cost - cost[0]), normalised_magnitude(change))
    else:
        alpha = np.full(n, settings.alpha)  # SBO: one alpha for every bird

    parents = pop[:m]
    target = roulette(prob, (m, d), rng)  # Eq. 32: j by roulette wheel, per bird and coordinate
    lam = alpha[:m, None] / (1.0 + prob[target])  # Eq. 32: lambda_j = alpha / (1 + P_j)
    moved = parents + lam * (0.5 * (pop[target, np.arange(d)] + elite) - parents)  # Eq. 32
    mutate = rng.random((m, d)) < settings.p_mutation  # step 5: each coordinate with probability p_m
    noise = sigma * rng.standard_normal((m, d))  # step 5: sigma N(0, 1) per coordinate
    base = moved if settings.mutation == "additive" else parents  # D28: after the update, or the old position
    child = np.where(mutate, base + noise, moved)
    child = np.clip(child, lower, upper)
    return Proposal(prob, alpha, elite, target, lam, moved, mutate, child)


def merge(
    pop: np.ndarray, cost: np.ndarray, child: np.ndarray, child_cost: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Step 6: the best N of the old birds and their children, sorted (old first, so ties keep the older bird).

    ``child[i]`` is the child of ``pop[i]``. Returns the new population, its costs and each bird's cost change
    (``f(child) - f(parent)`` for a child that entered, 0 for a bird that stayed; D17's In2).
    """
    n, m = cost.size, child_cost.size
    merged_cost = np.concatenate([cost, child_cost])
    with np.errstate(invalid="ignore"):
        merged_change = np.concatenate([np.zeros(n), child_cost - cost[:m]])
    keep = np.argsort(merged_cost, kind="stable")[:n]
    return np.concatenate([pop, child])[keep], merged_cost[keep], merged_change[keep]


class SBOSearch:
    """State of one SBO / IT2FSBO run, advanced by ``ask()`` and ``tell(costs)``.

    The first ``ask()`` returns the initial population (Eq. 30, drawn from ``rng`` on construction, its first
    rows replaced by ``x0`` if given); every later one the children of one iteration (:func:`propose`), at
    most ``limit`` of them. ``tell(costs)`` takes the costs of the rows the last ``ask()`` returned (NaN counts
    as +inf) and sorts the initial population or merges the children (:func:`merge`). A second ``ask()``
    before ``tell`` returns the same pending rows. ``pop`` and ``cost`` are the current population, best first.
    """

    def __init__(
        self,
        lower: np.ndarray,
        upper: np.ndarray,
        *,
        pop_size: int,
        rng: np.random.Generator,
        settings: SBOSettings | None = None,
        x0: np.ndarray | None = None,
    ):
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self.settings = SBOSettings() if settings is None else settings
        self.rng = rng
        self.pop_size = int(pop_size)
        span = self.upper - self.lower
        self.sigma = self.settings.sigma_frac * span  # step 5: sigma = 0.02 (Bmax - Bmin), per coordinate
        initial = self.lower + rng.random((self.pop_size, self.lower.size)) * span  # Eq. 30
        if x0 is not None:
            x0 = np.atleast_2d(np.asarray(x0, dtype=float))
            initial[: x0.shape[0]] = x0
        self._pending: np.ndarray | None = initial
        self.pop: np.ndarray | None = None  # sorted population, once the initial one is told
        self.cost: np.ndarray | None = None
        self.change = np.zeros(self.pop_size)  # f_i^k - f_i^{k-1} per bird; In2 = 0 at the first iteration
        self.iteration = 0  # iterations merged (0 until the first children are told)
        self.nfev = 0  # rows told
        self.last: Proposal | None = None  # the last iteration's proposal (for tests and diagnostics)

    @property
    def initialised(self) -> bool:
        return self.pop is not None

    def ask(self, limit: int | None = None) -> np.ndarray:
        """The rows to evaluate next (a copy), at most ``limit`` children (step 7)."""
        if self._pending is None:
            m = self.pop_size if limit is None else min(self.pop_size, int(limit))
            if m < 1:
                raise ConfigError("limit", limit, "at least 1 evaluation")
            self.last = propose(self.pop, self.cost, self.change, m, lower=self.lower, upper=self.upper,
                                sigma=self.sigma, settings=self.settings, rng=self.rng)
            self._pending = self.last.child
        return self._pending.copy()

    def tell(self, costs: np.ndarray) -> None:
        """Costs of the rows of the last ``ask()``, shape ``(rows,)``; NaN counts as +inf."""
        if self._pending is None:
            raise ConfigError("tell", "no pending rows", "call ask() first")
        costs = np.asarray(costs, dtype=float)
        if costs.shape != (self._pending.shape[0],):
            raise ConfigError("costs", costs.shape, f"one cost per asked row, shape ({self._pending.shape[0]},)")
        costs = np.where(np.isnan(costs), np.inf, costs)
        rows, self._pending = self._pending, None
        self.nfev += rows.shape[0]
        if self.pop is None:
            order = np.argsort(costs, kind="stable")
            self.pop, self.cost = rows[order], costs[order]
        else:
            self.pop, self.cost, self.change = merge(self.pop, self.cost, rows, costs)
            self.iteration += 1


def run_sbo(
    objective: Callable[[np.ndarray], np.ndarray],
    search: SBOSearch,
    *,
    budget: int,
    observer: Callable[[int, np.ndarray, np.ndarray], object] | None = None,
) -> SBOSearch:
    """Minimise ``objective`` (population -> costs) with ``search`` until ``budget`` rows are evaluated.

    Spends exactly ``budget`` evaluations (``budget >= pop_size``; the caller's counter records the best
    point) and returns ``search`` (``search.iteration`` iterations). ``observer(k, pop, cost)``, if given, sees
    the sorted population after the initial evaluation (k = 0) and after every merge (read-only; for tests
    and diagnostics).
    """
    while search.nfev < budget:
        X = search.ask(budget - search.nfev)  # step 7: never plan more evaluations than the budget allows
        search.tell(objective(X))
        if observer is not None:
            observer(search.iteration, search.pop, search.cost)
    return search
