"""E3 (Table 7, Fig. 6): fault diagnosis with the AEKF vs the A-AEKF (SPEC §5).

Set-up: computed-torque tracking on the true state (D23, blind to faults), true noise ``Q = 1e-7 I2``
(velocities), ``R = 1e-3 I2`` (encoders) per sample (D4); faults (Table 7): ``ρ1 = 0.7`` for t >= 10 s
(paper) and ``ρ2 = 0.4`` for 4 <= t < 16 s (D22). Both augmented filters (Eqs. 16-19) read the same
recorded saturated torque and measurements, start at ``X̂0 = 0``, ``P0 = I`` and assume ``Q̂0 = 1e-20 I6``,
``R̂0 = 1e-20 I2``; the AEKF keeps them, the A-AEKF adapts them (Algorithm 2, b = 0.999, Eq. 15 guard).

Decision (Eq. 20): ``|ρ̂i| > Th_i`` with the paper's ``Th = (0.05, 0.06)`` and with thresholds calibrated
per filter on fault-free runs (D12, :mod:`fdd_ftc.estimation.calibration`: grid of noise levels and
disturbances, max |ρ̂| after 2 s, margin 1.2). Metrics (:mod:`fdd_ftc.estimation.fdd_metrics`): detection,
delay, isolation, false-alarm time before the onset, fault-size error, ρ̂ RMSE on steady windows.

Threshold-free (issue 18, :mod:`fdd_ftc.experiments.roc_report`): table ``e3_fdd_roc`` (ROC AUC of ``|ρ̂i|`` with
a bootstrap interval over seeds, the decision at 1 % and 5 % false-alarm rate, where the paper's and the calibrated
thresholds sit on the curve) and the claims ``e3-roc-auc``, ``e3-roc-faster-1pct`` judged at equal false-alarm rate.

Claim criteria (fixed before running; SPEC is silent). A filter *identifies time, size and location* of
the faults when, with the given thresholds, in every seed each fault is detected on the right actuator
(isolated) within ``MAX_DELAY`` = 1 s of its onset, the mean fault-size error on the fault's steady window
is below the actuator's threshold, and a healthy actuator is flagged for less than ``MAX_FALSE_SHARE`` = 5 %
of its steady fault-free time (after the 2 s start-up). Paper profile: 30 seeds, 20 s; quick: 3 seeds, 12 s
(both onsets; the ρ2 fault's end at 16 s lies beyond the quick horizon).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import rerun.blueprint as rrb

from ..estimation.decision import PAPER_THRESHOLDS, threshold_flags
from ..estimation.evaluation import SENSITIVITY_SEEDS, fmt, log_estimates, run_variants, stride_for
from ..estimation.fdd_metrics import (
    DEFAULT_SETTLE, DEFAULT_STARTUP, event_metrics, events_from_scenario, false_alarm_time, healthy_mask, rho_rmse_steady,
    steady_mask,
)
from ..paper_scenarios import ASSUMED_COVARIANCE, E3_FAULTS, E3_TRUE_Q, E3_TRUE_R, constant_noise
from ..bands import mean_std_band
from ..figures import fault_estimates
from ..figures.faults import RHO_YLIM
from ..recording import Recording
from ..claims import REPRODUCED, AllOf, Claim, Compare, Measurement, Not, judge
from ..reports import Table
from ..scenario import Scenario
from .common import calibrated_thresholds, log_more_runs, usable_thresholds
from .filter_monte_carlo import filter_monte_carlo, has_estimator_contenders
from .registry import ExperimentResult, RunContext, experiment
from ..estimation.roc import roc_figure
from .roc_report import roc_claims, roc_results, roc_table
from ..contenders.estimators import estimator_runs, log_contenders, usable, with_status_rows
from ..contenders.report import Finding, candidate_findings, finite_mean, fmt as ffmt, paired_verdict, status_findings

PROFILES = {
    "quick": dict(horizon=12.0, seeds=3),  # calibration runs: common.CALIBRATION_PROFILES
    "paper": dict(horizon=20.0, seeds=30),
}
TRUE_Q, TRUE_R = E3_TRUE_Q, E3_TRUE_R
ASSUMED = ASSUMED_COVARIANCE
FILTERS = ("aekf", "a_aekf")
MAX_DELAY = 1.0  # s
MAX_FALSE_SHARE = 0.05


def scenario(horizon: float, seeds) -> Scenario:
    faults = tuple(f for f in E3_FAULTS if f.start <= horizon)
    return Scenario(name="e3", horizon=horizon, noise=constant_noise(TRUE_Q, TRUE_R), faults=faults, seeds=tuple(seeds))


def table7(sc: Scenario) -> Table:
    rows = [{"actuator": f.actuator, "kind": f.kind, "ρ (loss of effectiveness)": f.magnitude, "start [s]": f.start,
             "end [s]": np.nan if f.end is None else f.end, "source": "paper" if f.actuator == 1 else "D22"} for f in E3_FAULTS]
    return Table("table7_fault_schedule", "Table 7: first fault scenario, partial loss of effectiveness of the actuators",
                 pd.DataFrame(rows), notes=f"Run horizon {sc.horizon:g} s (events after it are not observed).")


def evaluate(t, rho_hat, rho_true, thresholds, events) -> dict:
    """Flags and all FDD metrics of one filter (B runs) with the given thresholds."""
    flags = threshold_flags(rho_hat, thresholds)
    ev = event_metrics(t, flags, rho_hat, rho_true, events)
    fa = false_alarm_time(t, flags, rho_true)  # (B, 2)
    healthy_time = (steady_mask(t, rho_true) & healthy_mask(rho_true)).sum(axis=0) * (t[1] - t[0])  # (2,)
    return {"flags": flags, "events": ev, "false_alarm": fa, "false_share": fa / np.maximum(healthy_time, 1e-12),
            "rho_rmse": rho_rmse_steady(t, rho_hat, rho_true), "thresholds": tuple(thresholds)}


def identification(key: str, label: str, m: dict, events) -> tuple[dict, AllOf, str]:
    """Measurements, criterion and evidence of "``label`` identifies every fault" (module docstring).

    Per event e: every seed isolates it (``isolated``) within ``MAX_DELAY`` of its onset (``delay``), and the
    mean fault-size error over seeds is below the actuator's threshold; per actuator: the mean false-alarm share
    of healthy time is below ``MAX_FALSE_SHARE``. Keys are prefixed with ``key``.
    """
    ev = m["events"]
    ms, terms, parts = {}, [], []
    for e, event in enumerate(events):
        k = f"{key}_f{e + 1}"
        th = m["thresholds"][event.actuator - 1]
        delay = ev["delay"][:, e]
        ms[f"{k}_isolated"] = Measurement(ev["isolated"][:, e], f"{label}: {event.label} isolated (per seed)")
        ms[f"{k}_delay"] = Measurement(delay, f"{label}: {event.label} detection delay (per seed)", "s")
        ms[f"{k}_in_time"] = Measurement(int(np.sum(ev["isolated"][:, e] & (delay <= MAX_DELAY))), "seeds isolated in time")
        ms[f"{k}_mean_delay"] = Measurement(np.nanmean(delay) if np.isfinite(delay).any() else np.nan, "mean delay", "s")
        size = np.nanmean(ev["size_error"][:, e]) if np.isfinite(ev["size_error"][:, e]).any() else np.nan
        ms[f"{k}_size_error"] = Measurement(abs(size), f"{label}: |mean ρ̂ − ρ| for {event.label}")
        ms[f"{k}_th"] = Measurement(th, f"threshold Th{event.actuator}")
        terms += [Compare(f"{k}_isolated", "==", 1), Compare(f"{k}_delay", "<=", MAX_DELAY),
                  Compare(f"{k}_size_error", "<", f"{k}_th")]
        parts.append(f"{event.label}: isolated within {MAX_DELAY:g} s in {{{k}_in_time:d}}/{{n:d}} seeds, mean delay "
                     f"{{{k}_mean_delay}} s, |size error| {{{k}_size_error}}")
    ms[f"{key}_false_share"] = Measurement(m["false_share"].mean(axis=0), f"{label}: false-alarm share of healthy time (ρ1, ρ2)")
    ms["n"] = Measurement(ev["isolated"].shape[0], "seeds")
    terms.append(Compare(f"{key}_false_share", "<", MAX_FALSE_SHARE))
    parts.append(f"false-alarm share of healthy time (ρ1, ρ2) {{{key}_false_share}}")
    return ms, AllOf(tuple(terms)), "; ".join(parts)


def e3_claims(all_metrics: dict, calibrations: dict, events, thresholds: str = "paper") -> list[Claim]:
    """The three E3 claims from the FDD metrics of both filters at both thresholds.

    The Fig. 6 claims are judged at the reading's thresholds (``thresholds``: ``"paper"``, the literal reading, or
    ``"calibrated"``, D12); e3-calibrated always at the calibrated ones.
    """
    a_ms, a_crit, a_ev = identification("a_aekf", "A-AEKF", all_metrics[("a_aekf", thresholds)], events)
    e_ms, e_crit, e_ev = identification("aekf", "AEKF", all_metrics[("aekf", thresholds)], events)
    e_rmse = all_metrics[("aekf", thresholds)]["rho_rmse"].mean(axis=0)
    which = "paper thresholds Th = (0.05, 0.06)" if thresholds == "paper" else "thresholds calibrated on fault-free runs, D12"
    ca_ms, ca_crit, ca_ev = identification("a_aekf_cal", "A-AEKF", all_metrics[("a_aekf", "calibrated")], events)
    ce_ms, ce_crit, ce_ev = identification("aekf_cal", "AEKF", all_metrics[("aekf", "calibrated")], events)
    th_a, th_e = calibrations["a_aekf"].thresholds, calibrations["aekf"].thresholds
    return [
        Claim("e3-a-aekf-identifies", f"Fig. 6: the A-AEKF detects the time, size and location of both faults ({which})",
              a_ms, a_crit, a_ev),
        Claim("e3-aekf-fails", "Fig. 6: the AEKF (fixed, wrong noise statistics) cannot estimate the fault parameters accurately",
              {**e_ms, "aekf_rho_rmse": Measurement(e_rmse, "AEKF ρ̂ RMSE on steady windows (ρ1, ρ2)")}, Not(e_crit),
              f"AEKF ({which}): " + e_ev + "; ρ̂ RMSE on steady windows {aekf_rho_rmse}",
              notes="The claim holds when the AEKF does not identify the faults by E3's criterion (see e3-calibrated for the "
                    "AEKF with calibrated thresholds)."),
        Claim("e3-calibrated", "Sec. II-A.3: with thresholds calibrated on fault-free runs (D12) the A-AEKF identifies "
              "both faults and the AEKF does not", {**ca_ms, **ce_ms}, AllOf((ca_crit, Not(ce_crit))),
              f"A-AEKF Th = ({fmt(th_a[0])}, {fmt(th_a[1])}): {ca_ev}. AEKF Th = ({fmt(th_e[0])}, {fmt(th_e[1])}): {ce_ev}"),
    ]


def _identifies(m: dict, events) -> bool:
    """The identification criterion of one filter's metrics, as a plain bool (sensitivity table)."""
    ms, crit, _ = identification("f", "", m, events)
    return judge(crit, ms) == REPRODUCED


def metrics_table(all_metrics: dict, events) -> Table:
    rows = []
    for (f, thl), m in all_metrics.items():
        ev = m["events"]
        for e, event in enumerate(events):
            rows.append({
                "filter": f, "thresholds": thl, "fault": event.label, "actuator": event.actuator,
                "Th of the actuator": m["thresholds"][event.actuator - 1], "runs": int(ev["detected"].shape[0]),
                "detected runs": int(ev["detected"][:, e].sum()), "isolated runs": int(ev["isolated"][:, e].sum()),
                "delay seed0 [s]": ev["delay"][0, e], "delay mean [s]": np.nanmean(ev["delay"][:, e]) if np.isfinite(ev["delay"][:, e]).any() else np.nan,
                "false alarm before onset mean [s]": ev["false_alarm_before"][:, e].mean(),
                "size error mean": np.nanmean(ev["size_error"][:, e]) if np.isfinite(ev["size_error"][:, e]).any() else np.nan,
            })
    return Table("e3_fdd_events", "E3: fault detection, isolation and size per fault (AEKF vs A-AEKF)", pd.DataFrame(rows),
                 notes=f"Delay from the onset to the first flag on the faulty actuator; isolated = detected while no healthy "
                       f"actuator is flagged; size error = mean ρ̂ − ρ from {DEFAULT_SETTLE:g} s after the onset to the fault's end; "
                       f"false alarms counted from the {DEFAULT_STARTUP:g} s start-up on (D12).")


def summary_table(all_metrics: dict, calibrations: dict) -> Table:
    rows = []
    for (f, thl), m in all_metrics.items():
        for i in range(2):
            row = {"filter": f, "thresholds": thl, "actuator": i + 1, "Th": m["thresholds"][i],
                   "false-alarm time mean [s]": m["false_alarm"][:, i].mean(),
                   "false-alarm share of healthy time": m["false_share"][:, i].mean(),
                   "ρ̂ RMSE steady seed0": m["rho_rmse"][0, i], "ρ̂ RMSE steady mean": m["rho_rmse"][:, i].mean(),
                   "ρ̂ RMSE steady std": m["rho_rmse"][:, i].std(ddof=1) if m["rho_rmse"].shape[0] > 1 else np.nan}
            if thl == "calibrated":
                row["max fault-free |ρ̂| (calibration)"] = calibrations[f].max_residual[i]
            rows.append(row)
    cal = next(iter(calibrations.values()))
    return Table("e3_fdd_summary", "E3: false alarms and ρ̂ accuracy per actuator (AEKF vs A-AEKF, paper and calibrated thresholds)",
                 pd.DataFrame(rows),
                 notes=f"Calibrated thresholds (D12): {cal.margin:g} x the largest |ρ̂| after {cal.startup:g} s over fault-free runs "
                       f"on the grid {'; '.join(dict.fromkeys(cal.conditions))}. An infinite threshold means the filter's "
                       f"fault-free residual was not finite (diverged) and cannot be calibrated; such a filter never flags.")


def sensitivity_table(t, sim, events) -> Table:
    """A-AEKF variants on the first recorded runs (paper profile; a sensitivity study, not a claim)."""
    base = dict(Q0=ASSUMED, R0=ASSUMED)
    variants = {
        "a_aekf (Eq. 15 as printed; the table's A-AEKF)": ("a_aekf", base),
        "a_aekf, biased Sage-Husa fallback instead of Eq. 15": ("a_aekf", {**base, "guard": "biased"}),
        "a_aekf, R̂ adapted only (Q̂ = Q̂0)": ("a_aekf", {**base, "adapt": "r"}),
        "aekf (Q̂ = R̂ = 1e-20; the table's AEKF)": ("aekf", base),
        "aekf with the true Q, R (ρ random-walk variance 1e-20)": ("aekf", dict(Q0=[1e-12, 1e-12, TRUE_Q, TRUE_Q, 1e-20, 1e-20], R0=TRUE_R)),
    }
    results = run_variants(sim, variants, Te=sim.scenario.Te)
    rows = []
    for label, res in results.items():
        with np.errstate(invalid="ignore", over="ignore"):
            m = evaluate(t, res.rho_hat, sim.rho[: res.rho_hat.shape[1]], PAPER_THRESHOLDS, events)
            ok = _identifies(m, events)
        r = m["rho_rmse"]
        N = res.guard_r.shape[1] - 1
        rows.append({"variant": label, "runs": r.shape[0], "ρ̂1 RMSE steady": float(np.mean(r[:, 0])), "ρ̂2 RMSE steady": float(np.mean(r[:, 1])),
                     "identifies (paper Th)": ok, "guard share R̂": float(res.guard_r.sum(axis=1).mean() / N),
                     "guard share Q̂": float(res.guard_q.sum(axis=1).mean() / N)})
    return Table("e3_a_aekf_sensitivity", "E3: A-AEKF variants on the same runs (sensitivity study)", pd.DataFrame(rows),
                 notes="Not a claim. The same recorded runs filtered by variants of the augmented filters; 'biased Sage-Husa "
                       "fallback' as in E1's sensitivity table; 'identifies' uses the claim criterion of this experiment with "
                       "Th = (0.05, 0.06). NaN = the filter diverged.")


def log_fdd(rec, t, sim, results, all_metrics, events, stride) -> None:
    ts = t[::stride]
    rec.series("fdd/true", ts, sim.rho[::stride], ("rho1", "rho2"))
    for f, res in results.items():
        rec.series(f"fdd/{f}", ts, res.rho_hat[0, ::stride], ("rho1", "rho2"))
        for thl in ("paper", "calibrated"):
            m = all_metrics[(f, thl)]
            suffix = "" if thl == "paper" else "_calibrated"
            rec.series(f"fdd/{f}{suffix}", ts, m["flags"][0, ::stride].astype(float), ("flag1", "flag2"))
            if thl == "calibrated" and all(np.isfinite(m["thresholds"])):
                rec.series(f"fdd/threshold_calibrated/{f}", ts, np.tile(m["thresholds"], (ts.size, 1)), ("rho1", "rho2"))
    rec.series("fdd/threshold", ts, np.tile(PAPER_THRESHOLDS, (ts.size, 1)), ("rho1", "rho2"))
    times, texts = [], []
    for ev in events:
        times.append(ev.onset)
        texts.append(f"fault onset: actuator {ev.actuator} loses {100 * ev.magnitude:.0f}%")
        if ev.end is not None and ev.end <= t[-1]:
            times.append(ev.end)
            texts.append(f"fault ends: actuator {ev.actuator}")
    for f in results:
        d = all_metrics[(f, "paper")]["events"]
        for e, ev in enumerate(events):
            if d["detected"][0, e]:
                times.append(ev.onset + d["delay"][0, e])
                texts.append(f"{f} detects the fault on actuator {ev.actuator} (paper thresholds), delay {d['delay'][0, e]:.3f} s")
    order = np.argsort(times, kind="stable")
    rec.text_events("events", [times[i] for i in order], [texts[i] for i in order], level="WARN")


def log_fdd_events(rec, t, results, rho_hats, all_metrics, events, stride: int = 1) -> None:
    """Seed 0's flag changes (paper thresholds) as markers on the ρ̂ curves and text, the fault onsets as
    markers on the true ρ (`fdd_ftc.recording.Recording.flag_events` / ``fault_markers``), and each filter's
    ρ̂ mean ± std over the runs (``bands/<filter>/rho<i>``, the band Fig. 6 shades; ``rho_hats``: every run's ρ̂)."""
    for f, res in results.items():
        if rho_hats[f].shape[0] > 1:
            rec.bands(f"bands/{f}", t, mean_std_band(rho_hats[f]), ("rho1", "rho2"), method=f, stride=stride)
        rec.flag_events(f"fdd/{f}", t, all_metrics[(f, "paper")]["flags"][0], method=f, values=res.rho_hat[0],
                        events="events/flags")
    rec.fault_markers("fdd/true", [e for e in events if e.onset <= t[-1]])


def blueprint() -> rrb.Blueprint:
    rho_views = [
        rrb.TimeSeriesView(name=f"ρ{i} [-] (Fig. 6)", contents=[f"/fdd/true/rho{i}", f"/fdd/aekf/rho{i}", f"/fdd/a_aekf/rho{i}",
                                                              f"/fdd/threshold/rho{i}", f"/fdd/true/rho{i}_onset",
                                                              f"/fdd/aekf/flag{i}_raised", f"/fdd/a_aekf/flag{i}_raised",
                                                              f"/bands/aekf/rho{i}", f"/bands/a_aekf/rho{i}"],
                           axis_y=rrb.ScalarAxis(range=RHO_YLIM),  # the figure's axis: a diverging ρ̂ hides the rest
                           plot_legend=rrb.PlotLegend("RightBottom"))  # below ρ = 0 after the onsets: the emptiest corner
        for i in (1, 2)
    ]
    flag_views = [
        rrb.TimeSeriesView(name=f"flag g_ρ{i} (Eq. 20, paper thresholds)", contents=[f"/fdd/aekf/flag{i}", f"/fdd/a_aekf/flag{i}"])
        for i in (1, 2)
    ]
    fig6 = rrb.Vertical(rrb.Grid(*rho_views, *flag_views, grid_columns=2), rrb.TextLogView(name="events", origin="events"),
                        row_shares=[4, 1], name="fault diagnosis (Fig. 6 layout)")
    noise = rrb.Grid(
        rrb.TimeSeriesView(name="A-AEKF R̂ diagonal", contents=["/a_aekf/r_hat/**"]),
        rrb.TimeSeriesView(name="A-AEKF Q̂ diagonal", contents=["/a_aekf/q_hat/**"]),
        rrb.TimeSeriesView(name="innovations", contents=["/*/innovation/**"]),
        rrb.TimeSeriesView(name="calibrated thresholds and flags", contents=["/fdd/threshold_calibrated/**", "/fdd/*_calibrated/**"]),
        grid_columns=2, name="noise estimates, calibrated decision",
    )
    states = rrb.Grid(*[rrb.TimeSeriesView(name=s, contents=[f"/truth/{s}", f"/aekf/estimate/{s}", f"/a_aekf/estimate/{s}"])
                        for s in ("theta1", "theta2", "dtheta1", "dtheta2")], grid_columns=2, name="states")
    return rrb.Blueprint(rrb.Tabs(fig6, noise, states), collapse_panels=True)


def contender_findings(cruns, all_metrics, rocs, crocs, events, Te: float) -> list[Finding]:
    """Issue 16: per E3 claim, each contender's fault diagnosis against the paper's filters on the same runs.

    e3-a-aekf-identifies: the claim's identification criterion applied to the contender at the paper thresholds
    (the claims' reading of the thresholds; contenders are not calibrated, D12 needs extra fault-free runs);
    ρ̂ RMSE on the steady windows per actuator, paired over seeds with each paper filter; e3-roc-*: the equal-FAR
    claims with the contender as the candidate against the A-AEKF (AUC with its paired bootstrap interval). D33."""
    out = []
    for name, r in cruns.items():
        if not r.ok:
            out += status_findings("e3", "e3-a-aekf-identifies", {name: r.status})
            continue
        if r.rho_hat is None:
            out += status_findings("e3", "e3-a-aekf-identifies", {name: "no fault estimate (returns 4 columns): not judged"})
            continue
        m = all_metrics[(name, "paper")]
        ms, crit, ev = identification(name, name, m, events)
        verdict = judge(crit, ms)
        paper_ms, paper_crit, _ = identification("a_aekf", "A-AEKF", all_metrics[("a_aekf", "paper")], events)
        holds = {REPRODUCED: "criterion holds"}
        out.append(Finding("e3", "e3-a-aekf-identifies", name, "a_aekf", "identifies time, size and location of both faults "
                           "(paper Th)", holds.get(verdict, verdict.lower()),
                           holds.get(judge(paper_crit, paper_ms), judge(paper_crit, paper_ms).lower()), "E3 criterion (MAX_DELAY, size error < Th, false "
                           f"share < {MAX_FALSE_SHARE:g})", "identifies" if verdict == REPRODUCED else "does not identify"))
        for f in FILTERS:
            for i in range(2):
                test, v = paired_verdict(m["rho_rmse"][:, i], all_metrics[(f, "paper")]["rho_rmse"][:, i])
                out.append(Finding("e3", "e3-aekf-fails", name, f, f"ρ̂{i + 1} RMSE on steady windows",
                                   ffmt(finite_mean(m["rho_rmse"][:, i])),
                                   ffmt(finite_mean(all_metrics[(f, "paper")]["rho_rmse"][:, i])), test, v))
        out += candidate_findings("e3", roc_claims("e3", {**rocs, **crocs}, events, candidate=name, baseline="a_aekf", Te=Te),
                                  name, "a_aekf", "the claim with the contender as candidate against the A-AEKF")
        if np.isfinite(r.diverged_at).any():
            out += status_findings("e3", "e3-a-aekf-identifies", {name: r.status})
    return out


def no_windows(t: np.ndarray) -> dict:
    """E3 reduces no state RMSE (its metrics read ρ̂)."""
    return {}


def monte_carlo(ctx: RunContext, sc: Scenario, settings: dict, *, keep: int, keep_all: bool = False, **kw):
    """E3's filters over ``sc.seeds`` in chunks; every seed's ρ̂ comes back (``filter_monte_carlo``)."""
    return filter_monte_carlo(ctx, sc, FILTERS, settings, no_windows, keep=keep, keep_all=keep_all, rho_hat=True, **kw)


@experiment("e3", title="fault diagnosis: AEKF vs A-AEKF", reproduces="Table 7, Fig. 6")
def run(ctx: RunContext) -> ExperimentResult:
    prof = PROFILES[ctx.profile]
    seeds = ctx.seed_list(prof["seeds"])
    sc = scenario(prof["horizon"], seeds)
    settings = {"Q0": ASSUMED, "R0": ASSUMED, "params": sc.arm, **ctx.reading.overrides("filter")}
    sensitivity = not (ctx.quick or ctx.study)  # the sensitivity table filters the first runs again
    # the Monte Carlo in chunks; kept whole: the runs the recording and the sensitivity table read; kept for every
    # seed: each filter's ρ̂, the pooled scores of the ROC (D38)
    mc = monte_carlo(ctx, sc, settings, keep=max(ctx.log_seeds, SENSITIVITY_SEEDS if sensitivity else 1),
                     keep_all=has_estimator_contenders(ctx))
    sim, results, t, rho_hats = mc.sim, mc.results, mc.t, mc.rho_hat

    calibrations = calibrated_thresholds(ctx, sc, FILTERS, **settings)  # D12, on fault-free runs
    # contenders (issue 16): the same recorded runs and assumptions (augmented model); judged at the paper thresholds
    cruns = estimator_runs(ctx, "e3", sim, sc, Q0=settings["Q0"], R0=settings["R0"], P0=settings.get("P0", 1.0), fault=True)
    faulty = {n: r for n, r in usable(cruns).items() if r.rho_hat is not None}

    events = events_from_scenario(sc)
    all_metrics = {}
    for f, rho_hat in rho_hats.items():
        all_metrics[(f, "paper")] = evaluate(t, rho_hat, sim.rho, PAPER_THRESHOLDS, events)
        th = calibrations[f].thresholds
        m = evaluate(t, rho_hat, sim.rho, usable_thresholds(th), events)
        m["thresholds"] = th
        all_metrics[(f, "calibrated")] = m

    claims = e3_claims(all_metrics, calibrations, events, ctx.reading.settings("thresholds")["thresholds"])
    # threshold-free diagnosis (issue 18): ROC/AUC and the decision at equal false-alarm rate, same runs
    rocs = roc_results(t, rho_hats, sim.rho, events, seed=ctx.base_seed,
                       fixed={f: {"paper Th": PAPER_THRESHOLDS, "calibrated Th": calibrations[f].thresholds} for f in results})
    claims += roc_claims("e3", rocs, events, Te=sc.Te)
    for n, r in faulty.items():  # after the paper's claims: a contender's rows come last in every table
        all_metrics[(n, "paper")] = evaluate(t, r.rho_hat, sim.rho, PAPER_THRESHOLDS, events)
    crocs = roc_results(t, {n: r.rho_hat for n, r in faulty.items()}, sim.rho, events, seed=ctx.base_seed,
                        fixed={n: {"paper Th": PAPER_THRESHOLDS} for n in faulty})
    findings = contender_findings(cruns, all_metrics, rocs, crocs, events, sc.Te)

    path = ctx.rrd_path("e3")
    stride = stride_for(t.size)
    with Recording(path, "e3", seed=seeds[0], properties=ctx.recording_properties) as rec:
        log_estimates(rec, t, sim.x, sim.y, results, stride=stride)
        log_contenders(rec, t, sim.x, cruns, stride=stride)
        log_fdd(rec, t, sim, results, all_metrics, events, stride)
        log_fdd_events(rec, t, results, rho_hats, all_metrics, events, stride)
        log_more_runs(rec, seeds, ctx.log_seeds, lambda view, k: (
            log_estimates(view, t, sim.x, sim.y, results, run=k, stride=stride),
            [view.series(f"fdd/{f}", t[::stride], r.rho_hat[k, ::stride], ("rho1", "rho2")) for f, r in results.items()]))
        rec.blueprint(blueprint())
    tables = [table7(sc), metrics_table(all_metrics, events), summary_table(all_metrics, calibrations),
              roc_table("e3_fdd_roc", "E3: fault diagnosis without a chosen threshold (ROC of |ρ̂i|, AEKF vs A-AEKF)",
                        {**rocs, **crocs}, events)]
    tables[1:] = [with_status_rows(tb, cruns, col) for tb, col in zip(tables[1:], ("filter", "filter", "estimator"))]
    if sensitivity:
        tables.append(sensitivity_table(t, sim, events))
    figures = {} if ctx.study else {"e3_fig6_fault_estimates": fault_estimates(
        t, sim.rho, {**rho_hats, **{n: r.rho_hat for n, r in faulty.items()}}, PAPER_THRESHOLDS,
        {f: all_metrics[(f, "paper")]["flags"] for f in [*results, *faulty]}, seed=seeds[0]),
        "e3_fdd_roc": roc_figure({**rocs, **crocs})}
    return ExperimentResult(tables=tables, claims=claims, recordings=[path], seeds=seeds, figures=figures, contenders=findings)
