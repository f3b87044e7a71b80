"""One scipy-style entry point for every optimiser of the project (names per SPEC section 6).

Conventions follow ``scipy.optimize`` (issue 12): ``seed`` an int or a ``numpy.random.Generator``, ``bounds``
a ``scipy.optimize.Bounds`` or ``(lower, upper)`` pairs, ``x0`` a point or an initial population,
``callback(intermediate_result)`` that stops the run by raising ``StopIteration`` (or returning True), a
scalar objective with ``vectorized=False`` for every method, and a result that is a
``scipy.optimize.OptimizeResult`` with ``status``, ``success``, ``population`` and ``population_energies``.
"""

from __future__ import annotations

import numbers
from collections.abc import Callable, Sequence

import numpy as np
import scipy.optimize

from fdd_ftc.errors import ConfigError
from fdd_ftc.optim.baselines import (
    BASELINE_DEFAULTS,
    LIBRARIES,
    FinalPopulation,
    Implementation,
    implementation,
    run_de,
    run_mealpy,
    run_pymoo,
)
from fdd_ftc.optim.budget import BudgetedObjective, BudgetExhausted, EvaluationLog, StopRequested, UserCodeError
from fdd_ftc.optim.it2fs import IntervalType2FLS
from fdd_ftc.optim.result import STATUS, History, OptimizeResult
from fdd_ftc.optim.sbo import SBOSearch, SBOSettings, run_sbo

__all__ = ["METHODS", "minimize"]

#: The paper's methods (Table 3), in its order.
METHODS = ("sbo", "it2fsbo", "ga", "pso", "de")

_SBO_OPTIONS = frozenset({"p_mutation", "sigma_frac", "mutation"})
#: Options per (method, library).
_OPTIONS: dict[tuple[str, str], frozenset[str]] = {
    ("sbo", "fdd_ftc"): _SBO_OPTIONS | {"alpha"},
    ("it2fsbo", "fdd_ftc"): _SBO_OPTIONS | {"gamma", "fls"},
    ("sbo", "mealpy"): frozenset(),
    ("ga", "mealpy"): frozenset({"pc", "pm", "selection", "k_way", "crossover", "mutation", "mutation_multipoints"}),
    ("pso", "mealpy"): frozenset(BASELINE_DEFAULTS["pso"]),
    ("ga", "pymoo"): frozenset(),
    ("pso", "pymoo"): frozenset(),
    ("de", "scipy"): frozenset(BASELINE_DEFAULTS["de"]),
}
_MIN_POP = 5  # scipy DE's init array and mealpy both need at least 5 members


def minimize(
    fun: Callable[[np.ndarray], np.ndarray],
    bounds: Sequence[tuple[float, float]] | np.ndarray | scipy.optimize.Bounds,
    *,
    method: str = "it2fsbo",
    budget: int = 25_000,
    pop_size: int = 50,
    seed: int | np.random.Generator = 0,
    x0: np.ndarray | None = None,
    callback: Callable[[OptimizeResult], object] | None = None,
    vectorized: bool = True,
    library: str | None = None,
    **options,
) -> OptimizeResult:
    """Minimise ``fun`` over the box ``bounds`` with at most ``budget`` evaluations.

    Parameters
    ----------
    fun
        With ``vectorized=True`` (default) ``fun(X)`` takes a population ``X`` of shape ``(N, d)`` (one candidate
        per row) and returns the ``N`` costs, shape ``(N,)``. With ``vectorized=False`` it takes one point of
        shape ``(d,)`` and returns a float (any method). NaN costs count as ``+inf``.
    bounds
        A ``scipy.optimize.Bounds`` (``lb``/``ub`` arrays, or scalars broadcast to the dimension of ``x0``;
        ``keep_feasible`` is implied: every method stays in the box) or ``d`` pairs ``(lower, upper)``;
        finite, ``lower < upper``.
    method
        ``"sbo"``, ``"it2fsbo"`` (this project), ``"ga"``, ``"pso"``, ``"de"`` (Table 3).
    budget
        Maximum number of evaluations (``>= pop_size``), enforced by a counter around ``fun``: a method never
        gets more, whatever the library would do by itself (D20).
    pop_size
        Population size (``>= 5``; mealpy's GA ``>= 10``, and ``int(k_way * pop_size) >= 2`` with its
        tournament selection; its ``selection="roulette"`` is refused, as it can hang), the same for every method.
    seed
        A non-negative integer or a ``numpy.random.Generator`` (used, and advanced, as it is); the same seed
        gives the same result. For sbo, it2fsbo and de an int ``s`` and ``default_rng(s)`` give the same
        run; mealpy and pymoo take an integer seed, so from a Generator they get one integer drawn from it.
        None is refused (decision: a run with fresh OS entropy is not reproducible; pass
        ``np.random.default_rng()`` to ask for one explicitly).
    x0
        A point ``(d,)`` or up to ``pop_size`` points ``(k, d)`` inside the bounds: they replace the first rows
        of the initial population (as scipy's ``differential_evolution``; mealpy and pymoo get a whole
        starting population, completed with uniform points).
    callback
        ``callback(intermediate_result)`` after every ``pop_size`` evaluations, with an :class:`OptimizeResult`
        of the run so far (``message = "in progress"``, no population); raising ``StopIteration`` (scipy's
        convention) or returning True stops the run, with ``status = 99`` and ``success = False``.
    library
        Which library runs ``method`` (:data:`~fdd_ftc.optim.baselines.LIBRARIES`): ``ga``/``pso`` ``"mealpy"``
        (default) or ``"pymoo"``; ``sbo`` ``"fdd_ftc"`` (default) or ``"mealpy"`` (the original algorithm,
        ``OriginalSBO``); the result's ``implementation`` says library, version, class and mode.
    options
        Method settings: sbo ``alpha`` (0.94), ``p_mutation`` (0.05), ``sigma_frac`` (0.02), ``mutation``
        (``"additive"`` or ``"replace"``, D28); it2fsbo the same without ``alpha``, plus ``gamma`` (1.0) or a
        whole ``fls``; mealpy ga ``pc``, ``pm``, ``selection``, ``k_way``, ``crossover``, ``mutation``,
        ``mutation_multipoints``; mealpy pso ``c1``, ``c2``, ``w``; de ``strategy``, ``mutation``,
        ``recombination``, ``tol``, ``atol`` (see :data:`BASELINE_DEFAULTS`). pymoo runs with its library's
        defaults, mealpy's SBO with the paper's settings.
    """
    _check_args(fun, method, budget, pop_size, callback, vectorized)
    impl = implementation(method, library)
    _check_options(impl, options)
    _check_mealpy_ga(impl, options, pop_size)
    seed = check_seed(seed)
    lower, upper, x0_arr = check_bounds_and_x0(bounds, x0, pop_size)
    settings = sbo_settings(method, options) if impl.library == "fdd_ftc" else None

    counter: BudgetedObjective

    def on_checkpoint(nfev, best_f, best_x):
        return callback(build_result(counter, impl, status=-1, message="in progress", success=True))

    counter = BudgetedObjective(
        fun,
        lower.size,
        int(budget),
        vectorized=vectorized,
        checkpoint=int(pop_size),
        on_checkpoint=on_checkpoint if callback is not None else None,
    )
    final = FinalPopulation()
    status, message = 0, STATUS[0]
    try:
        _dispatch(impl, counter, lower, upper, int(budget), int(pop_size), seed, x0_arr, settings, options, final)
        if counter.remaining > 0:
            status, message = 1, f"{impl.library} stopped by itself before the budget"
    except BudgetExhausted:
        pass
    except StopRequested as stop:
        status = 99
        message = "`callback` raised `StopIteration`." if stop.by_stop_iteration else "stopped by callback (it returned True)"
    except UserCodeError as err:  # the objective's or the callback's own error, as it was raised
        raise err.original from None
    counter.finish()
    return finish(counter, impl, status, message, final)


def finish(log: EvaluationLog, impl: Implementation, status: int, message: str, final: FinalPopulation) -> OptimizeResult:
    """The final result: ``status`` 2 and ``success`` False when no finite cost was found (scipy-style)."""
    found = bool(np.isfinite(log.best_f))
    if not found:
        message += "; no finite cost was found"
        if status in (0, 1):
            status = 2
    population, energies = final.get()
    return build_result(log, impl, status=status, message=message, success=found and status != 99,
                        population=population, population_energies=energies)


def build_result(log: EvaluationLog, impl: Implementation, *, status: int, message: str, success: bool,
                 population=None, population_energies=None) -> OptimizeResult:
    """An :class:`OptimizeResult` from the evaluation log (the counter's books, never the library's)."""
    return OptimizeResult(
        x=np.array(log.best_x, dtype=float) if log.best_x is not None else np.full(log.dim, np.nan),
        fun=float(log.best_f),
        nfev=int(log.nfev),
        nit=max(len(log.hist_nfev) - 1, 0),
        history=History(np.asarray(log.hist_nfev, dtype=int), np.asarray(log.hist_best, dtype=float)),
        status=int(status),
        success=bool(success),
        message=message,
        population=population,
        population_energies=population_energies,
        method=impl.method,
        library=impl.library,
        library_version=impl.version,
        implementation=str(impl),
    )


def _dispatch(impl, counter, lower, upper, budget, pop_size, seed, x0, settings, options, final):
    method, library = impl.method, impl.library
    if library == "fdd_ftc":
        search = SBOSearch(lower, upper, pop_size=pop_size, rng=as_generator(seed), settings=settings, x0=x0)
        final.read = lambda: (search.pop, search.cost)
        run_sbo(counter, search, budget=budget)
    elif library == "mealpy":
        run_mealpy(method, counter, lower, upper, budget=budget, pop_size=pop_size, seed=as_int_seed(seed),
                   options=options, final=final, x0=x0)
    elif library == "pymoo":
        run_pymoo(method, counter, lower, upper, budget=budget, pop_size=pop_size, seed=as_int_seed(seed),
                  final=final, x0=x0)
    elif library == "scipy":
        run_de(counter, lower, upper, budget=budget, pop_size=pop_size, rng=as_generator(seed), options=options,
               final=final, x0=x0)


def sbo_settings(method: str, options: dict) -> SBOSettings:
    """The validated :class:`SBOSettings` of ``sbo`` / ``it2fsbo`` from ``minimize``'s options."""
    opts = dict(options)
    if method == "it2fsbo":
        gamma, fls = opts.pop("gamma", None), opts.pop("fls", None)
        if fls is None:
            if gamma is not None and not (isinstance(gamma, numbers.Real) and not isinstance(gamma, bool)
                                          and np.isfinite(gamma) and gamma > 0.0):
                raise ConfigError("gamma", gamma, "a finite value > 0")
            fls = IntervalType2FLS() if gamma is None else IntervalType2FLS(gamma=gamma)
        elif gamma is not None:
            raise ConfigError("gamma", gamma, "give either gamma or a whole fls, not both")
        opts["fls"] = fls
        if not isinstance(fls, IntervalType2FLS):
            raise ConfigError("fls", fls, "an IntervalType2FLS")
    return SBOSettings(**opts)


MEALPY_GA_K_WAY = 0.2  # mealpy 3 BaseGA's default tournament fraction
MEALPY_GA_MIN_POP = 10  # its survivor step replaces the worst of a tournament of int(0.1 * pop_size) members


def _check_mealpy_ga(impl: Implementation, options: dict, pop_size: int) -> None:
    """What mealpy's GA needs of ``pop_size`` and ``k_way``, refused here instead of failing inside mealpy (an
    IndexError or ValueError from its selection): every generation its survivor step draws a tournament of
    ``int(0.1 * pop_size)`` members, and its tournament selection two parents from ``int(k_way * pop_size)``.
    Its roulette selection can loop for ever (the rule below) and is refused (D43)."""
    if (impl.method, impl.library) != ("ga", "mealpy"):
        return
    if pop_size < MEALPY_GA_MIN_POP:
        raise ConfigError("pop_size", pop_size, f"mealpy's GA needs pop_size >= {MEALPY_GA_MIN_POP} (its survivor step "
                                                f"draws a tournament of int(0.1 * pop_size) members); or library='pymoo'")
    selection = options.get("selection", "tournament")
    if selection == "roulette":  # mealpy 3 GA.selection_process__ / get_index_roulette_wheel_selection
        raise ConfigError("options[selection]", selection, "not 'roulette': mealpy 3's wheel gives the worst members "
                                                           "probability 0 and redraws until the two parents differ, "
                                                           "which never ends once all but one member tie at the worst "
                                                           "cost; use 'tournament' (default) or 'random'")
    if selection != "tournament":
        return
    k_way = options.get("k_way", MEALPY_GA_K_WAY)
    if isinstance(k_way, bool) or not isinstance(k_way, numbers.Real) or not 0.0 < k_way < 1.0:
        raise ConfigError("options[k_way]", k_way, "a fraction of the population in (0, 1) (mealpy's GA tournament)")
    if int(k_way * pop_size) < 2:
        raise ConfigError("options[k_way]", k_way, f"mealpy's GA draws two parents from a tournament of "
                                                   f"int(k_way * pop_size) members: needs k_way >= {2 / pop_size:g} "
                                                   f"at pop_size = {pop_size}")


def _as_float(value, field: str) -> np.ndarray:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(field, value, "numbers") from None


def check_bounds(bounds, dim: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(lower, upper)`` arrays from a ``scipy.optimize.Bounds`` or ``(lower, upper)`` pairs (validated)."""
    if isinstance(bounds, scipy.optimize.Bounds):
        lb, ub = _as_float(bounds.lb, "bounds.lb"), _as_float(bounds.ub, "bounds.ub")
        if lb.ndim > 1 or ub.ndim > 1:
            raise ConfigError("bounds", bounds, "Bounds with 1-D (or scalar) lb and ub")
        if dim is not None and lb.size == 1 and ub.size == 1:
            # scipy stores Bounds(-2, 2) as 1-element arrays and broadcasts them against x0 (as in
            # scipy.optimize.minimize); without x0 they are a 1-D box (as in differential_evolution)
            lb, ub = np.full(dim, lb.reshape(-1)[0]), np.full(dim, ub.reshape(-1)[0])
        try:
            lb, ub = np.broadcast_arrays(lb, ub)
        except ValueError:
            raise ConfigError("bounds", bounds, "Bounds with lb and ub of the same length") from None
        b = np.stack([lb, ub], axis=1)
    else:
        b = _as_float(bounds, "bounds")
    if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] < 1:
        raise ConfigError("bounds", bounds, "shape (d, 2): d >= 1 pairs (lower, upper), or a scipy.optimize.Bounds")
    if not np.all(np.isfinite(b)):
        raise ConfigError("bounds", bounds, "finite values")
    bad = np.flatnonzero(b[:, 0] >= b[:, 1])
    if bad.size:
        i = int(bad[0])
        raise ConfigError(f"bounds[{i}]", tuple(b[i]), "lower < upper")
    if dim is not None and b.shape[0] != dim:
        raise ConfigError("x0", f"{dim} coordinates", f"as many coordinates as bounds ({b.shape[0]})")
    return b[:, 0].copy(), b[:, 1].copy()


def check_bounds_and_x0(bounds, x0, pop_size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """``(lower, upper, x0)`` validated; ``x0`` gives the dimension of a ``Bounds`` with scalar ``lb``/``ub``."""
    if x0 is None:
        return (*check_bounds(bounds), None)
    x0 = _as_float(x0, "x0")
    if x0.ndim not in (1, 2) or x0.shape[-1] < 1:
        raise ConfigError("x0", x0, "one point of shape (d,) or points of shape (k, d)")
    lower, upper = check_bounds(bounds, x0.shape[-1])
    return lower, upper, check_x0(x0, lower, upper, pop_size)


def check_x0(x0: np.ndarray, lower: np.ndarray, upper: np.ndarray, pop_size: int) -> np.ndarray:
    """``x0`` as a ``(k, d)`` array of points inside the box, ``1 <= k <= pop_size``."""
    d = lower.size
    x = np.atleast_2d(x0)
    if x0.ndim not in (1, 2) or x.shape[1] != d or x.shape[0] < 1:
        raise ConfigError("x0", x0, f"one point of shape ({d},) or points of shape (k, {d})")
    if x.shape[0] > pop_size:
        raise ConfigError("x0", f"{x.shape[0]} points", f"at most pop_size ({pop_size}) points")
    if not np.all(np.isfinite(x)):
        raise ConfigError("x0", x0, "finite values")
    outside = np.argwhere((x < lower) | (x > upper))
    if outside.size:
        i, j = (int(v) for v in outside[0])
        raise ConfigError(f"x0[{i}, {j}]" if x0.ndim == 2 else f"x0[{j}]", float(x[i, j]),
                          f"inside the bounds [{lower[j]:g}, {upper[j]:g}]")
    return x.copy()


def _is_int(v) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def check_seed(seed) -> int | np.random.Generator:
    """``seed`` validated: a non-negative integer or a Generator (see ``minimize``'s ``seed``)."""
    if not isinstance(seed, np.random.Generator) and (not _is_int(seed) or seed < 0):
        raise ConfigError("seed", seed, "a non-negative integer or a numpy.random.Generator (None is refused: "
                          "pass np.random.default_rng() for a run from fresh entropy)")
    return seed


def as_generator(seed: int | np.random.Generator) -> np.random.Generator:
    """The Generator itself, or ``default_rng(seed)``."""
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(int(seed))


def as_int_seed(seed: int | np.random.Generator) -> int:
    """The integer itself, or one integer drawn from the Generator (for libraries that take an int seed)."""
    return int(seed.integers(2**32)) if isinstance(seed, np.random.Generator) else int(seed)


def check_method(method) -> None:
    # the library is checked once, by `implementation` (the one rule for which libraries run a method)
    if method not in METHODS:
        raise ConfigError("method", method, f"one of {', '.join(METHODS)}")


def check_pop_size(pop_size) -> None:
    if not _is_int(pop_size) or pop_size < _MIN_POP:
        raise ConfigError("pop_size", pop_size, f"an integer >= {_MIN_POP}")


def _check_args(fun, method, budget, pop_size, callback, vectorized) -> None:
    if not callable(fun):
        raise ConfigError("fun", fun, "a callable")
    check_method(method)
    check_pop_size(pop_size)
    if not _is_int(budget) or budget < pop_size:
        raise ConfigError("budget", budget, f"an integer >= pop_size ({pop_size})")
    if callback is not None and not callable(callback):
        raise ConfigError("callback", callback, "a callable or None")
    if not isinstance(vectorized, bool):
        raise ConfigError("vectorized", vectorized, "True or False")


def _check_options(impl: Implementation, options: dict) -> None:
    allowed = _OPTIONS[(impl.method, impl.library)]
    unknown = sorted(set(options) - allowed)
    if unknown:
        where = impl.method if impl.library in ("fdd_ftc", LIBRARIES[impl.method][0]) else f"{impl.method} ({impl.library})"
        raise ConfigError(f"options[{unknown[0]}]", options[unknown[0]],
                          f"not an option of {where}; allowed: {', '.join(sorted(allowed)) or 'none'}")
