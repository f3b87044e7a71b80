"""E8 (issue 13, beyond the paper): the paper's pipeline on a 6-DoF industrial arm, the UR5 of
example-robot-data through pinocchio (`fdd_ftc.arm.PinocchioArm`), with the generic n-joint blocks.

Set-up, fixed before any result was looked at (D30):

- Arm: the UR5 URDF (6 revolute joints), torque limits from the URDF (150, 150, 150, 28, 28, 28 N m, D5
  generalised), Te = 1 ms, RK4 plant (D3), E3's true noise on every joint (Q = 1e-7 on each velocity,
  R = 1e-3 on each encoder, D4), no disturbance.
- Reference: θd_i = offset_i + 0.5 sin(ω_i t), ω = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0) rad/s, offsets
  (0, −π/2, 0, −π/2, 0, 0) rad (the upper arm and forearm upright). Feasibility is checked, not tuned: the
  torque that tracks θd exactly must stay within 30 % of each limit, so a 70 % loss of effectiveness leaves
  the FTC law room (the table ``e8_setup`` gives the share; the run stops with an error otherwise).
  x0 = [θd(0) + 0.1 rad, 0] (an initial error, as the paper's x0 ≠ θd(0)), x̂0 = 0 (D8).
- Faults (E3's magnitudes, the schedule scaled to the horizon H): abrupt ρ2 = 0.7 (shoulder lift) for
  t ≥ 0.5 H; intermittent ρ3 = 0.4 (elbow) on [0.3 H, 0.8 H). The shoulder and elbow carry the gravity load,
  so their torques never vanish and ρ is observable on them (∂θ̈/∂ρ = −D⁻¹ diag(u), SPEC §2).
- Gains: the paper's/SPEC's, unchanged (SMC λ = k = 5; NTSC β = 5, p/q = 5/3, μ = 0.05, ε = 1e-3, dm = 0;
  computed torque Kp = 25, Kd = 10, D23). Every law acts through the arm's inverse dynamics
  (u = D acc + C θ̇ + g), so its error dynamics do not depend on the arm's inertia: the gains carry over
  without a rule in the inertia. Not tuned on the UR5.
- Filters: E3's assumed covariances Q̂0 = R̂0 = 1e-20, P0 = I, b = 0.999 (D8, D10, D11), the literal
  reading of Algorithm 2 unless ``--reading`` says otherwise; the decision thresholds are calibrated as in
  D12 (fault-free runs of the same set-up on seeds 1000 + base seed + i, margin 1.2, start-up 0.1 H).

Parts (mirroring E1, E3, E4, E5): ``estimation`` (EKF vs A-EKF on fault-free runs under computed torque,
RMSE per state after the start-up), ``fdd`` (AEKF vs A-AEKF on faulty runs under computed torque: detection,
isolation, delay, false alarms, ρ̂ RMSE), ``control`` (SMC vs NTSC on the true state, fault-free: RMSE after
the start-up and chattering), ``ftc`` (closed loop with the A-AEKF and the decision in the loop, estimate
fed back: NTSC without FTC, NTSC-FTC, and NTSC-FTC with ideal fault knowledge and the true state).

Windows (fractions of H): start-up [0, 0.1), fault-free [0.1, 0.3), ρ3 only [0.3, 0.5), both [0.5, 0.8),
ρ2 only [0.8, 1]. Claims as data, criteria those of E1/E3/E4/E5 (the shared constants in `.common`; no
experiment imports another), and ``e8-generalises``: all of them at once. Figure ``e8_ur5``
(`fdd_ftc.figures.arm_fdd_ftc`): ρ̂ on the faulted actuators and the closed loops' tracking-error norm, seed 0.

Contenders (issue 16, `run_contenders` below, D36, D37): estimator contenders on the same records
(rows in ``e8_estimation``, ``e8_fdd``, their D12 thresholds in ``e8_setup``), controller contenders in the control
part (``e8_control``); a contender that cannot run on the UR5 is its rows' error text.

Monte Carlo (D39): each part's seeds run in chunks (``fdd_ftc.montecarlo.monte_carlo_groups``, one task per part and
chunk on the active backend: the two records with the paper's filters, SMC and NTSC, the three loops), each reduced to
its per-seed metrics, divergence times and the filters' ρ̂; only seed 0 of the faulty record and of the loops comes
back whole (recording, figure), and every run of both records when an estimator contender filters them.

Recording ``e8.rrd``: ``arm/<variant>`` the arm in 3-D (base, joint origins and tool0 from pinocchio's
forward kinematics as a line strip, 50 Hz; ``arm/reference`` on θd), ``fault/true/rho<i>``,
``fdd/<filter>/rho_hat<i>``, ``fdd/<filter>/flag<i>`` (also of a fault-estimating contender), ``tracking/<variant>/e<i>``, ``control/<variant>/u<i>``
(seed 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import partial

import numpy as np
import pandas as pd
import rerun as rr

from ..arm_scenario import ArmScenario
from ..arm_views import arm_frames_3d
from ..claims import AllOf, AnyOf, Claim, Compare, Measurement
from ..control import metrics as M
from ..control.computed_torque import ComputedTorque
from ..control.ftc import FaultTolerant, TrueFault
from ..control.gains import NTSCGains, SMCGains
from ..control.ntsc import NTSC
from ..control.smc import SMC
from ..contenders.outcome import CheckedController, EstimatorRun, error_text, run_estimator
from ..contenders.protocols import EstimationProblem
from ..contenders.registry import of_kind
from ..contenders.report import Finding, finite_mean, fmt, friedman_text, paired_verdict, status_findings
from ..estimation.calibration import DEFAULT_MARGIN, thresholds_from_residuals
from ..estimation.decision import ThresholdDecision
from ..estimation.ekf import FilterConfig
from ..estimation.evaluation import paired_lower
from ..estimation.fdd_metrics import event_metrics, events_from_scenario, false_alarm_time, rho_rmse_steady
from ..estimation.run import run_filter
from ..figures import arm_fdd_ftc
from ..loop import concat_results, simulate
from ..montecarlo import monte_carlo_groups
from ..paper_scenarios import ASSUMED_COVARIANCE, E3_TRUE_Q, E3_TRUE_R
from ..recording import Recording
from ..reference import Reference
from ..reports import Table, summarise
from ..scenario import Fault
from .common import ALPHA, CHATTER_FREE, CHATTERS, COLORS, FAULT_RMSE_RATIO, IDEAL_RMSE_RATIO, TRACK_RMSE, divergence_text, kept_runs
from .filter_monte_carlo import has_estimator_contenders
from .registry import ExperimentResult, RunContext, experiment

ROBOT = "ur5"
PROFILES = {"quick": dict(horizon=2.0, seeds=2, cal_seeds=1), "paper": dict(horizon=5.0, seeds=8, cal_seeds=2)}
OMEGA = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0)  # rad/s per joint
AMPLITUDE = 0.5  # rad
OFFSET = (0.0, -math.pi / 2, 0.0, -math.pi / 2, 0.0, 0.0)  # rad: upper arm and forearm upright
X0_ERROR = 0.1  # rad, initial position error on every joint
FEASIBLE_SHARE = 0.3  # the exact-tracking torque must stay within this share of each limit (set-up check)
STARTUP = 0.1  # fraction of H: the filters' start-up transient (D12's 2 s of 20 s)
WINDOWS = ((0.1, 0.3, "fault-free"), (0.3, 0.5, "ρ3 only"), (0.5, 0.8, "ρ2 and ρ3"), (0.8, 1.0, "ρ2 only"))
FILTER_SETTINGS = dict(Q0=ASSUMED_COVARIANCE, R0=ASSUMED_COVARIANCE)  # E3's assumed covariances (SPEC §5)


def state_labels(n: int) -> list[str]:
    return [f"θ{i + 1}" for i in range(n)] + [f"θ̇{i + 1}" for i in range(n)]


def e8_scenario(horizon: float, seeds, faults: bool = True) -> ArmScenario:
    """The E8 scenario (module docstring); ``faults=False`` the fault-free one."""
    ref = Reference(amplitude=(AMPLITUDE,) * 6, omega=OMEGA, phase=(0.0,) * 6, offset=OFFSET)
    q0 = np.asarray(ref.sample(0.0)[0]) + X0_ERROR
    fl = (Fault(2, 0.7, 0.5 * horizon, n_actuators=6),
          Fault(3, 0.4, 0.3 * horizon, 0.8 * horizon, kind="interval", n_actuators=6)) if faults else ()
    return ArmScenario(robot=ROBOT, name="e8_ur5" if faults else "e8_ur5_fault_free", horizon=horizon, reference=ref,
                       x0=tuple(q0) + (0.0,) * 6, faults=fl, Q=E3_TRUE_Q, R=E3_TRUE_R, seeds=tuple(seeds))


def feasibility(sc: ArmScenario) -> np.ndarray:
    """(n,): max over the horizon of |τ| tracking θd exactly (inverse dynamics) / the joint's torque limit."""
    t = sc.times()[:: max(1, int(round(0.01 / sc.Te)))]
    q, dq, ddq = sc.reference.sample(t)
    return np.abs(sc.arm.inverse_dynamics(q, dq, ddq)).max(axis=0) / sc.tau_max


def _filter(name: str, sc: ArmScenario, reading: dict) -> FilterConfig:
    """E8's filter ``name``; ``reading``: the filter settings a non-literal reading changes."""
    n = sc.n
    x0 = tuple(sc.x_hat0) + ((0.0,) * n if name in ("aekf", "a_aekf") else ())
    return FilterConfig(name=name, Te=sc.Te, arm=sc.arm, x0=x0, **{**FILTER_SETTINGS, **reading})


def _mask(t, H, lo, hi):
    return (t >= lo * H - 1e-12) & ((t < hi * H - 1e-12) if hi < 1.0 else np.ones_like(t, dtype=bool))


# -- the parts -------------------------------------------------------------------------------------------------


def state_rmse(x_hat: np.ndarray, rec, H: float) -> np.ndarray:
    """(S, 2n) RMSE per state of the estimate ``x_hat`` (S, N, >= 2n) after the start-up; NaN where it diverged."""
    after = rec.t >= STARTUP * H
    n2 = rec.x.shape[-1]
    err = x_hat[:, after, :n2] - rec.x[:, after]
    return np.sqrt(np.mean(err**2, axis=1))


def fdd_metrics(sc, rec, rho_hat, thresholds) -> tuple[np.ndarray, dict]:
    """``(flags, metrics)`` of one fault estimate ρ̂ (S, N, n) on the faulty record at ``thresholds`` (Eq. 20)."""
    H, t = sc.horizon, rec.t
    events = events_from_scenario(sc)
    flags = ThresholdDecision(thresholds, n_actuators=sc.n)(rho_hat)
    m = event_metrics(t, flags, rho_hat, rec.rho, events, startup=STARTUP * H, settle=0.05 * H)
    m["false_alarm"] = false_alarm_time(t, flags, rec.rho, startup=STARTUP * H, settle=0.05 * H)
    m["rho_rmse"] = rho_rmse_steady(t, rho_hat, rec.rho, startup=STARTUP * H, settle=0.05 * H)
    m["labels"] = [e.label for e in events]
    return flags, m


def calibrated(t, rho_hat, name: str, horizon: float) -> tuple[float, ...]:
    """D12 thresholds from fault-free ρ̂ (S, N, n); an uncalibrated (non-finite) one never flags."""
    cal = thresholds_from_residuals(t, rho_hat, name=name, startup=STARTUP * horizon, margin=DEFAULT_MARGIN)
    return tuple(v if np.isfinite(v) else 1e300 for v in cal.thresholds)


def _calibrate(ctx, prof, horizon):
    """D12 thresholds per augmented filter from fault-free computed-torque runs on disjoint seeds; also the
    calibration record (a contender is calibrated on it too, D36)."""
    cal_seeds = [1000 + ctx.base_seed + i for i in range(prof["cal_seeds"])]
    sc = e8_scenario(horizon, cal_seeds, faults=False)
    rec = simulate(sc, ComputedTorque(arm=sc.arm))
    out = {}
    for name in ("aekf", "a_aekf"):
        res = run_filter(_filter(name, sc, ctx.reading.overrides("filter")).build(), rec.u_applied, rec.y, Te=sc.Te, t=rec.t)
        out[name] = calibrated(rec.t, res.rho_hat, name, horizon)
    return out, cal_seeds, (sc, rec)


def _ntsc_gains(ctx) -> NTSCGains:
    return NTSCGains().replace(**ctx.reading.overrides("ntsc")) if ctx.reading.overrides("ntsc") else NTSCGains()


def _windows_rmse(res, H) -> dict:
    """{window label: (S, n) RMSE of θ − θd}."""
    e = res.error
    return {lab: M.rmse(e[:, _mask(res.t, H, lo, hi)]) for lo, hi, lab in WINDOWS}


# -- Monte Carlo in chunks (D39) -------------------------------------------------------------------------------

# The parts' Monte Carlos, one group each: the two recorded computed-torque runs with the paper's filters on them,
# the two controllers and the three closed loops.
PARTS = ("estimation", "fdd", "control/smc", "control/ntsc", "ftc/ntsc", "ftc/ntsc_ftc", "ftc/ntsc_ftc_ideal")
# Measured (tracemalloc peak of part_chunk, 2 s, 2 and 4 seeds): 1598 and 1535 bytes per seed and sample for fdd (the
# record, both augmented filters' outputs, ρ̂ and flags), 1144 and 1102 for estimation, 769 and 603 for ftc/ntsc_ftc,
# 470 and 398 for control/ntsc; one size for all parts, from the largest; 2000 leaves a margin (as E4's and E5's).
BYTES_PER_SEED_SAMPLE = 2000


@dataclass(frozen=True)
class Reduced:
    """One filter's or controller's E8 Monte Carlo reduced to what E8 reads (D39); arrays have a first axis over the
    seeds."""

    diverged_at: np.ndarray  # (S,): the filter's or the run's divergence time, inf if never
    m: dict  # metric -> (S, ...): state RMSE; FDD metrics and every seed's ρ̂; control measures; RMSE per window
    kept: object = None  # the kept runs in seed order: a SimResult (closed loop) or the decision flags (FDD filter)

    @property
    def rho_hat(self):
        return self.m.get("rho_hat")


def part_chunk(chunk, *, part: str, horizon: float, reading: dict, thresholds: dict, ntsc: NTSCGains, u_ref_tv):
    """One chunk of one E8 part's seeds (:data:`PARTS`): ``(metrics, kept)`` for ``fdd_ftc.montecarlo``, the metrics
    ``{(filter or "", name): (B, ...)}``, the kept runs the chunk's SimResult runs (with the flags of each FDD filter)."""
    kind, _, name = part.partition("/")
    sc = e8_scenario(horizon, chunk.seeds, faults=kind != "estimation" and kind != "control")
    m, arm = {}, sc.arm
    if kind in ("estimation", "fdd"):  # the recorded runs under computed torque, filtered by the paper's filters
        r, flags = simulate(sc, ComputedTorque(arm=arm)), {}
        for f in ("ekf", "a_ekf") if kind == "estimation" else ("aekf", "a_aekf"):
            res = run_filter(_filter(f, sc, reading).build(), r.u_applied, r.y, Te=sc.Te, t=r.t)
            m[(f, "gone")] = res.diverged_at
            if kind == "estimation":
                m[(f, "rmse")] = state_rmse(res.x_hat, r, horizon)
                continue
            flags[f], fm = fdd_metrics(sc, r, res.rho_hat, thresholds[f])
            m.update({(f, k): v for k, v in fm.items() if k != "labels"})
            m[(f, "rho_hat")] = res.rho_hat  # every seed's: the figure orders its lines by their spread
        kept = {s: (run, {f: v[i : i + 1].copy() for f, v in flags.items()})
                for (s, run), i in zip(kept_runs(chunk, r).items(), chunk.keep_positions)}
        return m, kept
    if kind == "control":
        r = simulate(sc, SMC(gains=SMCGains(), arm=arm) if name == "smc" else NTSC(gains=ntsc, arm=arm))
        m[("", "rmse")], m[("", "tv")] = control_measures(r, horizon, u_ref_tv)
    elif name == "ntsc_ftc_ideal":
        r = simulate(sc, TrueFault(FaultTolerant(NTSC(gains=ntsc, arm=arm)), sc.rho))
    else:
        c = NTSC(gains=ntsc, arm=arm)
        r = simulate(sc, FaultTolerant(c) if name == "ntsc_ftc" else c, estimator=_filter("a_aekf", sc, reading).build(),
                     decision=ThresholdDecision(thresholds["a_aekf"], n_actuators=sc.n), feedback="estimate")
    if kind == "ftc":
        m.update({("", lab): v for lab, v in _windows_rmse(r, horizon).items()})
    m[("", "gone")] = r.diverged_at
    return m, kept_runs(chunk, r)


def kept_seeds(ctx, seeds) -> dict:
    """``{part: seeds kept whole}``: the first seed of the faulty record and of the closed loops (the recording and
    the figure read run 0); every seed of both records when an estimator contender filters them (D38/D39)."""
    every = has_estimator_contenders(ctx)
    return {p: tuple(seeds) if every and p in ("estimation", "fdd") else
            tuple(seeds[:1]) if p == "fdd" or p.startswith("ftc/") else () for p in PARTS}


def e8_monte_carlo(ctx, horizon: float, seeds, thresholds: dict, ntsc: NTSCGains, u_ref_tv, *, size: int | None = None):
    """Every part of :data:`PARTS` over ``seeds`` in chunks, one task per (part, chunk) on the active backend (D39);
    ``size``: seeds per chunk (results do not depend on it). Returns ``(records, parts)``: the kept runs of the two
    records ``{"estimation" | "fdd": SimResult or None}`` and ``{part: {filter or "": Reduced}}``."""
    keep = kept_seeds(ctx, seeds)
    fns = {p: partial(part_chunk, part=p, horizon=horizon, reading=dict(ctx.reading.overrides("filter")),
                      thresholds=dict(thresholds), ntsc=ntsc, u_ref_tv=u_ref_tv) for p in PARTS}
    sc = e8_scenario(horizon, seeds[:1])
    samples = sc.n_steps + 1
    held = 8.0 * sc.n * 2 * samples  # every seed's ρ̂ (one per actuator) of the two FDD filters (D39, D41)
    out = monte_carlo_groups(fns, seeds, bytes_per_seed=float(BYTES_PER_SEED_SAMPLE * samples), keep=keep, jobs=ctx.jobs,
                             size=size, held_bytes_per_seed=held)
    records, parts = {}, {}
    for p, mc in out.items():
        runs = [mc.kept[s] for s in keep[p]]
        flags = {}
        if p in ("estimation", "fdd"):
            records[p] = concat_results([r for r, _ in runs]) if runs else None
            flags = {f: np.concatenate([fl[f] for _, fl in runs]) for f in (runs[0][1] if runs else ())}
        per = {}
        for (f, k), v in mc.metrics.items():
            per.setdefault(f, {})[k] = v
        loop = concat_results(runs) if runs and p.startswith("ftc/") else None
        parts[p] = {f: Reduced(v.pop("gone"), v, flags.get(f, loop)) for f, v in per.items()}
    return records, parts


# -- the experiment ------------------------------------------------------------------------------------------


@experiment("e8", title="The paper's FDD + FTC pipeline on a 6-DoF arm (UR5, pinocchio)", reproduces="issue 13 (beyond the paper)")
def run(ctx: RunContext) -> ExperimentResult:
    prof = PROFILES[ctx.profile]
    H = prof["horizon"]
    seeds = ctx.seed_list(prof["seeds"])
    sc = e8_scenario(H, seeds)
    sc_free = e8_scenario(H, seeds, faults=False)
    share = feasibility(sc)
    if np.any(share > FEASIBLE_SHARE):
        raise RuntimeError(f"e8 set-up: the exact-tracking torque reaches {share.max():.0%} of a limit (> {FEASIBLE_SHARE:.0%})")
    ntsc_gains, smc_gains = _ntsc_gains(ctx), SMCGains()
    thresholds, cal_seeds, cal_run = _calibrate(ctx, prof, H)
    t = sc.times()
    q, dq, ddq = sc.reference.sample(t)
    u_ref_tv = M.chattering_index(sc.arm.inverse_dynamics(q, dq, ddq)[t >= STARTUP * H])  # the exact-tracking torque's

    # every part's seeds in chunks (D39, "E8 the same way"): computed torque on the true state (D23), fault-free and faulty, with the
    # paper's filters on the records; SMC vs NTSC on the true state, fault-free; the closed loops with the A-AEKF and
    # the decision in the loop (and the ideal one)
    records, parts = e8_monte_carlo(ctx, H, seeds, thresholds, ntsc_gains, u_ref_tv)
    rec_free, rec_fault = records["estimation"], records["fdd"]  # seed 0 (all with estimator contenders)
    est = parts["estimation"]
    est_rmse = {f: r.m["rmse"] for f, r in est.items()}
    labels = [e.label for e in events_from_scenario(sc)]
    fdd = {f: (r, r.kept, {**{k: v for k, v in r.m.items() if k != "rho_hat"}, "labels": labels}) for f, r in parts["fdd"].items()}
    ctrl = {c: parts[f"control/{c}"][""] for c in ("smc", "ntsc")}
    loop = {v: parts[f"ftc/{v}"][""] for v in ("ntsc", "ntsc_ftc", "ntsc_ftc_ideal")}

    tables = _tables(sc, share, thresholds, cal_seeds, est, est_rmse, fdd, ctrl, u_ref_tv, loop, ntsc_gains, smc_gains)
    claims = _claims(sc, est_rmse, fdd, ctrl, u_ref_tv, loop)
    # contenders (issue 16, D36, D37): the same records, seeds and criteria; rows after the paper's methods
    cont = run_contenders(ctx, sc, sc_free, rec_free, rec_fault, cal_run, est_rmse, fdd, ctrl, u_ref_tv)
    tables = cont.tables(tables)
    path = ctx.rrd_path("e8")
    runs = {v: r.kept for v, r in loop.items()}  # seed 0's
    _record(ctx, path, sc, rec_fault, fdd, runs, cont.fdd)
    figures = {} if ctx.study else {"e8_ur5": arm_fdd_ftc(rec_fault.t, rec_fault.rho, {k: r.rho_hat for k, (r, _, _) in fdd.items()},
                                                         thresholds, runs, sc.faults, seed=int(seeds[0]))}
    return ExperimentResult(tables=tables, claims=claims, recordings=[path], seeds=seeds, figures=figures,
                            inputs={"arm": f"{ROBOT} (example-robot-data URDF through pinocchio)",
                                    "calibration seeds": ", ".join(map(str, cal_seeds))}, contenders=cont.findings)


# -- tables ----------------------------------------------------------------------------------------------------


def estimation_rows(name: str, labels, rmse: np.ndarray, diverged) -> list[dict]:
    return [{"filter": name, "state": lab, **summarise(rmse[:, j], diverged)} for j, lab in enumerate(labels)]


def fdd_rows(name: str, n: int, m: dict, diverged) -> list[dict]:
    rows = []
    for e, lab in enumerate(m["labels"]):
        rows.append({"filter": name, "quantity": f"event {lab}: detected share", **summarise(m["detected"][:, e].astype(float), diverged)})
        rows.append({"filter": name, "quantity": f"event {lab}: isolated share", **summarise(m["isolated"][:, e].astype(float), diverged)})
        rows.append({"filter": name, "quantity": f"event {lab}: detection delay [s]", **summarise(m["delay"][:, e], diverged)})
    for j in range(n):
        rows.append({"filter": name, "quantity": f"false-alarm time ρ{j + 1} [s]", **summarise(m["false_alarm"][:, j], diverged)})
        rows.append({"filter": name, "quantity": f"ρ̂{j + 1} RMSE (steady windows)", **summarise(m["rho_rmse"][:, j], diverged)})
    return rows


def control_measures(r, H: float, u_ref_tv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(RMSE, torque TV / u_ref's)`` (S, n) of a fault-free control run after the start-up (E4's measures)."""
    after = r.t >= STARTUP * H
    return M.rmse(r.error[:, after]), M.chattering_index(r.u_applied[:, after]) / u_ref_tv


def control_rows(name: str, n: int, rm: np.ndarray, tv: np.ndarray, diverged) -> list[dict]:
    rows = []
    for j in range(n):
        rows.append({"controller": name, "joint": j + 1, "quantity": "RMSE after start-up [rad]", **summarise(rm[:, j], diverged)})
        rows.append({"controller": name, "joint": j + 1, "quantity": "torque TV / u_ref's", **summarise(tv[:, j], diverged)})
    return rows


def _tables(sc, share, thresholds, cal_seeds, est, est_rmse, fdd, ctrl, u_ref_tv, loop, ntsc_gains, smc_gains):
    n, H = sc.n, sc.horizon
    labels = state_labels(n)
    setup = pd.DataFrame({
        "joint": list(sc.arm.joint_names), "tau_max [N m]": sc.tau_max,
        "exact-tracking |τ| max / tau_max": share,
        "AEKF threshold": thresholds["aekf"], "A-AEKF threshold": thresholds["a_aekf"],
        "fault": ["" if not any(f.actuator == j + 1 for f in sc.faults) else
                  "; ".join(f"{f.kind} ρ = {f.magnitude:g} from {f.start:g} s" + (f" to {f.end:g} s" if f.end else "")
                            for f in sc.faults if f.actuator == j + 1) for j in range(n)],
    })
    rows = [row for name in ("ekf", "a_ekf") for row in estimation_rows(name, labels, est_rmse[name], est[name].diverged_at)]
    rows_fdd = [row for name, (res, flags, m) in fdd.items() for row in fdd_rows(name, n, m, res.diverged_at)]
    rows_c = [row for c, r in ctrl.items() for row in control_rows(c, n, r.m["rmse"], r.m["tv"], r.diverged_at)]
    rows_l = []
    for v, r in loop.items():
        for lab, val in r.m.items():
            for j in range(n):
                rows_l.append({"variant": v, "window": lab, "joint": j + 1, **summarise(val[:, j], r.diverged_at)})
    gains = (f"Gains (SPEC §3, unchanged, D30): SMC λ = {float(smc_gains.lam)}, k = {float(smc_gains.k)}; NTSC β = "
             f"{np.asarray(ntsc_gains.beta).tolist()}, p/q = {np.asarray(ntsc_gains.p).tolist()}/{np.asarray(ntsc_gains.q).tolist()}, "
             f"μ = {np.asarray(ntsc_gains.mu).tolist()}; computed torque Kp = 25, Kd = 10 (D23).")
    notes_div = " ".join(filter(None, [divergence_text(k, r.diverged_at) for k, r in {**ctrl, **loop}.items()]
                                 + [divergence_text(k, est[k].diverged_at) for k in est]
                                 + [divergence_text(k, fdd[k][0].diverged_at) for k in fdd]))
    w = "; ".join(f"{lab} [{lo * H:g}, {hi * H:g}) s" for lo, hi, lab in WINDOWS)
    return [
        Table("e8_setup", "E8: the UR5 set-up per joint (limits from the URDF, feasibility, calibrated thresholds, faults)",
              setup, notes=f"Thresholds: D12 on fault-free runs, seeds {cal_seeds}, margin {DEFAULT_MARGIN}, start-up {STARTUP * H:g} s. {gains}"),
        Table("e8_estimation", "E8: EKF vs A-EKF state estimation on the UR5 (fault-free, computed torque), RMSE after the start-up",
              pd.DataFrame(rows), notes=f"RMSE over t >= {STARTUP * H:g} s; Q̂0 = R̂0 = 1e-20, P0 = I, x̂0 = 0. {notes_div}".strip()),
        Table("e8_fdd", "E8: AEKF vs A-AEKF fault diagnosis on the UR5 (faulty, computed torque)", pd.DataFrame(rows_fdd),
              notes="Events and false alarms after the start-up; false alarms and ρ̂ RMSE outside 0.05 H after any change of ρ."),
        Table("e8_control", "E8: SMC vs NTSC on the UR5 (true state, fault-free)", pd.DataFrame(rows_c),
              notes="Torque TV / u_ref's: total variation of the applied torque after the start-up over that of the exact-tracking torque."),
        Table("e8_ftc", "E8: closed loop with the A-AEKF + decision in the loop (estimate fed back), RMSE of θ − θd per window",
              pd.DataFrame(rows_l), notes=f"Windows: {w}. ntsc_ftc_ideal: true state and true ρ(t)."),
    ]


# -- claims ----------------------------------------------------------------------------------------------------


def _claims(sc, est_rmse, fdd, ctrl, u_ref_tv, loop) -> list[Claim]:
    n, H = sc.n, sc.horizon
    labels = state_labels(n)
    S = est_rmse["ekf"].shape[0]
    claims = []
    # estimation (E1's criterion per state)
    ms, terms = {"n": Measurement(S, "seeds")}, []
    for j, lab in enumerate(labels):
        c = paired_lower(est_rmse["ekf"][:, j], est_rmse["a_ekf"][:, j])
        ms[f"ekf{j}"] = Measurement(np.mean(est_rmse["ekf"][:, j]), f"EKF mean RMSE {lab}")
        ms[f"aekf{j}"] = Measurement(np.mean(est_rmse["a_ekf"][:, j]), f"A-EKF mean RMSE {lab}")
        ms[f"wins{j}"] = Measurement(c["wins"], f"seeds with the A-EKF lower, {lab}")
        ms[f"p{j}"] = Measurement(c["p"], f"Wilcoxon p, {lab}")
        every = AllOf((Compare(f"wins{j}", "==", "n"), Compare(f"aekf{j}", "<", f"ekf{j}")))
        terms.append(every if S < 6 else AnyOf((AllOf((Compare(f"p{j}", "<", ALPHA), Compare(f"aekf{j}", "<", f"ekf{j}"))), every)))
    claims.append(Claim(
        "e8-estimation", "UR5: the A-EKF estimates every state with a lower RMSE than the EKF (E1's claim on 6 joints)",
        ms, AllOf(tuple(terms)),
        "; ".join(f"{lab}: EKF {{ekf{j}}} vs A-EKF {{aekf{j}}} (lower in {{wins{j}:d}}/{{n:d}})" for j, lab in enumerate(labels)),
        notes=f"Mean RMSE over seeds after {STARTUP * H:g} s; paired one-sided Wilcoxon, or all seeds when fewer than 6.",
    ))
    # fault diagnosis (E5's in-loop criterion, here on the recorded runs) and A-AEKF vs AEKF
    _, _, m = fdd["a_aekf"]
    _, _, m0 = fdd["aekf"]
    faulted = sorted({f.actuator - 1 for f in sc.faults})
    claims.append(Claim(
        "e8-fdd", "UR5: the A-AEKF with the decision logic detects and isolates both actuator faults (abrupt and intermittent)",
        {"detected": Measurement(m["detected"], "detected (run, event)"), "isolated": Measurement(m["isolated"], "isolated (run, event)"),
         "detected_share": Measurement(m["detected"].mean(0), "share of runs detecting each event"),
         "isolated_share": Measurement(m["isolated"].mean(0), "share of runs isolating each event"),
         "false_alarm": Measurement(m["false_alarm"].mean(0), "mean false-alarm time per actuator", "s")},
        AllOf((Compare("detected", "==", 1), Compare("isolated", "==", 1))),
        "per event (" + "; ".join(m["labels"]) + "): detected {detected_share:.0%}, isolated {isolated_share:.0%}; "
        "false-alarm time per actuator {false_alarm} s" + f" (mean of {S} seeds)",
    ))
    claims.append(Claim(
        "e8-fdd-adaptive", "UR5: the A-AEKF estimates the fault sizes more accurately than the AEKF (ρ̂ RMSE, faulted actuators)",
        {"a_aekf": Measurement(m["rho_rmse"][:, faulted].mean(0), "A-AEKF mean ρ̂ RMSE on the faulted actuators"),
         "aekf": Measurement(m0["rho_rmse"][:, faulted].mean(0), "AEKF mean ρ̂ RMSE on the faulted actuators")},
        Compare("a_aekf", "<", "aekf"),
        "ρ̂ RMSE on the steady windows, actuators " + ", ".join(str(j + 1) for j in faulted) + ": A-AEKF {a_aekf} vs AEKF {aekf}",
    ))
    # control (E4's criteria)
    rm, tv = {}, {}
    for c, r in ctrl.items():
        rm[c], tv[c] = r.m["rmse"], r.m["tv"]
    claims.append(Claim(
        "e8-ntsc-vs-smc", "UR5: NTSC tracks more accurately than SMC and is chattering-free where SMC chatters (E4's claims)",
        {"ntsc": Measurement(rm["ntsc"].mean(0), "NTSC mean RMSE after the start-up", "rad"),
         "smc": Measurement(rm["smc"].mean(0), "SMC mean RMSE after the start-up", "rad"),
         "ntsc_tv": Measurement(tv["ntsc"], "NTSC torque TV / u_ref's (run, joint)"),
         "smc_tv": Measurement(tv["smc"], "SMC torque TV / u_ref's (run, joint)"),
         "ntsc_tv_mean": Measurement(tv["ntsc"].mean(0), "mean per joint"), "smc_tv_mean": Measurement(tv["smc"].mean(0), "mean per joint")},
        AllOf((Compare("ntsc", "<=", "smc"), Compare("ntsc_tv", "<=", CHATTER_FREE), Compare("smc_tv", ">=", CHATTERS))),
        "RMSE after the start-up per joint: NTSC {ntsc} vs SMC {smc} rad; torque TV / u_ref's: NTSC {ntsc_tv_mean}, SMC {smc_tv_mean}",
    ))
    # closed-loop FTC (E5's criteria)
    wr = {v: r.m for v, r in loop.items()}
    keys = [lab for _, _, lab in WINDOWS]
    pre, faulty = keys[0], keys[1:]
    mean = lambda v, k: wr[v][k].mean(0)
    per_window = lambda v: np.array([mean(v, k) for k in faulty])
    claims.append(Claim(
        "e8-no-ftc-degrades", "UR5: without FTC, the NTSC's tracking degrades after the actuator faults",
        {"pre": Measurement(mean("ntsc", pre), "NTSC fault-free RMSE", "rad"),
         "ratio": Measurement(per_window("ntsc") / mean("ntsc", pre), "RMSE per faulty window / fault-free RMSE (window, joint)")},
        AllOf((Compare("pre", "<", TRACK_RMSE), Compare("ratio", ">", FAULT_RMSE_RATIO, over="any"))),
        "NTSC without FTC, A-AEKF feedback: RMSE per faulty window / fault-free {ratio}; fault-free RMSE {pre} rad",
    ))
    claims.append(Claim(
        "e8-ftc-keeps-tracking", "UR5: NTSC-FTC with the A-AEKF and the decision in the loop keeps tracking after the faults",
        {"ratio": Measurement(per_window("ntsc_ftc") / mean("ntsc_ftc", pre), "RMSE per faulty window / fault-free RMSE (window, joint)"),
         "faulty": Measurement(per_window("ntsc_ftc"), "RMSE per faulty window (window, joint)", "rad")},
        AllOf((Compare("ratio", "<=", FAULT_RMSE_RATIO), Compare("faulty", "<", TRACK_RMSE))),
        "NTSC-FTC, A-AEKF + decision: RMSE per faulty window / fault-free {ratio}; RMSE per faulty window {faulty} rad",
    ))
    claims.append(Claim(
        "e8-close-to-ideal", "UR5: NTSC-FTC with the FDD in the loop performs close to FTC with perfect fault knowledge",
        {"ratio": Measurement(per_window("ntsc_ftc") / per_window("ntsc_ftc_ideal"), "RMSE ntsc_ftc / ntsc_ftc_ideal (window, joint)"),
         "faulty": Measurement(per_window("ntsc_ftc"), "ntsc_ftc RMSE per faulty window (window, joint)", "rad"),
         "ideal": Measurement(per_window("ntsc_ftc_ideal"), "ideal RMSE per faulty window (window, joint)", "rad")},
        AllOf((Compare("ratio", "<=", IDEAL_RMSE_RATIO), Compare("faulty", "<", TRACK_RMSE))),
        "RMSE ntsc_ftc / ideal per faulty window (window x joint): {ratio}; ntsc_ftc {faulty} rad, ideal {ideal} rad",
    ))
    # all of them at once
    ms, terms = {}, []
    for c in claims:
        for k, v in c.measurements.items():
            ms[f"{c.id}:{k}"] = v
        terms.append(_prefixed(c.criterion, f"{c.id}:"))
    claims.append(Claim(
        "e8-generalises", "The scheme (A-AEKF FDD + decision + NTSC-FTC) generalises to a 6-DoF arm (UR5): every E8 claim holds",
        ms, AllOf(tuple(terms)), " ".join(f"{c.id}: {c.verdict}." for c in claims),
        notes="The conjunction of the E8 claims above, on their own measurements.",
    ))
    return claims


def _prefixed(c, prefix: str):
    """A criterion with its measurement names prefixed (the conjunction claim holds every part's numbers)."""
    if isinstance(c, Compare):
        right = f"{prefix}{c.right}" if isinstance(c.right, str) else c.right
        return Compare(f"{prefix}{c.left}", c.op, right, c.over)
    if isinstance(c, AllOf):
        return AllOf(tuple(_prefixed(t, prefix) for t in c.terms))
    if isinstance(c, AnyOf):
        return AnyOf(tuple(_prefixed(t, prefix) for t in c.terms))
    raise TypeError(f"unexpected criterion {c!r}")


# -- recording -------------------------------------------------------------------------------------------------


def _record(ctx, path, sc, rec_fault, fdd, loop, contender_fdd=None) -> None:
    n, t = sc.n, rec_fault.t
    with Recording(path, "e8", seed=int(sc.seeds[0]), properties=ctx.recording_properties) as rec:
        for j in range(n):
            rec.scalars(f"fault/true/rho{j + 1}", t, rec_fault.rho[:, j])
        # the paper's filters, then the fault-estimating contenders under their own name (issue 16)
        for name, (res, flags, _) in {**fdd, **(contender_fdd or {})}.items():
            for j in range(n):
                rec.scalars(f"fdd/{name}/rho_hat{j + 1}", t, res.rho_hat[0, :, j], method=name)
                rec.scalars(f"fdd/{name}/flag{j + 1}", t, flags[0, :, j].astype(float), method=name)
        for v, r in loop.items():
            for j in range(n):
                rec.scalars(f"tracking/{v}/e{j + 1}", t, r.error[0, :, j])
                rec.scalars(f"control/{v}/u{j + 1}", t, r.u_applied[0, :, j])
        draws = {"reference": loop["ntsc_ftc"].theta_d, **{v: r.x[0, :, :n] for v, r in loop.items()}}
        for v, q in draws.items():
            rec.line_strips_3d(f"arm/{v}", *arm_frames_3d(sc.arm, t, q, sc.Te))  # 3-D, 50 Hz
            color = COLORS.get(v, COLORS.get("truth") if v == "reference" else None)
            rec.static(f"arm/{v}", rr.LineStrips3D.from_fields(colors=[color] if color is not None else None, radii=[0.01]))

# -- contenders (issue 16, D36, D37) ------------------------------------------------------------------------------

# E8's contenders (issue 16): estimator and controller contenders on the UR5 beside the paper's methods.
#
# The same records, seeds and criteria as the paper's methods of each E8 part (D36, D37):
#
# - ``estimation``: an estimator contender filters the fault-free computed-torque record (``fault=False``) with the
#   EKF's assumed covariances and start; RMSE per state after the start-up, paired with the EKF and the A-EKF.
# - ``fdd``: it filters the faulty record with the augmented model (``fault=True``); a contender returning ρ̂ is
#   calibrated as the paper's filters (D12: the same fault-free calibration record, margin, start-up) and judged at
#   its own thresholds by E8's fault-diagnosis criteria; ρ̂ RMSE paired with the AEKF's and the A-AEKF's.
# - ``control``: a controller contender, built by ``controller(arm, Te)`` with the UR5's ``ArmModel``, drives the
#   fault-free scenario on the true state beside SMC and NTSC; RMSE and torque total variation after the start-up.
#
# The estimation problem carries the UR5 (``EstimationProblem.arm``), so ``problem.model`` is the arm's Euler map
# (the one E8's filters use) and the shapes are ``(S, N, 2n)`` / ``(S, N, 3n)``. A contender that raises, returns
# the wrong shape (a 2-DoF controller's torque) or diverges is its rows' status; the paper's rows, claims and
# recording do not change. Without contenders every function here adds nothing.

STATUS = "contender status"


@dataclass
class E8Contenders:
    """What the contenders produced: ``est`` / ``fdd_runs`` {name: EstimatorRun}, ``fdd`` {name: (run, flags,
    metrics)} of those with ρ̂, ``thresholds`` {name: Th}, ``ctrl`` {name: SimResult or error text}."""

    n: int
    est: dict = field(default_factory=dict)
    est_rmse: dict = field(default_factory=dict)
    fdd_runs: dict = field(default_factory=dict)
    fdd: dict = field(default_factory=dict)
    thresholds: dict = field(default_factory=dict)
    ctrl: dict = field(default_factory=dict)
    ctrl_measures: dict = field(default_factory=dict)
    findings: list = field(default_factory=list)

    def tables(self, tables: list[Table]) -> list[Table]:
        """``tables`` with the contenders' rows appended (and a status column) where they ran; else unchanged."""
        labels = state_labels(self.n)
        extra = {
            "e8_estimation": _rows(self.est, "filter", lambda k, r: estimation_rows(k, labels, self.est_rmse[k], r.diverged_at)),
            "e8_fdd": _rows(self.fdd_runs, "filter", lambda k, r: fdd_rows(k, self.n, self.fdd[k][2], r.diverged_at),
                            judged=set(self.fdd)),
            "e8_control": _rows(self.ctrl, "controller",
                                lambda k, r: control_rows(k, self.n, *self.ctrl_measures[k], r.diverged_at)),
        }
        out = []
        for tb in tables:
            rows, statuses = extra.get(tb.name, ([], {}))
            if tb.name == "e8_setup" and self.thresholds:  # each fault-estimating contender's D12 thresholds
                df = tb.frame.assign(**{f"{k} threshold": v for k, v in self.thresholds.items()})
                tb = Table(tb.name, tb.title, df, notes=tb.notes + " Contender thresholds: D12 on the same calibration runs (D36).")
            elif rows:
                df = pd.concat([tb.frame.assign(**{STATUS: ""}), pd.DataFrame(rows)], ignore_index=True)
                tb = Table(tb.name, tb.title, df, notes=(tb.notes + " Contender rows (issue 16): "
                                                         + "; ".join(f"{k}: {v}" for k, v in statuses.items()) + ".").strip())
            out.append(tb)
        return out


def _rows(runs: dict, column: str, build, judged=None) -> tuple[list[dict], dict]:
    """``(rows, {name: status})``: each contender's rows with its status, or one row naming it with the reason it
    has none (an error; ``judged`` given: no fault estimate)."""
    rows, statuses = [], {}
    for name, r in runs.items():
        status = _status(r)
        if _ok(r) and judged is not None and name not in judged:
            status = "no fault estimate (returns the states only): not judged"
        made = build(name, r) if _ok(r) and (judged is None or name in judged) else []
        rows += [{**row, STATUS: status} for row in made] or [{column: name, STATUS: status}]
        statuses[name] = status
    return rows, statuses


def _ok(r) -> bool:
    return not isinstance(r, str) and getattr(r, "ok", True)


def _status(r) -> str:
    if isinstance(r, str):
        return r
    if isinstance(r, EstimatorRun):
        return r.status
    gone = np.flatnonzero(np.isfinite(r.diverged_at))
    return f"diverged at t = {r.diverged_at[gone].min():.4g} s in {gone.size}/{r.diverged_at.size} runs" if gone.size else "ran"


def run_contenders(ctx, sc, sc_free, rec_free, rec_fault, cal_run, est_rmse, fdd, ctrl, u_ref_tv) -> E8Contenders:
    """Every E8 contender of ``ctx`` (module docstring); nothing in the readings study (the paper's methods only)."""
    cont = E8Contenders(n=sc.n)
    if ctx.study:
        return cont
    H = sc.horizon
    settings = {**FILTER_SETTINGS, "P0": 1.0, **ctx.reading.overrides("filter")}
    problem = lambda rec, fault: EstimationProblem(rec.u_applied, rec.y, rec.t, sc.Te, Q0=settings["Q0"], R0=settings["R0"],
                                                   P0=settings["P0"], fault=fault, experiment="e8", jobs=ctx.jobs, arm=sc.arm)
    for c in of_kind(ctx.contenders, "estimator"):
        r = cont.est[c.name] = run_estimator(c, problem(rec_free, False))
        if r.ok:
            cont.est_rmse[c.name] = state_rmse(r.states, rec_free, H)
        rf = cont.fdd_runs[c.name] = run_estimator(c, problem(rec_fault, True))
        if rf.ok and rf.rho_hat is not None:
            cal_sc, cal_rec = cal_run
            rc = run_estimator(c, problem(cal_rec, True))
            if not rc.ok or rc.rho_hat is None:  # calibration failed: the fault rows say why
                cont.fdd_runs[c.name] = EstimatorRun(c.name, None, None, f"calibration run: {rc.status}", rc.seconds,
                                                     n_state=rc.n_state)
                continue
            th = cont.thresholds[c.name] = calibrated(cal_rec.t, rc.rho_hat, c.name, H)
            flags, m = fdd_metrics(sc, rec_fault, rf.rho_hat, th)
            cont.fdd[c.name] = (rf, flags, m)
    for c in of_kind(ctx.contenders, "controller"):
        try:
            with np.errstate(all="ignore"):
                r = simulate(sc_free, CheckedController(c.controller(sc.arm, sc.Te), sc.n))
        except Exception as exc:  # a controller that cannot drive the UR5 is its rows' text (D37)
            cont.ctrl[c.name] = error_text(exc)
            continue
        cont.ctrl[c.name] = r
        cont.ctrl_measures[c.name] = control_measures(r, H, u_ref_tv)
    cont.findings = _findings(cont, sc, est_rmse, fdd, ctrl, u_ref_tv)
    return cont


def _paired(claim: str, name: str, measure: str, mine: np.ndarray, paper: dict) -> list[Finding]:
    """The contender against each paper method on one measure (S,), and the Friedman ranks of all (D33)."""
    out = []
    for f, v in paper.items():
        test, verdict = paired_verdict(mine, v)
        out.append(Finding("e8", claim, name, f, measure, fmt(finite_mean(mine)), fmt(finite_mean(v)), test, verdict))
    out.append(Finding("e8", claim, name, ", ".join(paper), measure, "-", "-", friedman_text({**paper, name: mine}), "ranks"))
    return out


def _findings(cont: E8Contenders, sc, est_rmse, fdd, ctrl, u_ref_tv) -> list[Finding]:
    out = []
    labels = state_labels(sc.n)
    faulted = sorted({f.actuator - 1 for f in sc.faults})
    for name, r in cont.est.items():
        if not r.ok or np.isfinite(r.diverged_at).any():
            out += status_findings("e8", "e8-estimation", {name: r.status})
        if r.ok:
            rm = np.where(np.isfinite(r.diverged_at)[:, None], np.nan, cont.est_rmse[name])
            for j, lab in enumerate(labels):
                out += _paired("e8-estimation", name, f"RMSE {lab} after the start-up", rm[:, j],
                               {f: est_rmse[f][:, j] for f in ("ekf", "a_ekf")})
    for name, r in cont.fdd_runs.items():
        if name not in cont.fdd:
            text = r.status if not r.ok else "no fault estimate (returns the states only): not judged"
            out += status_findings("e8", "e8-fdd", {name: text})
            continue
        _, _, m = cont.fdd[name]
        holds = lambda mm: bool(np.all(mm["detected"] == 1) and np.all(mm["isolated"] == 1))
        out.append(Finding("e8", "e8-fdd", name, "a_aekf", "detects and isolates every fault event (own D12 thresholds)",
                           "yes" if holds(m) else "no", "yes" if holds(fdd["a_aekf"][2]) else "no",
                           "E8's criterion: detected and isolated in every run and event",
                           "detects and isolates" if holds(m) else "does not detect and isolate"))
        for j in faulted:
            out += _paired("e8-fdd-adaptive", name, f"ρ̂{j + 1} RMSE (steady windows)", m["rho_rmse"][:, j],
                           {f: fdd[f][2]["rho_rmse"][:, j] for f in ("aekf", "a_aekf")})
        if np.isfinite(r.diverged_at).any():
            out += status_findings("e8", "e8-fdd", {name: r.status})
    paper = {c: (r.m["rmse"], r.m["tv"]) for c, r in ctrl.items()}
    for name, r in cont.ctrl.items():
        if isinstance(r, str):
            out += status_findings("e8", "e8-ntsc-vs-smc", {name: r})
            continue
        rm, tv = cont.ctrl_measures[name]
        gone = np.isfinite(r.diverged_at)
        rm = np.where(gone[:, None], np.nan, rm)
        for j in range(sc.n):
            out += _paired("e8-ntsc-vs-smc", name, f"RMSE e{j + 1} after the start-up [rad]", rm[:, j],
                           {c: p[0][:, j] for c, p in paper.items()})
        free = bool(np.all(tv[~gone] <= CHATTER_FREE)) if (~gone).any() else False
        out.append(Finding("e8", "e8-ntsc-vs-smc", name, "ntsc", f"chattering-free (torque TV / u_ref's <= {CHATTER_FREE:g})",
                           fmt(finite_mean(tv[~gone])), fmt(finite_mean(paper["ntsc"][1])), "every run and joint",
                           "chattering-free" if free else "chatters"))
        if gone.any():
            out += status_findings("e8", "e8-ntsc-vs-smc", {name: _status(r)})
    return out
