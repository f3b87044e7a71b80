"""Batched extended Kalman filter with optional noise adaptation: EKF, A-EKF, AEKF, A-AEKF (SPEC §2).

One class, :class:`AdaptiveEKF`, runs B independent filters at once (leading axis). State ``x̂`` (B, n),
covariance ``P`` (B, n, n), noise estimates ``Q̂`` (B, n, n) (full state, SPEC §2) and ``R̂`` (B, m, m).
The measurement is ``y = H x + v`` with ``H = [I_m 0]`` (D4; m = 2 encoders on the arm).

Sample k >= 1, given ``u_{k−1}`` and ``y_k`` (Algorithm 1; Algorithm 2 with ``adaptive=True``)::

    x̂⁻_k = f_d(x̂⁺_{k−1}, u_{k−1}),   F_{k−1} = ∂f_d/∂x |(x̂⁺_{k−1}, u_{k−1})
    P⁻_k = F_{k−1} P⁺_{k−1} F_{k−1}ᵀ + Q̂_{k−1}                 (F P Fᵀ symmetrised, D11)
    S_k = H P⁻_k Hᵀ + R̂_{k−1},   K_k = P⁻_k Hᵀ S_k⁻¹
    ξ_k = y_k − H x̂⁻_k,   x̂⁺_k = x̂⁻_k + K_k ξ_k,   NIS_k = ξ_kᵀ S_k⁻¹ ξ_k
    P⁺_k = (I − K_k H) P⁻_k (I − K_k H)ᵀ + K_k R̂_{k−1} K_kᵀ   (Joseph form, symmetrised; D9/D11)

Noise adaptation (Algorithm 2, Eqs. 10-14; D11 noise means q = r = 0)::

    Γ_k = (1 − b)/(1 − b^k),  0 < b < 1                     (D10: the paper's forgetting factor "ρ")
    R̂_k = (1 − Γ_k) R̂_{k−1} + Γ_k U_R,   U_R = ξ_k ξ_kᵀ − H P⁻_k Hᵀ
    Q̂_k = (1 − Γ_k) Q̂_{k−1} + Γ_k U_Q,   U_Q = K_k ξ_k ξ_kᵀ K_kᵀ + P⁺_k − F_{k−1} P⁺_{k−1} F_{k−1}ᵀ

Readings of Algorithm 2 / Eq. 15 (SPEC §7, D25, D26), all settings; the defaults are the literal reading:

- ``guard`` (D26), what replaces an update that trips ``guard_trigger``, run by run and separately for R̂
  and Q̂ (``X̂`` either estimate, ``U`` its bracketed term above):
  ``"printed"`` (default, Eq. 15 as printed) ``R̂_k = R̂_{k−1} + Γ_k H P⁻_k Hᵀ``,
  ``Q̂_k = Q̂_{k−1} + Γ_k F_{k−1} P⁺_{k−1} F_{k−1}ᵀ``; ``"biased"`` the biased Sage-Husa estimate
  ``(1 − Γ_k) X̂_{k−1} + Γ_k v vᵀ`` with v = ξ_k (R̂), K_k ξ_k (Q̂), or X̂_{k−1} when that is not positive
  definite either (e.g. at Γ_1 = 1); ``"forgetting_abs"`` ``(1 − Γ_k) X̂_{k−1} + Γ_k diag(|diag U|)``;
  ``"forgetting_max"`` ``(1 − Γ_k) X̂_{k−1} + Γ_k diag(max(diag U, floor))``; ``"eig_clip"`` the update
  projected onto the nearest matrix ⪰ f·I (Frobenius norm: symmetric eigen-decomposition, eigenvalues
  clipped at f = max(floor, 1e-12 λ_max); decision: the relative part, ``EIG_CLIP_REL``, keeps the result
  positive definite in floating point, which the paper's floor 1e-20 next to eigenvalues ~10 does not);
  ``"off"`` the plain update always.
- ``guard_trigger``: ``"not_pd"`` (default; the pivots of a batched LDLᵀ, :func:`is_positive_definite`) or
  ``"neg_diag"`` (a diagonal entry < 0 or NaN).
- ``guard_floor`` (decision): None (default) takes, per estimate, the diagonal of its initial value (R̂0,
  Q̂0) for ``forgetting_max`` and its smallest eigenvalue for ``eig_clip``: a fallback never puts an entry
  below what the user stated as the initial (and, in the paper's set-up, smallest credible) noise level,
  1e-20 there, and the floor scales with the user's units. A number sets one absolute floor for both
  estimates (e.g. to study Q̂0 = R̂0 = 1e-6 without raising the floor with them).
- ``q_shape`` (D25): ``"full"`` (default, SPEC §2), ``"diagonal"`` (only the diagonal of Q̂ adapts) or
  ``"velocity"`` (the paper's Q̂ = 1e-20 I₂ₓ₂: the velocity block adapts and, augmented, the ρ block;
  decision: the velocity-ρ cross block does not adapt, because the model's two noise sources, D4's torque
  noise on θ̇ and Eq. 17's random walk of ρ, are independent). Entries that do not adapt keep their Q̂0
  value exactly: every candidate (update and fallback) is shaped ``M ∘ Q̂ + (1 − M) ∘ Q̂0`` before the
  trigger tests it; ``eig_clip`` clips the shaped update and shapes again (positive definite whenever Q̂0
  does not couple adapted and fixed entries, as a diagonal Q̂0 does not).
- ``b`` and ``Q0``, ``R0``: any 0 < b < 1 and any positive definite matrices (the study uses
  b ∈ {0.95, 0.98, 0.99, 0.995, 0.999}, Q̂0 = R̂0 ∈ {1e-20, 1e-6}).

Every guard use is counted per run (``guard_r_count``, ``guard_q_count``); ``adapt="r"``/``"q"`` adapts
only R̂ or only Q̂ (studies). Γ_1 = 1, so the first adaptive update replaces the initial guesses entirely.

Dropouts (decision; SPEC silent): a measurement with any NaN entry is a dropout, the filter predicts only
(``x̂⁺_k = x̂⁻_k``, ``P⁺_k = P⁻_k``, no noise adaptation, ξ_k and NIS_k NaN, guard flags clear). The k of
Γ_k counts the run's measurement updates, not its samples (``updates``, per run): Γ_k is the weight that
makes R̂, Q̂ an exponentially weighted mean of the terms U seen so far, and a dropout adds no term.

Divergence (COMMON convention): after each sample a run whose x̂ or P (and, adaptive, Q̂ or R̂) is not
finite, or whose P is not positive definite to working precision, is stopped: ``diverged_k`` holds that
sample's index (−1 while it runs), its state and every later output are NaN, other runs continue.
Decision: "positive definite to working precision" means ``P + τ max_i |P_ii| I`` passes the pivot test
with τ = :data:`DIVERGENCE_TOL` = 1e-12. With the paper's R̂0 = 1e-20 the posterior P is numerically
singular (its measured block ~1e-20 next to O(1) entries) and an exact test fails from round-off alone
(smallest eigenvalue down to −3e-16 of the largest on E3's data under ``guard="biased"``), while a filter
that truly diverges goes indefinite by many orders more (``guard="off"``: at its second sample).

The block follows the ``fdd_ftc.blocks.Estimator`` protocol: ``reset(batch)``, then ``block(u_prev, y)`` once
per sample; the first call returns x̂0 without an update. With the augmented model (Eqs. 16-19) the same
class is the AEKF (adaptive=False) or the A-AEKF; the last m states are then ρ.

Implementation: on the paper's arm model (:class:`ArmEulerModel`) the steps run the compiled kernel
`fdd_ftc.kernels.ekf_step.ekf_steps` (the same arithmetic as one loop over runs, in place); on the Euler
model of any n-joint arm (`fdd_ftc.arm.euler_model.EulerModel`) the arm's forward-dynamics derivatives are
computed here (pinocchio's for a URDF arm) and `fdd_ftc.kernels.ekf_step.ekf_step_arm` does the rest of the
sample; both unless ``FDD_FTC_NO_NUMBA=1``. :meth:`AdaptiveEKF.step_reference` is the plain numpy definition
they are tested against, generic in n and m, and the only path for any other model (e.g. :class:`LinearModel`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import NamedTuple

import numpy as np

from .. import kernels
from ..blocks import EstimateOutput
from ..errors import ConfigError
from ..kernels.ekf_step import EIG_CLIP_REL, GUARD_CODES, KERNEL_COLUMNS, TRIGGER_CODES, ekf_step_arm, run_ekf_steps
from ..params import ArmParams
from .linalg import as_covariance, is_positive_definite, solve_each, sym
from ..arm.euler_model import EulerModel
from ..arm.model import ArmModel
from .models import ArmEulerModel

# SPEC §6 names -> (augmented, adaptive)
FILTER_KINDS: dict[str, tuple[bool, bool]] = {
    "ekf": (False, False),  # Algorithm 1, fixed Q̂, R̂
    "a_ekf": (False, True),  # Algorithm 2
    "aekf": (True, False),  # augmented EKF, Eqs. 16-19, fixed noise statistics
    "a_aekf": (True, True),  # augmented A-EKF
}
GUARDS = tuple(GUARD_CODES)  # printed, biased, off, forgetting_abs, forgetting_max, eig_clip (D26)
GUARD_TRIGGERS = tuple(TRIGGER_CODES)  # not_pd, neg_diag (D26)
Q_SHAPES = ("full", "diagonal", "velocity")  # D25
ADAPT = ("qr", "r", "q")
# what the closed-loop block reports besides x̂, ρ̂ (EstimateOutput.extras); "nis" may be added
BLOCK_EXTRAS = ("q_hat_diag", "r_hat_diag", "p_diag", "innovation", "guard_r", "guard_q", "guard_r_count", "guard_q_count")
EXTRA_NAMES = BLOCK_EXTRAS + ("nis",)
DIVERGENCE_TOL = 1e-12  # τ of the divergence test (module docstring)


# The packed per-sample output of the filters (AdaptiveEKF.run, the compiled kernel, the block): one row per
# sample, these quantities in this order, widths in n (states) and m (measurements). The one definition.
OUTPUT_FIELDS = ("x", "q_hat_diag", "r_hat_diag", "p_diag", "innovation", "nis", "guard_r", "guard_q")


def output_layout(n: int, m: int) -> tuple[dict[str, slice], int]:
    """``(slice of each OUTPUT_FIELDS quantity in a packed row, row width)``."""
    widths = {"x": n, "q_hat_diag": n, "r_hat_diag": m, "p_diag": n, "innovation": m, "nis": 1, "guard_r": 1, "guard_q": 1}
    cols, start = {}, 0
    for key in OUTPUT_FIELDS:
        cols[key] = slice(start, start + widths[key])
        start += widths[key]
    return cols, start


def _choice(field_name: str, value, options: tuple[str, ...]) -> str:
    if not (isinstance(value, str) and value in options):
        raise ConfigError(field_name, value, f"must be one of {options}")
    return value


def _real(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_)) and np.isfinite(value)


def validate_settings(*, b, guard, guard_trigger, guard_floor, q_shape, adapt, block_extras) -> tuple[str, ...]:
    """Check the filter settings shared by :class:`FilterConfig` and :class:`AdaptiveEKF`; returns the
    block extras as a tuple."""
    if not (_real(b) and 0.0 < b < 1.0):
        raise ConfigError("filter.b", b, "forgetting factor must be a number with 0 < b < 1 (D10)")
    _choice("filter.guard", guard, GUARDS)
    _choice("filter.guard_trigger", guard_trigger, GUARD_TRIGGERS)
    _choice("filter.q_shape", q_shape, Q_SHAPES)
    _choice("filter.adapt", adapt, ADAPT)
    if guard_floor is not None and not (_real(guard_floor) and guard_floor > 0):
        raise ConfigError("filter.guard_floor", guard_floor, "must be None (the initial Q̂0/R̂0) or a finite number > 0")
    if isinstance(block_extras, str) or not isinstance(block_extras, (tuple, list)):
        raise ConfigError("filter.block_extras", block_extras, f"must be a tuple of names from {EXTRA_NAMES}")
    for name in block_extras:
        _choice("filter.block_extras", name, EXTRA_NAMES)
    if len(set(block_extras)) != len(block_extras):
        raise ConfigError("filter.block_extras", block_extras, "must not repeat a name")
    return tuple(block_extras)


@dataclass(frozen=True)
class FilterConfig:
    """Settings of one filter. Defaults are the paper's E1 set-up (SPEC §5, D8, D10, D11) and the literal
    reading of Algorithm 2 / Eq. 15 (module docstring: ``guard``, ``guard_trigger``, ``guard_floor``, ``q_shape``).

    ``x0`` defaults to zeros (D8; the augmented filter starts at ρ̂ = 0), ``P0 = I`` (D8),
    ``Q0 = 1e-20 I``, ``R0 = 1e-20 I`` (the "assumed" covariances of E1-E3). Covariances are given as a
    scalar (times I), a diagonal or a full matrix and must be positive definite. ``block_extras``: the
    diagnostics the closed-loop block reports per sample (``EstimateOutput.extras``).
    """

    name: str = "a_ekf"
    Te: float = 1e-3
    b: float = 0.999  # D10/D11
    x0: tuple[float, ...] | None = None
    P0: object = 1.0
    Q0: object = 1e-20
    R0: object = 1e-20
    guard: str = "printed"  # Eq. 15 as printed (D26)
    guard_trigger: str = "not_pd"  # D26
    guard_floor: float | None = None  # None: diag / smallest eigenvalue of Q̂0, R̂0
    q_shape: str = "full"  # D25
    adapt: str = "qr"  # adaptive filters: "qr" = Algorithm 2; "r" or "q" adapt only R̂ or only Q̂ (studies)
    block_extras: tuple[str, ...] = BLOCK_EXTRAS
    params: ArmParams = field(default_factory=ArmParams)
    arm: object = None  # an n-joint fdd_ftc.arm.ArmModel (numpy path, EulerModel); None: the analytic arm of params

    def __post_init__(self) -> None:
        if self.arm is not None and not isinstance(self.arm, ArmModel):
            raise ConfigError("filter.arm", self.arm, "must be None (the paper's arm of params) or a fdd_ftc.arm.ArmModel")
        _choice("filter.name", self.name, tuple(FILTER_KINDS))
        if not (_real(self.Te) and self.Te > 0):
            raise ConfigError("filter.Te", self.Te, "sample period must be a finite number > 0 s")
        object.__setattr__(self, "Te", float(self.Te))  # np.float32, np.int64: the model takes a float
        object.__setattr__(self, "block_extras", validate_settings(
            b=self.b, guard=self.guard, guard_trigger=self.guard_trigger, guard_floor=self.guard_floor,
            q_shape=self.q_shape, adapt=self.adapt, block_extras=self.block_extras))
        if not isinstance(self.params, ArmParams):
            raise ConfigError("filter.params", self.params, "must be an ArmParams")
        n = self.n
        if self.x0 is not None:
            try:
                x0 = np.asarray(self.x0, dtype=float)
            except (TypeError, ValueError):
                raise ConfigError("filter.x0", self.x0, f"must be {n} finite numbers") from None
            if x0.shape != (n,) or not np.all(np.isfinite(x0)):
                raise ConfigError("filter.x0", self.x0, f"must be {n} finite numbers")
        as_covariance(self.P0, n, "filter.P0")
        as_covariance(self.Q0, n, "filter.Q0")
        as_covariance(self.R0, self.n_meas, "filter.R0")

    @property
    def n_meas(self) -> int:
        """Encoders = joints (2 on the paper's arm)."""
        return 2 if self.arm is None else self.arm.n

    @property
    def augmented(self) -> bool:
        return FILTER_KINDS[self.name][0]

    @property
    def adaptive(self) -> bool:
        return FILTER_KINDS[self.name][1]

    @property
    def n(self) -> int:
        return (3 if self.augmented else 2) * self.n_meas  # [θ, θ̇] (+ ρ), D1

    def build(self) -> "AdaptiveEKF":
        if self.arm is None:
            model = ArmEulerModel(Te=self.Te, params=self.params, augmented=self.augmented)
        else:  # any ArmModel: the Euler map and its Jacobians from the arm (D3, Eqs. 16-19), numpy path
            model = EulerModel(self.arm, Te=self.Te, augmented=self.augmented)
        x0 = np.zeros(self.n) if self.x0 is None else np.asarray(self.x0, dtype=float)
        return AdaptiveEKF(
            model, x0=x0, P0=self.P0, Q0=self.Q0, R0=self.R0, adaptive=self.adaptive, b=self.b, guard=self.guard,
            guard_trigger=self.guard_trigger, guard_floor=self.guard_floor, q_shape=self.q_shape, adapt=self.adapt,
            name=self.name, block_extras=self.block_extras,
        )


SETTINGS = tuple(f.name for f in fields(FilterConfig) if f.name != "name")  # what make_filter accepts


def check_settings(settings: dict, allowed: tuple[str, ...] = SETTINGS) -> None:
    """A ConfigError naming the first unknown setting and the allowed ones (instead of a TypeError)."""
    for key in settings:
        if key not in allowed:
            raise ConfigError(f"filter.{key}", settings[key], f"is not a filter setting; allowed: {', '.join(allowed)}")


def make_filter(name: str, **settings) -> "AdaptiveEKF":
    """``make_filter("a_aekf", Te=1e-3, Q0=1e-20)``: a ready filter block by its SPEC §6 name."""
    check_settings(settings)
    return FilterConfig(name=name, **settings).build()


def q_mask(q_shape: str, n: int, m: int, augmented: bool) -> np.ndarray | None:
    """The entries of Q̂ that adapt (D25) as a 0/1 matrix, or None for ``"full"`` (every entry)."""
    if q_shape == "full":
        return None
    if q_shape == "diagonal":
        return np.eye(n)
    if n != (3 if augmented else 2) * m:
        raise ConfigError("filter.q_shape", q_shape, f"'velocity' needs states [positions (m), velocities (m)"
                          f"{', ρ (m)' if augmented else ''}] with m = {m}; this model has n = {n}")
    M = np.zeros((n, n))
    M[m : 2 * m, m : 2 * m] = 1.0  # velocity block
    if augmented:
        M[2 * m :, 2 * m :] = 1.0  # ρ block; the velocity-ρ cross block stays at Q̂0 (module docstring)
    return M


def _floors(guard_floor, X0: np.ndarray) -> tuple[np.ndarray, float]:
    """``(floor per diagonal entry, eigenvalue floor)`` of one estimate (``guard_floor``, module docstring)."""
    if guard_floor is not None:
        return np.full(X0.shape[0], float(guard_floor)), float(guard_floor)
    d = np.diag(X0).copy()
    diagonal = np.array_equal(X0, np.diag(d))
    return d, float(d.min() if diagonal else np.linalg.eigvalsh(X0).min())


class Prediction(NamedTuple):
    """The time update of every run: ``x̂⁻`` (B, n), ``P⁻`` (B, n, n), ``F P⁺ Fᵀ`` (B, n, n) and ``F`` (B, n, n)."""

    x_prior: np.ndarray
    P_prior: np.ndarray
    FPFt: np.ndarray
    F: np.ndarray


class Update(NamedTuple):
    """The measurement update's gain ``K`` (B, n, m), ``S`` (B, m, m) and ``ξ`` (B, m) (NaN at dropouts)."""

    K: np.ndarray
    S: np.ndarray
    innovation: np.ndarray


class AdaptiveEKF:
    """B parallel (A-)EKFs over a model with ``predict(x, u) -> (x_next, F)`` and ``H = [I_m 0]``.

    Attributes after each sample: ``x`` (B, n), ``P`` (B, n, n), ``Q`` (B, n, n), ``R`` (B, m, m),
    ``innovation`` (B, m) (ξ_k; zeros before the first sample, NaN at a dropout), ``nis`` (B,) (NaN before
    the first update and at dropouts), ``guard_r``/``guard_q`` (B,) bool for the last sample,
    ``guard_r_count``/``guard_q_count`` (B,) int, ``updates`` (B,) int (measurement updates so far, the k of
    Γ_k), ``diverged_k`` (B,) int (the sample a run was stopped at, −1 while it runs), ``k`` the samples
    processed after x̂0.
    """

    def __init__(
        self,
        model,
        *,
        x0,
        P0=1.0,
        Q0=1e-20,
        R0=1e-20,
        adaptive: bool = True,
        b: float = 0.999,
        guard: str = "printed",
        guard_trigger: str = "not_pd",
        guard_floor: float | None = None,
        q_shape: str = "full",
        adapt: str = "qr",
        name: str | None = None,
        block_extras: tuple[str, ...] = BLOCK_EXTRAS,
    ):
        self.block_extras = validate_settings(
            b=b, guard=guard, guard_trigger=guard_trigger, guard_floor=guard_floor, q_shape=q_shape, adapt=adapt,
            block_extras=block_extras)
        self.model = model
        n, m = int(model.n), int(model.n_meas)
        if not 1 <= m <= n:
            raise ConfigError("model.n_meas", m, f"must be in [1, n = {n}]")
        try:
            x0 = np.asarray(x0, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError("filter.x0", x0, f"must be {n} finite numbers") from None
        if x0.shape != (n,) or not np.all(np.isfinite(x0)):
            raise ConfigError("filter.x0", x0, f"must be {n} finite numbers")
        self.n, self.m = n, m
        self.augmented = bool(model.augmented)
        self.n_state = n - m if self.augmented else n  # the last m states of an augmented model are ρ
        self.x0 = x0
        self.P0 = as_covariance(P0, n, "filter.P0")
        self.Q0 = as_covariance(Q0, n, "filter.Q0")
        self.R0 = as_covariance(R0, m, "filter.R0")
        self.adaptive = bool(adaptive)
        self.b = float(b)
        self.guard, self.guard_trigger, self.guard_floor = guard, guard_trigger, guard_floor
        self.q_shape, self.adapt = q_shape, adapt
        self.name = name or ("a_ekf" if adaptive else "ekf")
        self._H = np.eye(m, n)  # H = [I_m 0] (D4)
        self._q_mask = q_mask(q_shape, n, m, self.augmented)
        self._floor_r, self._eig_r = _floors(guard_floor, self.R0)
        self._floor_q, self._eig_q = _floors(guard_floor, self.Q0)
        self._gtab = np.array([np.nan])  # Γ_i at index i (Γ_0 undefined), extended on demand
        self._cols, self._width = output_layout(n, m)
        self._extra_cols = tuple((k, self._cols.get(k)) for k in self.block_extras)
        self._no_out = np.empty((0, 1, self._width))
        self._kernel = None
        if isinstance(model, (ArmEulerModel, EulerModel)):  # the compiled steps cover the arm models (kernels.ekf_step)
            shaped = self._q_mask is not None
            consts = model._consts if isinstance(model, ArmEulerModel) else (0.0,) * 5  # ekf_step_arm: unused
            self._kernel = dict(
                arm=model.arm if isinstance(model, EulerModel) else None,  # n joints: ekf_step_arm
                fcfg=np.array([*consts, model.Te, DIVERGENCE_TOL, self._eig_r, self._eig_q, *self._floor_r,
                               *self._floor_q]),
                icfg=np.array([self.augmented, self.adaptive, "r" in adapt, "q" in adapt, GUARD_CODES[guard],
                               TRIGGER_CODES[guard_trigger], shaped], dtype=np.int64),
                fixed=np.ascontiguousarray(np.stack([self.Q0, self._q_mask if shaped else np.ones((n, n))])),
                cols=np.array([self._cols[key].start for key in KERNEL_COLUMNS], dtype=np.int64),  # the kernel's offsets
            )
        self.batch = 0
        self.reset(1)

    # -- Estimator protocol -------------------------------------------------------------------------
    def reset(self, batch: int) -> None:
        """Start ``batch`` runs from x̂0, P0, Q̂0, R̂0; the next call returns x̂0 without an update."""
        if isinstance(batch, (bool, np.bool_)) or not (isinstance(batch, (int, np.integer)) and batch >= 1):
            raise ConfigError("batch", batch, "must be an integer >= 1")
        B, m = int(batch), self.m
        self.batch = B
        self.x = np.tile(self.x0, (B, 1))
        self.P = np.tile(self.P0, (B, 1, 1))
        self.Q = np.tile(self.Q0, (B, 1, 1))
        self.R = np.tile(self.R0, (B, 1, 1))
        self.innovation = np.zeros((B, m))
        self.nis = np.full(B, np.nan)
        self.guard_r = np.zeros(B, dtype=bool)
        self.guard_q = np.zeros(B, dtype=bool)
        self.guard_r_count = np.zeros(B, dtype=np.int64)
        self.guard_q_count = np.zeros(B, dtype=np.int64)
        self.updates = np.zeros(B, dtype=np.int64)
        self.diverged_k = np.full(B, -1, dtype=np.int64)
        self.k = 0
        self._started = False

    def __call__(self, u_prev: np.ndarray, y: np.ndarray) -> EstimateOutput:
        out = np.empty((self.batch, 1, self._width))
        if not self._started:  # k = 0: the initial estimate, no update (blocks.Estimator)
            self._started = True
            self._pack(out[:, 0])
        else:
            self._steps(self._per_run(u_prev, "u_prev"), self._per_run(y, "y"), 0, 0, 1, out, 0)
        return self._output(out[:, 0])

    def output(self) -> EstimateOutput:
        """The current estimate: x̂ (B, n_state), ρ̂ (B, m) or None, and the diagnostics of ``block_extras``
        (views of one fresh (B, width) array; the guard counts as (B, 1) copies)."""
        buf = np.empty((self.batch, self._width))
        self._pack(buf)
        return self._output(buf)

    @property
    def columns(self) -> dict[str, slice]:
        """Where each quantity sits in a packed row (:meth:`run`; :func:`output_layout`)."""
        return dict(self._cols)

    @property
    def width(self) -> int:
        """Columns of a packed row."""
        return self._width

    @property
    def diverged_at(self) -> np.ndarray:
        """(B,): the time of the sample each run was stopped at (``diverged_k · Te``; in samples for a model
        without ``Te``), ``inf`` for a run that has not diverged."""
        Te = float(getattr(self.model, "Te", 1.0))
        return np.where(self.diverged_k >= 0, self.diverged_k * Te, np.inf)

    def _output(self, row: np.ndarray) -> EstimateOutput:
        x = row[:, self._cols["x"]]
        rho = x[:, self.n_state :] if self.augmented else None
        extras = {}
        for key, cols in self._extra_cols:
            if cols is None:  # guard_r_count, guard_q_count: the running totals
                extras[key] = getattr(self, key)[:, None].astype(float)
            else:
                extras[key] = row[:, cols]
        return EstimateOutput(x_hat=x[:, : self.n_state], rho_hat=rho, extras=extras)

    def _pack(self, row: np.ndarray) -> None:
        """Row (B, width) of the packed output from the current attributes (the kernel's own packing)."""
        c = self._cols
        row[:, c["x"]] = self.x
        row[:, c["q_hat_diag"]] = np.diagonal(self.Q, axis1=1, axis2=2)
        row[:, c["r_hat_diag"]] = np.diagonal(self.R, axis1=1, axis2=2)
        row[:, c["p_diag"]] = np.diagonal(self.P, axis1=1, axis2=2)
        row[:, c["innovation"]] = self.innovation
        row[:, c["nis"]] = self.nis[:, None]
        row[:, c["guard_r"]] = self.guard_r[:, None]
        row[:, c["guard_q"]] = self.guard_q[:, None]

    def _per_run(self, a, field_name: str) -> np.ndarray:
        """One sample for every run as (B, 1, ·), float64, C-contiguous."""
        a = np.ascontiguousarray(a, dtype=float)
        if a.size % self.batch:
            raise ConfigError(field_name, a.shape, f"must hold one row per run (batch {self.batch})")
        return a.reshape(self.batch, 1, -1)

    def run(self, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Filter recorded inputs ``u`` (B, N, p) and measurements ``y`` (B, N, m) from a reset.

        Returns the packed rows (B, N, width), row k the estimate at sample k (x̂0 at k = 0, then the
        posterior after ``u[:, k−1]``, ``y[:, k]``); :attr:`columns` says where each quantity sits.
        """
        u = np.ascontiguousarray(u, dtype=float)
        y = np.ascontiguousarray(y, dtype=float)
        B, N = y.shape[:2]
        self.reset(B)
        out = np.empty((B, N, self._width))
        self._pack(out[:, 0])
        if N > 1:
            self._steps(u, y, 0, 1, N - 1, out, 1)
        return out

    # -- filter steps -------------------------------------------------------------------------------
    def gamma(self, k: int) -> float:
        """``Γ_k = (1 − b)/(1 − b^k)`` (Algorithm 2), k >= 1."""
        return (1.0 - self.b) / (1.0 - self.b**k)

    def _gamma_table(self, kmax: int) -> np.ndarray:
        """Γ_0..Γ_kmax (at least) as an array, ``gamma(k)`` at index k, computed once per k."""
        have = self._gtab.shape[0]
        if have <= kmax:
            more = [self.gamma(k) for k in range(have, max(kmax + 1, 2 * have))]
            self._gtab = np.concatenate([self._gtab, more])
        return self._gtab

    def step(self, u_prev: np.ndarray, y: np.ndarray) -> None:
        """Predict with ``u_{k−1}`` (B, p), update with ``y_k`` (B, m) (NaN entries: predict only), then
        adapt Q̂, R̂ if adaptive and stop a diverged run.

        The compiled kernel (`fdd_ftc.kernels.ekf_step`) on the arm model when ``kernels.ENABLED``, else
        :meth:`step_reference`; the two agree to round-off.
        """
        self._steps(self._per_run(u_prev, "u_prev"), self._per_run(y, "y"), 0, 0, 1, self._no_out, 0)

    def _steps(self, u, y, iu0: int, iy0: int, nsteps: int, out: np.ndarray, io0: int) -> None:
        """``nsteps`` samples: step j reads ``u[:, iu0 + j]``, ``y[:, iy0 + j]`` and, if ``out`` has rows,
        packs its output into ``out[:, io0 + j]`` (u, y, out: (B, ·, ·), float64, C-contiguous)."""
        kc = self._kernel
        if kc is None or not kernels.ENABLED:
            for j in range(nsteps):
                self.step_reference(u[:, iu0 + j], y[:, iy0 + j])
                if out.shape[0]:
                    self._pack(out[:, io0 + j])
            return
        if kc["arm"] is not None:  # n joints: the arm's derivatives here (pinocchio), the filter compiled
            arm, m = kc["arm"], self.m
            gtab = self._gamma_table(self.k + nsteps)
            for j in range(nsteps):
                uj = np.ascontiguousarray(u[:, iu0 + j])
                tau = (1.0 - self.x[:, 2 * m:]) * uj if self.augmented else uj  # (I − ρ̂) u (Eq. 16)
                fd = arm.forward_dynamics_derivatives(self.x[:, :m], self.x[:, m:2 * m], tau)
                self.k += 1
                ekf_step_arm(  # every attribute updated in place
                    self.x, self.P, self.Q, self.R, self.innovation, self.nis, self.guard_r, self.guard_q,
                    self.guard_r_count, self.guard_q_count, self.updates, self.diverged_k,
                    uj, np.ascontiguousarray(y[:, iy0 + j]), fd.ddq, fd.d_q, fd.d_dq, fd.minv, self.k, kc["fcfg"],
                    kc["icfg"], gtab, kc["fixed"], out, kc["cols"], io0 + j,
                )
            return
        run_ekf_steps(  # every attribute updated in place; split over threads at large batches (D42)
            self.x, self.P, self.Q, self.R, self.innovation, self.nis, self.guard_r, self.guard_q,
            self.guard_r_count, self.guard_q_count, self.updates, self.diverged_k,
            u, y, iu0, iy0, nsteps, self.k + 1, kc["fcfg"], kc["icfg"], self._gamma_table(self.k + nsteps),
            kc["fixed"], out, kc["cols"], io0,
        )
        self.k += nsteps

    def step_reference(self, u_prev: np.ndarray, y: np.ndarray) -> None:
        """The numpy definition of one sample for every run (any model); new arrays for every attribute."""
        self.update_reference(self.predict_reference(u_prev), y)

    def predict_reference(self, u_prev: np.ndarray) -> Prediction:
        """Time update (Algorithm 1 step 3) of every run; the attributes are left unchanged."""
        u = np.asarray(u_prev, dtype=float).reshape(self.batch, -1)
        with np.errstate(all="ignore"):  # a stopped run computes on NaN
            x_prior, F = self.model.predict(self.x, u)
            FPFt = sym(F @ self.P @ np.swapaxes(F, 1, 2))  # F_{k−1} P⁺_{k−1} F_{k−1}ᵀ, symmetrised (D11)
            P_prior = FPFt + self.Q
        return Prediction(x_prior, P_prior, FPFt, F)

    def update_reference(self, pred: Prediction, y: np.ndarray) -> Update:
        """Measurement update (step 4; predict only where ``y`` has a NaN), noise adaptation (step 6) and the
        divergence test, after :meth:`predict_reference`: sample ``k + 1`` becomes the current one."""
        B, n, m = self.batch, self.n, self.m
        y = np.asarray(y, dtype=float).reshape(B, m)
        self.k += 1
        alive = self.diverged_k < 0
        upd = alive & ~np.isnan(y).any(axis=1)  # the runs with a measurement update
        H, Pm = self._H, pred.P_prior
        with np.errstate(all="ignore"):
            HPHt = H @ Pm @ H.T
            S = HPHt + self.R
            K = np.swapaxes(solve_each(S, H @ Pm), 1, 2)  # K_k = P⁻ Hᵀ S⁻¹ (P⁻, S symmetric)
            xi = y - pred.x_prior @ H.T  # innovation ξ_k
            dx = (K @ np.where(upd[:, None], xi, 0.0)[:, :, None])[:, :, 0]  # K_k ξ_k
            A = np.eye(n) - K @ H
            P_post = sym(A @ Pm @ np.swapaxes(A, 1, 2) + K @ self.R @ np.swapaxes(K, 1, 2))  # Joseph (D9/D11)
            nis = np.einsum("bi,bi->b", xi, solve_each(S, xi[:, :, None])[:, :, 0])  # ξᵀ S⁻¹ ξ
        self.x = np.where(upd[:, None], pred.x_prior + dx, pred.x_prior)
        self.P = np.where(upd[:, None, None], P_post, Pm)
        self.innovation = np.where(upd[:, None], xi, np.nan)
        self.nis = np.where(upd, nis, np.nan)
        self.updates = self.updates + upd
        self.guard_r = np.zeros(B, dtype=bool)
        self.guard_q = np.zeros(B, dtype=bool)
        if self.adaptive:
            with np.errstate(all="ignore"):  # a diverging run's ξ ξᵀ may overflow: it is stopped just below, silently
                self._adapt_reference(np.flatnonzero(upd), xi, dx, HPHt, pred.FPFt)
        self._stop_diverged(alive)
        return Update(K=K, S=S, innovation=self.innovation.copy())

    def _adapt_reference(self, rows, xi, dx, HPHt, FPFt) -> None:
        """Algorithm 2 step 6 with the Eq. 15 guard (D26) and the shape of Q̂ (D25) for the updated ``rows``."""
        g = self._gamma_table(int(self.updates.max()))[self.updates[rows]][:, None, None]
        if "r" in self.adapt:
            v = xi[rows]
            vv = v[:, :, None] * v[:, None, :]  # ξ_k ξ_kᵀ
            R, fired = self._guarded(self.R[rows], vv - HPHt[rows], HPHt[rows], vv, g, self._floor_r, self._eig_r, None)
            self.R = self.R.copy()
            self.R[rows] = R
            self.guard_r[rows] = fired
            self.guard_r_count = self.guard_r_count + self.guard_r
        if "q" in self.adapt:
            v = dx[rows]
            vv = v[:, :, None] * v[:, None, :]  # K ξ ξᵀ Kᵀ
            U = vv + self.P[rows] - FPFt[rows]  # K ξ ξᵀ Kᵀ + P⁺_k − F P⁺_{k−1} Fᵀ
            Q, fired = self._guarded(self.Q[rows], U, FPFt[rows], vv, g, self._floor_q, self._eig_q, self._q_mask)
            self.Q = self.Q.copy()
            self.Q[rows] = Q
            self.guard_q[rows] = fired
            self.guard_q_count = self.guard_q_count + self.guard_q

    def _guarded(self, X, U, T, vv, g, floor, eig_floor, mask):
        """``(estimate, fired)``: the Algorithm 2 update ``(1 − Γ) X + Γ U`` (shaped by ``mask``) where the
        trigger does not fire, else the ``guard`` fallback (module docstring), run by run. ``T`` is Eq. 15's
        term, ``vv`` the biased estimate's ``v vᵀ``."""
        shape = (lambda A: A) if mask is None else (lambda A: np.where(mask == 1.0, A, self.Q0))
        with np.errstate(all="ignore"):
            new = shape((1.0 - g) * X + g * U)
            if self.guard == "off":
                return new, np.zeros(X.shape[0], dtype=bool)
            if self.guard_trigger == "not_pd":
                fired = ~is_positive_definite(new)
            else:
                fired = ~(np.diagonal(new, axis1=1, axis2=2) >= 0).all(axis=1)
            k = X.shape[-1]
            if self.guard == "printed":  # Eq. 15 as printed
                fb = X + g * T
            elif self.guard == "biased":  # biased Sage-Husa, else keep X̂_{k−1}
                fb = shape((1.0 - g) * X + g * vv)
                fb = np.where(is_positive_definite(fb)[:, None, None], fb, X)
            elif self.guard in ("forgetting_abs", "forgetting_max"):
                dU = np.diagonal(U, axis1=1, axis2=2)
                d = np.abs(dU) if self.guard == "forgetting_abs" else np.maximum(dU, floor)
                D = np.zeros_like(X)
                D[:, np.arange(k), np.arange(k)] = d
                fb = (1.0 - g) * X + g * D
            else:  # eig_clip; a non-finite update is left to the divergence test
                fb = new.copy()
                ok = fired & np.isfinite(new).all(axis=(1, 2))
                if ok.any():
                    w, V = np.linalg.eigh(new[ok])
                    f = np.maximum(eig_floor, EIG_CLIP_REL * w[:, -1:])  # max(floor, EIG_CLIP_REL λ_max) (decision)
                    fb[ok] = sym((V * np.maximum(w, f)[:, None, :]) @ np.swapaxes(V, 1, 2))
            fb = shape(fb)
        return np.where(fired[:, None, None], fb, new), fired

    def _stop_diverged(self, alive: np.ndarray) -> None:
        """Stop the runs whose x̂, P (Q̂, R̂) stopped being finite or P positive definite (module docstring)."""
        ok = np.isfinite(self.x).all(axis=1) & np.isfinite(self.P).all(axis=(1, 2))
        if self.adaptive:
            ok &= np.isfinite(self.Q).all(axis=(1, 2)) & np.isfinite(self.R).all(axis=(1, 2))
        ok &= is_positive_definite(np.where(ok[:, None, None], self.P, 1.0), DIVERGENCE_TOL)
        bad = alive & ~ok
        self.diverged_k = np.where(bad, self.k, self.diverged_k)
        self.guard_r_count = self.guard_r_count - (self.guard_r & bad)
        self.guard_q_count = self.guard_q_count - (self.guard_q & bad)
        self.guard_r = self.guard_r & ~bad
        self.guard_q = self.guard_q & ~bad
        for name in ("x", "P", "Q", "R", "innovation", "nis"):
            a = getattr(self, name).copy()
            a[bad] = np.nan
            setattr(self, name, a)
