"""E2 (Table 6, Fig. 5): EKF vs A-EKF under time-varying noise statistics (SPEC §5).

As E1 (same controller, initial conditions, assumed Q̂0 = 1e-20 I4, R̂0 = 1e-20 I2), but the true noise
changes: ``Q = R = 1e-6 I2`` for t < 5 s, ``1e-3 I2`` for 5 <= t < 15 s, ``1e-6 I2`` after (D4).

Table 6: per-state RMSE, whole horizon and after 1 s (D24), seed 0 and mean ± std over the seeds
(paper: 30 seeds, 20 s; quick: 3 seeds, 10 s, which covers the change at 5 s but not the return at 15 s).
A second table splits the horizon into the noise phases, for the paper's statements about Fig. 5:

- "before these changes, the EKF algorithm can estimate the true values of the states";
- "when the noise covariances change the EKF is unable to converge to the true values and diverges, while
  the proposed adaptive EKF continues to estimate the values".

Operational criteria (fixed before running; SPEC is silent). A filter *estimates the true values* in a
window when, for every state, its error RMS is below 10 % of the RMS of that true state in the window
(``TRACK_NRMSE``); the EKF *diverges* (is "unable to converge to the true values") in [5, 15) s when it
does not estimate the true values there by the same criterion. Means over the seeds. (A first version
called it divergence when the error RMS grew 3-fold from [1, 5) s; that measures the 1000-fold noise
increase rather than divergence, since any filter's error grows with the noise, so it was replaced; the
verdict of the combined claim does not depend on the choice.)
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import rerun.blueprint as rrb

from ..claims import AllOf, Claim, Compare, Measurement
from ..estimation.evaluation import (
    SENSITIVITY_SEEDS, STATE_UNITS, STATES, log_estimates, log_true_noise, noise_grid, rmse_table, run_variants,
    state_sensitivity_table, states_grid, stride_for,
)
from ..paper_scenarios import ASSUMED_COVARIANCE
from ..recording import Recording
from ..reports import Table, summarise
from ..scenario import NoiseSchedule, NoiseSegment, Scenario
from ..figures import state_estimates
from .common import (
    EKF_SCALE_NOTE, SENSITIVITY_NOTES, a_ekf_variants, bands_grid, divergence_text, log_error_bands, log_more_runs,
    noise_table, rmse_claims,
)
from .filter_monte_carlo import filter_monte_carlo, has_estimator_contenders, with_contender_rmse
from .registry import ExperimentResult, RunContext, experiment
from ..contenders.estimators import estimator_runs, log_contenders, rmse_findings, usable, with_status_rows

PROFILES = {"quick": dict(horizon=10.0, seeds=3), "paper": dict(horizon=20.0, seeds=30)}
LOW, HIGH = 1e-6, 1e-3  # SPEC §5, E2
CHANGE_ON, CHANGE_OFF = 5.0, 15.0
TRACK_NRMSE = 0.10
ASSUMED = ASSUMED_COVARIANCE  # Q̂0, R̂0 as in E1
FILTERS = ("ekf", "a_ekf")


def noise_schedule() -> NoiseSchedule:
    return NoiseSchedule((
        NoiseSegment(0.0, Q=LOW, R=LOW, where="noise[0]"),
        NoiseSegment(CHANGE_ON, Q=HIGH, R=HIGH, where="noise[1]"),
        NoiseSegment(CHANGE_OFF, Q=LOW, R=LOW, where="noise[2]"),
    ))


def scenario(horizon: float, seeds) -> Scenario:
    return Scenario(name="e2", horizon=horizon, noise=noise_schedule(), seeds=tuple(seeds))


def phase_windows(t: np.ndarray) -> dict[str, np.ndarray]:
    w = {
        "before the change [1, 5) s": (t >= 1.0) & (t < CHANGE_ON),
        "high noise [5, 15) s": (t >= CHANGE_ON) & (t < CHANGE_OFF),
    }
    if t[-1] > CHANGE_OFF + 1.0:
        w["after the change [15, end] s"] = t >= CHANGE_OFF
    return w


def phase_table(values: dict, signal: dict, diverged: dict) -> tuple[Table, dict]:
    """Error RMS and normalised error RMS (error RMS / RMS of the true state) per noise phase (long table).

    ``values``: phase window -> filter -> (B, 4) per-seed RMSE; ``signal``: phase window -> (B, 4) RMS of the true
    state over the window (both as ``filter_monte_carlo`` streams them)."""
    rows, nrmse = [], {}
    for wlabel, per_filter in values.items():
        for f, r in per_filter.items():
            nr = r / signal[wlabel]
            nrmse[(wlabel, f)] = {"rmse": r.mean(axis=0), "nrmse": nr.mean(axis=0)}
            for j, s in enumerate(STATES):
                summary = summarise(r[:, j], diverged[f])
                rows.append({"window": wlabel, "filter": f, "state": STATE_UNITS[s][0], "unit": STATE_UNITS[s][1],
                             "RMSE seed0": summary.pop("seed0"), "RMSE mean": summary.pop("mean"), "RMSE std": summary.pop("std"),
                             "RMSE / RMS(state) mean": summarise(nr[:, j], diverged[f])["mean"], **summary})
    table = Table("e2_rmse_by_noise_phase", "E2: estimation error per noise phase (Fig. 5 statements)", pd.DataFrame(rows),
                  notes=f"Tracking criterion: RMSE / RMS(state) < {TRACK_NRMSE:g} for every state; a filter that fails it in "
                        f"[5, 15) s is counted as diverged (unable to converge to the true values).")
    return table, nrmse


def phase_claims(nrmse: dict) -> list[Claim]:
    """The two Fig. 5 statements on the normalised error RMS per phase (mean over seeds, per state)."""
    before, during = "before the change [1, 5) s", "high noise [5, 15) s"
    ms = {
        "ekf_before": Measurement(nrmse[(before, "ekf")]["nrmse"], "EKF RMSE / RMS(state) on [1, 5) s"),
        "ekf_during": Measurement(nrmse[(during, "ekf")]["nrmse"], "EKF RMSE / RMS(state) on [5, 15) s"),
        "a_ekf_during": Measurement(nrmse[(during, "a_ekf")]["nrmse"], "A-EKF RMSE / RMS(state) on [5, 15) s"),
    }
    order = " (θ1, θ2, θ̇1, θ̇2)"
    return [
        Claim("e2-ekf-before-change", "Fig. 5: before the noise changes the EKF estimates the true states",
              {"ekf_before": ms["ekf_before"]}, Compare("ekf_before", "<", TRACK_NRMSE),
              "EKF RMSE / RMS(state) on [1, 5) s: {ekf_before}" + order),
        Claim("e2-ekf-diverges-a-ekf-tracks",
              "Fig. 5: when the noise covariances change the EKF diverges while the A-EKF keeps estimating the states",
              {"ekf_during": ms["ekf_during"], "a_ekf_during": ms["a_ekf_during"]},
              AllOf((Compare("ekf_during", ">=", TRACK_NRMSE, over="any"), Compare("a_ekf_during", "<", TRACK_NRMSE))),
              "EKF RMSE / RMS(state) on [5, 15) s: {ekf_during}; A-EKF: {a_ekf_during}" + order,
              notes=f"The EKF counts as diverged when some state's ratio is >= {TRACK_NRMSE:g}, a filter tracks when every "
                    f"state's ratio is < {TRACK_NRMSE:g}."),
    ]


def rmse_windows(t: np.ndarray) -> dict[str, np.ndarray]:
    """Table 6's windows (D24) and the noise phases, the windows E2's Monte Carlo reduces its RMSE over."""
    return {"whole horizon": np.ones_like(t, dtype=bool), "after 1 s (D24)": t >= 1.0, **phase_windows(t)}


def monte_carlo(ctx: RunContext, sc: Scenario, settings: dict, *, keep: int, keep_all: bool = False, **kw):
    """E2's filters over ``sc.seeds`` in chunks, reduced as they stream (``filter_monte_carlo``)."""
    return filter_monte_carlo(ctx, sc, FILTERS, settings, rmse_windows, keep=keep, keep_all=keep_all, **kw)


@experiment("e2", title="EKF vs A-EKF under time-varying noise statistics", reproduces="Table 6, Fig. 5")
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
    # contenders (issue 16): the same recorded runs (every seed kept then) and assumptions; extra rows, never in the
    # paper's claims
    cruns = estimator_runs(ctx, "e2", sim, sc, Q0=settings["Q0"], R0=settings["R0"], P0=settings.get("P0", 1.0))
    extra = usable(cruns)
    paper = {f: r.states for f, r in results.items()}
    theirs = {n: r.states for n, r in extra.items()}
    windows = {"whole horizon": np.ones_like(t, dtype=bool), "after 1 s (D24)": t >= 1.0}
    gone = {**mc.diverged, **{n: r.diverged_at for n, r in extra.items()}}
    table6, comparisons = rmse_table(
        "table6_rmse_varying_noise",
        "Table 6: RMSE of the state estimates under time-varying noise statistics (EKF vs A-EKF)",
        with_contender_rmse({w: mc.rmse[w] for w in windows}, sim.x, theirs, windows), baseline="ekf", candidate="a_ekf",
        notes=(f"True Q = R = {LOW:g} I2 for t < {CHANGE_ON:g} s, {HIGH:g} I2 for {CHANGE_ON:g} <= t < {CHANGE_OFF:g} s, "
               f"{LOW:g} I2 after (D4); assumed Q̂0 = {ASSUMED:g} I4, R̂0 = {ASSUMED:g} I2; x̂0 = 0, P0 = I; b = 0.999; "
               f"horizon {sc.horizon:g} s, {len(seeds)} seeds (seed0 = seed {seeds[0]})." + EKF_SCALE_NOTE
               + "".join(f" {divergence_text(f, d)}." for f, d in gone.items() if divergence_text(f, d))),
        diverged=gone,
    )
    table6 = with_status_rows(table6, cruns)
    phase = phase_windows(t)
    phases, nrmse = phase_table(with_contender_rmse({w: mc.rmse[w] for w in phase}, sim.x, theirs, phase), mc.signal, gone)
    phases = with_status_rows(phases, cruns)
    claims = rmse_claims("e2", "Table 6", comparisons, windows) + phase_claims(nrmse)
    findings = rmse_findings("e2", {w: c.id for w, c in zip(windows, claims)}, t, sim.x, windows, paper, cruns)
    findings += rmse_findings("e2", {w: "e2-ekf-diverges-a-ekf-tracks" for w in phase}, t, sim.x,
                              phase, paper, {n: r for n, r in cruns.items() if r.ok})

    tables = [table6, phases, noise_table(mc.noise["a_ekf"], "e2", np.nan, np.nan)]
    if sensitivity:
        variants = run_variants(sim, a_ekf_variants(), Te=sc.Te)
        tables.append(state_sensitivity_table("e2_a_ekf_sensitivity", "E2: A-EKF variants on the same runs (sensitivity study)",
                                              sim, variants, notes=SENSITIVITY_NOTES.format(runs=len(next(iter(variants.values())).x_hat))))

    path = ctx.rrd_path("e2")
    stride = stride_for(t.size)
    with Recording(path, "e2", seed=seeds[0], properties=ctx.recording_properties) as rec:
        log_estimates(rec, t, sim.x, sim.y, results, stride=stride)
        log_contenders(rec, t, sim.x, cruns, stride=stride)
        log_true_noise(rec, t, sc.noise, stride=stride)
        changes = [c for c in (CHANGE_ON, CHANGE_OFF) if c <= t[-1]]
        rec.text_events("events", changes, [f"true noise Q = R -> {HIGH:g} I2", f"true noise Q = R -> {LOW:g} I2"][: len(changes)],
                        level="WARN")
        log_error_bands(rec, t, mc.bands, stride=stride)
        log_more_runs(rec, seeds, ctx.log_seeds, lambda view, k: (log_estimates(view, t, sim.x, sim.y, results, run=k, stride=stride),
                                                                  log_contenders(view, t, sim.x, cruns, run=k, stride=stride)))
        rec.blueprint(rrb.Blueprint(rrb.Tabs(states_grid(FILTERS + tuple(extra), name="states and errors (Fig. 5 layout)"), bands_grid(FILTERS),
                                             noise_grid("a_ekf")),
                                    collapse_panels=True))
    high = [(CHANGE_ON, min(CHANGE_OFF, t[-1]), f"true Q = R = {HIGH:g} I2")] if CHANGE_ON < t[-1] else []
    figures = {} if ctx.study else {"e2_fig5_states": state_estimates(sim, {**results, **extra}, shaded=high, bands=mc.bands)}
    return ExperimentResult(tables=tables, claims=claims, recordings=[path], seeds=seeds, figures=figures, contenders=findings)
