"""E5 (Sec. II-D, Fig. 1): closed-loop active FTC — A-AEKF + decision (Eq. 20) + reconfigured NTSC-FTC (Eq. 29).

Plant and faults are E3's (SPEC §5): ρ1 = 0.7 for t ≥ 10 s, D22: ρ2 = 0.4 for 4 ≤ t < 16 s, true noise
``Q = 1e-7 I2``, ``R = 1e-3 I2``, no disturbance, ``u_max = 200 N m``. The A-AEKF is the estimation package's
``a_aekf`` block with E3's assumed covariances (``Q̂0 = R̂0 = 1e-20``), ``x̂0 = 0``, ``ρ̂0 = 0``, ``P0 = I`` (D8),
``b = 0.999`` (D11); the decision block uses the paper's thresholds ``Th = (0.05, 0.06)`` (Eq. 20).

Variants (names used in tables and entity paths):

======================  ==========  ==================  ====================================================
variant                 controller  state fed back      ρ̂ and flags used by the controller
======================  ==========  ==================  ====================================================
``ntsc_true``           NTSC        true                none (no FTC) — E4's fault case without disturbance
``ntsc``                NTSC        A-AEKF estimate     none (no FTC)
``ntsc_ftc_ideal``      NTSC-FTC    true                true ρ(t), flags ρ_i > 0 (ideal FDD, ideal state)
``ntsc_ftc_true_rho``   NTSC-FTC    A-AEKF estimate     true ρ(t), flags ρ_i > 0 (ideal FDD only)
``ntsc_ftc``            NTSC-FTC    A-AEKF estimate     A-AEKF ρ̂, decision flags — the paper's scheme
``smc_ftc``             SMC-FTC     A-AEKF estimate     A-AEKF ρ̂, decision flags
``ntsc_ftc_aekf``       NTSC-FTC    AEKF estimate       AEKF ρ̂ (fixed noise statistics), decision flags
``ntsc_ftc_fdd_a_aekf`` NTSC-FTC    true                A-AEKF ρ̂, decision flags (FDD only in the loop)
``ntsc_ftc_fdd_aekf``   NTSC-FTC    true                AEKF ρ̂, decision flags (FDD only in the loop)
======================  ==========  ==================  ====================================================

The last three are not in the paper (paper profile only). ``ntsc_ftc_aekf`` is the same scheme with the
non-adaptive augmented filter (same assumed covariances), added because the two filters behave very
differently in E3. The ``_fdd_`` variants feed the controller the true state and only the filter's ρ̂ and
flags: they separate the reconfiguration's dependence on the fault estimate from the state-estimate
feedback (the complement of ``ntsc_ftc_true_rho``).

``ntsc_ftc_true_rho`` isolates the fault diagnosis: it differs from ``ntsc_ftc`` only in ρ̂ and the flags,
so "the A-AEKF loop is close to the ideal" is judged against it (and ``ntsc_ftc_ideal`` is shown too).

Metrics (:mod:`fdd_ftc.control.metrics`) are given per window between fault changes — start-up
``[0, 2) s``, fault-free ``[2, 4) s``, ``[4, 10)`` ρ2 only, ``[10, 16)`` both, ``[16, 20]`` ρ1 only — so each
fault's effect is seen before and after it. A second table gives the in-loop FDD metrics
(:mod:`fdd_ftc.estimation.fdd_metrics`), a third the threshold-free diagnosis of every variant with a filter in
the loop (``e5_fdd_roc``, :mod:`fdd_ftc.experiments.roc_report`; claims ``e5-roc-*`` when both ``ntsc_ftc`` and
``ntsc_ftc_aekf`` run, i.e. in the paper profile).

Contenders (issue 16): a controller contender runs in ``ntsc_ftc``'s place (A-AEKF estimate, ρ̂ and flags) and
appears in the tables, the figure and the recording under its name; an estimator contender is replayed on
``ntsc_ftc``'s recorded loop and gets ROC rows beside it, judged by the same equal-FAR claims (D36).

Monte Carlo (D39): each variant's seeds run in chunks (``fdd_ftc.montecarlo.monte_carlo_groups``, one task per
variant and chunk on the active backend), each reduced to its per-seed window metrics, divergence time, in-loop FDD
metrics and ρ̂ (the ROC pools every seed's); only the runs the recording, the figure and the events read (the first
``--log-seeds``) come back whole, and every run of the loop an estimator contender replays.

Profiles: ``paper`` is the set-up above, 20 s, 10 seeds. ``quick`` (a smoke test, not the paper's set-up)
compresses the schedule to fit a 20 s budget: horizon 4 s, start-up 1 s, ρ2 = 0.4 on [2, 3.5) s, ρ1 = 0.7 from
3 s, 2 seeds,
only the four variants the brief requires (``ntsc``, ``ntsc_ftc_ideal``, ``ntsc_ftc``, ``smc_ftc``); the
close-to-ideal claim then falls back to ``ntsc_ftc_ideal``.

Recording ``e5.rrd``: ``fault/true/rho1``, ``fdd/threshold/rho1``, ``fdd/<variant>/rho_hat1``,
``fdd/<variant>/flag1``, ``reconfig/<variant>/rho_used1`` (the ρ̃ the FTC law applied: the reconfiguration
switching), ``tracking/<variant>/e1``, ``control/<variant>/u1``, ``estimate/<variant>/error/theta1``,
``arm/<variant>`` (2-D line strips, 50 Hz), ``events`` (fault onsets and the ``ntsc_ftc`` detections).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import numpy as np
import pandas as pd
import rerun.blueprint as rrb

from ..control import metrics as M
from ..control.ftc import TrueFault, make_controller
from ..control.gains import NTSCGains, SMCGains
from ..estimation import make_filter
from ..estimation.decision import PAPER_THRESHOLDS, ThresholdDecision
from ..estimation.fdd_metrics import event_metrics, events_from_scenario, false_alarm_time
from ..loop import SimResult, concat_results, simulate
from ..montecarlo import monte_carlo_groups
from ..recording import Recording
from ..claims import AllOf, Claim, Compare, Measurement
from ..reports import Table, summarise
from ..scenario import Scenario
from ..sim_views import fault_events
from .common import E5_FILTER as FILTER, E5_FILTER_Q0 as FILTER_Q0, E5_PROFILES as PROFILES
from .common import e5_filter_settings as filter_settings, e5_scenario as scenario
from .common import (COLORS, E3_Q, E3_R, FAULT_RMSE_RATIO, IDEAL_RMSE_RATIO, TRACK_RMSE, calibrated_thresholds, diverged_at, divergence_text, kept_runs, log_arm, log_more_runs,
                     ntsc_gains, usable_thresholds)
from .filter_monte_carlo import has_estimator_contenders
from .registry import ExperimentResult, RunContext, experiment
from .roc_report import roc_claims, roc_results, roc_table
from ..contenders.estimators import estimator_runs, usable, with_status_rows



@dataclass(frozen=True)
class Variant:
    controller: str  # smc, ntsc, smc_ftc, ntsc_ftc
    feedback: str  # "true" | "estimate"
    fdd: str  # "none" | "true" (oracle ρ) | "a_aekf" / "aekf" (that filter's ρ̂ + decision flags)
    label: str

    @property
    def filter(self) -> str | None:
        """The filter in the loop: the FDD filter, or the A-AEKF when only the state is estimated."""
        if self.fdd in ("a_aekf", "aekf"):
            return self.fdd
        return FILTER if self.feedback == "estimate" else None


VARIANTS = {
    "ntsc_true": Variant("ntsc", "true", "none", "NTSC, no FTC, true state"),
    "ntsc": Variant("ntsc", "estimate", "none", "NTSC, no FTC, A-AEKF state"),
    "ntsc_ftc_ideal": Variant("ntsc_ftc", "true", "true", "NTSC-FTC, true state, true ρ (ideal)"),
    "ntsc_ftc_true_rho": Variant("ntsc_ftc", "estimate", "true", "NTSC-FTC, A-AEKF state, true ρ"),
    "ntsc_ftc": Variant("ntsc_ftc", "estimate", "a_aekf", "NTSC-FTC + A-AEKF + decision (paper)"),
    "smc_ftc": Variant("smc_ftc", "estimate", "a_aekf", "SMC-FTC + A-AEKF + decision"),
    "ntsc_ftc_aekf": Variant("ntsc_ftc", "estimate", "aekf", "NTSC-FTC + AEKF + decision (not in the paper)"),
    "ntsc_ftc_fdd_a_aekf": Variant("ntsc_ftc", "true", "a_aekf", "NTSC-FTC, true state, A-AEKF ρ̂ + decision (not in the paper)"),
    "ntsc_ftc_fdd_aekf": Variant("ntsc_ftc", "true", "aekf", "NTSC-FTC, true state, AEKF ρ̂ + decision (not in the paper)"),
}


def build_filter(sc: Scenario, name: str = FILTER, **reading):
    """E5's filter; ``reading``: the filter settings a non-literal reading changes (fdd_ftc.readings)."""
    return make_filter(name, **filter_settings(sc, reading))


def simulate_variant(name: str, sc: Scenario, gains: NTSCGains, filter_reading: dict | None = None,
                     thresholds: dict | None = None, seeds=None) -> SimResult:
    """One E5 variant over ``seeds`` (default the scenario's; see the module table). ``filter_reading``: filter
    settings of a non-literal reading; ``thresholds``: ``{filter: Th}`` (default: the paper's Th for every filter)."""
    v = VARIANTS[name]
    controller = make_controller(v.controller, sc.arm, ntsc=gains, smc=SMCGains())
    kw = {}
    if v.filter is not None:
        kw["estimator"] = build_filter(sc, v.filter, **(filter_reading or {}))
    if v.fdd in ("a_aekf", "aekf"):
        kw["decision"] = ThresholdDecision((thresholds or {}).get(v.fdd, PAPER_THRESHOLDS))
    if v.fdd == "true":
        controller = TrueFault(controller, sc.rho)
    # a diverging filter overflows to inf/NaN; that is a result (counted in the table notes), not a warning
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return simulate(sc, controller, feedback=v.feedback, seeds=seeds, **kw)


# -- windows ---------------------------------------------------------------------------------------------


def windows(sc: Scenario, transient: float) -> list[tuple[float, float, str]]:
    """``(t0, t1, label)``: the start-up, then every interval between changes of the true ρ."""
    cuts = {transient, sc.horizon}
    for f in sc.faults:
        cuts.add(f.start)
        if f.end is not None:
            cuts.add(f.end)
    cuts = sorted(c for c in cuts if transient <= c <= sc.horizon)
    out = [(0.0, transient, "start-up")]
    for a, b in zip(cuts[:-1], cuts[1:]):
        rho = sc.rho(0.5 * (a + b))
        label = "fault-free" if not np.any(rho) else "ρ = (" + ", ".join(f"{r:g}" for r in rho) + ")"
        out.append((a, b + (1e-9 if b == sc.horizon else 0.0), label))
    return out


def window_name(w) -> str:
    t0, t1, label = w
    return f"[{t0:g}, {round(t1, 6):g}) s {label}"


def window_metrics(r: SimResult, wins) -> dict[str, dict[str, np.ndarray]]:
    out = {}
    for w in wins:
        t, e, u = M.window(r.t, r.error, r.u_applied, t0=w[0], t1=w[1])
        out[window_name(w)] = {
            "rmse": M.rmse(e), "max_abs": np.max(np.abs(e), axis=-2), "energy": M.control_energy(t, u),
            "chattering": M.chattering_index(u),
        }
    return out


WINDOW_LABELS = {"rmse": "RMSE e [rad]", "max_abs": "max |e| [rad]", "energy": "energy ∫u² dt [N² m² s]",
                 "chattering": "chattering Σ|Δu| [N m]"}


# -- Monte Carlo in chunks (D39) -------------------------------------------------------------------------

# Measured (tracemalloc peak of variant_chunk, 2 s, 8 and 16 seeds): 225 and 210 bytes per seed and sample for
# ntsc_ftc (A-AEKF and decision in the loop: the runs, the filter's state, the metrics' temporaries), 169 and 156
# for ntsc_ftc_ideal; 320 leaves a margin (an estimate from a measurement, as filter_monte_carlo's).
BYTES_PER_SEED_SAMPLE = 320


@dataclass(frozen=True)
class VariantMonteCarlo:
    """One variant's Monte Carlo reduced to what E5 reads (D39); per-seed arrays have a first axis over the seeds."""

    sim: SimResult  # the kept runs (the first seeds; every seed of an estimator contender's base), in seed order
    gone: np.ndarray  # (B,) divergence time of x, u_applied or x_hat, inf if never (common.diverged_at)
    wm: dict  # window name -> metric -> (B, 2), as window_metrics
    fdd: dict | None  # event_metrics and "false_alarm" (B, ...) when the controller reads a filter's ρ̂ and flags
    rho_hat: np.ndarray | None  # (B, N+1, 2) every seed's ρ̂, with fdd: the ROC pools all samples of all seeds


def loop_metrics(r: SimResult, wins, events, startup: float) -> dict:
    """What E5's tables, claims and ROC read of the batch ``r``, per seed (first axis over ``r.seeds``)."""
    m = {("gone",): diverged_at(r.t, r.x, r.u_applied, r.x_hat)}
    for k, per in window_metrics(r, wins).items():
        m.update({("wm", k, name): v for name, v in per.items()})
    if r.flags is not None and r.rho_hat is not None:
        ev = event_metrics(r.t, r.flags, r.rho_hat, r.rho, events, startup=startup)
        m.update({("fdd", key): v for key, v in ev.items()})
        m[("fdd", "false_alarm")] = false_alarm_time(r.t, r.flags, r.rho, startup=startup)
        m[("rho_hat",)] = r.rho_hat  # monte_carlo copies it: the view would hold the whole batch
    return m


def variant_chunk(chunk, *, name: str, sc: Scenario, gains: NTSCGains, filter_reading: dict, thresholds: dict, wins,
                  events, startup: float):
    """One chunk of one variant's seeds: ``(metrics, kept)`` for ``fdd_ftc.montecarlo`` (:func:`loop_metrics`)."""
    r = simulate_variant(name, sc, gains, filter_reading, thresholds, seeds=chunk.seeds)
    return loop_metrics(r, wins, events, startup), kept_runs(chunk, r)


def kept_seeds(ctx, seeds, names) -> dict:
    """``{variant: seeds kept whole}``: the first ``--log-seeds`` (recording; seed 0 for the figure and the events),
    and every seed of the estimator contenders' base loop (they replay all of its runs, D38/D39)."""
    first = tuple(seeds[: max(1, ctx.log_seeds or 1)])
    keep = {n: first for n in names}
    base = contender_base([n for n in names if VARIANTS[n].fdd in ("a_aekf", "aekf")])
    if base is not None and has_estimator_contenders(ctx):
        keep[base] = tuple(seeds)
    return keep


def contender_base(fdd_names):
    """The variant whose loop estimator contenders replay: the paper's scheme, else the first with FDD (or None)."""
    return "ntsc_ftc" if "ntsc_ftc" in fdd_names else next(iter(fdd_names), None)


def variant_monte_carlo(ctx, sc: Scenario, names, gains: NTSCGains, filter_reading: dict, thresholds: dict, wins, events,
                        startup: float, *, size: int | None = None) -> dict[str, VariantMonteCarlo]:
    """Every variant's seeds in chunks, one task per (variant, chunk) on the active backend (D39); ``size``: seeds
    per chunk (results do not depend on it)."""
    keep = kept_seeds(ctx, sc.seeds, names)
    fns = {n: partial(variant_chunk, name=n, sc=sc, gains=gains, filter_reading=dict(filter_reading or {}),
                      thresholds=dict(thresholds), wins=tuple(wins), events=tuple(events), startup=startup) for n in names}
    held = 8.0 * 2 * len(names) * (sc.n_steps + 1)  # at most every variant keeps every seed's ρ̂ (D39, D41)
    mcs = monte_carlo_groups(fns, sc.seeds, bytes_per_seed=float(BYTES_PER_SEED_SAMPLE * (sc.n_steps + 1)), keep=keep,
                             jobs=ctx.jobs, size=size, held_bytes_per_seed=held)
    return {n: _reduced(mcs[n], keep[n], wins) for n in names}


def _reduced(mc, keep, wins) -> VariantMonteCarlo:
    """A variant's folded Monte Carlo as :class:`VariantMonteCarlo` (the kept runs joined in seed order)."""
    m = mc.metrics
    wm = {window_name(w): {k: m[("wm", window_name(w), k)] for k in WINDOW_LABELS} for w in wins}
    fdd = {key[1]: v for key, v in m.items() if key[0] == "fdd"} or None
    return VariantMonteCarlo(concat_results([mc.kept[s] for s in keep]), m[("gone",)], wm, fdd, m.get(("rho_hat",)))


# -- recording -------------------------------------------------------------------------------------------


def _log(rec: Recording, name: str, r: SimResult, run: int = 0) -> None:
    t = r.t
    rec.series(f"tracking/{name}", t, r.error[run], ("e1", "e2"))
    rec.series(f"control/{name}", t, r.u_applied[run], ("u1", "u2"))
    if "control/rho_used" in r.extras:
        rec.series(f"reconfig/{name}", t, r.extras["control/rho_used"][run], ("rho_used1", "rho_used2"))
    if r.rho_hat is not None:
        rec.series(f"fdd/{name}", t, r.rho_hat[run], ("rho_hat1", "rho_hat2"))
    if r.flags is not None:
        rec.series(f"fdd/{name}", t, r.flags[run].astype(float), ("flag1", "flag2"))
    if r.x_hat is not None:
        rec.series(f"estimate/{name}/error", t, r.x_hat[run] - r.x[run], ("theta1", "theta2", "dtheta1", "dtheta2"))
    log_arm(rec, f"arm/{name}", t, r.x[run, :, :2], r.scenario.arm, r.scenario.Te, COLORS.get(name, (90, 90, 90)))


def blueprint(names) -> rrb.Blueprint:
    fdd = [n for n in names if VARIANTS[n].fdd in ("a_aekf", "aekf")]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.TimeSeriesView(name="ρ1: true, ρ̂, threshold", contents=["/fault/true/rho1", "/fdd/threshold/rho1",
                                                                            *[f"/fdd/{n}/rho_hat1" for n in fdd]]),
                rrb.TimeSeriesView(name="ρ2: true, ρ̂, threshold", contents=["/fault/true/rho2", "/fdd/threshold/rho2",
                                                                            *[f"/fdd/{n}/rho_hat2" for n in fdd]]),
                rrb.TimeSeriesView(name="flags g_ρ (Eq. 20)", contents=[f"/fdd/{n}/flag{i}" for n in fdd for i in (1, 2)]),
                rrb.TimeSeriesView(name="reconfiguration ρ̃ used by the FTC law", origin="reconfig"),
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(name="e1 [rad]", contents=[f"/tracking/{n}/e1" for n in names]),
                rrb.TimeSeriesView(name="e2 [rad]", contents=[f"/tracking/{n}/e2" for n in names]),
                rrb.TimeSeriesView(name="u1 [N m]", contents=[f"/control/{n}/u1" for n in names]),
                rrb.TimeSeriesView(name="u2 [N m]", contents=[f"/control/{n}/u2" for n in names]),
            ),
            rrb.Vertical(
                rrb.Spatial2DView(name="arm", origin="arm"),
                rrb.TimeSeriesView(name="A-AEKF state error", origin="estimate"),
                rrb.TextLogView(name="events", origin="events"),
            ),
            column_shares=[2, 2, 1],
        ),
        collapse_panels=True,
    )


# -- claims ----------------------------------------------------------------------------------------------


def _claims(wm: dict, wins, names, seeds, fdd: dict) -> list[Claim]:
    """The E5 claims from the per-window metrics ``wm[variant][window]`` (mean over seeds, per joint)."""
    n = len(seeds)
    keys = [window_name(w) for w in wins]
    pre = next((k for k, w in zip(keys, wins) if w[2] == "fault-free"), None)
    faulty = [k for k, w in zip(keys, wins) if w[2] not in ("fault-free", "start-up")]
    if pre is None or not faulty:
        return []
    rm = lambda v, k: wm[v][k]["rmse"].mean(0)  # mean over seeds, per joint (NaN if a run diverged)
    per_window = lambda v: np.array([rm(v, k) for k in faulty])  # (faulty windows, 2)
    windows_text = "; ".join(f"w{i + 1} = {k}" for i, k in enumerate(faulty))
    claims = []

    if "ntsc" in names:
        claims.append(Claim(
            "e5-no-ftc-degrades", "Without FTC, the NTSC's tracking degrades after the actuator faults (Sec. II-D)",
            {"pre": Measurement(rm("ntsc", pre), f"NTSC fault-free RMSE {pre}", "rad"),
             "ratio": Measurement(per_window("ntsc") / rm("ntsc", pre), "RMSE per faulty window / fault-free RMSE (window, joint)")},
            AllOf((Compare("pre", "<", TRACK_RMSE), Compare("ratio", ">", FAULT_RMSE_RATIO, over="any"))),
            "NTSC without FTC, A-AEKF state feedback: RMSE per faulty window / fault-free RMSE (window x joint) {ratio}; "
            "fault-free RMSE {pre} rad",
            notes=f"Faulty windows {windows_text}; per joint, mean of {n} seeds. The loop must track before the faults "
                  f"(RMSE < {TRACK_RMSE} rad) and degrade by more than 2x in some faulty window.",
        ))
    for v, cid in (("ntsc_ftc", "e5-ftc-keeps-tracking"), ("ntsc_ftc_ideal", "e5-ideal-ftc-keeps-tracking")):
        if v in names:
            claims.append(Claim(
                cid, "NTSC-FTC keeps tracking after the faults as before them (Theorem 1, Sec. II-D)"
                + (" — ideal FDD and state" if v.endswith("ideal") else " — A-AEKF + decision in the loop"),
                {"ratio": Measurement(per_window(v) / rm(v, pre), "RMSE per faulty window / fault-free RMSE (window, joint)"),
                 "faulty": Measurement(per_window(v), "RMSE per faulty window (window, joint)", "rad"),
                 "pre": Measurement(rm(v, pre), "fault-free RMSE", "rad")},
                AllOf((Compare("ratio", "<=", FAULT_RMSE_RATIO), Compare("faulty", "<", TRACK_RMSE))),
                f"{VARIANTS[v].label}: RMSE per faulty window / fault-free RMSE (window x joint) {{ratio}}; absolute RMSE "
                "fault-free {pre} rad, per faulty window {faulty} rad",
                notes=f"Faulty windows {windows_text}; per joint, mean of {n} seeds.",
            ))
    ref = "ntsc_ftc_true_rho" if "ntsc_ftc_true_rho" in names else "ntsc_ftc_ideal"
    if "ntsc_ftc" in names and ref in names:
        ms = {"ratio": Measurement(per_window("ntsc_ftc") / per_window(ref), f"RMSE of ntsc_ftc / {ref} per faulty window (window, joint)"),
              "faulty": Measurement(per_window("ntsc_ftc"), "ntsc_ftc RMSE per faulty window (window, joint)", "rad")}
        template = f"RMSE of ntsc_ftc / {ref} ({VARIANTS[ref].label}) per faulty window (window x joint): {{ratio}}; ntsc_ftc's RMSE {{faulty}} rad"
        for v in ("ntsc_ftc_aekf", "ntsc_ftc_fdd_a_aekf", "ntsc_ftc_fdd_aekf", "ntsc_ftc_ideal"):
            if v in names and v != ref:
                ms[v] = Measurement(per_window(v), f"{v} RMSE per faulty window (for reference, not judged)", "rad")
                template += f"; {v} ({VARIANTS[v].label}) {{{v}}} rad"
        claims.append(Claim(
            "e5-close-to-ideal",
            "With the A-AEKF and the decision logic in the loop, NTSC-FTC performs close to FTC with perfect fault knowledge",
            ms, AllOf((Compare("ratio", "<=", IDEAL_RMSE_RATIO), Compare("faulty", "<", TRACK_RMSE))), template,
            notes=f"Faulty windows {windows_text}; per joint, mean of {n} seeds; the loop must also track at all "
                  f"(RMSE < {TRACK_RMSE} rad).",
        ))
    if "ntsc_ftc" in names and "smc_ftc" in names:
        ch = lambda v: np.sum([wm[v][k]["chattering"].mean(0) for k in faulty], axis=0)
        claims.append(Claim(
            "e5-ntsc-vs-smc-ftc", "NTSC-FTC tracks better than SMC-FTC under the same FDD (Sec. III-C)",
            {"ntsc": Measurement(per_window("ntsc_ftc"), "NTSC-FTC RMSE per faulty window (window, joint)", "rad"),
             "smc": Measurement(per_window("smc_ftc"), "SMC-FTC RMSE per faulty window (window, joint)", "rad"),
             "ntsc_chattering": Measurement(ch("ntsc_ftc"), "NTSC-FTC chattering index over the faulty windows", "N m"),
             "smc_chattering": Measurement(ch("smc_ftc"), "SMC-FTC chattering index over the faulty windows", "N m")},
            AllOf((Compare("ntsc", "<=", "smc"), Compare("ntsc", "<", TRACK_RMSE))),
            "RMSE in the faulty windows (window x joint) NTSC-FTC {ntsc} vs SMC-FTC {smc} rad; chattering index over them "
            "NTSC-FTC {ntsc_chattering:.0f} vs SMC-FTC {smc_chattering:.0f} N m",
            notes=f"Faulty windows {windows_text}; per joint, mean of {n} seeds.",
        ))
    if "ntsc_ftc" in fdd:
        m = fdd["ntsc_ftc"]
        delay = np.nanmean(m["delay"], axis=0) if np.isfinite(m["delay"]).any() else np.full(m["detected"].shape[1], np.nan)
        claims.append(Claim(
            "e5-fdd-in-loop", "In the closed loop the A-AEKF detects and isolates each actuator fault (Sec. II-D, Fig. 1)",
            {"detected": Measurement(m["detected"], "detected (run, event)"), "isolated": Measurement(m["isolated"], "isolated (run, event)"),
             "detected_share": Measurement(m["detected"].mean(0), "share of runs detecting each event"),
             "isolated_share": Measurement(m["isolated"].mean(0), "share of runs isolating each event"),
             "delay": Measurement(delay, "mean detection delay per event", "s"),
             "false_alarm": Measurement(m["false_alarm"].mean(0), "false-alarm time per actuator", "s")},
            AllOf((Compare("detected", "==", 1), Compare("isolated", "==", 1))),
            "ntsc_ftc, per fault event (" + "; ".join(m["labels"]) + "): detected {detected_share:.0%}, isolated "
            "{isolated_share:.0%}, mean delay {delay} s; false-alarm time per actuator {false_alarm} s" + f" (mean of {n} seeds)",
        ))
    return claims


def _fixed_points(th) -> dict:
    """The thresholds placed on E5's ROC curves: the paper's, and the loop's own when a reading calibrated them."""
    th = tuple(float(v) for v in th)
    return {"paper Th": PAPER_THRESHOLDS} if th == tuple(PAPER_THRESHOLDS) else {"paper Th": PAPER_THRESHOLDS, "calibrated Th": th}


# -- experiment ------------------------------------------------------------------------------------------


def decision_thresholds(ctx, sc: Scenario, names, filter_reading: dict) -> tuple[dict, str]:
    """``({filter: Th}, note)``: the paper's Th (Eq. 20), or under the ``thresholds=calibrated`` reading each
    FDD filter's D12 thresholds calibrated on fault-free runs of this scenario with the same filter settings."""
    fdd_filters = sorted({VARIANTS[n].fdd for n in names} & {"a_aekf", "aekf"})
    if ctx.reading.settings("thresholds")["thresholds"] != "calibrated" or not fdd_filters:
        return {f: PAPER_THRESHOLDS for f in fdd_filters}, f"thresholds Th = {PAPER_THRESHOLDS} (Eq. 20)"
    settings = filter_settings(sc, filter_reading)
    del settings["Te"]
    cal = calibrated_thresholds(ctx, sc, fdd_filters, **settings)
    th = {f: usable_thresholds(cal[f].thresholds) for f in fdd_filters}
    return th, "thresholds calibrated on fault-free runs (D12): " + "; ".join(
        f"{f} Th = ({cal[f].thresholds[0]:.4g}, {cal[f].thresholds[1]:.4g})" for f in fdd_filters)


def contender_variant(contender, sc: Scenario, filter_reading: dict, thresholds: dict):
    """Issue 16: a controller contender in the paper's scheme's place: fed the A-AEKF estimate, ρ̂ and the decision
    flags of ``ntsc_ftc`` (same filter, thresholds, scenario and seeds). A SimResult or the error text."""
    from ..contenders.outcome import error_text

    try:
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            return simulate(sc, contender.controller(sc.arm, sc.Te), feedback="estimate",
                            estimator=build_filter(sc, FILTER, **(filter_reading or {})),
                            decision=ThresholdDecision(thresholds.get(FILTER, PAPER_THRESHOLDS)))
    except Exception as exc:  # a broken contender is its rows' text, never the paper's variants' end
        return error_text(exc)


def contender_findings(csims: dict, wm: dict, wins, gone: dict) -> list:
    """Per window after the start-up: each contender's RMSE against ``ntsc_ftc``'s and ``smc_ftc``'s, paired over
    seeds (the same seeds and in-loop FDD), for the claims on the FTC loop (D33)."""
    from ..contenders.report import Finding, finite_mean, fmt, paired_verdict, status_findings

    out = []
    for name, r in csims.items():
        if isinstance(r, str) or divergence_text(name, gone[name]):
            out += status_findings("e5", "e5-ntsc-vs-smc-ftc", {name: r if isinstance(r, str) else divergence_text(name, gone[name])})
            if isinstance(r, str):
                continue
        for w in wins[1:]:
            k = window_name(w)
            for j in range(2):
                c = np.where(np.isfinite(gone[name]), np.nan, wm[name][k]["rmse"][:, j])
                for ref in ("ntsc_ftc", "smc_ftc"):
                    if ref not in wm:
                        continue
                    test, verdict = paired_verdict(c, wm[ref][k]["rmse"][:, j])
                    out.append(Finding("e5", "e5-ntsc-vs-smc-ftc", name, ref, f"RMSE e{j + 1} on {k}", fmt(finite_mean(c)),
                                       fmt(finite_mean(wm[ref][k]["rmse"][:, j])), test, verdict))
    return out


def contender_rocs(ctx, base_run: SimResult, sc: Scenario, base: str, filter_reading: dict, events, startup: float):
    """Issue 16, D36: every estimator contender on ``base``'s recorded closed loop (its applied torque and encoder
    readings, the A-AEKF's assumed covariances and start): ``(runs, {name: ROCResult}, findings)``. The ROC is the
    one of the paper's in-loop filter (same runs, events, start-up), at the paper's Th; a contender that returns no
    ρ̂ or fails is its status line."""
    from ..contenders.outcome import EstimatorRun
    from ..contenders.report import status_findings

    settings = filter_settings(sc, filter_reading)
    cruns = estimator_runs(ctx, "e5", base_run, sc, Q0=settings["Q0"], R0=settings["R0"], P0=settings.get("P0", 1.0), fault=True)
    faulty = {n: r for n, r in usable(cruns).items() if r.rho_hat is not None}
    crocs = roc_results(base_run.t, {n: r.rho_hat for n, r in faulty.items()}, base_run.rho, events, seed=ctx.base_seed,
                        fixed={n: {"paper Th": PAPER_THRESHOLDS} for n in faulty}, startup=startup)
    findings = []
    for n, r in cruns.items():
        if not r.ok or np.isfinite(r.diverged_at).any():
            findings += status_findings("e5", "e5-roc-auc", {n: r.status})
        elif r.rho_hat is None:  # its ROC row says so, as an error row would
            cruns[n] = EstimatorRun(n, None, None, "no fault estimate (returns the states only): not judged", r.seconds)
            findings += status_findings("e5", "e5-roc-auc", {n: cruns[n].status})
    return cruns, crocs, findings


def _roc_findings(rocs: dict, crocs: dict, events, name: str, base: str, Te: float) -> list:
    """E5's equal-FAR claims with the contender as the candidate against the paper's in-loop filter (D33, D36)."""
    from ..contenders.report import candidate_findings

    return candidate_findings("e5", roc_claims("e5", {**rocs, **crocs}, events, candidate=name, baseline=base,
                                               where="closed loop", Te=Te),
                              name, base, f"the claim with the contender (replayed on {base}'s loop) as candidate against "
                                          f"{base}'s A-AEKF")


@experiment("e5", title="closed-loop active FTC: A-AEKF + decision + NTSC-FTC", reproduces="Sec. II-D, Fig. 1")
def run(ctx: RunContext) -> ExperimentResult:
    prof = PROFILES[ctx.profile]
    seeds = ctx.seed_list(prof["seeds"])
    sc = scenario(prof["horizon"], prof["faults"], seeds)
    names = prof["variants"]
    gains, gains_note, gains_source = ntsc_gains(ctx)
    filter_reading = ctx.reading.overrides("filter")
    thresholds, th_note = decision_thresholds(ctx, sc, names, filter_reading)
    wins = windows(sc, prof["transient"])
    events = events_from_scenario(sc)
    mcs = variant_monte_carlo(ctx, sc, names, gains, filter_reading, thresholds, wins, events, prof["transient"])
    res = {n: mc.sim for n, mc in mcs.items()}  # the kept runs (recording, figure, estimator contenders), D39
    from ..contenders.registry import of_kind

    # a controller contender's loop is one batch of every seed, kept whole (issue 16, D39)
    csims = {c.name: contender_variant(c, sc, filter_reading, thresholds)
             for c in ([] if ctx.study else of_kind(ctx.contenders, "controller"))}

    rows = []
    wm = {n: mc.wm for n, mc in mcs.items()}
    gone = {n: mc.gone for n, mc in mcs.items()}
    for n in names:
        for w in wins:
            k = window_name(w)
            for j in range(2):
                for mname, label in WINDOW_LABELS.items():
                    rows.append({"variant": n, "window": k, "joint": j + 1, "metric": label, **summarise(wm[n][k][mname][:, j], gone[n])})
    for n, r in csims.items():  # contender rows after the paper's variants, with their status
        if isinstance(r, str):
            rows.append({"variant": n, "contender status": r})
            continue
        gone[n] = diverged_at(r.t, r.x, r.u_applied, r.x_hat)
        wm[n] = window_metrics(r, wins)
        status = divergence_text(n, gone[n]) or "ran"
        rows += [{"variant": n, "window": window_name(w), "joint": j + 1, "metric": label,
                  **summarise(wm[n][window_name(w)][mname][:, j], gone[n]), "contender status": status}
                 for w in wins for j in range(2) for mname, label in WINDOW_LABELS.items()]
    findings = contender_findings(csims, wm, wins, gone)
    table = Table(
        "e5_active_ftc",
        "E5: closed-loop active FTC — tracking before and after each fault",
        pd.DataFrame(rows),
        notes=(
            f"Profile {ctx.profile}: horizon {sc.horizon} s, Te = {sc.Te} s, faults: "
            + "; ".join(f"ρ{f.actuator} = {f.magnitude:g} on [{f.start:g}, {'end' if f.end is None else f'{f.end:g}'})" for f in sc.faults)
            + f"; true noise Q = {E3_Q:g} I2, R = {E3_R:g} I2; no disturbance; u_max = {sc.u_max} N m. "
            f"A-AEKF: Q̂0 = R̂0 = {FILTER_Q0:g}, x̂0 = 0, ρ̂0 = 0, P0 = I, b = 0.999"
            + (f" (reading: {', '.join(f'{k} = {v}' for k, v in filter_reading.items())})" if filter_reading else "")
            + f"; {th_note}; "
            "reconfiguration: ρ̃_i = clip(ρ̂_i, 0, 0.95) while flag i is up, else 0 (Fig. 1, D16). Variants: "
            + "; ".join(f"{n} = {VARIANTS[n].label}" for n in names)
            + "".join(f"; {n} = contender controller + A-AEKF + decision (issue 16)" for n in csims)
            + f". {gains_note}. SMC-FTC: λ = k = 5. Metrics on the applied torque, per window; seed0 = first seed; "
            "mean ± std over the runs with a finite value that did not diverge. Diverged runs (non-finite state, estimate or "
            "torque): " + ("; ".join(divergence_text(n, d) for n, d in gone.items() if divergence_text(n, d)) or "none") + "."
        ),
    )

    fdd, fdd_rows = {}, []
    for n, mc in mcs.items():  # the paper's variants only: a contender's loop uses ntsc_ftc's filter and decision
        if mc.fdd is None:
            continue
        m = fdd[n] = {**mc.fdd, "labels": [ev.label for ev in events]}
        for e, ev in enumerate(events):
            for key, label in (("detected", "detected [fraction]"), ("isolated", "isolated [fraction]"),
                               ("delay", "detection delay [s]"), ("false_alarm_before", "false-alarm time before onset [s]"),
                               ("size_error", "mean ρ̂ − ρ after 1 s [-]")):
                fdd_rows.append({"variant": n, "event": ev.label, "metric": label, **summarise(m[key][:, e].astype(float), gone[n])})
    tables = [table]
    if fdd_rows:
        tables.append(Table(
            "e5_fdd_in_loop",
            "E5: fault detection and isolation by the A-AEKF inside the closed loop",
            pd.DataFrame(fdd_rows),
            notes=f"Per fault event (fdd_ftc.estimation.fdd_metrics), start-up {prof['transient']:g} s excluded; "
            f"{th_note}. 'detected'/'isolated' means are the fraction of runs.",
        ))

    claims = _claims(wm, wins, names, seeds, fdd)
    # threshold-free diagnosis in the loop (issue 18): every variant whose controller reads a filter's ρ̂ and flags
    cruns = {}
    if fdd:
        r0 = res[next(iter(fdd))]
        rocs = roc_results(r0.t, {n: mcs[n].rho_hat for n in fdd}, r0.rho, events, seed=ctx.base_seed,
                           fixed={n: _fixed_points(thresholds.get(VARIANTS[n].fdd, PAPER_THRESHOLDS)) for n in fdd},
                           startup=prof["transient"])
        # estimator contenders (issue 16, D36): replayed on the paper scheme's loop data, judged as its filter is
        base = contender_base(list(fdd))  # kept whole when an estimator contender replays it (kept_seeds)
        cruns, crocs, cfind = contender_rocs(ctx, res[base], sc, base, filter_reading, events, prof["transient"])
        findings += cfind
        roc = roc_table("e5_fdd_roc", "E5: fault diagnosis in the closed loop without a chosen threshold (ROC of |ρ̂i|)",
                        {**rocs, **crocs}, events, notes=f"Start-up window {prof['transient']:g} s (the profile's transient). "
                                                         f"Decision in the loop: {th_note}." + (
                            f" Contender estimators replayed on {base}'s recorded loop (its torque and encoder readings; "
                            "their ρ̂ does not act on the loop, D36)." if cruns else ""))
        tables.append(with_status_rows(roc, cruns, "estimator"))
        if "ntsc_ftc" in rocs and "ntsc_ftc_aekf" in rocs:  # paper profile: the scheme with either filter
            claims += roc_claims("e5", rocs, events, candidate="ntsc_ftc", baseline="ntsc_ftc_aekf", where="closed loop",
                                 Te=sc.Te)
        findings += [f for name in crocs for f in _roc_findings(rocs, crocs, events, name, base, sc.Te)]

    path = ctx.rrd_path("e5")
    with Recording(path, "e5", seed=seeds[0], properties=ctx.recording_properties) as rec:
        t = sc.times()
        rec.series("fault/true", t, sc.rho(t), ("rho1", "rho2"))
        rec.series("fdd/threshold", t[[0, -1]], np.tile(thresholds.get(FILTER, PAPER_THRESHOLDS), (2, 1)), ("rho1", "rho2"))
        for n, r in res.items():
            _log(rec, n, r)
            log_more_runs(rec, r.seeds, ctx.log_seeds, lambda view, k: _log(view, n, r, run=k))
        for n, r in csims.items():
            if not isinstance(r, str):
                _log(rec, n, r)
        for n, r in usable(cruns).items():  # an estimator contender's ρ̂ on the replayed loop (D36)
            if r.rho_hat is not None:
                rec.series(f"fdd/{n}", t, r.rho_hat[0], ("rho_hat1", "rho_hat2"))
        rec.fault_markers("fault/true", sc.faults)
        times, texts = fault_events(sc)
        if "ntsc_ftc" in res and res["ntsc_ftc"].flags is not None:
            fl = res["ntsc_ftc"].flags[0]
            for i in range(2):
                rises = np.flatnonzero(np.diff(fl[:, i].astype(int)) == 1) + 1
                times += list(t[rises])
                texts += [f"ntsc_ftc: flag {i + 1} up (ρ̂{i + 1} = {res['ntsc_ftc'].rho_hat[0, k, i]:.3f})" for k in rises]
        order = np.argsort(times, kind="stable")
        rec.text_events("events", [times[i] for i in order], [texts[i] for i in order], level="WARN")
        rec.blueprint(blueprint(names))
    from ..figures import active_ftc

    loops = {**res, **{n: r for n, r in csims.items() if not isinstance(r, str)}}  # contenders under their own name
    figures = {} if ctx.study else {"e5_active_ftc": active_ftc(loops, sc.faults)}
    return ExperimentResult(tables=tables, claims=claims, recordings=[path], seeds=seeds, inputs={"NTSC gains": gains_source},
                            figures=figures, contenders=findings)
