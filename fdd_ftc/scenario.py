"""Scenarios as data: horizon, sample period, initial state, reference, faults, noise, disturbance, seeds.

A scenario is a frozen dataclass validated on construction, built in Python or loaded from TOML
(`Scenario.from_toml`). Every error names the field, the bad value and the allowed range.

TOML layout (all keys optional; defaults are the paper's set-up, SPEC §1 and §5)::

    name = "example"
    horizon = 20.0          # s
    Te = 0.001              # s, sample period (D3)
    x0 = [0.5, 0.5, 1.5708, 3.1416]
    x_hat0 = [0, 0, 0, 0]   # D8
    seeds = [0, 1, 2]       # or a count: seeds = 30  ->  0..29
    disturbance = 0.0       # dm of D6
    u_max = 200.0           # D5; u_max = false disables saturation
    integrator = "rk4"      # D3
    [arm]                   # D2, see ArmParams
    m1 = 1.0
    [reference]             # D7
    amplitude = [1.0, 1.0]
    [[faults]]              # several allowed, also on the same actuator
    actuator = 1            # 1 or 2
    kind = "step"           # "step" (from start on), "interval" ([start, end)), "ramp" (0 at start -> magnitude at end, held)
    magnitude = 0.7         # ρ in [0, 1)
    start = 10.0
    [[noise]]               # piecewise-constant, first segment starts at 0 (D4)
    start = 0.0
    Q = 1e-4                # scalar -> q I, [a, b] -> diag, [[..],[..]] -> full 2x2
    R = 1e-5
    [sensor]                # encoder dropouts, spikes and faults (fdd_ftc.sensor); default: none
    dropout_probability = 0.01   # per sample; a number (both encoders) or [p1, p2]; a lost sample is NaN
    spike_probability = 0.001    # per sample, outliers of +-spike_size (either sign)
    spike_size = 0.1             # rad
    [[sensor.events]]       # several allowed
    encoder = 1             # 1 or 2
    kind = "dropout"        # "dropout" (NaN), "stuck" (repeats its last output), "bias" (adds value)
    start = 5.0
    end = 6.0               # optional: to the end
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from .errors import ConfigError
from .params import ArmParams
from .plant import INTEGRATORS, Plant
from .reference import Reference
from .sensor import SensorConfig

FAULT_KINDS = ("step", "interval", "ramp")
PAPER_X0 = (0.5, 0.5, math.pi / 2, math.pi)  # Sec. III-B


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def covariance_2x2(value, field_name: str, *, strict: bool = False) -> tuple[tuple[float, float], tuple[float, float]]:
    """Normalise a scalar, a diagonal pair or a 2x2 nested list to a symmetric 2x2 covariance.

    ``strict`` demands positive definite (for a filter's assumed covariance); otherwise positive
    semi-definite is enough (a true noise may be switched off with 0).
    """
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(field_name, value, "must be a number, a pair (diagonal) or a 2x2 matrix") from None
    if a.ndim == 0:
        a = a * np.eye(2)
    elif a.shape == (2,):
        a = np.diag(a)
    if a.shape != (2, 2) or not np.all(np.isfinite(a)):
        raise ConfigError(field_name, value, "must be a finite number, a pair (diagonal) or a 2x2 matrix")
    if not np.allclose(a, a.T, rtol=1e-12, atol=0.0):
        raise ConfigError(field_name, value, "must be symmetric")
    lowest = float(np.linalg.eigvalsh(a).min())
    if strict and lowest <= 0:
        raise ConfigError(field_name, value, "must be positive definite (all eigenvalues > 0)")
    if lowest < -1e-15 * max(1.0, float(np.abs(a).max())):
        raise ConfigError(field_name, value, "must be positive semi-definite (no negative eigenvalue)")
    return (float(a[0, 0]), float(a[0, 1])), (float(a[1, 0]), float(a[1, 1]))


@dataclass(frozen=True)
class Fault:
    """Loss of effectiveness ``ρ`` of one actuator (Eq. 16), as a function of time.

    ``step``: ρ = magnitude for t >= start (abrupt, permanent); ``interval``: magnitude on [start, end)
    (intermittent); ``ramp``: rises linearly from 0 at ``start`` to ``magnitude`` at ``end``, then holds.
    """

    actuator: int
    magnitude: float
    start: float = 0.0
    end: float | None = None
    kind: str = "step"
    where: str = field(default="faults[?]", compare=False, repr=False)  # for error messages only

    def __post_init__(self) -> None:
        w = self.where
        if self.actuator not in (1, 2) or isinstance(self.actuator, bool):
            raise ConfigError(f"{w}.actuator", self.actuator, "must be 1 or 2")
        if self.kind not in FAULT_KINDS:
            raise ConfigError(f"{w}.kind", self.kind, f"must be one of {FAULT_KINDS}")
        if not _finite(self.magnitude) or not 0.0 <= self.magnitude < 1.0:
            raise ConfigError(f"{w}.magnitude", self.magnitude, "ρ must be in [0, 1)")
        if not _finite(self.start) or self.start < 0:
            raise ConfigError(f"{w}.start", self.start, "must be a finite time >= 0 s")
        if self.kind == "step":
            if self.end is not None:
                raise ConfigError(f"{w}.end", self.end, "a 'step' fault is permanent: give no end (use 'interval')")
        else:
            if self.end is None or not _finite(self.end):
                raise ConfigError(f"{w}.end", self.end, f"a '{self.kind}' fault needs a finite end time")
            if self.end <= self.start:
                raise ConfigError(f"{w}.end", self.end, f"must be after start = {self.start}")

    def rho(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        if self.kind == "step":
            return np.where(t >= self.start, self.magnitude, 0.0)
        if self.kind == "interval":
            return np.where((t >= self.start) & (t < self.end), self.magnitude, 0.0)
        frac = np.clip((t - self.start) / (self.end - self.start), 0.0, 1.0)
        return self.magnitude * frac

    @property
    def onset(self) -> float:
        return self.start


@dataclass(frozen=True)
class NoiseSegment:
    """Noise covariances in force from ``start`` on (D4): Q on the velocity states, R on the encoders."""

    start: float
    Q: tuple = ((0.0, 0.0), (0.0, 0.0))
    R: tuple = ((0.0, 0.0), (0.0, 0.0))
    where: str = field(default="noise[?]", compare=False, repr=False)

    def __post_init__(self) -> None:
        if not _finite(self.start) or self.start < 0:
            raise ConfigError(f"{self.where}.start", self.start, "must be a finite time >= 0 s")
        object.__setattr__(self, "Q", covariance_2x2(self.Q, f"{self.where}.Q"))
        object.__setattr__(self, "R", covariance_2x2(self.R, f"{self.where}.R"))


@dataclass(frozen=True)
class NoiseSchedule:
    """Piecewise-constant noise statistics; the first segment starts at t = 0."""

    segments: tuple[NoiseSegment, ...] = (NoiseSegment(0.0),)

    def __post_init__(self) -> None:
        if not self.segments:
            raise ConfigError("noise", [], "needs at least one segment starting at 0")
        if self.segments[0].start != 0.0:
            raise ConfigError("noise[0].start", self.segments[0].start, "the first segment must start at 0")
        for i in range(1, len(self.segments)):
            if self.segments[i].start <= self.segments[i - 1].start:
                raise ConfigError(
                    f"noise[{i}].start", self.segments[i].start, f"must be after noise[{i-1}].start = {self.segments[i-1].start}"
                )

    def segment_index(self, t: np.ndarray) -> np.ndarray:
        starts = np.array([s.start for s in self.segments])
        return np.searchsorted(starts, np.asarray(t, dtype=float), side="right") - 1

    def Q(self, t) -> np.ndarray:
        """True process-noise covariance at ``t``: (2, 2) or (N, 2, 2)."""
        return np.array([s.Q for s in self.segments])[self.segment_index(t)]

    def R(self, t) -> np.ndarray:
        """True measurement-noise covariance at ``t``: (2, 2) or (N, 2, 2)."""
        return np.array([s.R for s in self.segments])[self.segment_index(t)]


def _vector(value, n: int, field_name: str) -> tuple[float, ...]:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != n:
        raise ConfigError(field_name, value, f"must be a list of {n} finite numbers")
    if not all(_finite(v) for v in value):
        raise ConfigError(field_name, value, f"must be a list of {n} finite numbers")
    return tuple(float(v) for v in value)


@dataclass(frozen=True)
class Scenario:
    """Everything a closed-loop run needs besides the blocks themselves."""

    name: str = "example"
    horizon: float = 20.0
    Te: float = 1e-3
    x0: tuple[float, float, float, float] = PAPER_X0
    x_hat0: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # D8
    reference: Reference = Reference()
    faults: tuple[Fault, ...] = ()
    noise: NoiseSchedule = NoiseSchedule()
    arm: ArmParams = ArmParams()
    disturbance: float = 0.0  # dm, D6
    u_max: float | None = 200.0  # D5
    integrator: str = "rk4"  # D3
    seeds: tuple[int, ...] = (0,)
    sensor: SensorConfig = SensorConfig()  # D4 encoders; dropouts, spikes, sensor events (fdd_ftc.sensor)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError("name", self.name, "must be a non-empty string")
        if not _finite(self.Te) or self.Te <= 0:
            raise ConfigError("Te", self.Te, "sample period must be > 0 s")
        if not _finite(self.horizon) or self.horizon < self.Te:
            raise ConfigError("horizon", self.horizon, f"must be >= Te = {self.Te} s")
        object.__setattr__(self, "x0", _vector(self.x0, 4, "x0"))
        object.__setattr__(self, "x_hat0", _vector(self.x_hat0, 4, "x_hat0"))
        if not _finite(self.disturbance) or self.disturbance < 0:
            raise ConfigError("disturbance", self.disturbance, "dm must be >= 0")
        if self.u_max is not None and (not _finite(self.u_max) or self.u_max <= 0):
            raise ConfigError("u_max", self.u_max, "must be > 0 N m (or false for no saturation)")
        if self.integrator not in INTEGRATORS:
            raise ConfigError("integrator", self.integrator, f"must be one of {INTEGRATORS}")
        seeds = tuple(self.seeds)
        if not seeds or not all(isinstance(s, (int, np.integer)) and not isinstance(s, bool) and s >= 0 for s in seeds):
            raise ConfigError("seeds", self.seeds, "must be a non-empty list of integers >= 0 (or a count > 0)")
        if len(set(seeds)) != len(seeds):
            raise ConfigError("seeds", self.seeds, "must not repeat a seed")
        object.__setattr__(self, "seeds", tuple(int(s) for s in seeds))
        object.__setattr__(self, "faults", tuple(self.faults))
        if not isinstance(self.sensor, SensorConfig):
            raise ConfigError("sensor", self.sensor, "must be a fdd_ftc.sensor.SensorConfig")

    # -- derived quantities -------------------------------------------------------------------------
    @property
    def n_steps(self) -> int:
        return int(round(self.horizon / self.Te))

    def times(self) -> np.ndarray:
        """Sample times ``t_k = k Te``, k = 0..n_steps."""
        return np.arange(self.n_steps + 1) * self.Te

    def rho(self, t) -> np.ndarray:
        """True fault ``ρ(t)``: (2,) or (N, 2). Faults on one actuator compound: 1 − ρ = Π (1 − ρ_j)."""
        t = np.asarray(t, dtype=float)
        keep = np.ones(t.shape + (2,))
        for f in self.faults:
            keep[..., f.actuator - 1] *= 1.0 - f.rho(t)
        return 1.0 - keep

    def plant(self) -> Plant:
        return Plant(self.arm, u_max=self.u_max, disturbance_amplitude=self.disturbance, integrator=self.integrator)

    def with_(self, **changes) -> "Scenario":
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    # -- (de)serialisation ------------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: dict) -> "Scenario":
        data = dict(data)
        allowed = {f.name for f in fields(cls)}
        for key in data:
            if key not in allowed:
                raise ConfigError(key, data[key], f"unknown scenario field; allowed: {', '.join(sorted(allowed))}")
        kw: dict = {}
        for key in ("name", "horizon", "Te", "x0", "x_hat0", "disturbance", "integrator"):
            if key in data:
                kw[key] = data[key]
        if "u_max" in data:
            kw["u_max"] = None if data["u_max"] is False else data["u_max"]
        if "seeds" in data:
            s = data["seeds"]
            if isinstance(s, int) and not isinstance(s, bool):
                if s <= 0:
                    raise ConfigError("seeds", s, "a seed count must be > 0")
                s = range(s)
            elif not isinstance(s, (list, tuple)):
                raise ConfigError("seeds", s, "must be a list of integers >= 0 or a count > 0")
            kw["seeds"] = tuple(s)
        if "arm" in data:
            kw["arm"] = _build(ArmParams, data["arm"], "arm")
        if "reference" in data:
            kw["reference"] = _build(Reference, data["reference"], "reference", tuple_fields=True)
        if "faults" in data:
            kw["faults"] = tuple(
                _build(Fault, f, f"faults[{i}]", extra={"where": f"faults[{i}]"}) for i, f in enumerate(_list(data["faults"], "faults"))
            )
        if "sensor" in data:
            kw["sensor"] = SensorConfig.from_dict(data["sensor"])
        if "noise" in data:
            kw["noise"] = NoiseSchedule(
                tuple(
                    _build(NoiseSegment, s, f"noise[{i}]", extra={"where": f"noise[{i}]"})
                    for i, s in enumerate(_list(data["noise"], "noise"))
                )
            )
        return cls(**kw)

    @classmethod
    def from_toml(cls, path: str | Path) -> "Scenario":
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise ConfigError("scenario file", str(path), "does not exist") from None
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError("scenario file", str(path), f"is not valid TOML ({exc})") from None
        return cls.from_dict(data)

    def to_dict(self) -> dict:
        """Plain-data form (TOML/JSON friendly) of this scenario; ``from_dict`` inverts it."""
        d = {
            "name": self.name,
            "horizon": self.horizon,
            "Te": self.Te,
            "x0": list(self.x0),
            "x_hat0": list(self.x_hat0),
            "seeds": list(self.seeds),
            "disturbance": self.disturbance,
            "u_max": False if self.u_max is None else self.u_max,
            "integrator": self.integrator,
            "arm": asdict(self.arm),
            "reference": {k: list(v) for k, v in asdict(self.reference).items()},
            "faults": [
                {k: v for k, v in (("actuator", f.actuator), ("kind", f.kind), ("magnitude", f.magnitude), ("start", f.start), ("end", f.end)) if v is not None}
                for f in self.faults
            ],
            "noise": [{"start": s.start, "Q": [list(r) for r in s.Q], "R": [list(r) for r in s.R]} for s in self.noise.segments],
            "sensor": self.sensor.to_dict(),
        }
        return d


def _list(value, name: str) -> list:
    if not isinstance(value, (list, tuple)):
        raise ConfigError(name, value, "must be an array of tables ([[...]] in TOML)")
    return list(value)


def _build(cls, data, name: str, *, extra: dict | None = None, tuple_fields: bool = False):
    if not isinstance(data, dict):
        raise ConfigError(name, data, "must be a table")
    allowed = {f.name for f in fields(cls)} - {"where"}
    for key in data:
        if key not in allowed:
            raise ConfigError(f"{name}.{key}", data[key], f"unknown field; allowed: {', '.join(sorted(allowed))}")
    kw = {k: (tuple(v) if tuple_fields and isinstance(v, list) else v) for k, v in data.items()}
    try:
        return cls(**kw, **(extra or {}))
    except TypeError as exc:  # a missing required field
        raise ConfigError(name, data, f"is incomplete ({exc})") from None
