"""State estimation and fault diagnosis (SPEC §2): EKF, A-EKF, AEKF, A-AEKF, decision (Eq. 20), metrics.

- `models`: Euler-discretised arm (D3), plain 4-state and augmented 6-state (Eqs. 16-19), analytic Jacobians.
- `ekf`: `AdaptiveEKF`, one batched class for Algorithm 1 and Algorithm 2 (Eq. 15 guard), `make_filter`.
- `filterpy_baseline`: the conventional EKF of D9 (filterpy driven by the project's model).
- `run`: `run_filter(...)` over recorded sequences (E1-E3), NIS and divergence marks in `FilterResult`.
- `single`: `SingleRunFilter`, a filterpy-style single-run view (``predict(u)`` / ``update(z)``).
- `decision`: the fixed-threshold test of Eq. 20; `calibration`: thresholds from fault-free runs (D12).
- `fdd_metrics`: detection delay, false alarms, missed detection, isolation, ρ̂ RMSE.
"""

from .ekf import FILTER_KINDS, AdaptiveEKF, FilterConfig, make_filter
from .models import ArmEulerModel, LinearModel
from .run import FilterResult, run_filter
from .single import SingleRunFilter

__all__ = [
    "FILTER_KINDS", "AdaptiveEKF", "ArmEulerModel", "FilterConfig", "FilterResult", "LinearModel", "make_filter",
    "run_filter", "SingleRunFilter",
]
