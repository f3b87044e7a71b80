"""E4 (Sec. III-C): conventional SMC vs NTSC, on the true state, without fault tolerance.

Three cases, each simulated for both controllers over the same Monte Carlo seeds:

- ``nominal``: no fault, no disturbance;
- ``disturbance``: D6 disturbance ``d(t) = dm [sin 2t, cos 2t]`` with ``dm = 0.1``;
- ``faults``: E3's fault schedule (ρ1 = 0.7 for t ≥ 10 s; D22: ρ2 = 0.4 for 4 ≤ t < 16 s) with ``dm = 0.1``
  (SPEC §5: "E3's faults without FTC, with dm = 0.1"), no fault tolerance.

Decisions (SPEC is silent):

- Noise: E3's true noise (``Q = 1e-7 I2`` on the velocities, ``R = 1e-3 I2`` on the encoders, D4) in every
  case, so E4 and E5 run the same plant; the controllers see the true state (``feedback="true"``), so
  only the process noise reaches them. Saturation ``u_max = 200 N m`` (D5).
- NTSC's robustness term (D15) uses the scenario's bound: ``dm = 0.1`` where the disturbance acts, 0 in
  the nominal case. SMC as in SPEC §3 (λ = k = 5). NTSC gains (:func:`~fdd_ftc.experiments.common.ntsc_gains`):
  ``--gains FILE``, else E7's tuning in the same invocation, else E7's tuning run here; never a file an
  earlier run left in ``--out`` (the table header says which).
- Metrics (:mod:`fdd_ftc.control.metrics`) use the applied (saturated) torque.
- Chattering-free is judged against the torque that tracks θd exactly, ``u_ref = D(θd) θ̈d + C θ̇d + g``
  on the reference trajectory: its total variation is the smooth part every good controller must have.

The recording ``e4.rrd`` groups entities by case: ``<case>/tracking/<ctrl>/e1``, ``<case>/control/<ctrl>/u1``,
``<case>/surface/ntsc/psi1`` (ψ), ``<case>/surface/smc/s1`` (s), ``<case>/arm/<ctrl>`` (the arm as 2-D line
strips at 50 Hz; ``<case>/arm/reference`` is the arm on θd), ``faults/fault/true/rho1`` and ``faults/events``.
The blueprint has one tab per case.

Monte Carlo (D39): every (case, controller)'s seeds run in chunks (``fdd_ftc.montecarlo.monte_carlo_groups``, one
task per run and chunk on the active backend), each reduced to its per-seed metrics and divergence time; only the
first ``--log-seeds`` runs (recording, figures) come back whole. Controller contenders run whole, as before.
"""

from __future__ import annotations

from functools import partial

import numpy as np
import pandas as pd
import rerun.blueprint as rrb

from ..control import metrics as M
from ..control.ftc import make_controller
from ..control.gains import NTSCGains, SMCGains
from ..control.ntsc import torque_for_acceleration
from ..errors import ConfigError
from ..loop import SimResult, concat_results, simulate
from ..montecarlo import monte_carlo_groups
from ..claims import AllOf, Claim, Compare, Measurement
from ..paper_scenarios import E3_FAULTS, constant_noise
from ..figures import controller_comparison
from ..recording import Recording
from ..reports import Table, summarise
from ..sim_views import fault_events
from ..scenario import Scenario
from .common import CHATTER_FREE, CHATTERS, COLORS, E3_Q, E3_R, diverged_at, divergence_text, kept_runs, log_arm, log_more_runs, ntsc_gains
from .registry import ExperimentResult, RunContext, experiment

PROFILES = {"quick": dict(horizon=5.0, seeds=2), "paper": dict(horizon=20.0, seeds=20)}
CASES = ("nominal", "disturbance", "faults")
CONTROLLERS = ("smc", "ntsc")
# extra runs: the printed Eq. 25 law (D14) next to the derived one, and a noise-free nominal pair that
# isolates the control law's own chattering from its reaction to the process noise
EXTRA_RUNS = (("nominal", "ntsc_printed"), ("noise_free", "smc"), ("noise_free", "ntsc"))
DM = 0.1  # disturbance amplitude of the disturbed cases (SPEC §5)
METRIC_LABELS = {
    "rmse": "RMSE e [rad]",
    "iae": "IAE [rad s]",
    "max_abs_after": "max |e| after 2 s [rad]",
    "energy": "energy ∫u² dt [N² m² s]",
    "chattering": "chattering Σ|Δu| [N m]",
    "t_reach": "time to |e| < 0.01 rad [s]",
}


# -- set-up ----------------------------------------------------------------------------------------------


def case_scenario(case: str, horizon: float, seeds) -> Scenario:
    """The scenario of one E4 case (see the module docstring)."""
    base = Scenario(name=f"e4_{case}", horizon=horizon, noise=constant_noise(E3_Q, E3_R), seeds=tuple(seeds))
    if case == "nominal":
        return base
    if case == "noise_free":
        return base.with_(noise=constant_noise(0.0, 0.0), seeds=tuple(seeds)[:1])  # deterministic: one run
    if case == "disturbance":
        return base.with_(disturbance=DM)
    if case == "faults":
        return base.with_(disturbance=DM, faults=tuple(f for f in E3_FAULTS if f.start <= horizon))
    raise ConfigError("case", case, f"must be one of {CASES}")


def build_controller(name: str, scenario: Scenario, gains: NTSCGains):
    """Controller ``name`` for ``scenario``; NTSC's D15 term uses the scenario's disturbance bound.

    ``ntsc_printed`` is NTSC with the printed Eq. 25 exponent ``1 − q/p`` (D14's named variant).
    """
    gains = gains.replace(dm=scenario.disturbance)
    if name == "ntsc_printed":
        return make_controller("ntsc", scenario.arm, ntsc=gains.replace(variant="printed"))
    return make_controller(name, scenario.arm, ntsc=gains, smc=SMCGains())


def _simulate_case(case: str, controller: str, horizon: float, seeds: tuple, gains: NTSCGains, runs=None) -> SimResult:
    """``controller`` in ``case`` (the case's scenario of ``seeds``) over ``runs`` (default: the scenario's seeds)."""
    sc = case_scenario(case, horizon, seeds)
    return simulate(sc, build_controller(controller, sc, gains), seeds=runs)


# -- Monte Carlo in chunks (D39) -------------------------------------------------------------------------

# Measured (tracemalloc peak of case_chunk, 2 s, 8 and 16 seeds, faults/ntsc and nominal/smc): 170 and 157 bytes
# per seed and sample (the runs with ψ or s, the metrics' temporaries); 240 leaves a margin (an estimate from a
# measurement, as E5's).
BYTES_PER_SEED_SAMPLE = 240


def run_metrics(r: SimResult) -> dict:
    """What E4's tables and claims read of the batch ``r``, per seed: ``{(part, metric): (B, 2)}`` with the parts
    ``all`` (SPEC §3's metrics), ``after`` (t >= 2 s), ``fault`` (after the first onset, faulty cases only), and
    ``("gone",)`` (B,) the divergence time of x or u_applied."""
    e, u = r.error, r.u_applied
    m = {("all", k): v for k, v in M.tracking_metrics(r.t, e, u).items()}
    _, e2, u2 = M.window(r.t, e, u, t0=M.TRANSIENT)
    m[("after", "rmse")], m[("after", "chattering")] = M.rmse(e2), M.chattering_index(u2)
    if r.scenario.faults:
        m[("fault", "max_abs_after")] = M.max_abs_after(r.t, e, min(f.start for f in r.scenario.faults))
    m[("gone",)] = diverged_at(r.t, r.x, r.u_applied)
    return m


def case_chunk(chunk, *, case: str, controller: str, horizon: float, seeds: tuple, gains: NTSCGains):
    """One chunk of one (case, controller)'s seeds: ``(metrics, kept)`` for ``fdd_ftc.montecarlo`` (:func:`run_metrics`)."""
    r = _simulate_case(case, controller, horizon, seeds, gains, runs=chunk.seeds)
    return run_metrics(r), kept_runs(chunk, r)


def case_monte_carlo(ctx, keys, horizon: float, seeds, gains: NTSCGains, *, size: int | None = None):
    """Every ``(case, controller)`` of ``keys`` over its case's seeds in chunks, one task per (key, chunk) on the
    active backend (D39); ``size``: seeds per chunk (results do not depend on it). Returns ``(res, mets, gone)``:
    the kept runs ``{key: SimResult}`` (the first ``--log-seeds``: recording, figures), ``{(case, c, part): {metric:
    (S, 2)}}`` and ``{key: (S,)}``."""
    runs = {k: case_scenario(k[0], horizon, seeds).seeds for k in keys}  # noise_free: one run
    keep = {k: s[: max(1, ctx.log_seeds or 1)] for k, s in runs.items()}
    fns = {k: partial(case_chunk, case=k[0], controller=k[1], horizon=horizon, seeds=tuple(seeds), gains=gains) for k in keys}
    samples = case_scenario(CASES[0], horizon, seeds).n_steps + 1
    out = monte_carlo_groups(fns, runs, bytes_per_seed=float(BYTES_PER_SEED_SAMPLE * samples), keep=keep, jobs=ctx.jobs,
                             size=size)
    res, mets, gone = {}, {}, {}
    for k, mc in out.items():
        res[k] = concat_results([mc.kept[s] for s in keep[k]])
        for (part, *name), v in mc.metrics.items():
            if part == "gone":
                gone[k] = v
            else:
                mets.setdefault((*k, part), {})[name[0]] = v
    return res, mets, gone


# -- metrics and tables --------------------------------------------------------------------------------


def metric_rows(metrics: dict[str, np.ndarray], diverged=None, **keys) -> list[dict]:
    """Long-format rows ``{**keys, joint, metric, seed0, mean, std, runs, diverged runs, ...}`` from ``{name: (S, 2)}``."""
    rows = []
    for j in range(2):
        for name, label in METRIC_LABELS.items():
            if name in metrics:
                rows.append({**keys, "joint": j + 1, "metric": label, **summarise(metrics[name][:, j], diverged)})
    return rows


def reference_torque(scenario: Scenario) -> np.ndarray:
    """``u_ref(t)`` (N+1, 2): the torque that makes the nominal arm follow θd exactly (no fault/disturbance)."""
    th, dth, ddth = scenario.reference.sample(scenario.times())
    return torque_for_acceleration(np.concatenate([th, dth], -1), ddth, scenario.arm)


# -- recording -------------------------------------------------------------------------------------------


def log_controller_run(rec: Recording, prefix: str, name: str, r: SimResult, run: int = 0) -> None:
    """Tracking error, applied torque, ψ or s and the arm of run ``run`` under ``prefix/``."""
    t = r.t
    rec.series(f"{prefix}tracking/{name}", t, r.error[run], ("e1", "e2"))
    rec.series(f"{prefix}control/{name}", t, r.u_applied[run], ("u1", "u2"))
    for key, label in (("control/psi", "psi"), ("control/s", "s")):
        if key in r.extras:
            rec.series(f"{prefix}surface/{name}", t, r.extras[key][run], (f"{label}1", f"{label}2"))
    log_arm(rec, f"{prefix}arm/{name}", t, r.x[run, :, :2], r.scenario.arm, r.scenario.Te, COLORS.get(name, (0, 0, 0)))


def _case_tab(case: str) -> rrb.Container:
    p = f"/{case}"
    ctrls = CONTROLLERS + tuple(c for cs, c in EXTRA_RUNS if cs == case)
    return rrb.Horizontal(
        rrb.Vertical(
            rrb.TimeSeriesView(name=f"{case}: e1 [rad]", contents=[f"{p}/tracking/{c}/e1" for c in ctrls]),
            rrb.TimeSeriesView(name=f"{case}: e2 [rad]", contents=[f"{p}/tracking/{c}/e2" for c in ctrls]),
            rrb.TimeSeriesView(name=f"{case}: u1 [N m]", contents=[f"{p}/control/{c}/u1" for c in ctrls]),
            rrb.TimeSeriesView(name=f"{case}: u2 [N m]", contents=[f"{p}/control/{c}/u2" for c in ctrls]),
            rrb.TimeSeriesView(name=f"{case}: ψ (NTSC), s (SMC)", origin=f"{p}/surface"),
        ),
        rrb.Vertical(
            rrb.Spatial2DView(name=f"{case}: arm (blue NTSC, orange SMC, grey θd)", origin=f"{p}/arm"),
            *([rrb.TimeSeriesView(name="true ρ", origin=f"{p}/fault/true"), rrb.TextLogView(name="events", origin=f"{p}/events")]
              if case == "faults" else []),
        ),
        column_shares=[3, 2],
        name=case,
    )


def blueprint() -> rrb.Blueprint:
    return rrb.Blueprint(rrb.Tabs(*[_case_tab(c) for c in CASES], active_tab=0), collapse_panels=True)


# -- claims ----------------------------------------------------------------------------------------------


def _chattering_claim(cid: str, case: str, what: str, mets: dict, u_ref_tv: np.ndarray) -> Claim:
    """NTSC chattering-free (total variation <= 1.5 x u_ref's) where SMC chatters (>= 5 x), for t >= 2 s."""
    tv = {c: mets[(case, c, "after")]["chattering"] / u_ref_tv for c in CONTROLLERS}  # (S, 2)
    ratio = mets[(case, "smc", "after")]["chattering"] / mets[(case, "ntsc", "after")]["chattering"]
    n = tv["ntsc"].shape[0]
    ms = {
        "ntsc_tv": Measurement(tv["ntsc"], "NTSC torque total variation / u_ref's (per run and joint)"),
        "smc_tv": Measurement(tv["smc"], "SMC torque total variation / u_ref's (per run and joint)"),
        "ntsc_tv_mean": Measurement(tv["ntsc"].mean(0), "mean per joint"), "ntsc_tv_max": Measurement(tv["ntsc"].max(), "max"),
        "smc_tv_mean": Measurement(tv["smc"].mean(0), "mean per joint"), "smc_tv_min": Measurement(tv["smc"].min(), "min"),
        "ratio": Measurement(ratio.mean(0), "chattering-index ratio SMC/NTSC per joint"),
    }
    return Claim(
        cid, "NTSC is chattering-free where SMC chatters (Sec. I, II-B, III-C)", ms,
        AllOf((Compare("ntsc_tv", "<=", CHATTER_FREE), Compare("smc_tv", ">=", CHATTERS))),
        f"{what}, t >= 2 s, {n} run(s): total variation of the applied torque / that of the exact-tracking torque u_ref: "
        "NTSC {ntsc_tv_mean} (max {ntsc_tv_max}), SMC {smc_tv_mean} (min {smc_tv_min}) per joint; chattering-index ratio "
        "SMC/NTSC {ratio}",
    )


def _claims(res: dict, mets: dict, u_ref_tv: np.ndarray, seeds: list[int]) -> list[Claim]:
    n = len(seeds)
    claims = [
        _chattering_claim("e4-chattering-law", "noise_free", "nominal case without noise (the control law alone)", mets, u_ref_tv),
        _chattering_claim("e4-chattering-noisy", "nominal", f"nominal case with E3's process noise Q = {E3_Q:g} I2", mets, u_ref_tv),
    ]
    # accuracy after the transient, nominal and disturbed
    ms, terms, parts = {}, [], []
    for case in ("nominal", "disturbance"):
        for c in CONTROLLERS:
            ms[f"{c}_{case}"] = Measurement(mets[(case, c, "after")]["rmse"].mean(0), f"{c.upper()} mean RMSE after 2 s, {case}", "rad")
            ms[f"{c}_{case}_all"] = Measurement(mets[(case, c, "all")]["rmse"].mean(0), f"{c.upper()} mean RMSE, whole horizon, {case}", "rad")
        terms.append(Compare(f"ntsc_{case}", "<=", f"smc_{case}"))
        parts.append(f"{case}: RMSE(t >= 2 s) NTSC {{ntsc_{case}}} vs SMC {{smc_{case}}} rad (whole horizon, start-up transient "
                     f"included: NTSC {{ntsc_{case}_all}} vs SMC {{smc_{case}_all}})")
    claims.append(Claim(
        "e4-accuracy", "NTSC tracks more accurately than conventional SMC (Sec. III-C)", ms, AllOf(tuple(terms)),
        "; ".join(parts) + f" (mean of {n} seeds, per joint)",
    ))
    # robustness to the disturbance
    mx = mets[("disturbance", "ntsc", "all")]["max_abs_after"]
    claims.append(Claim(
        "e4-robustness", "NTSC is robust to the bounded disturbance d(t) = 0.1 [sin 2t, cos 2t] (Sec. III-C)",
        {"max_abs": Measurement(mx, "NTSC max |e| after 2 s with dm = 0.1 (per run and joint)", "rad"),
         "worst": Measurement(mx.max(0), "worst run per joint", "rad"),
         "worst_nominal": Measurement(mets[("nominal", "ntsc", "all")]["max_abs_after"].max(0), "without disturbance", "rad")},
        Compare("max_abs", "<", M.SETTLE_TOL),
        f"max |e| after 2 s with dm = 0.1: NTSC {{worst:.6g}} rad (worst of {n} seeds, per joint); without disturbance "
        "{worst_nominal:.6g}",
    ))
    # faults without FTC degrade both controllers
    if ("faults", "ntsc", "fault") in mets:
        ms, terms = {}, []
        for c in CONTROLLERS:
            after = mets[("faults", c, "fault")]["max_abs_after"]
            ms[f"{c}_worst_joint"] = Measurement(after.max(axis=1), f"{c.upper()} max |e| after the onset, worse joint (per run)", "rad")
            ms[f"{c}_mean"] = Measurement(after.mean(0), f"{c.upper()} mean max |e| per joint", "rad")
            terms.append(Compare(f"{c}_worst_joint", ">", M.SETTLE_TOL))
        first = min(f.start for f in res[("faults", "ntsc")].scenario.faults)
        claims.append(Claim(
            "e4-faults-degrade", "Without fault tolerance, actuator faults degrade tracking (motivation of the active FTC, Sec. I)",
            ms, AllOf(tuple(terms)),
            f"E3's faults (first onset {first:g} s), no FTC: mean max |e| after the onset per joint: SMC {{smc_mean}}, "
            f"NTSC {{ntsc_mean}} rad ({n} seeds)",
            notes="Every run of both controllers must leave the 0.01 rad band.",
        ))
    return claims


# -- experiment ------------------------------------------------------------------------------------------


def _contender_sims(ctx: RunContext, horizon: float, seeds) -> dict:
    """Issue 16: ``{(case, name): SimResult or error text}`` of every controller contender in each case, the same
    scenarios and seeds as the paper's controllers (true-state feedback); run here, one after the other."""
    from ..contenders.outcome import error_text
    from ..contenders.registry import of_kind

    out = {}
    for c in ([] if ctx.study else of_kind(ctx.contenders, "controller")):
        for case in CASES:
            sc = case_scenario(case, horizon, tuple(seeds))
            try:
                with np.errstate(all="ignore"):
                    out[(case, c.name)] = simulate(sc, c.controller(sc.arm, sc.Te))
            except Exception as exc:  # a broken contender is its rows' text, never the paper's controllers' end
                out[(case, c.name)] = error_text(exc)
    return out


def contender_rows_and_findings(csims: dict, res: dict, mets: dict) -> tuple[list[dict], list]:
    """Table rows of the controller contenders (as the paper's) and, per case, their RMSE after 2 s against the
    NTSC's and SMC's (paired over seeds) with the Friedman ranks (D33)."""
    from ..contenders.report import Finding, finite_mean, fmt, friedman_text, paired_verdict, status_findings

    rows, findings = [], []
    claim = {"nominal": "e4-accuracy", "disturbance": "e4-robustness", "faults": "e4-faults-degrade"}
    for (case, name), r in csims.items():
        if isinstance(r, str):
            rows.append({"case": case, "controller": name, "contender status": r})
            findings += status_findings("e4", claim[case], {name: r})
            continue
        m = run_metrics(r)  # the paper's controllers' metrics, on the contender's whole batch
        gone, after = m[("gone",)], m[("after", "rmse")]
        status = divergence_text(name, gone) or "ran"
        m_all = {k[1]: v for k, v in m.items() if k[0] == "all"}
        rows += [{**row, "contender status": status} for row in metric_rows(m_all, gone, case=case, controller=name)]
        rows += [{"case": case, "controller": name, "joint": j + 1, "metric": "RMSE e after 2 s [rad]",
                  **summarise(after[:, j], gone), "contender status": status} for j in range(2)]
        after = np.where(np.isfinite(gone)[:, None], np.nan, after)
        for j in range(2):
            for c in CONTROLLERS:
                test, verdict = paired_verdict(after[:, j], mets[(case, c, "after")]["rmse"][:, j])
                findings.append(Finding("e4", claim[case], name, c, f"{case}: RMSE e{j + 1} after 2 s [rad]",
                                        fmt(finite_mean(after[:, j])), fmt(finite_mean(mets[(case, c, "after")]["rmse"][:, j])),
                                        test, verdict))
            findings.append(Finding("e4", claim[case], name, ", ".join(CONTROLLERS), f"{case}: RMSE e{j + 1} after 2 s [rad]",
                                    "-", "-", friedman_text({**{c: mets[(case, c, "after")]["rmse"][:, j] for c in CONTROLLERS},
                                                             name: after[:, j]}), "ranks"))
        if status != "ran":
            findings += status_findings("e4", claim[case], {name: status})
    return rows, findings


@experiment("e4", title="SMC vs NTSC: tracking, disturbance, faults without FTC", reproduces="Sec. III-C")
def run(ctx: RunContext) -> ExperimentResult:
    prof = PROFILES[ctx.profile]
    seeds = ctx.seed_list(prof["seeds"])
    horizon = prof["horizon"]
    gains, gains_note, gains_source = ntsc_gains(ctx)
    keys = [(case, c) for case in CASES for c in CONTROLLERS] + list(EXTRA_RUNS)
    res, mets, gone = case_monte_carlo(ctx, keys, horizon, seeds, gains)  # res: the kept runs (D39)

    rows = []
    for case, c in keys:
        rows += metric_rows(mets[(case, c, "all")], gone[(case, c)], case=case, controller=c)
        rows += [
            {"case": case, "controller": c, "joint": j + 1, "metric": "RMSE e after 2 s [rad]",
             **summarise(mets[(case, c, "after")]["rmse"][:, j], gone[(case, c)])}
            for j in range(2)
        ]
    csims = _contender_sims(ctx, horizon, seeds)
    crows, findings = contender_rows_and_findings(csims, res, mets)
    order = {k: i for i, k in enumerate((*CASES, "noise_free"))}
    frame = pd.DataFrame(rows + crows)
    frame = frame.assign(_o=frame["case"].map(order)).sort_values(["_o", "joint", "metric", "controller"], kind="stable")
    frame = frame.drop(columns="_o").reset_index(drop=True)
    sc0 = res[("nominal", "ntsc")].scenario
    _, u_ref_after = M.window(sc0.times(), reference_torque(sc0)[None], t0=M.TRANSIENT)
    u_ref_tv = M.chattering_index(u_ref_after)  # (1, 2)

    table = Table(
        "e4_smc_vs_ntsc",
        "E4: conventional SMC vs NTSC (true-state feedback, no fault tolerance)",
        frame,
        notes=(
            f"Horizon {horizon} s, Te = {sc0.Te} s, RK4 plant, u_max = {sc0.u_max} N m, E3's noise "
            f"(Q = {E3_Q:g} I2, R = {E3_R:g} I2), controllers on the true state. Cases: nominal; disturbance dm = {DM}; "
            "faults = E3's schedule (ρ1 = 0.7 for t >= 10 s, ρ2 = 0.4 for 4 <= t < 16 s, D22) with dm = 0.1, faults inside "
            "the horizon only; noise_free = nominal without noise (one run). ntsc_printed = NTSC with the printed Eq. 25 "
            f"exponent 1 − q/p (D14). SMC: λ = k = 5. {gains_note}; D14 ε = 1e-3, D15 dm tanh(ψ/φ) with the case's dm, "
            "φ = 0.01. Metrics on the applied torque; time to reach = first time after which |e| stays < 0.01 rad "
            "(mean over the runs that settled, counted in `runs`). seed0 = first seed; mean ± std over the runs with a finite value. "
            f"Total variation of the exact-tracking torque u_ref for t >= 2 s: {u_ref_tv[0].round(2).tolist()} N m."
        ),
    )
    claims = _claims(res, mets, u_ref_tv, seeds)

    path = ctx.rrd_path("e4")
    with Recording(path, "e4", seed=seeds[0], properties=ctx.recording_properties) as rec:
        for case in CASES:
            r0 = res[(case, "ntsc")]
            for (cs, c), r in res.items():
                if cs == case:
                    log_controller_run(rec, f"{case}/", c, r)
                    log_more_runs(rec, r.seeds, ctx.log_seeds, lambda view, k: log_controller_run(view, f"{case}/", c, r, run=k))
            for (cs, c), r in csims.items():
                if cs == case and not isinstance(r, str):
                    log_controller_run(rec, f"{case}/", c, r)
            log_arm(rec, f"{case}/arm/reference", r0.t, r0.theta_d, r0.scenario.arm, r0.scenario.Te, COLORS["reference"])
            if r0.scenario.faults:
                rec.series(f"{case}/fault/true", r0.t, r0.rho, ("rho1", "rho2"))
                rec.fault_markers(f"{case}/fault/true", r0.scenario.faults)
                times, texts = fault_events(r0.scenario)
                rec.text_events(f"{case}/events", times, texts, level="WARN")
        rec.blueprint(blueprint())
    figures = {} if ctx.study else {f"e4_{case}_smc_vs_ntsc": controller_comparison({**{c: res[(case, c)] for c in CONTROLLERS},
                                                                **{n: r for (cs, n), r in csims.items() if cs == case and not isinstance(r, str)}},
                                                               u_ref=reference_torque(res[(case, "ntsc")].scenario) if case == "nominal" else None)
               for case in ("nominal", "faults")}
    return ExperimentResult(tables=[table], claims=claims, recordings=[path], seeds=seeds, inputs={"NTSC gains": gains_source},
                            figures=figures, contenders=findings)
