"""The threshold-free diagnosis table and the equal-false-alarm-rate claims shared by E3 and E5 (issue 18).

From the ρ̂ of every estimator on the same runs (:mod:`fdd_ftc.estimation.roc`): a long table with, per
estimator, actuator and operating point (FAR 1 %, FAR 5 %, the paper's and the calibrated thresholds), the
AUC with its bootstrap interval over seeds, the threshold, the achieved FAR and TPR, the mean detection
delay, the detection and isolation rates, the runs used and the diverged runs; and two claims beside the
fixed-threshold ones:

- ``<prefix>-roc-auc``: the candidate's (A-AEKF's) AUC is higher than the baseline's (AEKF's) on both
  actuators, and the paired bootstrap interval of the difference lies above 0;
- ``<prefix>-roc-faster-1pct``: at a 1 % FAR (each estimator at its own threshold for that FAR) the
  candidate's mean detection delay of every fault is lower than the baseline's, a run that misses the fault
  counting as an infinite delay, it isolates the fault in at least as large a share of runs, and it flags at
  least as large a share of the faulty samples (TPR) on both actuators. The TPR term is needed because the FAR is
  per sample: at 1 kHz a 1 % FAR means about ten false flags a second, so a flag raised at random rises first
  about ``Te (1 − FAR) / FAR`` ≈ 0.1 s after any onset, and a short first-flag delay alone is no evidence.

Both need every run of both estimators finite: a diverged run makes the claim NOT JUDGED (the numbers in the
table are those of the finite runs). These criteria are ours (SPEC is silent; fixed before running).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..claims import AllOf, Claim, Compare, Measurement
from ..estimation.roc import DEFAULT_BOOTSTRAP, DEFAULT_FAR_TARGETS, auc_difference, far_label, fdd_roc
from ..reports import DIVERGED_COL, Table

CLAIM_FAR = 0.01  # the false-alarm rate at which the detection claims are judged
LABELS = {"aekf": "AEKF", "a_aekf": "A-AEKF", "ntsc_ftc": "A-AEKF (ntsc_ftc)", "ntsc_ftc_aekf": "AEKF (ntsc_ftc_aekf)"}


def roc_results(t, rho_hats: dict, rho_true, events, *, fixed: dict | None = None, seed: int = 0,
                n_boot: int = DEFAULT_BOOTSTRAP, **kw) -> dict:
    """``{name: ROCResult}`` for each estimator's ρ̂ (B, N, 2) on the same runs; ``fixed[name]`` its given thresholds."""
    return {name: fdd_roc(t, rh, rho_true, events, name=name, fixed=(fixed or {}).get(name), seed=seed, n_boot=n_boot, **kw)
            for name, rh in rho_hats.items()}


def _per_actuator(values: np.ndarray, events, i: int) -> np.ndarray:
    """The columns of (B, E) ``values`` belonging to the events on actuator ``i + 1``, flattened."""
    cols = [e for e, ev in enumerate(events) if ev.actuator == i + 1]
    return values[:, cols].ravel()


def roc_table(name: str, title: str, results: dict, events, *, notes: str = "") -> Table:
    rows = []
    for est, r in results.items():
        for i in range(2):
            for p in r.points:
                det = _per_actuator(p.detected, events, i)
                iso = _per_actuator(p.isolated, events, i)
                delay = _per_actuator(np.where(p.detected == 1, p.delay, np.nan), events, i)
                known = np.isfinite(det)
                rows.append({
                    "estimator": est, "actuator": i + 1, "AUC": r.auc[i], "AUC CI low": r.auc_ci[i, 0],
                    "AUC CI high": r.auc_ci[i, 1], "operating point": p.label, "FAR target": p.far_target,
                    "threshold": p.thresholds[i], "FAR": p.far[i], "TPR": p.tpr[i],
                    "delay mean [s]": float(np.nanmean(delay)) if np.isfinite(delay).any() else np.nan,
                    "detection rate": float(det[known].mean()) if known.any() else np.nan,
                    "isolation rate": float(iso[known].mean()) if known.any() else np.nan,
                    "runs": int(r.finite.sum()), DIVERGED_COL: r.diverged,
                })
    r0 = next(iter(results.values()))
    base = (f"ROC of the Eq. 20 residual |ρ̂i| (scikit-learn roc_curve/roc_auc_score) pooled over the finite runs: "
            f"negatives = healthy samples after the start-up window (D12) and outside the settle time after a change of ρi, "
            f"positives = faulty samples after the start-up window. AUC interval: {100 * r0.level:g} % percentile bootstrap "
            f"over seeds ({r0.auc_boot.shape[0]} resamples of whole runs; with few seeds it is narrow and coarse). "
            f"Operating point 'FAR x %': per actuator the smallest threshold flagging at most x % of the pooled negatives, "
            f"chosen on these runs (an oracle for comparing estimators at equal FAR, not a calibration). Delay: mean over "
            f"the runs that detected the actuator's fault; rates over the finite runs. A diverged run (ρ̂ not finite) is "
            f"excluded and counted.")
    return Table(name, title, pd.DataFrame(rows), notes=f"{base} {notes}".strip())


def _finite_marker(r) -> np.ndarray:
    return np.where(r.finite, 1.0, np.nan)


def roc_claims(prefix: str, results: dict, events, *, candidate: str = "a_aekf", baseline: str = "aekf",
               far: float = CLAIM_FAR, where: str = "", Te: float) -> list[Claim]:
    """The two equal-FAR claims (module docstring) of ``candidate`` against ``baseline``; ``Te`` the sample period."""
    a, b = results[candidate], results[baseline]
    la, lb = LABELS.get(candidate, candidate), LABELS.get(baseline, baseline)
    diff, diff_ci = auc_difference(a, b)
    finite = {f"{candidate}_finite": Measurement(_finite_marker(a), f"{la} ρ̂ finite in each run (NaN = diverged)"),
              f"{baseline}_finite": Measurement(_finite_marker(b), f"{lb} ρ̂ finite in each run (NaN = diverged)")}
    finite_terms = (Compare(f"{candidate}_finite", "==", 1), Compare(f"{baseline}_finite", "==", 1))
    auc_ms = {
        **finite,
        f"{candidate}_auc": Measurement(a.auc, f"{la} AUC (actuators 1, 2)"),
        f"{baseline}_auc": Measurement(b.auc, f"{lb} AUC (actuators 1, 2)"),
        f"{candidate}_auc_low": Measurement(a.auc_ci[:, 0], f"{la} AUC CI low"),
        f"{candidate}_auc_high": Measurement(a.auc_ci[:, 1], f"{la} AUC CI high"),
        f"{baseline}_auc_low": Measurement(b.auc_ci[:, 0], f"{lb} AUC CI low"),
        f"{baseline}_auc_high": Measurement(b.auc_ci[:, 1], f"{lb} AUC CI high"),
        "auc_diff": Measurement(diff, f"{la} − {lb} AUC"),
        "auc_diff_low": Measurement(diff_ci[:, 0], f"lower end of the {100 * a.level:g} % paired bootstrap interval of {la} − {lb} AUC"),
        "auc_diff_high": Measurement(diff_ci[:, 1], "upper end of that interval"),
        "n": Measurement(a.runs, "runs"),
    }
    auc_crit = AllOf((*finite_terms, Compare(f"{candidate}_auc", ">", f"{baseline}_auc"), Compare("auc_diff_low", ">", 0)))
    auc_ev = (f"{la} AUC {{{candidate}_auc:.4f}} (CI low {{{candidate}_auc_low:.4f}}, high {{{candidate}_auc_high:.4f}}); "
              f"{lb} AUC {{{baseline}_auc:.4f}} (CI low {{{baseline}_auc_low:.4f}}, high {{{baseline}_auc_high:.4f}}); "
              f"difference {{auc_diff:.4f}}, paired interval [{{auc_diff_low:.4f}}, {{auc_diff_high:.4f}}] over {{n:d}} runs")

    pa, pb = a.point(far_label(far)), b.point(far_label(far))
    det_ms, det_terms, parts = dict(finite), list(finite_terms), []
    for name, p, lab in ((candidate, pa, la), (baseline, pb, lb)):
        det_ms[f"{name}_th"] = Measurement(p.thresholds, f"{lab} thresholds at FAR {100 * far:g} % (Th1, Th2)")
        det_ms[f"{name}_far"] = Measurement(p.far, f"{lab} achieved FAR (actuators 1, 2)")
        det_ms[f"{name}_tpr"] = Measurement(p.tpr, f"{lab} TPR at that FAR (actuators 1, 2)")
    # a flag raised at random on a share `far` of the samples rises first after Te (1 − far) / far on average: a first-flag
    # delay near this is no evidence of detection, hence the TPR term (ours; SPEC is silent)
    det_ms["chance_delay"] = Measurement(Te * (1 - far) / far, f"mean first-flag delay of a random flag at FAR {100 * far:g} %", "s")
    det_terms.append(Compare(f"{candidate}_tpr", ">=", f"{baseline}_tpr"))
    for e, ev in enumerate(events):
        for name, p, lab in ((candidate, pa, la), (baseline, pb, lb)):
            d = p.delay_or_inf()[:, e]
            iso = p.isolated[:, e]
            ok = np.isfinite(iso)
            det_ms[f"{name}_f{e + 1}_delay"] = Measurement(float(np.mean(d[ok])) if ok.any() else np.nan,
                                                           f"{lab}: mean delay for {ev.label} (a miss = inf)", "s")
            det_ms[f"{name}_f{e + 1}_isolation"] = Measurement(float(np.mean(iso[ok])) if ok.any() else np.nan,
                                                               f"{lab}: share of runs isolating {ev.label}")
        det_terms += [Compare(f"{candidate}_f{e + 1}_delay", "<", f"{baseline}_f{e + 1}_delay"),
                      Compare(f"{candidate}_f{e + 1}_isolation", ">=", f"{baseline}_f{e + 1}_isolation")]
        parts.append(f"{ev.label}: mean delay {la} {{{candidate}_f{e + 1}_delay}} s vs {lb} {{{baseline}_f{e + 1}_delay}} s, "
                     f"isolated in {{{candidate}_f{e + 1}_isolation:.0%}} vs {{{baseline}_f{e + 1}_isolation:.0%}} of runs")
    det_ev = (f"Thresholds at FAR {100 * far:g} %: {la} {{{candidate}_th}} (FAR {{{candidate}_far}}, TPR {{{candidate}_tpr}}), "
              f"{lb} {{{baseline}_th}} (FAR {{{baseline}_far}}, TPR {{{baseline}_tpr}}); " + "; ".join(parts)
              + "; a random flag at this FAR would rise first after {chance_delay} s on average")
    at = f" ({where})" if where else ""
    return [
        Claim(f"{prefix}-roc-auc", f"Threshold-free{at}: the {la}'s residual |ρ̂i| separates faulty from healthy samples "
              f"better than the {lb}'s (higher ROC AUC on both actuators)", auc_ms, auc_crit, auc_ev),
        Claim(f"{prefix}-roc-faster-{100 * far:g}pct", f"At an equal {100 * far:g} % false-alarm rate{at} the {la} detects "
              f"every fault sooner than the {lb}, isolates it at least as often and flags at least as many faulty samples",
              det_ms, AllOf(tuple(det_terms)), det_ev,
              notes="Each estimator at its own threshold for that false-alarm rate on these runs (fdd_ftc.estimation.roc)."),
    ]
