"""The joint-encoder sensor: its configuration (a scenario's ``[sensor]`` table) and the sensor block.

The block (:class:`EncoderSensor`, protocol ``fdd_ftc.blocks.Sensor``) measures, per sample ``t_k = k Te``::

    y_k = [θ1, θ2]_k + v_k,   v_k = L_R(t_k) z_k,   L_R L_Rᵀ = R(t_k),   z_k ~ N(0, I2)        (D4)

(``z_k``: columns 2-3 of the loop's :class:`fdd_ftc.noise.WhiteNoise`; on an n-joint arm ``y_k = θ_k + v_k``
with n encoders and columns n..2n−1, D35), then per encoder, in this order:

1. events (``[[sensor.events]]``) on ``[start, end)``: ``"bias"`` adds ``value``; ``"stuck"`` repeats the
   encoder's last output before the event (after noise and bias; the first sample's own value when the event
   starts at 0); ``"dropout"`` gives NaN;
2. spikes (outliers): with probability ``spike_probability`` per sample, ``± spike_size`` (either sign with
   probability 1/2) is added;
3. dropouts: with probability ``dropout_probability`` per sample, NaN.

A dropout is passed on as NaN: the estimator sees it (a filter should predict only for that sample). The
computed-torque, SMC and NTSC controllers fed the *true* state (``feedback="true"``) never see the measurement.

Randomness of dropouts and spikes (decision, SPEC is silent): a stream of its own per seed,
``default_rng(SeedSequence((seed, SENSOR_STREAM)))``, 3 uniforms per encoder and sample (dropout, spike,
sign; drawn as (3, n) per sample), drawn whenever any probability is > 0. So switching dropouts or spikes on never changes the noise
values ``v_k`` (or ``w_k``), and the spikes do not move when the dropout probability changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .blocks import SensorOutput
from .errors import ConfigError
from .noise import CHUNK, ScheduledFactors, WhiteNoise, apply_factor, sensor_columns

EVENT_KINDS = ("dropout", "stuck", "bias")
SENSOR_STREAM = 1  # SeedSequence((seed, SENSOR_STREAM)) seeds the dropout/spike draws


def _number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool) and math.isfinite(v)


def _per_encoder(value, name: str, low: float, high: float, n: int = 2) -> tuple[float, ...]:
    """A number (every encoder) or one per encoder (a pair on the paper's arm), each in [low, high]."""
    items = (value,) * n if _number(value) else value
    which = "a pair of them (encoder 1, encoder 2)" if n == 2 else f"{n} of them (one per encoder)"
    rule = f"must be a number in [{low:g}, {high:g}] or {which}"
    if isinstance(items, (str, bytes)) or not hasattr(items, "__len__") or len(items) != n:
        raise ConfigError(name, value, rule)
    if not all(_number(v) and low <= v <= high for v in items):
        raise ConfigError(name, value, rule)
    return tuple(float(v) for v in items)


def _encoder_count(n) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ConfigError("sensor.n_encoders", n, "must be an integer >= 1 (the arm's joints)")
    return int(n)


@dataclass(frozen=True)
class SensorEvent:
    """A sensor fault or a planned outage of one encoder on ``[start, end)`` (``end=None``: to the end);
    ``n_encoders`` the arm's (2 on the paper's arm)."""

    encoder: int
    kind: str
    start: float = 0.0
    end: float | None = None
    value: float = 0.0  # the bias (rad) of a "bias" event
    where: str = field(default="sensor.events[?]", compare=False, repr=False)  # for error messages only
    n_encoders: int = field(default=2, compare=False, repr=False)

    def __post_init__(self) -> None:
        w = self.where
        n = _encoder_count(self.n_encoders)
        if isinstance(self.encoder, bool) or self.encoder not in range(1, n + 1):
            raise ConfigError(f"{w}.encoder", self.encoder, "must be 1 or 2" if n == 2 else f"must be an integer in 1..{n}")
        if self.kind not in EVENT_KINDS:
            raise ConfigError(f"{w}.kind", self.kind, f"must be one of {EVENT_KINDS}")
        if not _number(self.start) or self.start < 0:
            raise ConfigError(f"{w}.start", self.start, "must be a finite time >= 0 s")
        if self.end is not None and (not _number(self.end) or self.end <= self.start):
            raise ConfigError(f"{w}.end", self.end, f"must be a finite time after start = {self.start} s (or omitted)")
        if not _number(self.value):
            raise ConfigError(f"{w}.value", self.value, "must be a finite number (rad)")
        if self.kind != "bias" and self.value != 0:
            raise ConfigError(f"{w}.value", self.value, f"only a 'bias' event takes a value, not '{self.kind}'")

    def active(self, t: np.ndarray) -> np.ndarray:
        return (t >= self.start) & (True if self.end is None else t < self.end)


@dataclass(frozen=True)
class SensorConfig:
    """Dropouts, spikes and events of the encoders (module docstring), two on the paper's arm, ``n_encoders``
    on an n-joint one (a number then applies to every encoder); the default is the plain D4 sensor."""

    dropout_probability: tuple[float, ...] = 0.0
    spike_probability: tuple[float, ...] = 0.0
    spike_size: tuple[float, ...] = 0.0  # rad
    events: tuple[SensorEvent, ...] = ()
    n_encoders: int = field(default=2, compare=False, repr=False)

    def __post_init__(self) -> None:
        n = _encoder_count(self.n_encoders)
        for key, high in (("dropout_probability", 1.0), ("spike_probability", 1.0), ("spike_size", math.inf)):
            object.__setattr__(self, key, _per_encoder(getattr(self, key), f"sensor.{key}", 0.0, high, n))
        if isinstance(self.events, (str, bytes)) or not hasattr(self.events, "__iter__"):
            raise ConfigError("sensor.events", self.events, "must be a list of SensorEvent ([[sensor.events]] tables)")
        events = tuple(self.events)
        for i, e in enumerate(events):
            if not isinstance(e, SensorEvent):
                raise ConfigError(f"sensor.events[{i}]", e, "must be a SensorEvent")
            if e.encoder > n:
                raise ConfigError(f"sensor.events[{i}].encoder", e.encoder, f"must be an integer in 1..{n}")
        object.__setattr__(self, "events", events)

    @property
    def random(self) -> bool:
        """True when dropouts or spikes are drawn at random."""
        return any(p > 0 for p in self.dropout_probability + self.spike_probability)

    @classmethod
    def from_dict(cls, data, name: str = "sensor", n_encoders: int = 2) -> "SensorConfig":
        """From a scenario's ``[sensor]`` table (keys as the fields; ``events`` an array of tables)."""
        if not isinstance(data, dict):
            raise ConfigError(name, data, "must be a table")
        allowed = ("dropout_probability", "spike_probability", "spike_size", "events")
        for key in data:
            if key not in allowed:
                raise ConfigError(f"{name}.{key}", data[key], f"unknown field; allowed: {', '.join(allowed)}")
        kw = {k: data[k] for k in allowed[:3] if k in data}
        if "events" in data:
            if not isinstance(data["events"], (list, tuple)):
                raise ConfigError(f"{name}.events", data["events"], "must be an array of tables ([[sensor.events]])")
            kw["events"] = tuple(_event(e, f"{name}.events[{i}]", n_encoders) for i, e in enumerate(data["events"]))
        return cls(**kw, n_encoders=n_encoders)

    def to_dict(self) -> dict:
        return {
            "dropout_probability": list(self.dropout_probability), "spike_probability": list(self.spike_probability),
            "spike_size": list(self.spike_size),
            "events": [{k: v for k, v in (("encoder", e.encoder), ("kind", e.kind), ("start", e.start), ("end", e.end),
                                          ("value", e.value)) if v is not None} for e in self.events],
        }


def _event(data, name: str, n_encoders: int = 2) -> SensorEvent:
    if not isinstance(data, dict):
        raise ConfigError(name, data, "must be a table")
    allowed = ("encoder", "kind", "start", "end", "value")
    for key in data:
        if key not in allowed:
            raise ConfigError(f"{name}.{key}", data[key], f"unknown field; allowed: {', '.join(allowed)}")
    for key in ("encoder", "kind"):
        if key not in data:
            raise ConfigError(name, data, f"is incomplete: needs '{key}'")
    return SensorEvent(**data, where=name, n_encoders=n_encoders)


class EncoderSensor:
    """The sensor block (module docstring): ``reset(seeds)``, then ``block(t_k, x_k) -> SensorOutput`` once per
    sample k = 0, 1, ... (the i-th call after a reset is sample i, at ``t_i = i Te``).

    Noise, events and random draws are prepared :data:`fdd_ftc.noise.CHUNK` samples at a time. Without
    ``white`` the block draws its own :class:`~fdd_ftc.noise.WhiteNoise` (columns 2-3): the same numbers as
    when the loop shares one source between this block and the process noise. ``factors``: the scenario's
    noise factors (an n-joint arm, D35; default the eigen-factors of the schedule's R).
    """

    def __init__(self, schedule, Te: float, config: SensorConfig = SensorConfig(), white: WhiteNoise | None = None,
                 factors: ScheduledFactors | None = None):
        if not isinstance(config, SensorConfig):
            raise ConfigError("sensor", config, "must be a fdd_ftc.sensor.SensorConfig")
        self.config, self.Te = config, float(Te)
        self._factors = ScheduledFactors(schedule, "R", Te) if factors is None else factors
        self.n = n = config.n_encoders
        if self._factors.factors.shape[-1] != n:
            raise ConfigError("sensor.n_encoders", n, f"must match the noise's {self._factors.factors.shape[-1]} encoders")
        self._columns = sensor_columns(n)
        self._white, self._own = (WhiteNoise(width=2 * n), True) if white is None else (white, False)
        kinds = {e.kind for e in config.events}
        self._has_bias, self._has_stuck = "bias" in kinds, "stuck" in kinds
        self._may_drop = "dropout" in kinds or any(p > 0 for p in config.dropout_probability)
        self._may_spike = any(p > 0 and s > 0 for p, s in zip(config.spike_probability, config.spike_size))

    @classmethod
    def from_scenario(cls, scenario, white: WhiteNoise | None = None) -> "EncoderSensor":
        """The encoders of a `Scenario` or an `ArmScenario` (its noise factors, D4 / D35)."""
        return cls(scenario.noise_schedule(), scenario.Te, scenario.sensor, white, factors=scenario.noise_factors("R"))

    def reset(self, seeds) -> None:
        seeds = tuple(int(s) for s in seeds)
        if self._own:
            self._white.reset(seeds)
        if self.config.random:
            self._rngs = [np.random.default_rng(np.random.SeedSequence((s, SENSOR_STREAM))) for s in seeds]
        self._k, self._chunk, self._held = 0, -1, None

    def _prepare(self, c: int) -> None:
        """Noise, event masks and random draws of samples c·CHUNK .. (c+1)·CHUNK − 1."""
        k0, k1 = c * CHUNK, (c + 1) * CHUNK
        z = self._white.chunk(c)[:, :, self._columns]
        self._v = apply_factor(self._factors.rows(k0, k1), z)  # (CHUNK, B, n), D4
        t = np.arange(k0, k1) * self.Te
        cfg, B, n = self.config, z.shape[0], self.n
        bias, stuck, drop = np.zeros((CHUNK, n)), np.zeros((CHUNK, n), bool), np.zeros((CHUNK, 1, n), bool)
        for e in cfg.events:
            on = e.active(t)
            if e.kind == "bias":
                bias[:, e.encoder - 1] += np.where(on, e.value, 0.0)
            elif e.kind == "stuck":
                stuck[:, e.encoder - 1] |= on
            else:
                drop[:, 0, e.encoder - 1] |= on
        self._bias = bias if self._has_bias else None
        self._stuck = stuck if self._has_stuck else None
        self._spike = None
        if cfg.random:
            u = np.stack([r.random((CHUNK, 3, n)) for r in self._rngs], 1)  # (CHUNK, B, [dropout, spike, sign], n)
            drop = drop | (u[:, :, 0] < np.array(cfg.dropout_probability))
            if self._may_spike:
                hit = u[:, :, 1] < np.array(cfg.spike_probability)
                self._spike = np.where(hit, np.where(u[:, :, 2] < 0.5, 1.0, -1.0) * np.array(cfg.spike_size), 0.0)
        self._drop = np.broadcast_to(drop, (CHUNK, B, n)) if self._may_drop else None
        self._chunk = c

    @property
    def plain(self) -> bool:
        """True when the block only adds the D4 noise (no events, spikes or dropouts): ``y_k = θ_k + v_k``."""
        return not (self.config.events or self._may_drop or self._may_spike)

    def plain_noise_chunk(self, c: int) -> np.ndarray:
        """``v_k`` (CHUNK, B, n) of samples c·CHUNK .. (c+1)·CHUNK − 1 of a :attr:`plain` sensor, the numbers its
        calls add (the compiled closed loop of `fdd_ftc.kernels.closed_loop` adds them itself)."""
        if not self.plain:
            raise RuntimeError("plain_noise_chunk: this sensor has events, spikes or dropouts")
        if c != self._chunk:
            self._prepare(c)
        return self._v

    def __call__(self, t: float, x: np.ndarray) -> SensorOutput:
        c, j = divmod(self._k, CHUNK)
        if c != self._chunk:
            self._prepare(c)
        self._k += 1
        y = x[:, : self.n] + self._v[j]  # D4
        if self._bias is not None:
            y += self._bias[j]
        if self._stuck is not None:
            s = self._stuck[j]
            if self._held is None:
                self._held = y.copy()
            y[:, s] = self._held[:, s]
            self._held[:, ~s] = y[:, ~s]
        if self._spike is not None:
            y += self._spike[j]
        if self._drop is not None:
            y[self._drop[j]] = np.nan
        return SensorOutput(y)
