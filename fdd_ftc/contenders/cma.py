"""Shipped optimiser contender: CMA-ES of the ``cmaes`` package (issue 16), on E6's Table 3 and E7's NTSC tuning.

Same rules as the paper's methods (D20, `fdd_ftc.contenders.optimisers`): population ``pop_size`` (λ), exactly
``budget`` evaluations, the run's optimiser seed. D32: CMA-ES searches the unit cube mapped affinely onto the
bounds (so one step size fits bounds of different widths, E7), starts from a mean drawn uniformly in the cube from
the run's seed (a start at the centre would sit on the optimum of most of F1-F13, which no other method is given)
with ``sigma0 = 0.3`` (0.3 of the range), and restarts from a new uniform mean, same λ and σ0, when ``should_stop()``
says it has converged, until the budget is spent. The last generation is evaluated only as far as the budget
allows (it is not told to CMA-ES: the run ends there).
"""

from __future__ import annotations

import numpy as np

SIGMA0 = 0.3  # D32, in units of the range of each coordinate


class CMAESContender:
    """``--contender cmaes`` (module docstring)."""

    name = "cmaes"
    kind = "optimiser"

    @property
    def version(self) -> str:
        import cmaes

        return cmaes.__version__

    def minimize(self, fun, bounds, *, budget: int, pop_size: int, seed: int) -> None:
        from threadpoolctl import threadpool_limits

        # CMA-ES's eigendecomposition of a d x d covariance (d <= 30) gains nothing from BLAS threads and, on a
        # shared 2-core machine, lost 5x to them (measured: 17 s vs 3.3 s per 30-D, 25,000-evaluation run)
        with threadpool_limits(limits=1):
            self._minimize(fun, bounds, budget=budget, pop_size=pop_size, seed=seed)

    def _minimize(self, fun, bounds, *, budget: int, pop_size: int, seed: int) -> None:
        from cmaes import CMA

        lo, hi = bounds[:, 0], bounds[:, 1]
        d = lo.size
        rng = np.random.default_rng(seed)
        unit = np.tile([0.0, 1.0], (d, 1))
        left = budget
        while left > 0:
            opt = CMA(mean=rng.uniform(0.0, 1.0, d), sigma=SIGMA0, bounds=unit, population_size=pop_size,
                      seed=int(rng.integers(2**31 - 1)))
            while left > 0 and not opt.should_stop():
                Z = np.array([opt.ask() for _ in range(opt.population_size)])
                m = min(len(Z), left)
                f = np.asarray(fun(lo + Z[:m] * (hi - lo)), dtype=float)
                left -= m
                if m < len(Z):
                    return  # the budget ends inside this generation
                opt.tell(list(zip(Z, np.where(np.isfinite(f), f, np.finfo(float).max))))  # D32: no inf for CMA-ES
