"""E1 (Table 5, Fig. 4): EKF vs A-EKF under constant noise statistics (SPEC §5).

Set-up: the arm tracks θd = [sin t, cos t] (D7) under the computed-torque controller on the true state
(D23), true noise ``Q = 1e-4 I2`` on the velocities and ``R = 1e-5 I2`` on the encoders per sample (D4),
``x0 = [0.5, 0.5, π/2, π]``, 20 s at Te = 1 ms. Both filters read the same recorded saturated torque and
measurements, start from ``x̂0 = 0``, ``P0 = I`` (D8) and assume ``Q̂0 = 1e-20 I4``, ``R̂0 = 1e-20 I2``;
the EKF keeps them (Algorithm 1), the A-EKF adapts them (Algorithm 2, b = 0.999, Eq. 15 guard as printed).

Table 5: per-state RMSE over the whole horizon and after the first 1 s (D24), seed 0 and mean ± std over
the Monte Carlo seeds (paper profile 30 seeds, 20 s; quick profile 3 seeds, 10 s). D9 check: on seed 0
the project's EKF is compared with filterpy's ExtendedKalmanFilter driven by the same model.
"""

from __future__ import annotations

import numpy as np
import rerun.blueprint as rrb

from ..estimation.evaluation import (
    STATE_LABELS, STATES, SENSITIVITY_SEEDS, log_estimates, log_true_noise, noise_grid, rmse, rmse_table, run_variants,
    state_sensitivity_table, states_grid, stride_for,
)
from ..estimation.filterpy_baseline import run_filterpy_ekf
from ..estimation.models import ArmEulerModel
from ..paper_scenarios import ASSUMED_COVARIANCE, constant_noise
from ..recording import Recording
from ..scenario import Scenario
from ..figures import state_estimates
from .common import (
    EKF_SCALE_NOTE, SENSITIVITY_NOTES, a_ekf_variants, bands_grid, divergence_text, log_error_bands, log_more_runs,
    noise_table, rmse_claims,
)
from .filter_monte_carlo import filter_monte_carlo, has_estimator_contenders, with_contender_rmse
from .registry import ExperimentResult, RunContext, experiment
from ..contenders.estimators import estimator_runs, log_contenders, rmse_findings, usable, with_status_rows

PROFILES = {"quick": dict(horizon=10.0, seeds=3), "paper": dict(horizon=20.0, seeds=30)}
TRUE_Q, TRUE_R = 1e-4, 1e-5  # SPEC §5, E1
ASSUMED = ASSUMED_COVARIANCE  # Q̂0, R̂0
FILTERS = ("ekf", "a_ekf")


def scenario(horizon: float, seeds) -> Scenario:
    return Scenario(name="e1", horizon=horizon, noise=constant_noise(TRUE_Q, TRUE_R), seeds=tuple(seeds))


def filterpy_check(sc: Scenario, sim, ours, t) -> str:
    """D9 on seed 0 with E1's assumed noise: project EKF vs filterpy (same model, same data)."""
    model = ArmEulerModel(Te=sc.Te, params=sc.arm)
    xs, _ = run_filterpy_ekf(model, sim.u_applied[:1], sim.y[:1], x0=np.zeros(4), P0=1.0, Q=ASSUMED, R=ASSUMED)
    diff = np.abs(ours.x_hat[:1] - xs)[0]
    after = t >= 1.0
    r_fp = rmse(xs[:, :, :4] - sim.x[:1])[0]
    r_us = rmse(ours.states[:1] - sim.x[:1])[0]
    return (
        f"D9 check (seed 0): |x̂_project − x̂_filterpy| max {diff.max():.2e} over the run, {diff[after].max():.2e} after 1 s. "
        f"With Q̂ = R̂ = 1e-20 and P0 = I the first updates cancel 1 − (1 − 1e-20) and are round-off dominated, so two "
        f"correct implementations differ early and then agree as the filter forgets its start (the same code agrees with "
        f"filterpy to 1e-9 on well-conditioned noise, tests/test_estimation_ekf.py). Whole-horizon RMSE filterpy / project: "
        + ", ".join(f"{STATE_LABELS[s]} {r_fp[j]:.4g} / {r_us[j]:.4g}" for j, s in enumerate(STATES)) + "."
    )


def rmse_windows(t: np.ndarray) -> dict[str, np.ndarray]:
    """Table 5's windows (D24): the whole horizon and after the first 1 s."""
    return {"whole horizon": np.ones_like(t, dtype=bool), "after 1 s (D24)": t >= 1.0}


def monte_carlo(ctx: RunContext, sc: Scenario, settings: dict, *, keep: int, keep_all: bool = False, **kw):
    """E1's filters over ``sc.seeds`` in chunks, reduced as they stream (``filter_monte_carlo``)."""
    return filter_monte_carlo(ctx, sc, FILTERS, settings, rmse_windows, keep=keep, keep_all=keep_all, **kw)


@experiment("e1", title="EKF vs A-EKF under constant noise statistics", reproduces="Table 5, Fig. 4")
def run(ctx: RunContext) -> ExperimentResult:
    prof = PROFILES[ctx.profile]
    seeds = ctx.seed_list(prof["seeds"])
    sc = scenario(prof["horizon"], seeds)
    settings = {"Q0": ASSUMED, "R0": ASSUMED, **ctx.reading.overrides("filter")}
    sensitivity = not (ctx.quick or ctx.study)  # the sensitivity table filters the first runs again
    # the Monte Carlo in chunks; kept whole: the runs the recording, the figure and the checks read (D38)
    mc = monte_carlo(ctx, sc, settings, keep=max(ctx.log_seeds, SENSITIVITY_SEEDS if sensitivity else 1),
                     keep_all=has_estimator_contenders(ctx))
    sim, results, t = mc.sim, mc.results, mc.t
    windows = rmse_windows(t)
    check = "" if ctx.study else filterpy_check(sc, sim, results["ekf"], t)  # a cross-check, not a claim
    gone = mc.diverged
    # contenders (issue 16): the same recorded runs (every seed kept then) and assumptions; extra rows, never in the
    # paper's claims
    cruns = estimator_runs(ctx, "e1", sim, sc, Q0=settings["Q0"], R0=settings["R0"], P0=settings.get("P0", 1.0))
    extra = usable(cruns)
    values = with_contender_rmse(mc.rmse, sim.x, {n: r.states for n, r in extra.items()}, windows)
    table, comparisons = rmse_table(
        "table5_rmse_constant_noise",
        "Table 5: RMSE of the state estimates under constant noise statistics (EKF vs A-EKF)",
        values, baseline="ekf", candidate="a_ekf",
        notes=(f"True Q = {TRUE_Q:g} I2 (velocities), R = {TRUE_R:g} I2 per sample; assumed Q̂0 = {ASSUMED:g} I4, "
               f"R̂0 = {ASSUMED:g} I2; x̂0 = 0, P0 = I; b = 0.999; horizon {sc.horizon:g} s, Te = {sc.Te:g} s, "
               f"{len(seeds)} seeds (seed0 = seed {seeds[0]}). Computed-torque tracking on the true state (D23); "
               f"the filters read the saturated torque and the encoder measurements. " + check + EKF_SCALE_NOTE
               + "".join(f" {divergence_text(f, d)}." for f, d in gone.items() if divergence_text(f, d))),
        diverged={**gone, **{n: r.diverged_at for n, r in extra.items()}},
    )
    table = with_status_rows(table, cruns)
    claims = rmse_claims("e1", "Table 5", comparisons, windows)
    findings = rmse_findings("e1", {w: c.id for w, c in zip(windows, claims)}, t, sim.x, windows,
                             {f: r.states for f, r in results.items()}, cruns)

    tables = [table, noise_table(mc.noise["a_ekf"], "e1", TRUE_Q, TRUE_R)]
    if sensitivity:  # sensitivity to the reading of Algorithm 2 / Eq. 15, and the EKF with the true noise
        oracle = {"ekf with the true noise (Q̂ = diag(1e-12, 1e-12, q, q), R̂ = R), reference": (
            "ekf", dict(Q0=[1e-12, 1e-12, TRUE_Q, TRUE_Q], R0=TRUE_R))}
        variants = run_variants(sim, a_ekf_variants(oracle), Te=sc.Te)
        tables.append(state_sensitivity_table("e1_a_ekf_sensitivity", "E1: A-EKF variants on the same runs (sensitivity study)",
                                              sim, variants, notes=SENSITIVITY_NOTES.format(runs=len(next(iter(variants.values())).x_hat))))

    path = ctx.rrd_path("e1")
    stride = stride_for(t.size)
    with Recording(path, "e1", seed=seeds[0], properties=ctx.recording_properties) as rec:
        log_estimates(rec, t, sim.x, sim.y, results, stride=stride)
        log_contenders(rec, t, sim.x, cruns, stride=stride)
        log_true_noise(rec, t, sc.noise, stride=stride)
        log_error_bands(rec, t, mc.bands, stride=stride)
        log_more_runs(rec, seeds, ctx.log_seeds, lambda view, k: (log_estimates(view, t, sim.x, sim.y, results, run=k, stride=stride),
                                                                  log_contenders(view, t, sim.x, cruns, run=k, stride=stride)))
        rec.blueprint(rrb.Blueprint(rrb.Tabs(states_grid(FILTERS + tuple(extra)), bands_grid(FILTERS), noise_grid("a_ekf")),
                                    collapse_panels=True))
    figures = {} if ctx.study else {"e1_fig4_states": state_estimates(sim, {**results, **extra}, bands=mc.bands)}
    return ExperimentResult(tables=tables, claims=claims, recordings=[path], seeds=seeds, figures=figures, contenders=findings)
