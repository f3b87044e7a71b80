"""What several experiments share; no experiment imports another.

- Monte Carlo summaries that keep diverged runs visible (:func:`summarise`, :func:`diverged_at`);
- the NTSC gains E4 and E5 use and where they came from (:func:`ntsc_gains`): a ``--gains FILE``, the
  gains E7 tuned earlier in the same invocation, or E7's tuning run here (never a file an earlier run left
  in ``--out``);
- the E1/E2 claims on RMSE and the A-EKF's noise-estimate table; the claim criteria E4, E5 and E8 share;
- drawing helpers and colours of the recordings.
"""

from __future__ import annotations

import copy
import json
from dataclasses import replace
from functools import partial
from pathlib import Path

import numpy as np
import pandas as pd
import rerun as rr

from ..claims import AllOf, AnyOf, Claim, Compare, Measurement
from ..control.gains import NTSCGains
from ..errors import ConfigError
from ..estimation.evaluation import STATE_LABELS, STATES
from ..control.metrics import TRANSIENT
from ..paper_scenarios import ASSUMED_COVARIANCE, E3_FAULTS, E3_TRUE_Q, E3_TRUE_R, constant_noise
from ..recording import Recording
from ..reports import Table, summarise
from ..scenario import Fault, Scenario
from ..sim_views import arm_strips
from ..style import STYLES, viewer_color

E3_Q, E3_R = E3_TRUE_Q, E3_TRUE_R  # E3's true noise (SPEC §5), also the plant noise of E4 and E5
ALPHA = 0.05  # significance level of every one-sided test in the claims
# claim criteria shared by E4, E5 and E8 (each written once here)
TRACK_RMSE = 0.05  # rad: a window's RMSE below this counts as "tracking" (E5, E8; 1 rad reference amplitude in E5)
CHATTER_FREE, CHATTERS = 1.5, 5.0  # torque total variation / u_ref's: at most (chattering-free), at least (chatters) (E4, E8)
FAULT_RMSE_RATIO = 2.0  # without FTC some faulty window's RMSE exceeds this x the fault-free one; with FTC none does (E5, E8)
IDEAL_RMSE_RATIO = 1.5  # the FDD-in-the-loop FTC's RMSE at most this x the ideal-fault-knowledge one (E5, E8)

# the arm drawings' colours in the recordings: the figures' colours (`fdd_ftc.style`, one source for both)
COLORS = {k: viewer_color(k) for k in STYLES}


# -- Monte Carlo summaries ---------------------------------------------------------------------------------


def diverged_at(t: np.ndarray, *arrays: np.ndarray) -> np.ndarray:
    """(B,): the time of each run's first non-finite sample in any of ``arrays`` (each (B, N, ...)), inf if none."""
    t = np.asarray(t, dtype=float)
    bad = None
    for a in arrays:
        if a is None:
            continue
        a = np.asarray(a, dtype=float)
        b = ~np.isfinite(a.reshape(a.shape[0], a.shape[1], -1)).all(axis=2)
        bad = b if bad is None else bad | b
    if bad is None:
        raise ConfigError("diverged_at", "no arrays", "needs at least one (B, N, ...) array")
    first = np.argmax(bad, axis=1)
    return np.where(bad.any(axis=1), t[first], np.inf)


def kept_runs(chunk, r) -> dict:
    """``{seed: run}``: the runs of ``chunk.keep`` out of the chunk's batch ``r`` (a ``SimResult``), each copied so
    that it does not hold the chunk's batch alive (a view would); the scenario is shared, not copied (D39)."""
    return {seed: copy.deepcopy(r.run(i), {id(r.scenario): r.scenario}) for seed, i in zip(chunk.keep, chunk.keep_positions)}


def divergence_text(name: str, diverged) -> str:
    """``"a_aekf diverged in 3/30 runs (first at t = 1.2 s, seed index 4)"`` or ``""`` when none did."""
    d = np.asarray(diverged, dtype=float)
    gone = np.flatnonzero(np.isfinite(d))
    if not gone.size:
        return ""
    i = gone[np.argmin(d[gone])]
    return f"{name} diverged in {gone.size}/{d.size} runs (first at t = {d[i]:.4g} s, run {i})"


# -- NTSC gains for E4 and E5 ----------------------------------------------------------------------------------

GAIN_KEYS = ("beta", "mu", "p", "q", "eps", "phi")


def load_tuned_gains(path: Path) -> tuple[NTSCGains, dict]:
    """NTSC gains and their provenance from a tuned-gains file (as E7 writes it), validated like any input.

    Schema: ``{"ntsc": {"beta": .., "mu": .., "p": .., "q": ..}, "provenance": {"experiment", "profile",
    "seeds", "commit"}, ...}``; each gain a scalar or a per-joint pair, checked by :class:`NTSCGains`.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError("--gains", str(path), "does not exist") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError("--gains", str(path), f"cannot be read as JSON ({exc})") from None
    if not isinstance(data, dict) or not isinstance(data.get("ntsc"), dict) or not {"beta", "mu"} <= set(data["ntsc"]):
        raise ConfigError("--gains", str(path), "needs an 'ntsc' table with at least 'beta' and 'mu'")
    unknown = sorted(set(data["ntsc"]) - set(GAIN_KEYS))
    if unknown:
        raise ConfigError(f"--gains {path}: ntsc.{unknown[0]}", data["ntsc"][unknown[0]], f"unknown gain; allowed: {', '.join(GAIN_KEYS)}")
    prov = data.get("provenance")
    if not isinstance(prov, dict) or not {"experiment", "profile", "seeds", "commit"} <= set(prov):
        raise ConfigError("--gains", str(path), "needs a 'provenance' table (experiment, profile, seeds, commit): which run tuned them")
    try:
        gains = NTSCGains(**{k: data["ntsc"][k] for k in GAIN_KEYS if k in data["ntsc"]})
    except (TypeError, ValueError) as exc:
        if isinstance(exc, ConfigError):
            raise ConfigError(f"--gains {path}: {exc.field}", exc.value, exc.rule) from None
        raise ConfigError("--gains", str(path), f"holds invalid gains ({exc})") from None
    return gains, prov


def tuned_gains_payload(gains: NTSCGains, cost: float, provenance: dict) -> dict:
    return {"ntsc": {"beta": np.asarray(gains.beta).reshape(-1).tolist(), "mu": np.asarray(gains.mu).reshape(-1).tolist(),
                     "p": np.asarray(gains.p).reshape(-1).astype(int).tolist(), "q": np.asarray(gains.q).reshape(-1).astype(int).tolist()},
            "cost": float(cost), "provenance": provenance}


def gains_note(gains: NTSCGains, source: str) -> str:
    return (f"NTSC gains: {source} (β = {np.round(gains.beta, 4).tolist()}, μ = {np.round(gains.mu, 4).tolist()}, "
            f"p/q = {np.asarray(gains.p).tolist()}/{np.asarray(gains.q).tolist()})")


def describe_provenance(prov: dict) -> str:
    from ..reports import describe_seeds

    return f"{prov['experiment']}, profile {prov['profile']}, seeds {describe_seeds(prov['seeds'])}, commit {prov['commit']}"


def ntsc_gains(ctx) -> tuple[NTSCGains, str, str]:
    """``(gains, table note, provenance line)`` of the NTSC gains E4 and E5 use (module docstring).

    ``--gains FILE`` (``ctx.gains``) wins; else the gains E7 tuned earlier in this invocation
    (``ctx.produced["tuned_gains"]``); else E7's tuning is run here with the same profile and seeds, so
    ``reproduce e4`` alone gives the tables ``reproduce all`` gives.
    """
    if ctx.gains is not None:
        gains, prov = load_tuned_gains(ctx.gains)
        source = f"file {ctx.gains} (tuned by {describe_provenance(prov)})"
    else:
        payload = ctx.produced.get("tuned_gains")
        if payload is None:
            payload = tune_gains(ctx)
            ctx.produced["tuned_gains"] = payload
        g = payload["ntsc"]
        gains, prov = NTSCGains(beta=g["beta"], mu=g["mu"], p=g["p"], q=g["q"]), payload["provenance"]
        source = f"tuned by {describe_provenance(prov)} in this invocation"
    # A reading of the NTSC law (exponent, ε, φ) applies on top of the tuned gains: the same tuned β, μ, p/q
    # under another defensible law (docs/decisions.md, Readings: no re-tuning per reading).
    changed = ctx.reading.overrides("ntsc")
    if changed:
        gains = replace(gains, **changed)
        source += "; reading " + ", ".join(f"{k} = {v}" for k, v in changed.items())
    return gains, gains_note(gains, source), source


# -- E5's scenario and filter (shared: the readings study filters E5's fault-free runs) -------------------------

E5_FILTER = "a_aekf"
E5_FILTER_Q0 = E5_FILTER_R0 = ASSUMED_COVARIANCE  # E3's assumed covariances (SPEC §5)
E5_QUICK_FAULTS = (
    Fault(actuator=1, magnitude=0.7, start=3.0, kind="step", where="faults[0]"),
    Fault(actuator=2, magnitude=0.4, start=2.0, end=3.5, kind="interval", where="faults[1]"),
)
E5_PROFILES = {
    "quick": dict(horizon=4.0, seeds=2, faults=E5_QUICK_FAULTS, transient=1.0,
                  variants=("ntsc", "ntsc_ftc_ideal", "ntsc_ftc", "smc_ftc")),
    "paper": dict(horizon=20.0, seeds=10, faults=E3_FAULTS, transient=TRANSIENT,
                  variants=("ntsc_true", "ntsc", "ntsc_ftc_ideal", "ntsc_ftc_true_rho", "ntsc_ftc", "smc_ftc",
                            "ntsc_ftc_aekf", "ntsc_ftc_fdd_a_aekf", "ntsc_ftc_fdd_aekf")),
}


def e5_scenario(horizon: float, faults, seeds) -> Scenario:
    return Scenario(name="e5", horizon=horizon, faults=tuple(faults), noise=constant_noise(E3_Q, E3_R), seeds=tuple(seeds))


def e5_filter_settings(sc: Scenario, reading: dict | None = None) -> dict:
    """E5's filter settings (SPEC §5 assumed covariances), with what a non-literal reading changes on top."""
    return {"Te": sc.Te, "x0": (*sc.x_hat0, 0.0, 0.0), "Q0": E5_FILTER_Q0, "R0": E5_FILTER_R0, "params": sc.arm,
            **(reading or {})}


# -- E7's tuning (shared: E4 and E5 run it when no gains are given) -----------------------------------------------

TUNING_METHODS = ("sbo", "it2fsbo")
# SPEC D21 fixes the problem, not the budget. Paper profile: 20 paired runs per optimiser (a one-sided signed-
# rank test on 20 pairs can reach p ~ 1e-6; on 6 pairs no better than 1/64), 400 evaluations of a 5 s run each
# (population 20 simulated as one batch).
TUNING_PROFILES = {
    "quick": dict(horizon=1.0, pop_size=6, budget=30, runs=2),
    "paper": dict(horizon=5.0, pop_size=20, budget=400, runs=20),
}


def _tune(method: str, seed: int, *, problem, prof, options):
    from ..optim import minimize

    return minimize(problem, problem.bounds, method=method, budget=prof["budget"], pop_size=prof["pop_size"], seed=seed,
                    **options)


def tuning_runs(ctx, options: dict | None = None) -> tuple[list[int], object, dict]:
    """Every (optimiser, seed) tuning run of E7's profile: ``(seeds, problem, {method: [OptimizeResult]})``.
    ``options``: keywords a non-literal reading passes to ``minimize`` (the SBO mutation, D28)."""
    from ..parallel import map_tasks
    from ..tuning import NTSCTuningProblem, tuning_scenario

    prof = TUNING_PROFILES[ctx.profile]
    seeds = ctx.seed_list(prof["runs"])
    problem = NTSCTuningProblem(scenario=tuning_scenario(prof["horizon"]))
    tasks = [(method, seed) for method in TUNING_METHODS for seed in seeds]
    done = map_tasks(partial(_tune, problem=problem, prof=prof, options=options or {}), tasks, ctx.jobs)
    return seeds, problem, {m: [res for (mm, _), res in zip(tasks, done) if mm == m] for m in TUNING_METHODS}


def best_gains_payload(ctx, seeds, problem, results) -> dict:
    """The tuned gains E4/E5 use: the best IT2FSBO run over all seeds, with its provenance."""
    from ..reports import git_commit

    cost = np.array([r.fun for r in results["it2fsbo"]])
    best = results["it2fsbo"][int(np.argmin(cost))]
    prov = {"experiment": "e7", "profile": ctx.profile, "seeds": list(seeds), "commit": git_commit(), "reading": ctx.reading.label}
    return tuned_gains_payload(problem.decode(best.x), best.fun, prov)


def tune_gains(ctx) -> dict:
    import sys

    print(f"[{ctx.profile}] no --gains given: tuning the NTSC as E7 does (IT2FSBO, best of its runs)", file=sys.stderr)
    seeds, problem, results = tuning_runs(ctx)
    return best_gains_payload(ctx, seeds, problem, results)


# -- D12 calibration (E3 and, under the 'thresholds=calibrated' reading, E5) -------------------------------------

CALIBRATION_PROFILES = {"quick": dict(cal_seeds=1, cal_horizon=4.0), "paper": dict(cal_seeds=3, cal_horizon=10.0)}


def calibrated_thresholds(ctx, sc, filters, **settings) -> dict:
    """D12: each augmented filter's thresholds from fault-free runs of ``sc`` over the calibration grid, on
    seeds ``1000 + base seed + i`` (disjoint from any experiment's Monte Carlo seeds). ``{filter: Calibration}``."""
    from ..estimation.calibration import DEFAULT_MARGIN, calibrate, calibration_grid, record_fault_free

    prof = CALIBRATION_PROFILES[ctx.profile]
    grid = calibration_grid(quick=ctx.quick)
    cal_seeds = [1000 + ctx.base_seed + i for i in range(prof["cal_seeds"])]
    tc, uc, yc, labels = record_fault_free(sc.with_(horizon=prof["cal_horizon"]), grid, cal_seeds, progress=ctx.progress,
                                           cache=ctx.records)
    return calibrate(filters, tc, uc, yc, Te=sc.Te, margin=DEFAULT_MARGIN, conditions=labels, **settings)


def usable_thresholds(th) -> tuple:
    """A threshold that could not be calibrated (the fault-free residual diverged) never flags."""
    return tuple(v if np.isfinite(v) else 1e300 for v in th)


# -- E1/E2: RMSE claims, noise table, A-EKF variants -----------------------------------------------------------


def rmse_claims(prefix: str, table_name: str, comparisons: dict, windows) -> list[Claim]:
    """Per window: the A-EKF has a lower RMSE than the EKF for every state (paired over seeds).

    Per state s the criterion is: with 6 or more seeds, (one-sided Wilcoxon p_s < 0.05 and the A-EKF's mean
    lower) or the A-EKF lower in every seed; with fewer seeds (no Wilcoxon p can reach 0.05), lower in every seed.
    "Lower in every seed" also asks for the lower mean, which it implies for finite RMSEs: a diverged run (NaN
    mean) then leaves the claim NOT JUDGED instead of counting as a loss.
    """
    claims = []
    for w in windows:
        ms, terms = {}, []
        n = comparisons[(w, STATES[0])]["n"]
        for s in STATES:
            c = comparisons[(w, s)]
            lab = STATE_LABELS[s]
            ms[f"ekf_{s}"] = Measurement(np.mean(c["a"]), f"EKF mean RMSE {lab}")
            ms[f"a_ekf_{s}"] = Measurement(np.mean(c["b"]), f"A-EKF mean RMSE {lab}")
            ms[f"wins_{s}"] = Measurement(c["wins"], f"seeds with the A-EKF lower, {lab}")
            ms[f"p_{s}"] = Measurement(c["p"], f"Wilcoxon p, {lab}")
            every = AllOf((Compare(f"wins_{s}", "==", "n"), Compare(f"a_ekf_{s}", "<", f"ekf_{s}")))  # lower in every seed
            terms.append(every if n < 6 else AnyOf((AllOf((Compare(f"p_{s}", "<", ALPHA), Compare(f"a_ekf_{s}", "<", f"ekf_{s}"))), every)))
        ms["n"] = Measurement(n, "seeds")
        template = "; ".join(
            f"{STATE_LABELS[s]}: EKF {{ekf_{s}}} vs A-EKF {{a_ekf_{s}}}, A-EKF lower in {{wins_{s}:d}}/{{n:d}} seeds, p = {{p_{s}}}"
            for s in STATES)
        claims.append(Claim(
            id=f"{prefix}-rmse-{'all' if w.startswith('whole') else 'after1s'}",
            statement=f"{table_name}: the A-EKF estimates every state with a lower RMSE than the EKF ({w})",
            measurements=ms, criterion=AllOf(tuple(terms)), evidence_template=template,
            notes="Mean RMSE over seeds; paired one-sided Wilcoxon signed-rank test, or all seeds when fewer than 6.",
        ))
    return claims


def noise_metrics(res) -> dict[str, np.ndarray]:
    """Per run (first axis) what :func:`noise_table` summarises: the final Q̂ and R̂ diagonals and the share of
    updates where the Eq. 15 guard replaced the Algorithm 2 update (R̂, Q̂)."""
    N = res.guard_r.shape[1] - 1
    return {"q_end": res.q_hat_diag[:, -1], "r_end": res.r_hat_diag[:, -1], "guard_r": res.guard_r.sum(axis=1) / N,
            "guard_q": res.guard_q.sum(axis=1) / N}


def noise_table(noise: dict, name: str, true_q: float, true_r: float) -> Table:
    """The A-EKF's final noise estimates and guard use over the runs; ``noise``: :func:`noise_metrics` (per run)."""
    rq, rr_ = noise["q_end"], noise["r_end"]
    rows = []
    for j, s in enumerate(("θ1", "θ2", "θ̇1", "θ̇2")):
        rows.append({"quantity": f"Q̂[{s},{s}] at the end", "true": true_q if j >= 2 else 0.0, **summarise(rq[:, j])})
    for j in range(2):
        rows.append({"quantity": f"R̂[y{j+1},y{j+1}] at the end", "true": true_r, **summarise(rr_[:, j])})
    for label, g in (("Eq. 15 guard share, R̂ updates", noise["guard_r"]), ("Eq. 15 guard share, Q̂ updates", noise["guard_q"])):
        rows.append({"quantity": label, "true": np.nan, **summarise(g)})
    return Table(f"{name}_noise_estimates", f"{name.upper()}: the A-EKF's final noise estimates and guard use", pd.DataFrame(rows),
                 notes="Q̂ is full-state (SPEC §2); the true process noise acts on the velocities only (D4), so the true Q̂ "
                       "position entries are 0. Guard share = fraction of updates where Eq. 15 replaced the Algorithm 2 update.")


def a_ekf_variants(extra: dict | None = None) -> dict:
    """Sensitivity of the A-EKF to the reading of Algorithm 2 / Eq. 15 (paper profile; not claims)."""
    base = dict(Q0=ASSUMED_COVARIANCE, R0=ASSUMED_COVARIANCE)
    v = {
        "a_ekf (Eq. 15 as printed; the table's A-EKF)": ("a_ekf", base),
        "a_ekf, biased Sage-Husa fallback instead of Eq. 15": ("a_ekf", {**base, "guard": "biased"}),
        "a_ekf, no guard": ("a_ekf", {**base, "guard": "off"}),
        "a_ekf, R̂ adapted only (Q̂ = Q̂0)": ("a_ekf", {**base, "adapt": "r"}),
        "ekf (Q̂ = R̂ = 1e-20; the table's EKF)": ("ekf", base),
    }
    v.update(extra or {})
    return v


EKF_SCALE_NOTE = (
    " The EKF's gain K = P⁻Hᵀ(H P⁻ Hᵀ + R̂)⁻¹ is unchanged when Q̂, R̂ and P0 are scaled together, so its estimates "
    "depend only on the ratio Q̂ : R̂ and on P0 relative to them (tests/test_readings.py::test_ekf_is_scale_invariant): "
    "with Q̂0 = R̂0 the scale 1e-20 acts only through its size relative to P0 = I, which the noise0 reading varies."
)

SENSITIVITY_NOTES = (
    "Sensitivity study, not a claim: the same recorded runs (the first {runs} seeds) filtered by variants of the "
    "A-EKF. 'biased Sage-Husa fallback': when an update is not positive definite use (1 − Γ) R̂ + Γ ξξᵀ and "
    "(1 − Γ) Q̂ + Γ K ξ ξᵀ Kᵀ instead of Eq. 15 (a common PD-preserving fallback, not in the paper). "
    "Guard share = fraction of updates where the guard replaced the Algorithm 2 update. NaN = the filter diverged."
)


# -- recordings ------------------------------------------------------------------------------------------------------


def log_arm(rec: Recording, entity: str, t: np.ndarray, theta: np.ndarray, arm, Te: float, color) -> None:
    """The arm as 2-D line strips over time, downsampled to ~50 Hz, in a fixed colour."""
    rec.line_strips(entity, *arm_strips(t, theta, arm, Te))
    rec.static(entity, rr.LineStrips2D.from_fields(colors=[color], radii=[0.015]))


# -- recordings beyond seed 0 and Monte Carlo bands (issue 11) ------------------------------------------------


def log_more_runs(rec, seeds, log_seeds: int, log_one) -> None:
    """Log runs 1 .. ``log_seeds``-1 of ``seeds`` with ``log_one(view, run)``, each under ``seeds/seed<s>/``
    (`fdd_ftc.recording.logged_runs`); run 0 is the caller's, at SPEC §6's paths."""
    from ..recording import logged_runs

    for k, _, prefix in logged_runs(seeds, log_seeds)[1:]:
        log_one(rec.under(prefix), k)


def log_error_bands(rec, t, bands: dict, *, stride: int = 1) -> None:
    """``bands/<filter>/error/<state>``: each filter's ±RMS band over the runs (``{filter: Band}``,
    `fdd_ftc.bands.rms_band`, streamed over seed chunks by E1/E2), the band the error panels of Figs. 4/5 shade
    (`fdd_ftc.figures.state_estimates`); nothing for a single run."""
    for name, band in bands.items():
        if band.runs < 2:
            return
        rec.bands(f"bands/{name}/error", t, band, STATES, method=name, stride=stride)


def bands_grid(filters, *, name: str = "Monte Carlo error bands"):
    """One view per state: seed 0's error and each filter's ±RMS band over the runs (:func:`log_error_bands`)."""
    import rerun.blueprint as rrb

    return rrb.Grid(*[rrb.TimeSeriesView(name=f"error {STATE_LABELS[s]}: seed 0 and ±RMS over the runs",
                                         contents=[c for f in filters for c in (f"/{f}/error/{s}", f"/bands/{f}/error/{s}")])
                      for s in STATES], grid_columns=2, name=name)
