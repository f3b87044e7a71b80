"""Baselines of Table 3 and contenders from maintained libraries (D20, D27): which library runs which method.

* GA and PSO: mealpy 3 (default, ``GA.BaseGA`` / ``PSO.OriginalPSO``, ``solve(mode="single")``) or pymoo 0.6
  (``GA`` / ``PSO`` with vectorised evaluation, the library's documented defaults);
* DE: ``scipy.optimize.differential_evolution`` (vectorised);
* SBO also from mealpy (``SBO.OriginalSBO``), the original algorithm as a reference: in mealpy 3.0's default
  ``mode="single"`` it does not move (it writes the new position's cost onto the old agent and keeps the old
  position, ``SBO.py`` ``OriginalSBO.evolve``), so it runs in ``mode="swarm"``, where the new positions
  replace the population (D27: a baseline that does not optimise is a defect, not a reading);

Each runner receives the budget counter as its objective and simply runs the library until the counter
refuses (``BudgetExhausted``) or the library stops by itself; ``minimize`` reads the result from the counter,
never from the library's own bookkeeping. Each runner tells ``final`` how to read the library's current
population, which ``minimize`` reports even when the run was interrupted.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from fdd_ftc.errors import ConfigError
from fdd_ftc.optim.budget import BudgetedObjective

__all__ = [
    "BASELINE_DEFAULTS",
    "LIBRARIES",
    "FinalPopulation",
    "Implementation",
    "implementation",
    "library_of",
    "run_de",
    "run_mealpy",
    "run_pymoo",
]

#: Library defaults made explicit (the paper gives no settings for its baselines): the default library of each.
BASELINE_DEFAULTS: dict[str, dict[str, object]] = {
    # mealpy 3 GA.BaseGA defaults: tournament selection, uniform crossover, flip mutation.
    "ga": {"pc": 0.95, "pm": 0.025},
    # mealpy 3 PSO.OriginalPSO defaults.
    "pso": {"c1": 2.05, "c2": 2.05, "w": 0.4},
    # scipy defaults, except tol = 0: DE is not allowed to stop on its own convergence test before the budget.
    "de": {"strategy": "best1bin", "mutation": (0.5, 1.0), "recombination": 0.7, "tol": 0.0, "atol": 0.0},
}

#: Libraries that implement each method; the first is the default (``library=None``).
LIBRARIES: dict[str, tuple[str, ...]] = {
    "sbo": ("fdd_ftc", "mealpy"),
    "it2fsbo": ("fdd_ftc",),
    "ga": ("mealpy", "pymoo"),
    "pso": ("mealpy", "pymoo"),
    "de": ("scipy",),
}

# mealpy: (module, class, solve mode). SBO in "swarm": see the module docstring.
_MEALPY = {"ga": ("GA", "BaseGA", "single"), "pso": ("PSO", "OriginalPSO", "single"), "sbo": ("SBO", "OriginalSBO", "swarm")}
# mealpy OriginalSBO's settings, the paper's (alpha 0.94, p_m 0.05, z = psw 0.02; SPEC section 4).
_MEALPY_SBO = {"alpha": 0.94, "p_m": 0.05, "psw": 0.02}
_MEALPY_MAX_EPOCH = 100_000  # mealpy's validator rejects more


@dataclass(frozen=True)
class Implementation:
    """What runs a method: library, version, class or function, how it is called, and its settings."""

    method: str
    library: str
    version: str
    name: str
    mode: str
    settings: dict = field(default_factory=dict)

    def __str__(self) -> str:
        settings = f" {self.settings}" if self.settings else ""
        return f"{self.library} {self.version} {self.name} ({self.mode}){settings}"


def implementation(method: str, library: str | None = None) -> Implementation:
    """The :class:`Implementation` of ``method`` in ``library`` (default: the method's first library)."""
    if method not in LIBRARIES:
        raise ConfigError("method", method, f"one of {', '.join(LIBRARIES)}")
    lib = LIBRARIES[method][0] if library is None else library
    if lib not in LIBRARIES[method]:  # before the branches below, which read the library alone (scipy: DE)
        raise ConfigError("library", lib, f"for {method} one of {', '.join(LIBRARIES[method])}")
    if (method, lib) == ("sbo", "fdd_ftc"):
        return Implementation(method, lib, _own_version(), "fdd_ftc.optim.sbo.run_sbo", "SBO, Eqs. 30-32")
    if (method, lib) == ("it2fsbo", "fdd_ftc"):
        return Implementation(method, lib, _own_version(), "fdd_ftc.optim.sbo.run_sbo",
                              "SBO with the D18 interval type-2 fuzzy alpha, Eqs. 30-37")
    if lib == "mealpy":
        import mealpy

        module, cls, mode = _MEALPY[method]
        settings = _MEALPY_SBO if method == "sbo" else BASELINE_DEFAULTS[method]
        return Implementation(method, lib, str(mealpy.__version__), f"{module}.{cls}", f'solve(mode="{mode}")',
                              dict(settings))
    if lib == "pymoo":
        import pymoo

        cls = {"ga": "GA", "pso": "PSO"}[method]
        return Implementation(method, lib, str(pymoo.__version__), f"pymoo.algorithms.soo.nonconvex.{method}.{cls}",
                              "vectorised evaluation, library defaults")
    import scipy  # the one library left: scipy, for DE

    return Implementation(method, lib, str(scipy.__version__), "scipy.optimize.differential_evolution",
                          "vectorized=True, updating='deferred', population by init, polish=False",
                          dict(BASELINE_DEFAULTS["de"]))


def library_of(method: str, library: str | None = None) -> tuple[str, str]:
    """(library name, version) that implements ``method`` (see :func:`implementation` for class and mode)."""
    impl = implementation(method, library)
    return impl.library, impl.version


def _own_version() -> str:
    import fdd_ftc  # here, not at the top: fdd_ftc.__version__ is set after the package's own imports

    return str(fdd_ftc.__version__)


class FinalPopulation:
    """Set by a runner to a function returning the library's current ``(population, costs)``."""

    def __init__(self):
        self.read: Callable[[], tuple[np.ndarray | None, np.ndarray | None]] | None = None

    def get(self) -> tuple[np.ndarray | None, np.ndarray | None]:
        pop, cost = (None, None) if self.read is None else self.read()
        if pop is None:
            return None, None
        return np.array(pop, dtype=float), np.array(cost, dtype=float)


def fill_population(x0: np.ndarray | None, lower, upper, pop_size: int, rng: np.random.Generator):
    """``x0``'s rows followed by uniform points in the box: a whole starting population, or None without x0."""
    if x0 is None:
        return None
    start = lower + rng.random((pop_size, lower.size)) * (upper - lower)
    start[: x0.shape[0]] = x0
    return start


def run_mealpy(
    method: str,
    objective: BudgetedObjective,
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    budget: int,
    pop_size: int,
    seed: int,
    options: dict,
    final: FinalPopulation,
    x0: np.ndarray | None = None,
) -> None:
    """GA (``GA.BaseGA``), PSO (``PSO.OriginalPSO``) or SBO (``SBO.OriginalSBO``) from mealpy, per candidate.

    With ``x0`` mealpy needs a whole starting population: ``x0``'s rows, then uniform points drawn from
    ``default_rng(seed)``.
    """
    import mealpy
    from mealpy import FloatVar

    module, cls_name, mode = _MEALPY[method]
    cls = getattr(getattr(mealpy, module), cls_name)
    defaults = _MEALPY_SBO if method == "sbo" else BASELINE_DEFAULTS[method]
    # More epochs than the budget can pay for: the counter, not mealpy, ends the run.
    epochs = min(_MEALPY_MAX_EPOCH, math.ceil(budget / pop_size) + 2)
    model = cls(epoch=epochs, pop_size=pop_size, **{**defaults, **options})
    final.read = lambda: _mealpy_population(model)
    problem = {
        "bounds": FloatVar(lb=lower.tolist(), ub=upper.tolist()),
        "obj_func": objective.one,
        "minmax": "min",
        "log_to": None,  # mealpy logs every epoch otherwise
    }
    start = fill_population(x0, lower, upper, pop_size, np.random.default_rng(seed))
    model.solve(problem, mode=mode, seed=seed, starting_solutions=start)


def _mealpy_population(model):
    pop = getattr(model, "pop", None)
    if not pop or any(a.target is None for a in pop):
        return None, None
    return [a.solution for a in pop], [a.target.fitness for a in pop]


def run_pymoo(
    method: str,
    objective: BudgetedObjective,
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    budget: int,
    pop_size: int,
    seed: int,
    final: FinalPopulation,
    x0: np.ndarray | None = None,
) -> None:
    """GA or PSO from pymoo 0.6, the library's defaults, the whole population evaluated in one call.

    Terminates on ``("n_eval", budget)``; a last generation larger than what is left is truncated by the
    counter (its extra members cost +inf). With ``x0`` the starting population is ``x0``'s rows, then uniform
    points drawn from ``default_rng(seed)``.
    """
    from pymoo.core.problem import Problem
    from pymoo.optimize import minimize as pymoo_minimize

    if method == "ga":
        from pymoo.algorithms.soo.nonconvex.ga import GA as Algorithm
    else:
        from pymoo.algorithms.soo.nonconvex.pso import PSO as Algorithm

    class Budgeted(Problem):
        def __init__(self):
            super().__init__(n_var=lower.size, n_obj=1, xl=lower, xu=upper)

        def _evaluate(self, x, out, *args, **kwargs):
            out["F"] = objective(x)

    start = fill_population(x0, lower, upper, pop_size, np.random.default_rng(seed))
    algorithm = Algorithm(pop_size=pop_size) if start is None else Algorithm(pop_size=pop_size, sampling=start)
    final.read = lambda: _pymoo_population(algorithm)
    pymoo_minimize(Budgeted(), algorithm, termination=("n_eval", budget), seed=seed, verbose=False,
                   copy_algorithm=False)


def _pymoo_population(algorithm):
    pop = getattr(algorithm, "pop", None)
    if pop is None or len(pop) == 0 or pop.get("F") is None or pop.get("F").size == 0:
        return None, None
    return pop.get("X"), pop.get("F")[:, 0]


def run_de(
    objective: Callable[[np.ndarray], np.ndarray],
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    budget: int,
    pop_size: int,
    rng: np.random.Generator,
    options: dict,
    final: FinalPopulation,
    x0: np.ndarray | None = None,
) -> None:
    """DE from ``scipy.optimize.differential_evolution``, vectorised, with exactly ``pop_size`` members.

    The population size is set through ``init`` (uniform in the box, like Eq. 30; its first rows replaced by
    ``x0``) rather than ``popsize``, which scipy multiplies by the dimension. scipy evaluates ``pop_size``
    points per generation, so ``maxiter = ceil((budget - pop_size) / pop_size)`` uses the whole budget (the
    counter truncates the last generation if needed); ``polish=False`` because polishing would spend
    evaluations outside the budget. scipy's own callback keeps the population of the last generation.
    """
    from scipy.optimize import differential_evolution

    init = lower + rng.random((pop_size, lower.size)) * (upper - lower)
    if x0 is not None:
        init[: x0.shape[0]] = x0
    state = {}
    final.read = lambda: (state.get("population"), state.get("energies"))

    def keep(intermediate_result):
        state["population"] = intermediate_result.population
        state["energies"] = intermediate_result.population_energies

    keep(differential_evolution(
        lambda x: objective(np.asarray(x).T),  # vectorized=True passes x as (d, S)
        bounds=list(zip(lower.tolist(), upper.tolist())),
        maxiter=max(1, math.ceil((budget - pop_size) / pop_size)),
        init=init,
        polish=False,
        vectorized=True,
        updating="deferred",
        rng=rng,
        callback=keep,
        **{**BASELINE_DEFAULTS["de"], **options},
    ))
