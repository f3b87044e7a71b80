"""The closed loop, wired in one place: plant -> sensor -> estimator -> decision -> controller -> plant.

`simulate` runs a batch of seeds in one vectorised pass (leading axis B = len(seeds)). Each seed owns
its random streams, so a batch gives the same numbers as the seeds run one at a time. The scenario is the
paper's 2-DoF arm (`fdd_ftc.scenario.Scenario`) or any n-joint arm (`fdd_ftc.arm_scenario.ArmScenario`,
issue 13): one loop for both; below, n = 2 on the paper's arm (state 2n, encoders and torques n).

Per sample k (t_k = k Te), in this order:

1. sensor block: ``y_k`` from the true state, by default ``θ_k + v_k``, ``v_k ~ N(0, R(t_k))`` (D4, D35),
   with the scenario's dropouts, spikes and sensor events (`fdd_ftc.sensor.EncoderSensor`)
2. estimator (optional): predict with the torque applied at k−1, update with ``y_k`` -> ``x̂_k, ρ̂_k``
3. decision (optional): flags ``g_ρ = |ρ̂| > Th`` (Eq. 20)
4. controller: ``u_k`` from the true state or from ``x̂_k`` (``feedback``), the reference, ``ρ̂_k``, flags
5. plant: RK4 over one sample with ``sat(u_k)`` and the true ``ρ(t_k)`` held (D3, D5), then the process-noise
   block's ``w_k``, by default ``~ N(0, Q(t_k))``, added to the joint velocities (D4, `fdd_ftc.noise.ProcessNoise`).

The default sensor and process noise share one `fdd_ftc.noise.WhiteNoise` (one Generator per seed,
columns 0..n−1 process noise, n..2n−1 encoder noise), so they draw exactly the numbers of the first version.

Decision (SPEC is silent): the estimator is fed the *saturated* torque, which the drive electronics know.

Divergence (convention shared by the package): a run whose true state ``x_k``, estimate ``x̂_k`` or
``ρ̂_k``, or applied torque ``sat(u_k)`` is not finite at sample k is stopped there: ``diverged_at`` holds
``t_k`` (``inf`` for a run that did not diverge), its stored samples after k are NaN (its flags after k are
raised, as Eq. 20's decision does for a NaN residual), and the other runs continue unchanged. Decision:
the applied torque is checked, not the command, so a command of ±inf that saturation turns into ±u_max
is a torque the plant can take. A NaN measurement (a sensor dropout) is not divergence.

Storage: the loop stages each quantity time-major for a few hundred samples and copies the chunk into the
(B, N+1, ·) result arrays (contiguous writes instead of one scattered write per run and sample). Only the
outputs asked for are stored (``outputs``); by default what the experiments read (:data:`DEFAULT_OUTPUTS`).

Fast path: for the common block set (default plain encoder sensor and process noise, RK4 plant, no block or
the compiled A-(A)EKF as estimator, no block or `ThresholdDecision`, NTSC or SMC, bare or in `FaultTolerant`,
and no estimator or sensor extras asked for) the loop runs compiled, a noise chunk per call
(`fdd_ftc.kernels.closed_loop`): the same kernels in the same order, the same numbers (tested equal, bit for
bit), without Python work per sample. Any other block takes the block-by-block loop below.
"""

from __future__ import annotations

import numpy as np

from .blocks import Controller, Estimator, ProcessNoiseSource, Sensor, SensorOutput
from .errors import ConfigError
from .noise import CHUNK, ProcessNoise, WhiteNoise, covariance_factor  # noqa: F401  (covariance_factor: public here)
from .progress import progress_bar
from .arm_scenario import ArmScenario
from .plant import Plant
from .scenario import Scenario
from .sensor import EncoderSensor
from .validate import require_memory

FEEDBACK = ("true", "estimate")
OUTPUTS = ("x", "y", "u", "u_applied", "x_hat", "rho_hat", "flags")  # the per-sample arrays of a SimResult
WIDTH_PER_JOINT = {"x": 2, "y": 1, "u": 1, "u_applied": 1, "x_hat": 2, "rho_hat": 1, "flags": 1}  # per joint: x, x̂ are 2n wide
EXTRA_SOURCES = ("control", "estimator", "sensor")  # extras are stored as "<source>/<name>"
DEFAULT_OUTPUTS = ("x", "y", "u_applied", "x_hat", "rho_hat", "flags", "control/*")  # what the experiments read
ALL_OUTPUTS = OUTPUTS + tuple(f"{s}/*" for s in EXTRA_SOURCES)
STAGE_BYTES = 1 << 21  # staging buffers per quantity stay around this size (and hold 16..64 samples)


class OutputNotStoredError(LookupError):
    """A SimResult field (or extra) that `simulate` was not asked to store."""


class _Output:
    """A per-sample array of a SimResult: the array, None when its block was absent, or an error when the
    caller did not ask `simulate` to store it."""

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, obj, objtype=None):
        if obj is None:
            return self
        if self.name in obj.not_stored:
            raise OutputNotStoredError(
                f"SimResult.{self.name} was not stored; ask simulate(..., outputs=DEFAULT_OUTPUTS + ('{self.name}',)) "
                "or outputs='all'"
            )
        return obj._arrays.get(self.name)


class Extras(dict):
    """The diagnostics of the blocks, ``"<source>/<name>"`` -> (B, N+1, k); reading one that a block produced
    but `simulate` did not store raises :class:`OutputNotStoredError` (``in`` is False for it)."""

    def __init__(self, data=(), not_stored=()):
        super().__init__(data)
        self.not_stored = frozenset(not_stored)

    def __missing__(self, key):
        if key in self.not_stored:
            raise OutputNotStoredError(f"extras[{key!r}] was not stored; ask simulate(..., outputs=(..., {key!r})) or outputs='all'")
        raise KeyError(key)

    def __reduce__(self):  # pickles (parallel workers) with its not_stored set
        return (Extras, (dict(self), self.not_stored))


class SimResult:
    """Time series of a batch of closed-loop runs. Batched arrays are (B, N+1, ...).

    ``x`` (B, N+1, 2n) true state, ``y`` (B, N+1, n) measurements, ``u`` / ``u_applied`` (B, N+1, n) commanded /
    saturated torque, ``x_hat`` (B, N+1, 2n), ``rho_hat`` (B, N+1, n), ``flags`` (B, N+1, n) bool (None without
    estimator / fault estimate / decision), ``rho`` (N+1, n) true fault, ``theta_d`` (N+1, n) reference,
    ``extras`` (``"control/psi"``, ``"estimator/p_diag"``, ...), ``diverged_at`` (B,) seconds or inf.
    A field not in ``stored`` raises :class:`OutputNotStoredError` when read.
    """

    x = _Output()
    y = _Output()
    u = _Output()
    u_applied = _Output()
    x_hat = _Output()
    rho_hat = _Output()
    flags = _Output()

    def __init__(self, scenario: Scenario, seeds: tuple[int, ...], t: np.ndarray, rho: np.ndarray, theta_d: np.ndarray,
                 arrays: dict[str, np.ndarray | None], extras: Extras, diverged_at: np.ndarray, not_stored=()):
        self.scenario, self.seeds, self.t, self.rho, self.theta_d = scenario, tuple(seeds), t, rho, theta_d
        self._arrays, self.extras, self.diverged_at = dict(arrays), extras, diverged_at
        self.not_stored = frozenset(not_stored)

    @property
    def stored(self) -> tuple[str, ...]:
        return tuple(n for n in OUTPUTS if n not in self.not_stored)

    @property
    def diverged(self) -> np.ndarray:
        """(B,) bool: the runs that were stopped (module docstring)."""
        return np.isfinite(self.diverged_at)

    @property
    def error(self) -> np.ndarray:
        """Tracking error ``e = θ − θd``, (B, N+1, n)."""
        return self.x[..., : self.scenario.n] - self.theta_d

    def run(self, i: int) -> "SimResult":
        """The i-th run of the batch as a batch of one."""
        pick = lambda a: None if a is None else a[i : i + 1]
        return SimResult(
            self.scenario, (self.seeds[i],), self.t, self.rho, self.theta_d,
            {k: pick(v) for k, v in self._arrays.items()}, Extras({k: v[i : i + 1] for k, v in self.extras.items()},
                                                              self.extras.not_stored),
            self.diverged_at[i : i + 1], self.not_stored,
        )

    def __repr__(self) -> str:
        return (f"SimResult({self.scenario.name!r}, runs={len(self.seeds)}, samples={self.t.size}, stored={self.stored}, "
                f"extras={tuple(self.extras)}, diverged={int(self.diverged.sum())})")


def concat_results(parts: list[SimResult]) -> SimResult:
    """Join batches of the same scenario (e.g. the chunks of a parallel run) along the run axis."""
    first = parts[0]
    if len(parts) == 1:
        return first
    cat = lambda name: None if first._arrays.get(name) is None else np.concatenate([p._arrays[name] for p in parts])
    return SimResult(
        first.scenario, tuple(s for p in parts for s in p.seeds), first.t, first.rho, first.theta_d,
        {k: cat(k) for k in first._arrays}, Extras({k: np.concatenate([p.extras[k] for p in parts]) for k in first.extras},
                                                   first.extras.not_stored),
        np.concatenate([p.diverged_at for p in parts]), first.not_stored,
    )


# -- argument checks ---------------------------------------------------------------------------------------


def _parse_outputs(outputs) -> tuple[frozenset, frozenset]:
    """``(base outputs, extra patterns)`` from ``"default"``, ``"all"`` or names (see :data:`ALL_OUTPUTS`)."""
    if isinstance(outputs, str):
        outputs = {"default": DEFAULT_OUTPUTS, "all": ALL_OUTPUTS}.get(outputs, (outputs,))
    try:
        names = tuple(outputs)
    except TypeError:
        raise ConfigError("outputs", outputs, "must be 'default', 'all' or a list of output names") from None
    base, extra = set(), set()
    for n in names:
        src, _, key = n.partition("/") if isinstance(n, str) else ("", "", "")
        if isinstance(n, str) and n in OUTPUTS:
            base.add(n)
        elif src in EXTRA_SOURCES and key:
            extra.add(n)
        else:
            raise ConfigError("outputs", n, f"must be one of {OUTPUTS} or '<source>/<name>' ('<source>/*' for all) "
                                            f"with source in {EXTRA_SOURCES}")
    return frozenset(base), frozenset(extra)


def _check_block(block, protocol, field: str, what: str) -> None:
    if not isinstance(block, protocol):
        raise ConfigError(field, block, f"must be a {what} block ({protocol.__module__}.{protocol.__name__})")


def _seed_tuple(scenario: Scenario, seeds, base) -> tuple[int, ...]:
    if seeds is None:
        return scenario.seeds
    if isinstance(seeds, (str, bytes)) or not hasattr(seeds, "__iter__"):
        raise ConfigError("seeds", seeds, "must be a list of integers >= 0")
    if hasattr(seeds, "__len__"):  # refuse a huge batch before materialising it
        _require_memory(scenario, len(seeds), base)
    out = tuple(seeds)
    if not out:
        raise ConfigError("seeds", seeds, "must name at least one run")
    if not all(isinstance(s, (int, np.integer)) and not isinstance(s, bool) and s >= 0 for s in out):
        raise ConfigError("seeds", seeds, "must be integers >= 0 (a non-integer seed is not truncated)")
    if len(set(int(s) for s in out)) != len(out):
        raise ConfigError("seeds", seeds, "must not repeat a seed")
    return tuple(int(s) for s in out)


def _stage_rows(batch: int) -> int:
    return int(np.clip(STAGE_BYTES // (32 * max(batch, 1)), 16, 64))


def _bytes_per_run_step(base, joints: int) -> int:
    return sum(WIDTH_PER_JOINT[name] * joints * (1 if name == "flags" else 8) for name in base)


def _require_memory(scenario: Scenario | ArmScenario, batch: int, base, extra_bytes: float = 0.0) -> float:
    """Refuse (ConfigError on ``seeds``) a simulation whose arrays would not fit; returns the estimate."""
    n, j = scenario.n_steps + 1, scenario.n
    per_run = CHUNK * 8 * 4 * j + _stage_rows(batch) * 8 * 20 * j + 4096  # noise chunks, staging, a Generator
    nbytes = batch * n * _bytes_per_run_step(base, j) + extra_bytes + 40.0 * j * n + batch * per_run
    require_memory(nbytes, "seeds", batch, f"simulate ({batch} runs x {n} samples of {scenario.name!r})")
    return nbytes


# -- the loop ------------------------------------------------------------------------------------------------


class _ExtraStore:
    """The extras of one source: staged per sample, copied to (B, N+1, k) arrays at each flush."""

    def __init__(self, source: str, patterns: frozenset, batch: int, n: int, rows: int, budget):
        self.source, self.batch, self.n, self.rows, self.budget = source, batch, n, rows, budget
        self.all = f"{source}/*" in patterns
        self.keys = {p for p in patterns if p.startswith(source + "/")}
        self.wanted = self.all or bool(self.keys)
        self.stage: dict[str, tuple[np.ndarray, bool]] = {}
        self.arrays: dict[str, np.ndarray] = {}
        self.seen: set[str] = set()
        self._noted = -1

    def put(self, j: int, extras: dict) -> None:
        for name, value in extras.items():
            entry = self.stage.get(name)
            if entry is None:
                entry = self._first(name, value)
            if entry is not False:
                st, flat = entry
                st[j] = value if flat else np.reshape(value, (self.batch, -1))

    def note(self, extras: dict) -> None:
        """Remember the names of extras not stored (for the error when one is read); cheap when they repeat."""
        if len(extras) != self._noted:
            self._noted = len(extras)
            self.seen.update(f"{self.source}/{name}" for name in extras)

    def _first(self, name: str, value):
        key = f"{self.source}/{name}"
        self.seen.add(key)
        if not (self.all or key in self.keys):
            self.stage[name] = False
            return False
        value = np.asarray(value, dtype=float)
        width = value.reshape(self.batch, -1).shape[1]
        self.budget(self.batch * self.n * width * 8.0)
        self.arrays[key] = np.full((self.batch, self.n, width), np.nan)  # NaN before a key's first sample
        entry = (np.full((self.rows, self.batch, width), np.nan), value.shape == (self.batch, width))
        self.stage[name] = entry
        return entry

    def flush(self, k0: int, m: int) -> None:
        for name, entry in self.stage.items():
            if entry is not False:
                self.arrays[f"{self.source}/{name}"][:, k0 : k0 + m] = entry[0][:m].swapaxes(0, 1)
                entry[0].fill(np.nan)  # NaN where a block leaves a key out, as before its first sample


def simulate(
    scenario: Scenario | ArmScenario,
    controller: Controller,
    *,
    estimator: Estimator | None = None,
    decision=None,
    sensor: Sensor | None = None,
    process_noise: ProcessNoiseSource | None = None,
    feedback: str = "true",
    seeds=None,
    outputs="default",
    progress: bool = False,
) -> SimResult:
    """Run the closed loop for a batch of seeds.

    Parameters
    ----------
    scenario : the plant, horizon, faults, noise and sensor set-up: the paper's arm (``fdd_ftc.scenario.Scenario``)
        or an n-joint arm (``fdd_ftc.arm_scenario.ArmScenario``; blocks built for its ``arm``, e.g. ``NTSC(arm=...)``).
    controller : block ``(t, x, ref, ρ̂, flags) -> ControlOutput`` (``fdd_ftc.blocks.Controller``).
    estimator : optional block ``(u_prev, y) -> EstimateOutput``; needed for ``feedback="estimate"``.
    decision : optional block ``ρ̂ -> flags``; without it all flags stay down.
    sensor : block ``(t, x) -> SensorOutput`` (``fdd_ftc.blocks.Sensor``); default the scenario's encoders
        (`fdd_ftc.sensor.EncoderSensor`: D4 noise, dropouts, spikes, sensor events).
    process_noise : block ``t -> w`` (``fdd_ftc.blocks.ProcessNoiseSource``); default D4's ``N(0, Q(t))``.
    feedback : ``"true"`` feeds the controller the true state, ``"estimate"`` the estimator's ``x̂``.
    seeds : the runs of the batch (default ``scenario.seeds``); seed s draws its own noise.
    outputs : what to store: ``"default"`` (:data:`DEFAULT_OUTPUTS`, what the experiments read), ``"all"``, or
        names from :data:`OUTPUTS` and ``"<source>/<name>"`` extras (``"estimator/*"`` for all of a source).
    progress : show a progress bar on stderr.

    Inputs handed to a block (the state, the measurement, the previous torque) are views valid during
    the call; a block that keeps one must copy it.
    """
    if not isinstance(scenario, (Scenario, ArmScenario)):
        raise ConfigError("scenario", scenario, "must be a fdd_ftc.scenario.Scenario or a fdd_ftc.arm_scenario.ArmScenario")
    _check_block(controller, Controller, "controller", "controller")
    if estimator is not None:
        _check_block(estimator, Estimator, "estimator", "estimator")
    if decision is not None and not callable(decision):
        raise ConfigError("decision", decision, "must be a decision block ρ̂ -> flags (fdd_ftc.blocks.FaultDecision)")
    if sensor is not None:
        _check_block(sensor, Sensor, "sensor", "sensor")
    if process_noise is not None:
        _check_block(process_noise, ProcessNoiseSource, "process_noise", "process-noise")
    if feedback not in FEEDBACK:
        raise ConfigError("feedback", feedback, f"must be one of {FEEDBACK}")
    if feedback == "estimate" and estimator is None:
        raise ConfigError("feedback", feedback, "'estimate' needs an estimator block")
    base, patterns = _parse_outputs(outputs)
    seeds = _seed_tuple(scenario, seeds, base)
    B, N, Te, J = len(seeds), scenario.n_steps, scenario.Te, scenario.n
    stored = set(base) - ({"x_hat", "rho_hat"} if estimator is None else set()) - ({"flags"} if decision is None else set())
    planned = [_require_memory(scenario, B, stored)]

    def budget(nbytes: float) -> None:  # an extra seen on the first sample: check it fits as well
        planned[0] += nbytes
        require_memory(planned[0], "seeds", B, f"simulate ({B} runs x {N + 1} samples, with the blocks' extras)")

    plant = scenario.plant()
    t = scenario.times()
    rho = scenario.rho(t)
    theta_d, dtheta_d, ddtheta_d = scenario.reference.sample(t)
    own_blocks = sensor is None and process_noise is None  # the scenario's D4 sensor and process noise
    white = WhiteNoise(seeds, width=2 * J) if sensor is None or process_noise is None else None
    sensor = EncoderSensor.from_scenario(scenario, white) if sensor is None else sensor
    process_noise = ProcessNoise.from_scenario(scenario, white) if process_noise is None else process_noise

    n, C = N + 1, _stage_rows(B)
    full = lambda name, dtype=float: np.empty((B, n, WIDTH_PER_JOINT[name] * J), dtype=dtype) if name in stored else None
    fused = _fused_blocks(plant, controller, estimator, decision, sensor, process_noise, patterns, theta_d, own_blocks)
    if fused is not None:
        controller.reset(B)
        sensor.reset(seeds)
        process_noise.reset(seeds)
        if estimator is not None:
            estimator.reset(B)
        res, extra_arrays, seen, stop, rho_given = _run_fused(
            fused, scenario, plant, controller, t, rho, (theta_d, dtheta_d, ddtheta_d), sensor, process_noise, estimator, decision,
            feedback, stored, patterns, B, N, full, budget, progress)
        return _finish(scenario, seeds, t, rho, theta_d, res, extra_arrays, seen, stop, rho_given, estimator, base)
    res = {name: full(name) for name in ("x", "y", "u", "u_applied")}
    Sx = np.empty((C + 1, B, 2 * J))  # x_k staged; row C is the first state of the next chunk
    Sx[0] = np.array(scenario.x0)
    Sua = np.empty((C, B, J))
    Sy = np.empty((C, B, J)) if res["y"] is not None else None
    Su = np.empty((C, B, J)) if res["u"] is not None else None
    Sxh = Srh = Sfl = None
    rho_given = None  # does the estimator give ρ̂ (decided on its first output)
    if estimator is not None:
        estimator.reset(B)
        Sxh = np.empty((C, B, 2 * J))
        res["x_hat"] = full("x_hat")
    if decision is not None:
        res["flags"] = full("flags", bool)
        Sfl = np.zeros((C, B, J), dtype=bool) if res["flags"] is not None else None
    controller.reset(B)
    sensor.reset(seeds)
    process_noise.reset(seeds)
    extras = {s: _ExtraStore(s, patterns, B, n, C, budget) for s in EXTRA_SOURCES}
    ex_sensor, ex_est, ex_ctrl = extras["sensor"], extras["estimator"], extras["control"]
    stop = np.full(B, -1)  # sample index at which each run diverged (-1: it did not)

    def flush(k0: int, m: int) -> None:
        checked = [Sx[:m], Sua[:m]] + ([Sxh[:m]] if Sxh is not None else []) + ([Srh[:m]] if rho_given else [])
        if not np.isfinite(sum(float(a.sum()) for a in checked)):  # a sum of finite numbers is finite unless ~1e308
            bad = np.zeros((m, B), dtype=bool)
            for a in checked:
                bad |= ~np.isfinite(a).all(axis=2)
            new = bad.any(axis=0) & (stop < 0)
            if new.any():
                stop[new] = k0 + bad[:, new].argmax(axis=0)
        for name, stage in (("x", Sx), ("y", Sy), ("u", Su), ("u_applied", Sua), ("x_hat", Sxh), ("rho_hat", Srh), ("flags", Sfl)):
            if res.get(name) is not None and stage is not None:
                res[name][:, k0 : k0 + m] = stage[:m].swapaxes(0, 1)
        for store in extras.values():
            store.flush(k0, m)

    zero_rho = np.zeros((B, J))
    no_flags = np.zeros((B, J), dtype=bool)
    u_prev = np.zeros((B, J))
    k0 = 0
    steps = progress_bar(range(n), desc=f"simulate {scenario.name}", enabled=progress, unit="step")
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # divergence is detected, not warned
        for k in steps:
            j = k - k0
            xk, tk = Sx[j], t[k]
            sens = sensor(tk, xk)  # 1. sensor (D4)
            if type(sens) is not SensorOutput:
                sens = sens if isinstance(sens, SensorOutput) else SensorOutput(np.asarray(sens, dtype=float))
            yk = sens.y
            if Sy is not None:
                Sy[j] = yk
            if sens.extras:
                ex_sensor.put(j, sens.extras) if ex_sensor.wanted else ex_sensor.note(sens.extras)
            rho_k, flags_k, fb = zero_rho, no_flags, xk
            if estimator is not None:  # 2. estimator
                est = estimator(u_prev, yk)
                Sxh[j] = est.x_hat
                if rho_given is None:
                    rho_given = est.rho_hat is not None
                    if rho_given:
                        Srh = np.empty((C, B, J))
                        res["rho_hat"] = full("rho_hat")
                if rho_given:
                    if est.rho_hat is None:
                        raise ConfigError("estimator", estimator, "gave ρ̂ at the first sample but None later")
                    Srh[j] = rho_k = est.rho_hat
                if feedback == "estimate":
                    fb = est.x_hat
                if est.extras:
                    ex_est.put(j, est.extras) if ex_est.wanted else ex_est.note(est.extras)
            if decision is not None:  # 3. decision (Eq. 20)
                flags_k = np.asarray(decision(rho_k), dtype=bool)
                if Sfl is not None:
                    Sfl[j] = flags_k
            out = controller(tk, fb, (theta_d[k], dtheta_d[k], ddtheta_d[k]), rho_k, flags_k)  # 4. controller
            if Su is not None:
                Su[j] = out.u
            if out.extras:
                ex_ctrl.put(j, out.extras) if ex_ctrl.wanted else ex_ctrl.note(out.extras)
            if k < N:  # 5. plant under the saturated torque, then process noise on the velocities (D3-D5)
                plant.sample_step(xk, out.u, tk, Te, rho[k], process_noise(tk), Sx[j + 1], Sua[j])
            else:
                Sua[j] = plant.saturate(out.u)
            u_prev = Sua[j]
            if j + 1 == C or k == N:
                flush(k0, j + 1)
                Sx[0] = Sx[j + 1]
                k0 = k + 1

    extra_arrays = {k: v for s in extras.values() for k, v in s.arrays.items()}
    seen = {k for s in extras.values() for k in s.seen}
    return _finish(scenario, seeds, t, rho, theta_d, res, extra_arrays, seen, stop, rho_given, estimator, base)


def _finish(scenario, seeds, t, rho, theta_d, res, extra_arrays, seen, stop, rho_given, estimator, base) -> SimResult:
    """Stop the diverged runs (NaN after the first bad sample, flags raised) and assemble the SimResult."""
    diverged_at = np.full(len(seeds), np.inf)
    for b in np.flatnonzero(stop >= 0):
        kb = stop[b]
        diverged_at[b] = t[kb]
        for a in list(res.values()) + list(extra_arrays.values()):
            if a is not None:
                a[b, kb + 1 :] = True if a.dtype == bool else np.nan
    if estimator is not None and not rho_given:
        res["rho_hat"] = None
    arrays = {name: res.get(name) for name in OUTPUTS}
    return SimResult(scenario, seeds, t, rho, theta_d, arrays, Extras(extra_arrays, seen - set(extra_arrays)), diverged_at,
                     not_stored=set(OUTPUTS) - set(base))


# -- the compiled fast path (module docstring) ------------------------------------------------------------------


def _fused_blocks(plant, controller, estimator, decision, sensor, process_noise, patterns, theta_d, own_blocks):
    """``(law, ftc)`` when the compiled closed loop covers these blocks (module docstring), else None."""
    from . import kernels
    from .control.ftc import FaultTolerant
    from .control.ntsc import NTSC
    from .control.smc import SMC
    from .estimation.decision import ThresholdDecision
    from .estimation.ekf import AdaptiveEKF
    from .kernels.closed_loop import LAW_NTSC, LAW_SMC

    if not (kernels.ENABLED and own_blocks and type(plant) is Plant and plant.integrator == "rk4" and sensor.plain):
        return None
    if any(p.startswith(("estimator/", "sensor/")) for p in patterns):
        return None
    if estimator is not None and not (type(estimator) is AdaptiveEKF and estimator._kernel is not None
                                      and estimator._kernel["arm"] is None):  # the paper's arm model (ekf_steps)
        return None
    if decision is not None and type(decision) is not ThresholdDecision:
        return None
    ftc = type(controller) is FaultTolerant
    law = controller.base if ftc else controller
    if type(law) not in (NTSC, SMC) or np.ndim(theta_d) != 2 or np.shape(theta_d)[1] != 2:
        return None
    return (LAW_NTSC if type(law) is NTSC else LAW_SMC), ftc


def _no_filter_state(B: int) -> tuple:
    """Arrays of the filter state's types for a loop without estimator (the kernel never reads them)."""
    f, i = np.zeros, lambda *s: np.zeros(s, dtype=np.int64)
    return (f((B, 6)), f((B, 6, 6)), f((B, 6, 6)), f((B, 2, 2)), f((B, 2)), f(B), np.zeros(B, bool), np.zeros(B, bool),
            i(B), i(B), i(B), i(B), f(1), i(1), f(1), f((2, 6, 6)), f((0, 1, 1)), i(8))


def _run_fused(fused, scenario, plant, controller, t, rho, ref, sensor, process_noise, estimator, decision, feedback,
               stored, patterns, B, N, full, budget, progress):
    """The closed loop through `fdd_ftc.kernels.closed_loop`, a noise chunk per call; returns what the
    block-by-block loop hands to :func:`_finish` (the same arrays, extras and divergence marks)."""
    from .control.ntsc import batch_gains
    from .kernels.closed_loop import run_closed_loop_chunk

    law_code, ftc = fused
    law = controller.base if ftc else controller
    n = N + 1
    aug = estimator is not None and estimator.augmented
    res = {name: full(name) for name in ("x", "y", "u", "u_applied")}
    if estimator is not None:
        res["x_hat"] = full("x_hat")
        if aug:
            res["rho_hat"] = full("rho_hat")
    if decision is not None:
        res["flags"] = full("flags", bool)
    none3 = np.empty((0, 0, 0))
    out = lambda name: none3 if res.get(name) is None else res[name]
    # the controller's extras, as the block-by-block loop stores them ("<source>/<name>", first-seen order)
    ctrl = _ExtraStore("control", patterns, B, n, 1, budget)
    names = [law._EXTRA] + (["rho_used"] if ftc else [])
    extra_arrays, seen = {}, {f"control/{k}" for k in names}
    for k in names:
        key = f"control/{k}"
        if ctrl.all or key in ctrl.keys:
            budget(B * n * 2 * 8.0)
            extra_arrays[key] = np.empty((B, n, 2))
    if estimator is not None and estimator.block_extras:
        seen |= {f"estimator/{k}" for k in estimator.block_extras}
    surf = extra_arrays.get(f"control/{law._EXTRA}", none3)
    used = extra_arrays.get("control/rho_used", none3)
    if estimator is not None:
        e = estimator
        est = (e.x, e.P, e.Q, e.R, e.innovation, e.nis, e.guard_r, e.guard_q, e.guard_r_count, e.guard_q_count,
               e.updates, e.diverged_k, e._kernel["fcfg"], e._kernel["icfg"], e._gamma_table(n), e._kernel["fixed"],
               e._no_out, e._kernel["cols"])
    else:
        est = _no_filter_state(B)
    gains = np.stack(batch_gains(law._cache, law.gains, law._GAIN_NAMES, B))
    thd, dthd, ddthd = (np.ascontiguousarray(r, dtype=float) for r in ref)
    x = np.empty((B, 4))
    x[:] = np.array(scenario.x0, dtype=float)  # as the staged loop's Sx[0]
    scratch = dict(x_next=np.empty((B, 4)), u_prev=np.zeros((B, 2)), y3=np.empty((B, 1, 2)), u3=np.empty((B, 1, 2)),
                   fb=np.empty((B, 4)))
    th = np.asarray(decision._th if decision is not None else (np.inf, np.inf), dtype=float)
    u_max = np.inf if plant.u_max is None else float(plant.u_max)
    rho_c = np.ascontiguousarray(rho, dtype=float)
    stop = np.full(B, -1, dtype=np.int64)
    flags = res["flags"] if res.get("flags") is not None else np.empty((0, 0, 0), dtype=bool)
    outs = [out("x"), out("y"), out("u"), out("u_applied"), out("x_hat"), out("rho_hat"), flags, surf, used]
    settings = (law._k, ftc, float(getattr(controller, "rho_max", 0.0)), u_max, plant._kernel_constants,
                float(plant.disturbance_amplitude), float(scenario.Te))
    bar = progress_bar(total=n, desc=f"simulate {scenario.name}", enabled=progress, unit="step")
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # divergence is detected, not warned
        for c in range(-(-n // CHUNK)):
            k0, k1 = c * CHUNK, min(n, (c + 1) * CHUNK)
            v = sensor.plain_noise_chunk(c)
            w = process_noise.noise_chunk(c)
            run_closed_loop_chunk(
                k0, k1, 0, N, t, rho_c, thd, dthd, ddthd, v, w, x, *scratch.values(), est, estimator is not None,
                feedback == "estimate", aug, decision is not None, th, law_code, gains, *settings, *outs, stop)
            bar.update(k1 - k0)
    bar.close()
    if estimator is not None:  # the block as its calls leave it: N updates after x̂0
        estimator.k, estimator._started = N, True
    return res, extra_arrays, seen, stop, aug
