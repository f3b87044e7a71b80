"""E8's contenders (issue 16): estimator and controller contenders on the UR5 beside the paper's methods.

The same records, seeds and criteria as the paper's methods of each E8 part (D36, D37):

- ``estimation``: an estimator contender filters the fault-free computed-torque record (``fault=False``) with the
  EKF's assumed covariances and start; RMSE per state after the start-up, paired with the EKF and the A-EKF.
- ``fdd``: it filters the faulty record with the augmented model (``fault=True``); a contender returning ρ̂ is
  calibrated as the paper's filters (D12: the same fault-free calibration record, margin, start-up) and judged at
  its own thresholds by E8's fault-diagnosis criteria; ρ̂ RMSE paired with the AEKF's and the A-AEKF's.
- ``control``: a controller contender, built by ``controller(arm, Te)`` with the UR5's ``ArmModel``, drives the
  fault-free scenario on the true state beside SMC and NTSC; RMSE and torque total variation after the start-up.

The estimation problem carries the UR5 (``EstimationProblem.arm``), so ``problem.model`` is the arm's Euler map
(the one E8's filters use) and the shapes are ``(S, N, 2n)`` / ``(S, N, 3n)``. A contender that raises, returns
the wrong shape (a 2-DoF controller's torque) or diverges is its rows' status; the paper's rows, claims and
recording do not change. Without contenders every function here adds nothing.

Not an experiment module (no ``eN_`` name): a part of E8 that reads E8's row and metric helpers, called by
``e8_ur5.run`` (experiments import no other experiment, tests/test_experiment_imports.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..arm_loop import simulate_arm
from ..contenders.outcome import CheckedController, EstimatorRun, error_text, run_estimator
from ..contenders.protocols import EstimationProblem
from ..contenders.registry import of_kind
from ..contenders.report import Finding, finite_mean, fmt, friedman_text, paired_verdict, status_findings
from ..reports import Table
from .e8_ur5 import (
    CHATTER_FREE, FILTER_SETTINGS, STARTUP, calibrated, control_measures, control_rows, estimation_rows, fdd_metrics,
    fdd_rows, state_labels, state_rmse,
)

STATUS = "contender status"


@dataclass
class E8Contenders:
    """What the contenders produced: ``est`` / ``fdd_runs`` {name: EstimatorRun}, ``fdd`` {name: (run, flags,
    metrics)} of those with ρ̂, ``thresholds`` {name: Th}, ``ctrl`` {name: ArmSimResult or error text}."""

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
                r = simulate_arm(sc_free, CheckedController(c.controller(sc.arm, sc.Te), sc.n))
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
    paper = {c: control_measures(r, sc.horizon, u_ref_tv) for c, r in ctrl.items()}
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
