"""Scenarios as data: horizon, sample period, initial state, reference, faults, noise, disturbance, seeds.

A scenario is a frozen dataclass validated on construction, built in Python or loaded from TOML
(`Scenario.from_toml`). Every error names the field, the bad value and the allowed range
(`fdd_ftc.validate`); numbers may be Python or numpy scalars, lists may be numpy arrays, booleans and
strings are never taken for numbers. Decisions on inputs SPEC leaves open:

- ``horizon`` must be a whole number of samples ``Te`` (up to round-off, 1e-6 of a sample); it is never
  rounded silently. One run must fit in memory (``n_steps`` samples) or the scenario is refused.
- ``seeds``: a count ``n`` (-> ``0..n-1``, in Python as in TOML) or distinct integers >= 0; a float seed is
  refused, never truncated.
- faults on one actuator compound, ``1 − ρ = Π (1 − ρ_j)``; the compound ρ must stay < 1 at every time
  (many faults of 0.99 reach 1.0 exactly in floating point: refused). A fault or noise change after the
  horizon is allowed (a short run of a longer scenario) and simply never happens.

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

import json
import math
import re
from dataclasses import MISSING, asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from . import validate
from .errors import ConfigError
from .noise import ScheduledFactors
from .params import ArmParams
from .plant import INTEGRATORS, Plant
from .reference import Reference
from .sensor import SensorConfig
from .validate import choice, integer, real, real_vector

FAULT_KINDS = ("step", "interval", "ramp")
PAPER_X0 = (0.5, 0.5, math.pi / 2, math.pi)  # Sec. III-B
STEP_TOLERANCE = 1e-6  # horizon/Te may miss a whole number of samples by this much (round-off), no more
MIN_BYTES_PER_RUN_STEP = 80  # what any run stores per sample: state (4), measurement, torque, applied torque (2 each)


def _put(obj, name: str, value) -> None:
    """Store the validated, normalised value on a frozen dataclass."""
    object.__setattr__(obj, name, value)


def covariance_2x2(value, field_name: str, *, strict: bool = False) -> tuple[tuple[float, float], tuple[float, float]]:
    """Normalise a scalar, a diagonal pair or a 2x2 nested list to a symmetric 2x2 covariance.

    ``strict`` demands positive definite (for a filter's assumed covariance); otherwise positive
    semi-definite is enough (a true noise may be switched off with 0).
    """
    return covariance_nxn(value, field_name, 2, strict=strict)


def covariance_nxn(value, field_name: str, n: int, *, strict: bool = False) -> tuple[tuple[float, ...], ...]:
    """:func:`covariance_2x2` for ``n`` joints: a scalar, ``n`` numbers (diagonal) or an n x n nested list."""
    shape = "a pair (diagonal) or a 2x2 matrix" if n == 2 else f"{n} numbers (diagonal) or a {n}x{n} matrix"
    a = validate.numeric_array(value, field_name, f"must be a number, {shape}")
    if a.ndim == 0:
        a = a * np.eye(n)
    elif a.shape == (n,):
        a = np.diag(a)
    if a.shape != (n, n) or not np.all(np.isfinite(a)):
        raise ConfigError(field_name, value, f"must be a finite number, {shape}")
    if not np.allclose(a, a.T, rtol=1e-12, atol=0.0):
        raise ConfigError(field_name, value, "must be symmetric")
    lowest = float(np.linalg.eigvalsh(a).min())
    if strict and lowest <= 0:
        raise ConfigError(field_name, value, "must be positive definite (all eigenvalues > 0)")
    if lowest < -1e-15 * max(1.0, float(np.abs(a).max())):
        raise ConfigError(field_name, value, "must be positive semi-definite (no negative eigenvalue)")
    return tuple(tuple(float(v) for v in row) for row in a)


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
    n_actuators: int = field(default=2, compare=False, repr=False)  # actuators of the arm (2: the paper's arm)

    def __post_init__(self) -> None:
        w = self.where
        n = self.n_actuators
        rule = "must be the integer 1 or 2" if n == 2 else f"must be an integer in 1..{n}"
        _put(self, "actuator", integer(self.actuator, f"{w}.actuator", rule, choices=tuple(range(1, n + 1))))
        _put(self, "kind", choice(self.kind, f"{w}.kind", FAULT_KINDS))
        _put(self, "magnitude", real(self.magnitude, f"{w}.magnitude", "ρ must be in [0, 1)", low=0.0, high=1.0, high_open=True))
        _put(self, "start", real(self.start, f"{w}.start", "must be a finite time >= 0 s", low=0.0))
        if self.kind == "step":
            if self.end is not None:
                raise ConfigError(f"{w}.end", self.end, "a 'step' fault is permanent: give no end (use 'interval')")
        else:
            if self.end is None:
                raise ConfigError(f"{w}.end", self.end, f"a '{self.kind}' fault needs a finite end time")
            _put(self, "end", real(self.end, f"{w}.end", f"a '{self.kind}' fault needs a finite end time"))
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


def compound_rho(faults, t, n: int) -> np.ndarray:
    """True fault ``ρ(t)`` of ``n`` actuators: (n,) or (N, n). Faults on one actuator compound:
    1 − ρ = Π (1 − ρ_j)."""
    t = np.asarray(t, dtype=float)
    keep = np.ones(t.shape + (n,))
    for f in faults:
        keep[..., f.actuator - 1] *= 1.0 - f.rho(t)
    return 1.0 - keep


def check_compound_fault(faults, n: int) -> None:
    """The compound ρ of each of ``n`` actuators stays < 1 at all times (the arm keeps some authority, Eq. 16).

    Between breakpoints every factor ``1 − ρ_j(t)`` is constant or falls linearly, so the compound ρ is
    largest at a start/end time or just before an end (an interval fault's ``[start, end)``): checking
    those times with :func:`compound_rho` itself (same arithmetic as the plant sees) covers every time.
    """
    if not faults:
        return
    ends = np.array([f.end for f in faults if f.end is not None], dtype=float)
    t = np.concatenate([[f.start for f in faults], ends, np.nextafter(ends, -np.inf)])
    rho = compound_rho(faults, t, n)
    for j in range(n):
        if rho[:, j].max() >= 1.0:
            on = [f.magnitude for f in faults if f.actuator == j + 1]
            k = int(np.argmax(rho[:, j]))
            raise ConfigError(
                f"faults on actuator {j + 1}", on,
                f"{len(on)} faults compound to ρ = 1 − Π(1 − ρ_j) = {rho[k, j]:.17g} at t = {t[k]:g} s; it must stay < 1",
            )


@dataclass(frozen=True)
class NoiseSegment:
    """Noise covariances in force from ``start`` on (D4): Q on the velocity states, R on the encoders;
    ``n_joints`` x ``n_joints`` each (2 on the paper's arm; an n-joint `fdd_ftc.arm_scenario.ArmScenario`, D35)."""

    start: float
    Q: object = 0.0
    R: object = 0.0
    where: str = field(default="noise[?]", compare=False, repr=False)
    n_joints: int = field(default=2, compare=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", real(self.start, f"{self.where}.start", "must be a finite time >= 0 s", low=0.0))
        object.__setattr__(self, "Q", covariance_nxn(self.Q, f"{self.where}.Q", self.n_joints))
        object.__setattr__(self, "R", covariance_nxn(self.R, f"{self.where}.R", self.n_joints))


@dataclass(frozen=True)
class NoiseSchedule:
    """Piecewise-constant noise statistics; the first segment starts at t = 0."""

    segments: tuple[NoiseSegment, ...] = (NoiseSegment(0.0),)

    def __post_init__(self) -> None:
        if not isinstance(self.segments, (list, tuple)) or not all(isinstance(s, NoiseSegment) for s in self.segments):
            raise ConfigError("noise", self.segments, "must be a list of NoiseSegment, the first starting at 0")
        object.__setattr__(self, "segments", tuple(self.segments))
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
        _put(self, "name", validate.text(self.name, "name"))
        _put(self, "Te", real(self.Te, "Te", "sample period must be a number > 0 s", low=0.0, low_open=True))
        _put(self, "horizon", real(self.horizon, "horizon", f"must be a number >= Te = {self.Te} s", low=self.Te))
        self._check_samples()
        _put(self, "x0", real_vector(self.x0, 4, "x0"))
        _put(self, "x_hat0", real_vector(self.x_hat0, 4, "x_hat0"))
        _put(self, "disturbance", real(self.disturbance, "disturbance", "dm must be a number >= 0", low=0.0))
        if self.u_max is not None:
            _put(self, "u_max", real(self.u_max, "u_max", "must be > 0 N m (or false for no saturation)", low=0.0, low_open=True))
        _put(self, "integrator", choice(self.integrator, "integrator", INTEGRATORS))
        if validate.is_integer(self.seeds) and self.seeds > 0:  # a count: its batch must fit before the tuple is built
            self.require_memory(int(self.seeds), MIN_BYTES_PER_RUN_STEP, "the scenario's seeds")
        _put(self, "seeds", validate.seeds(self.seeds, "seeds"))
        self.require_memory(len(self.seeds), MIN_BYTES_PER_RUN_STEP, "the scenario's seeds")  # simulate runs them all
        for name, cls in (("reference", Reference), ("noise", NoiseSchedule), ("arm", ArmParams)):
            if not isinstance(getattr(self, name), cls):
                raise ConfigError(name, getattr(self, name), f"must be a {cls.__name__} object")
        if isinstance(self.faults, (Fault, str, bytes, dict)) or not isinstance(self.faults, (list, tuple)):
            raise ConfigError("faults", self.faults, "must be a tuple of Fault (several allowed, also on one actuator)")
        for i, f in enumerate(self.faults):
            if not isinstance(f, Fault):
                raise ConfigError(f"faults[{i}]", f, "must be a Fault")
            if f.actuator > 2:  # a fault built for a larger arm (n_actuators > 2)
                raise ConfigError(f"faults[{i}].actuator", f.actuator, "must be the integer 1 or 2")
        _put(self, "faults", tuple(self.faults))
        self._check_compound_fault()
        if not isinstance(self.sensor, SensorConfig):
            raise ConfigError("sensor", self.sensor, "must be a fdd_ftc.sensor.SensorConfig")

    def _check_samples(self) -> None:
        """horizon = n Te for a whole n (up to round-off; never rounded silently), and one run fits in memory."""
        ratio = self.horizon / self.Te
        if not math.isfinite(ratio):
            raise ConfigError("horizon", self.horizon, f"horizon/Te is not a finite number of samples (Te = {self.Te} s)")
        n = round(ratio)
        validate.require_memory(
            float(n + 1) * MIN_BYTES_PER_RUN_STEP, "horizon", self.horizon,
            f"one run of horizon/Te = {n:.3g} samples (Te = {self.Te:g} s)", hint="use a shorter horizon or a larger Te",
        )
        if abs(ratio - n) > STEP_TOLERANCE:
            below, above = math.floor(ratio) * self.Te, math.ceil(ratio) * self.Te
            raise ConfigError(
                "horizon", self.horizon,
                f"must be a whole number of samples Te = {self.Te:g} s (horizon/Te = {ratio:.6g}); e.g. {below:.10g} or {above:.10g}",
            )

    def _check_compound_fault(self) -> None:
        """The compound ρ of each actuator stays < 1 at all times (the arm keeps some authority, Eq. 16).

        Between breakpoints every factor ``1 − ρ_j(t)`` is constant or falls linearly, so the compound ρ is
        largest at a start/end time or just before an end (an interval fault's ``[start, end)``): checking
        those times with `rho` itself (same arithmetic as the plant sees) covers every time.
        """
        check_compound_fault(self.faults, 2)

    # -- derived quantities -------------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Joints (and actuators) of the paper's planar arm: 2 (an n-joint arm: `fdd_ftc.arm_scenario.ArmScenario`)."""
        return 2

    def noise_schedule(self) -> NoiseSchedule:
        """The true noise, Q(t) and R(t) (D4); the loop's sensor and process-noise blocks draw from it."""
        return self.noise

    def noise_factors(self, cov: str) -> ScheduledFactors:
        """The factors ``L(t_k)`` of ``cov`` ("Q" or "R"): the eigen-factors of each segment's covariance (D4)."""
        return ScheduledFactors(self.noise, cov, self.Te)

    @property
    def n_steps(self) -> int:
        return int(round(self.horizon / self.Te))  # a whole number up to round-off (checked on construction)

    def require_memory(self, runs: int, bytes_per_run_step: float, what: str = "this simulation") -> None:
        """Refuse (ConfigError on ``seeds``) ``runs`` runs of ``bytes_per_run_step`` per sample that would not fit."""
        validate.require_memory(
            float(runs) * (self.n_steps + 1) * bytes_per_run_step, "seeds", runs,
            f"{what} ({runs} runs x {self.n_steps + 1} samples)",
        )

    def times(self) -> np.ndarray:
        """Sample times ``t_k = k Te``, k = 0..n_steps."""
        return np.arange(self.n_steps + 1) * self.Te

    def rho(self, t) -> np.ndarray:
        """True fault ``ρ(t)``: (2,) or (N, 2). Faults on one actuator compound: 1 − ρ = Π (1 − ρ_j)."""
        return compound_rho(self.faults, t, 2)

    def plant(self) -> Plant:
        return Plant(self.arm, u_max=self.u_max, disturbance_amplitude=self.disturbance, integrator=self.integrator)

    def with_(self, **changes) -> "Scenario":
        """A copy with some fields changed (validated again)."""
        allowed = {f.name for f in fields(self)}
        for key in changes:
            if key not in allowed:
                raise ConfigError(_key(key), changes[key], f"unknown scenario field; allowed: {', '.join(sorted(allowed))}")
        return replace(self, **changes)

    # -- (de)serialisation ------------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: dict) -> "Scenario":
        if not isinstance(data, dict):
            raise ConfigError("scenario", data, "must be a table (a dict of scenario fields)")
        data = dict(data)
        allowed = {f.name for f in fields(cls)}
        for key in data:
            if key not in allowed:
                raise ConfigError(_key(key), data[key], f"unknown scenario field; allowed: {', '.join(sorted(allowed))}")
        kw: dict = {}
        for key in ("name", "horizon", "Te", "x0", "x_hat0", "disturbance", "integrator"):
            if key in data:
                kw[key] = data[key]
        if "u_max" in data:
            kw["u_max"] = None if data["u_max"] is False else data["u_max"]
        if "seeds" in data:
            kw["seeds"] = data["seeds"]  # a count or a list: Scenario validates both
        if "arm" in data:
            kw["arm"] = _build(ArmParams, data["arm"], "arm")
        if "reference" in data:
            kw["reference"] = _build(Reference, data["reference"], "reference")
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
        """Load a TOML scenario (UTF-8, a byte-order mark allowed); errors name the file and the entry."""
        return validate.build_from_toml_file(path, cls.from_dict)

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


_BARE_KEY = re.compile(r"[A-Za-z0-9_-]{1,40}")


def _key(key) -> str:
    """An unknown key as the message shows it: bare if TOML would write it bare, else quoted and shortened
    (``""``, a key with spaces or a newline stays one readable line)."""
    if isinstance(key, str) and _BARE_KEY.fullmatch(key):
        return key
    text = json.dumps(str(key), ensure_ascii=True)
    return text if len(text) <= 42 else text[:38] + '..."'


def _build(cls, data, name: str, *, extra: dict | None = None):
    if not isinstance(data, dict):
        raise ConfigError(name, data, "must be a table")
    allowed = {f.name for f in fields(cls)} - {"where", "n_actuators", "n_joints", "n_encoders"}
    for key in data:
        if key not in allowed:
            raise ConfigError(f"{name}.{_key(key)}", data[key], f"unknown field; allowed: {', '.join(sorted(allowed))}")
    missing = [f.name for f in fields(cls) if f.default is MISSING and f.default_factory is MISSING and f.name not in data]
    if missing:
        raise ConfigError(name, data, f"missing required field(s): {', '.join(missing)}")
    return cls(**data, **(extra or {}))
