"""Validated controller gains (SPEC §3), broadcastable per joint and per run.

Every gain may be given as

- a scalar (the same for both joints and every run),
- a per-joint pair, shape ``(2,)``,
- a per-run table, shape ``(B, 2)`` — E7 tunes a whole optimiser population in one batched simulation.

Gains are stored as read-only float arrays of the shape they were given, so they broadcast against the
controller's ``(B, 2)`` error arrays. Invalid values raise :class:`fdd_ftc.errors.ConfigError` whose
message names the gain (with the run/joint index for arrays), the value and the rule that failed, e.g.
``ntsc.p = 4: p and q must be odd positive integers``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ..errors import ConfigError
from ..validate import choice, numeric_array

NTSC_VARIANTS = ("derived", "printed")
RHO_MAX_DEFAULT = 0.95  # D16


def _as_gain(prefix: str, name: str, value) -> np.ndarray:
    """Convert to a read-only float array of shape (), (2,) or (B, 2)."""
    arr = numeric_array(value, f"{prefix}.{name}")  # bools, strings ("5") and complex refused, not converted
    if not (arr.ndim == 0 or (arr.ndim in (1, 2) and arr.shape[-1] == 2 and arr.size > 0)):
        raise ConfigError(
            f"{prefix}.{name}", value, f"shape {arr.shape} not allowed: use a scalar, (2,) per joint or (B, 2) per run"
        )
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{prefix}.{name}", _first(arr, ~np.isfinite(arr))[1], "must be finite")
    arr.setflags(write=False)
    return arr


def _first(arr: np.ndarray, bad: np.ndarray) -> tuple[str, object]:
    """Index suffix and value of the first offending element (``""`` and the value for a scalar)."""
    if arr.ndim == 0:
        v = arr.item()
        return "", int(v) if float(v).is_integer() else v
    idx = tuple(int(i) for i in np.argwhere(bad)[0])
    v = arr[idx].item()
    return "[" + ", ".join(map(str, idx)) + "]", int(v) if float(v).is_integer() else v


def _check(prefix: str, name: str, arr: np.ndarray, bad: np.ndarray, rule: str) -> None:
    bad = np.broadcast_to(bad, arr.shape)
    if np.any(bad):
        suffix, v = _first(arr, bad)
        raise ConfigError(f"{prefix}.{name}{suffix}", v, rule)


def _batch_of(prefix: str, arrays: dict[str, np.ndarray]) -> int | None:
    """The common run count B of the per-run gains, or None when all are scalar/per-joint."""
    batch = None
    for name, arr in arrays.items():
        if arr.ndim == 2:
            if batch is not None and arr.shape[0] != batch:
                raise ConfigError(
                    f"{prefix}.{name}", f"shape {arr.shape}", f"per-run gains must share one run count B = {batch}"
                )
            batch = arr.shape[0]
    return batch


class _Gains:
    """Shared behaviour: the per-run count and a check against the simulation's batch size."""

    _prefix = "gains"

    @property
    def batch(self) -> int | None:
        return _batch_of(self._prefix, {f.name: getattr(self, f.name) for f in fields(self) if f.name != "variant"})

    def check_batch(self, batch: int) -> None:
        """Raise ConfigError if per-run gains do not match ``batch`` runs."""
        b = self.batch
        if b is not None and b != batch:
            raise ConfigError(f"{self._prefix}", f"B = {b}", f"per-run gains must have one row per run (batch {batch})")


@dataclass(frozen=True, eq=False)
class NTSCGains(_Gains):
    """Gains of the non-singular terminal synergetic controller (Eqs. 21-25, D13-D15).

    ``β > 0``, ``p, q`` odd positive integers with ``1 < p/q < 2`` (Eq. 21), ``μ > 0`` (Eq. 23),
    ``ε > 0`` the regularisation of ``|ė|^{1−p/q}`` (D14), ``dm ≥ 0`` the amplitude of the robustness term
    ``dm tanh(ψ/φ)`` and ``φ > 0`` its boundary width (D15). Defaults before tuning: β = 5, p = 5, q = 3,
    μ = 0.05 (SPEC §3), ε = 1e-3 (D14), dm = 0 (no disturbance bound assumed), φ = 0.01 (D15).

    ``variant``: ``"derived"`` (D14: exponent ``1 − p/q``, the law that follows from Eq. 24) or
    ``"printed"`` (exponent ``1 − q/p`` as printed in Eqs. 25 and 29).
    """

    beta: object = 5.0
    p: object = 5
    q: object = 3
    mu: object = 0.05
    eps: object = 1e-3
    dm: object = 0.0
    phi: object = 0.01
    variant: str = "derived"

    _prefix = "ntsc"

    def __post_init__(self) -> None:
        pre = self._prefix
        arrs = {}
        for name in ("beta", "p", "q", "mu", "eps", "dm", "phi"):
            arrs[name] = _as_gain(pre, name, getattr(self, name))
            object.__setattr__(self, name, arrs[name])
        for name in ("p", "q"):
            a = arrs[name]
            _check(pre, name, a, (a <= 0) | (a != np.round(a)) | (np.mod(np.round(a), 2) != 1),
                   "p and q must be odd positive integers")
        ratio_p, ratio_q = np.broadcast_arrays(arrs["p"], arrs["q"])
        ratio = ratio_p / ratio_q
        if np.any((ratio <= 1) | (ratio >= 2)):
            suffix, _ = _first(ratio, (ratio <= 1) | (ratio >= 2))
            idx = tuple(int(i) for i in suffix.strip("[]").split(", ")) if suffix else ()
            raise ConfigError(
                f"{pre}.p/q{suffix}", f"{int(ratio_p[idx])}/{int(ratio_q[idx])}", "must satisfy 1 < p/q < 2 (Eq. 21)"
            )
        for name, rule in (("beta", "β must be > 0"), ("mu", "μ must be > 0 (Eq. 23)"),
                           ("eps", "ε must be > 0 (D14)"), ("phi", "φ must be > 0 (D15)")):
            _check(pre, name, arrs[name], arrs[name] <= 0, rule)
        _check(pre, "dm", arrs["dm"], arrs["dm"] < 0, "dm must be >= 0 (D15)")
        choice(self.variant, f"{pre}.variant", NTSC_VARIANTS)
        _ = self.batch  # per-run shapes must agree
        # derived constants used every sample (not fields)
        ratio = arrs["p"] / arrs["q"]
        object.__setattr__(self, "ratio", ratio)  # p/q
        object.__setattr__(self, "k", arrs["q"] * arrs["beta"] / arrs["p"])  # qβ/p
        object.__setattr__(self, "expo", 1.0 - ratio if self.variant == "derived" else 1.0 - 1.0 / ratio)  # D14

    def replace(self, **changes) -> NTSCGains:
        kw = {f.name: getattr(self, f.name) for f in fields(self)}
        kw.update(changes)
        return NTSCGains(**kw)


@dataclass(frozen=True, eq=False)
class SMCGains(_Gains):
    """Gains of conventional sliding mode control: ``s = ė + λ e`` with ``λ > 0``, switching gain ``k > 0``.

    Defaults ``λ = 5``, ``k = 5`` (SPEC §3).
    """

    lam: object = 5.0
    k: object = 5.0

    _prefix = "smc"

    def __post_init__(self) -> None:
        for name, rule in (("lam", "λ must be > 0"), ("k", "k must be > 0")):
            a = _as_gain(self._prefix, name, getattr(self, name))
            object.__setattr__(self, name, a)
            _check(self._prefix, name, a, a <= 0, rule)
        _ = self.batch

    def replace(self, **changes) -> SMCGains:
        kw = {f.name: getattr(self, f.name) for f in fields(self)}
        kw.update(changes)
        return SMCGains(**kw)
