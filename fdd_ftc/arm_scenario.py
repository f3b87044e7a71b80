"""Scenarios of an n-joint arm (issue 13): the arm from example-robot-data or a URDF, per-joint reference,
per-actuator faults, constant diagonal noise, torque limits from the URDF, seeds; and its plant block.

The 2-DoF `fdd_ftc.scenario.Scenario` keeps the paper's set-up (and the compiled fast path); this is its
generic counterpart for any `fdd_ftc.arm.ArmModel`, run by `fdd_ftc.loop.simulate`. TOML layout
(keys as in `Scenario` where they mean the same; a shipped example: `reproduce/scenarios/arms/ur5_example.toml`)::

    name = "ur5_example"
    horizon = 4.0           # s, a whole number of samples Te
    Te = 0.001              # s (D3)
    x0 = [...]              # 2n numbers [θ, θ̇] (D1 order generalised); default [θd(0), 0]
    x_hat0 = [...]          # 2n numbers; default zeros (D8)
    seeds = 4               # a count or distinct integers >= 0
    u_max = "urdf"          # the URDF's effort limits per joint (default), a number for every joint, or false
    Q = 1e-7                # variance of the process noise on each joint velocity (D4), scalar or n numbers
    R = 1e-3                # variance of each encoder's noise (D4), scalar or n numbers
    disturbance = 0.0       # dm of D35 (D6 on n joints)
    [[noise]]               # instead of Q, R: piecewise-constant noise as in Scenario (D4), n x n matrices
    start = 0.0             # Q, R: a scalar (times I), n numbers (diagonal) or an n x n matrix
    Q = 1e-7
    R = 1e-3
    [sensor]                # encoder dropouts, spikes and events as in Scenario (fdd_ftc.sensor), n encoders:
    dropout_probability = 0.01   # a number (every encoder) or n numbers
    [[sensor.events]]
    encoder = 4             # 1..n
    kind = "stuck"
    start = 1.0
    [arm]
    robot = "ur5"           # an example-robot-data name (fdd_ftc.arm.pinocchio_arm.ROBOTS), or
    # urdf = "path/arm.urdf"
    [reference]             # θd_i = offset_i + amplitude_i sin(omega_i t + phase_i), n entries each
    amplitude = [...]
    omega = [...]
    phase = [...]
    offset = [...]
    [[faults]]              # as in Scenario, actuator in 1..n
    actuator = 2
    kind = "step"
    magnitude = 0.7
    start = 2.0

Decisions (D30, D35; SPEC is silent beyond 2 joints): the noise is per-joint constant variances ``Q``, ``R``
(factor diag(√q), D30) or a piecewise-constant schedule of n x n covariances (``noise``; eigen-factors as the
2-DoF scenario, D4); the sensor's dropouts, spikes and events are the 2-DoF sensor's on n encoders; the
disturbance is D6 generalised, ``d_j(t) = dm s_n sin(2t + (j − 1)π/n)`` with ``s_n = √(2/n)`` (n >= 2, so
``‖d(t)‖ = dm`` at every instant; at n = 2 it is D6's ``dm [sin 2t, cos 2t]``; ``s_1 = 1``) (D35); the torque
limits are the URDF's effort limits (D5 generalised: ``|u_i| <= tau_max_i``).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from . import validate
from .arm.integrate import rk4_step
from .arm.model import ArmModel
from .errors import ConfigError
from .noise import ScheduledFactors
from .reference import Reference
from .scenario import STEP_TOLERANCE, Fault, NoiseSchedule, NoiseSegment, _build, check_compound_fault, compound_rho
from .sensor import SensorConfig
from .validate import real, real_vector

ARM_KEYS = ("robot", "urdf")


@functools.lru_cache(maxsize=8)
def load_arm(robot: str | None, urdf: str | None) -> ArmModel:
    """The arm of an example-robot-data name or a URDF file (loaded once per process)."""
    from .arm.pinocchio_arm import PinocchioArm, load

    if (robot is None) == (urdf is None):
        raise ConfigError("arm", {"robot": robot, "urdf": urdf}, "give exactly one of robot (a name) or urdf (a path)")
    return load(robot) if robot is not None else PinocchioArm.from_urdf(urdf)


def _per_joint(value, n: int, name: str, rule: str) -> tuple[float, ...]:
    """A scalar (the same for every joint) or ``n`` numbers, each finite and >= 0."""
    a = validate.numeric_array(value, name, rule)
    a = np.broadcast_to(a, (n,)) if a.ndim == 0 else a
    if a.shape != (n,) or not np.all(np.isfinite(a)) or np.any(a < 0):
        raise ConfigError(name, value, rule)
    return tuple(float(v) for v in a)


@dataclass(frozen=True)
class ArmScenario:
    """Everything a closed-loop run of an n-joint arm needs besides the blocks (module docstring)."""

    robot: str | None = None  # an example-robot-data name; "ur5" when neither robot, urdf nor arm_model is given
    urdf: str | None = None
    name: str = "arm"
    horizon: float = 4.0
    Te: float = 1e-3
    reference: Reference | None = None  # default: every joint at rest at 0 (amplitude 0)
    x0: tuple[float, ...] | None = None  # default [θd(0), 0]
    x_hat0: tuple[float, ...] | None = None  # default zeros (D8)
    faults: tuple[Fault, ...] = ()
    Q: object = 0.0  # velocity process-noise variance per joint (D4)
    R: object = 0.0  # encoder noise variance per joint (D4)
    u_max: object = "urdf"  # "urdf", a number, or None (no saturation)
    seeds: tuple[int, ...] = (0,)
    arm_model: ArmModel | None = field(default=None, compare=False, repr=False)  # an ArmModel given directly
    noise: NoiseSchedule | None = None  # n x n segments instead of Q, R (D35)
    sensor: SensorConfig | None = None  # default: the plain D4 sensor of n encoders
    disturbance: float = 0.0  # dm of D35

    def __post_init__(self) -> None:
        put = lambda k, v: object.__setattr__(self, k, v)
        if self.arm_model is not None:  # given directly, or loaded before (a copy made by with_)
            if not isinstance(self.arm_model, ArmModel):
                raise ConfigError("arm_model", self.arm_model, "must be a fdd_ftc.arm.ArmModel")
        else:
            if self.robot is None and self.urdf is None:
                put("robot", "ur5")
            put("arm_model", load_arm(self.robot, None if self.urdf is None else str(self.urdf)))
        n = self.n
        put("name", validate.text(self.name, "name"))
        put("Te", real(self.Te, "Te", "sample period must be a number > 0 s", low=0.0, low_open=True))
        put("horizon", real(self.horizon, "horizon", f"must be a number >= Te = {self.Te} s", low=self.Te))
        ratio = self.horizon / self.Te
        if abs(ratio - round(ratio)) > STEP_TOLERANCE:
            raise ConfigError("horizon", self.horizon, f"must be a whole number of samples Te = {self.Te:g} s")
        if self.reference is None:
            put("reference", Reference((0.0,) * n, (1.0,) * n, (0.0,) * n, (0.0,) * n))
        if not isinstance(self.reference, Reference) or self.reference.n != n:
            raise ConfigError("reference", self.reference, f"must be a Reference of {n} joints")
        if self.x0 is None:
            put("x0", tuple(self.reference.sample(0.0)[0]) + (0.0,) * n)
        put("x0", real_vector(self.x0, 2 * n, "x0", f"must be 2n = {2 * n} finite numbers [θ, θ̇]"))
        put("x_hat0", real_vector((0.0,) * (2 * n) if self.x_hat0 is None else self.x_hat0, 2 * n, "x_hat0",
                                  f"must be 2n = {2 * n} finite numbers [θ, θ̇]"))
        if isinstance(self.faults, (Fault, str, bytes, dict)) or not isinstance(self.faults, (list, tuple)):
            raise ConfigError("faults", self.faults, "must be a tuple of Fault")
        for i, f in enumerate(self.faults):
            if not isinstance(f, Fault) or not 1 <= f.actuator <= n:
                raise ConfigError(f"faults[{i}]", f, f"must be a Fault on an actuator in 1..{n}")
        put("faults", tuple(self.faults))
        check_compound_fault(self.faults, n)
        put("Q", _per_joint(self.Q, n, "Q", f"must be a variance >= 0 or {n} of them, one per joint velocity"))
        put("R", _per_joint(self.R, n, "R", f"must be a variance >= 0 or {n} of them, one per encoder"))
        if self.noise is not None:
            if not isinstance(self.noise, NoiseSchedule):
                raise ConfigError("noise", self.noise, f"must be a NoiseSchedule of {n} x {n} NoiseSegment (n_joints={n})")
            for i, seg in enumerate(self.noise.segments):
                if np.shape(seg.Q) != (n, n):
                    raise ConfigError(f"noise[{i}]", seg, f"must be a NoiseSegment of {n} joints (n_joints={n})")
            if any(self.Q) or any(self.R):
                raise ConfigError("noise", self.noise, "give the noise either as Q, R (constant, per joint) or as "
                                                      "noise segments, not both")
        if self.sensor is None:
            put("sensor", SensorConfig(n_encoders=n))
        if not isinstance(self.sensor, SensorConfig) or self.sensor.n_encoders != n:
            raise ConfigError("sensor", self.sensor, f"must be a SensorConfig of {n} encoders (n_encoders={n})")
        put("disturbance", real(self.disturbance, "disturbance", "dm must be a number >= 0", low=0.0))
        if isinstance(self.u_max, str):
            if self.u_max != "urdf":
                raise ConfigError("u_max", self.u_max, "must be 'urdf', a number > 0 or false")
        elif self.u_max is not None:
            put("u_max", real(self.u_max, "u_max", "must be 'urdf', a number > 0 N m or false", low=0.0, low_open=True))
        put("seeds", validate.seeds(self.seeds, "seeds"))

    # -- derived ------------------------------------------------------------------------------------
    @property
    def arm(self) -> ArmModel:
        return self.arm_model

    @property
    def n(self) -> int:
        return self.arm_model.n

    @property
    def n_steps(self) -> int:
        return int(round(self.horizon / self.Te))

    @property
    def tau_max(self) -> np.ndarray:
        """Per-joint saturation (n,) (D5 generalised; inf where unbounded)."""
        if self.u_max == "urdf":
            return np.array(self.arm.limits.tau_max)
        return np.full(self.n, np.inf if self.u_max is None else float(self.u_max))

    def times(self) -> np.ndarray:
        return np.arange(self.n_steps + 1) * self.Te

    def rho(self, t) -> np.ndarray:
        """True fault ρ(t): (n,) or (N, n); faults on one actuator compound."""
        return compound_rho(self.faults, t, self.n)

    def plant(self) -> "ArmPlant":
        return ArmPlant(self.arm, self.tau_max, self.disturbance)

    def noise_schedule(self) -> NoiseSchedule:
        """The true noise as a schedule of n x n covariances (``noise``, or one segment diag(Q), diag(R))."""
        if self.noise is not None:
            return self.noise
        return NoiseSchedule((NoiseSegment(0.0, Q=self.Q, R=self.R, where="Q, R", n_joints=self.n),))

    def noise_factors(self, cov: str) -> ScheduledFactors:
        """The factors ``L(t_k)`` of ``cov`` ("Q" or "R"): per-joint variances keep diag(√q) (D30: the numbers
        of the constant noise do not depend on the ordering of its eigenvalues); a ``noise`` schedule takes the
        2-DoF scenario's eigen-factors (D35)."""
        schedule = self.noise_schedule()
        if self.noise is not None:
            return ScheduledFactors(schedule, cov, self.Te)
        return ScheduledFactors(schedule, cov, self.Te, factors=[np.diag(np.sqrt(getattr(self, cov)))])

    def with_(self, **changes) -> "ArmScenario":
        allowed = {f.name for f in fields(self)}
        for key in changes:
            if key not in allowed:
                raise ConfigError(key, changes[key], f"unknown arm-scenario field; allowed: {', '.join(sorted(allowed))}")
        return replace(self, **changes)

    # -- TOML -----------------------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: dict) -> "ArmScenario":
        if not isinstance(data, dict):
            raise ConfigError("scenario", data, "must be a table")
        allowed = {"name", "horizon", "Te", "x0", "x_hat0", "seeds", "u_max", "Q", "R", "arm", "reference", "faults",
                   "noise", "sensor", "disturbance"}
        for key in data:
            if key not in allowed:
                raise ConfigError(str(key), data[key], f"unknown arm-scenario field; allowed: {', '.join(sorted(allowed))}")
        kw = {k: data[k] for k in ("name", "horizon", "Te", "x0", "x_hat0", "seeds", "Q", "R", "disturbance") if k in data}
        if "u_max" in data:
            kw["u_max"] = None if data["u_max"] is False else data["u_max"]
        arm = data.get("arm", {"robot": "ur5"})
        if not isinstance(arm, dict) or set(arm) - set(ARM_KEYS) or len(arm) != 1:
            raise ConfigError("arm", arm, "must be a table with exactly one of robot = \"<name>\" or urdf = \"<path>\"")
        kw["robot"], kw["urdf"] = arm.get("robot"), arm.get("urdf")
        probe = load_arm(kw["robot"], kw["urdf"])
        n = probe.n
        if "reference" in data:
            ref = data["reference"]
            if not isinstance(ref, dict):
                raise ConfigError("reference", ref, "must be a table")
            unknown = set(ref) - {"amplitude", "omega", "phase", "offset"}
            if unknown:
                raise ConfigError(f"reference.{sorted(unknown)[0]}", ref[sorted(unknown)[0]], "unknown field; allowed: amplitude, offset, omega, phase")
            full = {"amplitude": [0.0] * n, "omega": [1.0] * n, "phase": [0.0] * n, "offset": [0.0] * n, **ref}
            kw["reference"] = Reference(**{k: full[k] for k in ("amplitude", "omega", "phase", "offset")})
        if "faults" in data:
            if not isinstance(data["faults"], list):
                raise ConfigError("faults", data["faults"], "must be an array of tables ([[faults]])")
            kw["faults"] = tuple(_fault(f, i, n) for i, f in enumerate(data["faults"]))
        if "noise" in data:
            if not isinstance(data["noise"], list):
                raise ConfigError("noise", data["noise"], "must be an array of tables ([[noise]])")
            kw["noise"] = NoiseSchedule(tuple(_build(NoiseSegment, seg, f"noise[{i}]", extra={"where": f"noise[{i}]", "n_joints": n})
                                              for i, seg in enumerate(data["noise"])))
        if "sensor" in data:
            kw["sensor"] = SensorConfig.from_dict(data["sensor"], n_encoders=n)
        return cls(**kw)

    @classmethod
    def from_toml(cls, path: str | Path) -> "ArmScenario":
        return validate.build_from_toml_file(path, cls.from_dict)


def names_a_robot(path) -> bool:
    """Does the TOML scenario file ``path`` name an n-joint arm (``[arm] robot = ...`` or ``urdf = ...``)? A file
    that cannot be read or parsed answers False (the 2-DoF loader then reports the error)."""
    try:
        data = validate.read_toml_file(path, "scenario file")
    except ConfigError:
        return False
    arm = data.get("arm")
    return isinstance(arm, dict) and any(k in arm for k in ARM_KEYS)


def _fault(data, i: int, n: int) -> Fault:
    where = f"faults[{i}]"
    if not isinstance(data, dict):
        raise ConfigError(where, data, "must be a table")
    allowed = {"actuator", "magnitude", "start", "end", "kind"}
    for key in data:
        if key not in allowed:
            raise ConfigError(f"{where}.{key}", data[key], f"unknown field; allowed: {', '.join(sorted(allowed))}")
    for key in ("actuator", "magnitude"):
        if key not in data:
            raise ConfigError(where, data, f"missing required field(s): {key}")
    return Fault(**data, where=where, n_actuators=n)


@dataclass(frozen=True, eq=False)
class ArmPlant:
    """The true plant block of an n-joint arm: ``sat(u)`` per joint (D5 generalised), RK4 over one sample
    with ``u`` and the true ``ρ`` held (D3) through the arm's forward dynamics (Eq. 16 / Eq. 38), the
    disturbance ``d(t)`` (D35) added to the joint accelerations."""

    arm: ArmModel
    tau_max: np.ndarray
    disturbance_amplitude: float = 0.0

    def saturate(self, u: np.ndarray) -> np.ndarray:
        return np.clip(u, -self.tau_max, self.tau_max)

    def disturbance(self, t) -> np.ndarray:
        """``d_j(t) = dm s_n sin(2t + (j − 1)π/n)``, s_n = √(2/n) for n >= 2, 1 for n = 1 (D35; D6 on n
        joints: ‖d‖ = dm at every t for n >= 2, since n equally spaced phases of sin² sum to n/2); scalar
        or array ``t`` -> (..., n)."""
        n = self.arm.n
        scale = np.sqrt(2.0 / n) if n >= 2 else 1.0
        phase = np.arange(n) * (np.pi / n)
        return self.disturbance_amplitude * scale * np.sin(2.0 * np.asarray(t, dtype=float)[..., None] + phase)

    def advance(self, x: np.ndarray, u: np.ndarray, t: float, dt: float, rho=0.0) -> np.ndarray:
        """One sample under an already saturated ``u`` (B, n) and the fault ``ρ`` (n,) or (B, n)."""
        return rk4_step(self.arm, x, u, t, dt, rho, self.disturbance if self.disturbance_amplitude > 0 else None)

    def step(self, x: np.ndarray, u: np.ndarray, t: float, dt: float, rho=0.0) -> np.ndarray:
        return self.advance(x, self.saturate(u), t, dt, rho)

    def sample_step(self, x: np.ndarray, u: np.ndarray, t: float, dt: float, rho: np.ndarray, w: np.ndarray,
                    x_out: np.ndarray, ua_out: np.ndarray) -> None:
        """One sample of the closed loop (`fdd_ftc.plant.Plant.sample_step` on n joints): ``ua = sat(u)`` (D5)
        into ``ua_out`` (B, n), the step of :meth:`advance` under ``ua`` and ``ρ`` held (D3), then the
        process-noise increment ``w`` (B, n) on the velocities (D4) into ``x_out`` (B, 2n)."""
        ua_out[...] = self.saturate(u)
        x_out[...] = self.advance(x, ua_out, t, dt, rho)
        x_out[:, self.arm.n:] += w


__all__ = ["ArmPlant", "ArmScenario", "load_arm"]
