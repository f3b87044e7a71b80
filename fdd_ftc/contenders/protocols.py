"""What a contender is: one protocol per kind of method the experiments compare (issue 16).

A contender is any object with a ``name`` (its rows, recordings and report sections are filed under it), a
``kind`` (``"estimator"``, ``"controller"`` or ``"optimiser"``) and the one method of its kind:

* **estimator** (E1-E3, E5, E8): ``estimate(problem: EstimationProblem) -> array (B, N, 4)`` the state estimates
  ``[θ1, θ2, θ̇1, θ̇2]`` of every recorded run, or ``(B, N, 6)`` with the fault estimate ``ρ̂`` appended
  (optional: E3, E5 and E8 judge the fault diagnosis only of a contender that returns it). It reads the same
  recorded torque and measurements, the same assumed noise and the same start as the paper's filters. On an
  n-joint arm (E8: ``problem.arm`` is not None) the shapes are ``(B, N, 2n)`` ``[θ, θ̇]`` and ``(B, N, 3n)``
  with ρ̂ (``problem.n_state``, ``problem.n``); ``problem.model`` is then that arm's Euler map (D37).
* **controller** (E4-E5, E8): ``controller(arm, Te: float) -> fdd_ftc.blocks.Controller``, a block
  ``reset(batch)`` / ``__call__(t, x, ref, rho_hat, flags) -> ControlOutput`` the closed loop drives. ``arm`` is
  the paper's ``ArmParams`` in E4-E5 and an n-joint ``fdd_ftc.arm.ArmModel`` in E8 (``arm.n`` joints; a
  controller that cannot drive it is reported in its E8 rows, D37).
* **optimiser** (E6-E7): ``minimize(fun, bounds, *, budget, pop_size, seed) -> object``: ``fun(X)`` takes a
  population ``(m, d)`` and returns its ``m`` costs; ``bounds`` is ``(d, 2)``. The result is read from the
  evaluation counter around ``fun`` (the best point it saw), never from what ``minimize`` returns, and the
  counter stops the run at ``budget`` evaluations (D20: the same books as the paper's methods).

Nothing here imports a contender's library; ``fdd_ftc.contenders.registry`` collects them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..errors import ConfigError
from ..params import ArmParams

KINDS = ("estimator", "controller", "optimiser")


@dataclass(frozen=True, eq=False)
class EstimationProblem:
    """The recorded runs an estimator contender filters, with the paper's filters' assumptions (SPEC §5).

    ``u`` (B, N, 2) is the saturated torque applied over ``[t_k, t_{k+1})``, ``y`` (B, N, 2) the encoder
    measurements at ``t_k`` (NaN = dropout), ``t`` (N,) the sample times at period ``Te``. The estimate at
    k = 0 is ``x0`` (no update); at k >= 1 the posterior after predicting with ``u[:, k−1]`` and updating
    with ``y[:, k]`` (the timing of `fdd_ftc.estimation.run.run_filter`). ``Q0`` / ``R0``: the assumed
    process / measurement covariance the EKF is given (scalar = times I, or a diagonal); ``P0`` the initial
    covariance; ``fault``: the paper's filters estimate ρ here (E3, Eqs. 16-19), so ``model`` is augmented
    and a contender may return ρ̂ as columns 5-6. The arrays are read-only.

    ``arm``: None for the paper's 2-DoF arm of ``params``; an n-joint `fdd_ftc.arm.ArmModel` (E8), then the
    state is ``[θ, θ̇]`` (2n) plus ρ (n) and ``u``, ``y`` have n columns (D37).
    """

    u: np.ndarray
    y: np.ndarray
    t: np.ndarray
    Te: float
    params: ArmParams = field(default_factory=ArmParams)
    Q0: Any = 1e-20
    R0: Any = 1e-20
    P0: Any = 1.0
    fault: bool = False
    experiment: str = ""
    jobs: int = 1  # processes the contender may use (``--jobs``); its result must not depend on it
    arm: Any = None  # an n-joint fdd_ftc.arm.ArmModel (E8), or None: the paper's arm of params (D37)

    def __post_init__(self) -> None:
        u, y, t = (np.asarray(a, dtype=float) for a in (self.u, self.y, self.t))
        if u.ndim != 3 or y.ndim != 3 or u.shape[:2] != y.shape[:2] or t.shape != (y.shape[1],):
            raise ConfigError("problem", f"u {u.shape}, y {y.shape}, t {t.shape}", "u (B, N, p), y (B, N, m), t (N,)")
        if self.arm is not None and y.shape[2] != self.arm.n:
            raise ConfigError("problem.y", y.shape, f"(B, N, {self.arm.n}): one encoder per joint of the arm")
        for name, a in (("u", u), ("y", y), ("t", t)):
            a.setflags(write=False)  # a contender cannot change the data the paper's methods are judged on
            object.__setattr__(self, name, a)

    @property
    def n_joints(self) -> int:
        return 2 if self.arm is None else int(self.arm.n)

    @property
    def n_state(self) -> int:
        return 2 * self.n_joints

    @property
    def n(self) -> int:
        """Size of the estimated state: 4, or 6 with ρ (``fault``); 2n, or 3n with ρ, on an n-joint arm."""
        return (3 if self.fault else 2) * self.n_joints

    @property
    def x0(self) -> np.ndarray:
        return np.zeros(self.n)

    @property
    def model(self):
        """The paper's filters' process model: Euler-discretised arm (D3), augmented with ρ when ``fault``; on an
        n-joint arm the same map of that arm (`fdd_ftc.arm.euler_model.EulerModel`, the one E8's filters use)."""
        if self.arm is not None:
            from ..arm.euler_model import EulerModel

            return EulerModel(arm=self.arm, Te=self.Te, augmented=self.fault)
        from ..estimation.models import ArmEulerModel

        return ArmEulerModel(Te=self.Te, params=self.params, augmented=self.fault)


@runtime_checkable
class EstimatorContender(Protocol):
    name: str
    kind: str  # "estimator"

    def estimate(self, problem: EstimationProblem) -> np.ndarray: ...


@runtime_checkable
class ControllerContender(Protocol):
    name: str
    kind: str  # "controller"

    def controller(self, arm: ArmParams, Te: float): ...


@runtime_checkable
class OptimiserContender(Protocol):
    name: str
    kind: str  # "optimiser"

    def minimize(self, fun, bounds: np.ndarray, *, budget: int, pop_size: int, seed: int) -> Any: ...


METHOD_OF_KIND = {"estimator": "estimate", "controller": "controller", "optimiser": "minimize"}


def check_contender(obj, where: str = "contender"):
    """``obj`` if it is a contender (name, kind, the kind's method), else a one-line ConfigError."""
    name = getattr(obj, "name", None)
    if not isinstance(name, str) or not name.isidentifier():
        raise ConfigError(f"{where}.name", name, "a Python identifier (it names rows, recording paths and report sections)")
    kind = getattr(obj, "kind", None)
    if kind not in KINDS:
        raise ConfigError(f"{where}.kind", kind, f"one of {', '.join(KINDS)}")
    if not callable(getattr(obj, METHOD_OF_KIND[kind], None)):
        raise ConfigError(f"{where}.{METHOD_OF_KIND[kind]}", None, f"an {kind} contender needs a method {METHOD_OF_KIND[kind]}()")
    return obj
