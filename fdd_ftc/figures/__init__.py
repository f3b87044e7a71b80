"""Static figures (matplotlib, Agg): one function per figure, on the library's public result objects.

Each function returns a ``matplotlib.figure.Figure`` 800 px wide, captioned (``fig.get_label()``);
:func:`save_figure` writes it as a deterministic PNG (<= 300 kB). Colours and labels come from
`fdd_ftc.style`, Monte Carlo bands from `fdd_ftc.bands`, so the recordings show the same.

======================================  ===========================  ===============================================
function                                figure                       input
======================================  ===========================  ===============================================
:func:`tuning_convergence`              E7 (the paper's Fig. 3 claim) ``{method: [History | OptimizeResult]}``
:func:`state_estimates`                 Fig. 4 (E1), Fig. 5 (E2)      ``SimResult``, ``{filter: FilterResult}``
:func:`fault_estimates`                 Fig. 6 (E3)                   t, true ρ, ``{filter: ρ̂ (B, N, 2)}``, Th, flags
:func:`controller_comparison`           E4                            ``{controller: SimResult}``
:func:`active_ftc`                      E5                            ``{variant: SimResult}``, faults
:func:`arm_fdd_ftc`                     E8 (n-joint arm)              t, true ρ, ``{filter: ρ̂}``, Th, ``{variant: SimResult}``
:func:`benchmark_convergence`           Table 3 (E6)                  ``{(function, algorithm): [best-so-far]}``, f_min
:func:`claims_summary`                  all claims                    ``[(experiment, claim id, verdict)]``
:func:`claims_matrix`                   claims x readings             DataFrame of verdicts (+ numbers)
======================================  ===========================  ===============================================

>>> from fdd_ftc.figures import state_estimates, save_figure                      # doctest: +SKIP
>>> save_figure(state_estimates(sim, {"ekf": ekf, "a_ekf": a_ekf}), "fig4.png")   # doctest: +SKIP
"""

from .arm import arm_fdd_ftc
from .canvas import DPI, MAX_BYTES, WIDTH_PX, png_bytes, save_figure
from .claims import claims_matrix, claims_summary
from .control import active_ftc, controller_comparison
from .estimates import state_estimates
from .faults import fault_estimates
from .optimisation import benchmark_convergence, tuning_convergence

__all__ = [
    "DPI", "MAX_BYTES", "WIDTH_PX", "active_ftc", "arm_fdd_ftc", "benchmark_convergence", "claims_matrix", "claims_summary",
    "controller_comparison", "fault_estimates", "png_bytes", "save_figure", "state_estimates", "tuning_convergence",
]
