"""The closed loop of an n-joint arm (`fdd_ftc.arm_scenario.ArmScenario`): the numpy reference path of
`fdd_ftc.loop.simulate` for any `fdd_ftc.arm.ArmModel` (issue 13).

Per sample k (t_k = k Te), the order of `fdd_ftc.loop` (its module docstring states the decisions)::

    1. y_k = θ_k + v_k,  v_k = L_R(t_k) z_k, then the sensor's events, spikes, dropouts  (D4, D35)
    2. estimator (optional): predict with sat(u_{k−1}), update with y_k -> x̂_k, ρ̂_k
    3. decision (optional): flags = |ρ̂_k| > Th                               (Eq. 20)
    4. controller: u_k from x_k or x̂_k (``feedback``), θd(t_k), ρ̂_k, flags
    5. plant: RK4 with sat(u_k), ρ(t_k) held and d(t) (D3, D5, D35), then w_k = L_Q(t_k) z_k on the velocities (D4)

The sensor and the process noise are the 2-DoF loop's blocks on n joints (`fdd_ftc.sensor.EncoderSensor`,
`fdd_ftc.noise.ProcessNoise`) with the scenario's factors (`ArmScenario.noise_factors`). Random numbers: one
``numpy`` Generator per seed (``default_rng(seed)``), 2n standard normals per sample (columns 0..n−1 the
process noise, n..2n−1 the encoders), drawn in chunks (`fdd_ftc.noise.WhiteNoise`), and the sensor's own
stream for random dropouts and spikes: a run gives the same numbers alone or in any batch.

Divergence (the package's convention): a run whose x_k, x̂_k, ρ̂_k or sat(u_k) is not finite is stopped at
sample k: ``diverged_at`` holds t_k (inf otherwise), its later samples are NaN (flags raised).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .arm_scenario import ArmScenario
from .errors import ConfigError
from .noise import ProcessNoise, WhiteNoise
from .sensor import EncoderSensor

FEEDBACK = ("true", "estimate")


@dataclass
class ArmSimResult:
    """Time series of a batch of runs: ``x`` (B, N+1, 2n), ``y`` (B, N+1, n), ``u_applied`` (B, N+1, n),
    ``x_hat`` (B, N+1, 2n) or None, ``rho_hat`` (B, N+1, n) or None, ``flags`` (B, N+1, n) or None, ``rho``
    (N+1, n) true fault, ``theta_d`` (N+1, n), ``extras`` {"control/<name>": (B, N+1, k)}, ``diverged_at`` (B,)."""

    scenario: ArmScenario
    seeds: tuple[int, ...]
    t: np.ndarray
    rho: np.ndarray
    theta_d: np.ndarray
    x: np.ndarray
    y: np.ndarray
    u_applied: np.ndarray
    x_hat: np.ndarray | None
    rho_hat: np.ndarray | None
    flags: np.ndarray | None
    extras: dict
    diverged_at: np.ndarray

    @property
    def error(self) -> np.ndarray:
        """Tracking error ``θ − θd``, (B, N+1, n)."""
        return self.x[..., : self.scenario.n] - self.theta_d


def simulate_arm(scenario: ArmScenario, controller, *, estimator=None, decision=None, feedback: str = "true",
                 seeds=None, control_extras: tuple[str, ...] = ()) -> ArmSimResult:
    """Run the closed loop of ``scenario`` for a batch of seeds (module docstring). ``control_extras``: the
    controller diagnostics to store (e.g. ``("psi", "rho_used")``)."""
    if not isinstance(scenario, ArmScenario):
        raise ConfigError("scenario", scenario, "must be a fdd_ftc.arm_scenario.ArmScenario")
    if feedback not in FEEDBACK:
        raise ConfigError("feedback", feedback, f"must be one of {FEEDBACK}")
    if feedback == "estimate" and estimator is None:
        raise ConfigError("feedback", feedback, "'estimate' needs an estimator block")
    seeds = scenario.seeds if seeds is None else tuple(int(s) for s in seeds)
    if not seeds or len(set(seeds)) != len(seeds) or min(seeds) < 0:
        raise ConfigError("seeds", seeds, "must be distinct integers >= 0, at least one")
    n, B, N, Te = scenario.n, len(seeds), scenario.n_steps, scenario.Te
    plant = scenario.plant()
    t = scenario.times()
    rho = scenario.rho(t)
    theta_d, dtheta_d, ddtheta_d = scenario.reference.sample(t)
    white = WhiteNoise(seeds, width=2 * n)  # shared by the two blocks (columns 0..n−1, n..2n−1)
    schedule = scenario.noise_schedule()
    sensor = EncoderSensor(schedule, Te, scenario.sensor, white, factors=scenario.noise_factors("R"))
    process = ProcessNoise(schedule, Te, white, factors=scenario.noise_factors("Q"))
    sensor.reset(seeds)
    process.reset(seeds)
    x = np.full((B, N + 1, 2 * n), np.nan)
    y = np.full((B, N + 1, n), np.nan)
    ua = np.full((B, N + 1, n), np.nan)
    x_hat = np.full((B, N + 1, 2 * n), np.nan) if estimator is not None else None
    rho_hat = None
    flags = np.ones((B, N + 1, n), dtype=bool) if decision is not None else None
    extras: dict[str, np.ndarray] = {}
    if estimator is not None:
        estimator.reset(B)
    controller.reset(B)
    xk = np.tile(np.array(scenario.x0), (B, 1))
    u_prev = np.zeros((B, n))
    zero_rho, no_flags = np.zeros((B, n)), np.zeros((B, n), dtype=bool)
    stop = np.full(B, -1)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        for k in range(N + 1):
            x[:, k] = xk
            yk = sensor(t[k], xk).y  # 1. encoders (D4, D35)
            y[:, k] = yk
            rho_k, flags_k, fb = zero_rho, no_flags, xk
            if estimator is not None:  # 2. estimator
                est = estimator(u_prev, yk)
                x_hat[:, k] = est.x_hat
                if est.rho_hat is not None:
                    if rho_hat is None:
                        rho_hat = np.full((B, N + 1, n), np.nan)
                    rho_hat[:, k] = rho_k = est.rho_hat
                if feedback == "estimate":
                    fb = est.x_hat
            if decision is not None:  # 3. decision (Eq. 20)
                flags_k = np.asarray(decision(rho_k), dtype=bool)
                flags[:, k] = flags_k
            out = controller(t[k], fb, (theta_d[k], dtheta_d[k], ddtheta_d[k]), rho_k, flags_k)  # 4. controller
            for name in control_extras:
                if name in out.extras:
                    if name not in extras:
                        extras[name] = np.full((B, N + 1, np.shape(out.extras[name])[-1]), np.nan)
                    extras[name][:, k] = out.extras[name]
            u_k = plant.saturate(out.u)
            ua[:, k] = u_k
            bad = ~(np.isfinite(xk).all(1) & np.isfinite(u_k).all(1))
            if estimator is not None:
                bad |= ~np.isfinite(x_hat[:, k]).all(1)
                if rho_hat is not None:
                    bad |= ~np.isfinite(rho_hat[:, k]).all(1)
            new = bad & (stop < 0)
            stop[new] = k
            if k < N:  # 5. plant, then process noise on the velocities (D3-D5)
                xk = plant.advance(xk, u_k, t[k], Te, rho[k])
                xk[:, n:] += process(t[k])
                xk[stop >= 0] = np.nan  # a stopped run stays stopped (its neighbours are independent)
            u_prev = u_k
    diverged_at = np.full(B, np.inf)
    arrays = [x, y, ua] + [a for a in (x_hat, rho_hat) if a is not None] + list(extras.values())
    for b in np.flatnonzero(stop >= 0):
        kb = stop[b]
        diverged_at[b] = t[kb]
        for a in arrays:
            a[b, kb + 1:] = np.nan
        if flags is not None:
            flags[b, kb + 1:] = True
    return ArmSimResult(scenario, seeds, t, rho, theta_d, x, y, ua, x_hat, rho_hat, flags,
                        {f"control/{k}": v for k, v in extras.items()}, diverged_at)
