"""Fault diagnosis judged without a chosen threshold: ROC, AUC, detection at a fixed false-alarm rate (issue 18).

The Eq. 20 decision flags actuator i when ``|r_ρi| = |ρ̂i| > Th_i``. Sweeping ``Th_i`` traces the receiver
operating characteristic of the residual ``|ρ̂i|`` per actuator, from the same Monte Carlo runs:

- *negatives*: samples where actuator i is healthy (true ``ρi = 0``), after the start-up window (D12,
  ``startup`` = 2 s) and outside ``settle`` s after any change of the true ``ρi`` — the samples on which
  :func:`fdd_ftc.estimation.fdd_metrics.false_alarm_time` counts false alarms, so the false-alarm rate (FAR)
  here is E3's "false-alarm share of healthy time";
- *positives*: samples where actuator i is faulty (``ρi ≠ 0``) after the start-up window, including the
  detection transient right after an onset (a slow detector pays for it). (SPEC is silent; decided here.)

The curve and the pooled AUC come from scikit-learn (``roc_curve``, ``roc_auc_score``) over the samples of
all finite runs. The AUC's confidence interval is a percentile bootstrap over *seeds* (whole runs are
resampled with replacement, never single samples: samples 1 ms apart are not independent): a resample's
pooled AUC is ``wᵀUw / ((w·P)(w·N))`` with ``U[a, b]`` the Mann-Whitney count of (positive of run a,
negative of run b) pairs ranked correctly (ties ½), ``P``/``N`` the runs' positive/negative counts and ``w``
the resample's multiplicities — exactly the AUC scikit-learn gives on the resampled pool (tested), at the
cost of one matrix product per resample. The multiplicities are drawn from ``numpy.random.default_rng(seed)``
and depend only on ``seed`` and the number of finite runs, so two estimators evaluated on the same runs share
them and :func:`auc_difference` is a paired bootstrap. Only the finite runs are resampled.

An *operating point* is a pair of thresholds ``(Th1, Th2)`` at which the decision (Eq. 20,
:func:`fdd_ftc.estimation.decision.threshold_flags`) is run and judged by
:func:`fdd_ftc.estimation.fdd_metrics.event_metrics`: the achieved FAR and TPR per actuator, the detection
delay, detection and isolation of every fault event. :func:`far_threshold` gives the threshold of a target
FAR: the smallest threshold whose FAR on the pooled negatives is at most the target, so the achieved FAR is
within one sample (``1/n_negatives``) below the target when no two residuals tie. Such a threshold is chosen
on the very runs it is judged on: an oracle for comparing detectors at equal FAR, not a calibration.

A run whose ρ̂ is not finite anywhere (a diverged filter) is excluded from every number and counted
(``diverged``); its entries in per-run arrays are NaN.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from sklearn.metrics import roc_auc_score, roc_curve

from ..errors import ConfigError
from .decision import threshold_flags
from .fdd_metrics import DEFAULT_SETTLE, DEFAULT_STARTUP, event_metrics, healthy_mask, steady_mask

DEFAULT_FAR_TARGETS = (0.01, 0.05)
DEFAULT_BOOTSTRAP = 1000
DEFAULT_LEVEL = 0.95
_SMALLEST_THRESHOLD = np.nextafter(0.0, 1.0)  # Eq. 20 thresholds must be > 0: a residual of exactly 0 is never flagged


# -- samples -----------------------------------------------------------------------------------------------------


def sample_masks(t, rho_true, *, startup: float = DEFAULT_STARTUP, settle: float = DEFAULT_SETTLE):
    """``(negatives, positives)``, each (N, 2) bool: the ROC's healthy and faulty samples per actuator (module docstring)."""
    t = np.asarray(t, dtype=float)
    healthy = healthy_mask(rho_true)
    neg = steady_mask(t, rho_true, startup=startup, settle=settle) & healthy
    pos = (t >= startup)[:, None] & ~healthy
    return neg, pos


def finite_runs(rho_hat) -> np.ndarray:
    """(B,) bool: runs whose ρ̂ is finite at every sample (the others diverged and are excluded)."""
    return np.isfinite(np.asarray(rho_hat, dtype=float)).all(axis=(1, 2))


# -- AUC and its bootstrap over seeds --------------------------------------------------------------------------------


def pair_counts(neg_scores, pos_scores) -> np.ndarray:
    """(B, B): ``U[a, b]`` = #(positive of run a > negative of run b) + ½ #ties (Mann-Whitney, per pair of runs)."""
    negs = [np.sort(np.asarray(n, dtype=float)) for n in neg_scores]
    U = np.zeros((len(pos_scores), len(negs)))
    for a, p in enumerate(pos_scores):
        p = np.asarray(p, dtype=float)
        for b, n in enumerate(negs):
            U[a, b] = 0.5 * (np.searchsorted(n, p, "left").sum() + np.searchsorted(n, p, "right").sum())
    return U


def weighted_auc(U, n_pos, n_neg, weights) -> np.ndarray:
    """Pooled AUC of runs taken ``weights`` times (K, B): ``wᵀUw / ((w·P)(w·N))``; NaN where a class is empty."""
    w = np.atleast_2d(np.asarray(weights, dtype=float))
    num = np.einsum("ka,ab,kb->k", w, U, w)
    den = (w @ np.asarray(n_pos, dtype=float)) * (w @ np.asarray(n_neg, dtype=float))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan)


def bootstrap_counts(n_runs: int, n_boot: int = DEFAULT_BOOTSTRAP, seed: int = 0) -> np.ndarray:
    """(n_boot, n_runs) multiplicities of runs (seeds) resampled with replacement; a function of its arguments only."""
    if not (isinstance(n_boot, (int, np.integer)) and n_boot >= 1):
        raise ConfigError("roc.n_boot", n_boot, "must be an integer >= 1")
    rng = np.random.default_rng(seed)
    return rng.multinomial(n_runs, np.full(n_runs, 1.0 / n_runs), size=n_boot)


def percentile_interval(samples, level: float = DEFAULT_LEVEL) -> tuple[float, float]:
    """Percentile interval of bootstrap ``samples`` (NaN resamples, e.g. only diverged runs drawn, are left out)."""
    s = np.asarray(samples, dtype=float)
    s = s[np.isfinite(s)]
    if s.size == 0:
        return (np.nan, np.nan)
    lo, hi = np.quantile(s, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


# -- operating points ------------------------------------------------------------------------------------------------


def far_threshold(negatives, far: float) -> float:
    """The smallest Eq. 20 threshold whose false-alarm rate ``mean(negatives > th)`` is at most ``far``.

    With ``n`` negatives and ``m = floor(far · n)``: ``th`` is the (m+1)-th largest negative, so at most ``m``
    negatives exceed it (FAR <= far) and, without ties, exactly ``m`` (FAR > far − 1/n).
    """
    if not (isinstance(far, (int, float, np.floating)) and np.isfinite(far) and 0 <= far < 1):
        raise ConfigError("roc.far", far, "a false-alarm rate must be a number in [0, 1)")
    neg = np.sort(np.asarray(negatives, dtype=float).ravel())[::-1]
    if neg.size == 0:
        raise ConfigError("roc.negatives", "[]", "needs at least one healthy sample after the start-up window")
    m = int(np.floor(far * neg.size + 1e-9))  # 1e-9: far · n that should be an integer but rounds below it
    return float(max(neg[m], _SMALLEST_THRESHOLD))


@dataclass(frozen=True)
class OperatingPoint:
    """The decision at thresholds ``(Th1, Th2)`` on the finite runs; per-run arrays are NaN for diverged runs.

    ``far``/``tpr`` (2,): share of negative/positive samples flagged, pooled over runs. ``delay``, ``detected``,
    ``isolated`` (B, E) per run and fault event (``delay`` NaN when missed), as in ``event_metrics``.
    """

    label: str
    far_target: float  # NaN for given thresholds (paper, calibrated)
    thresholds: tuple[float, float]
    far: np.ndarray
    tpr: np.ndarray
    delay: np.ndarray = field(repr=False)
    detected: np.ndarray = field(repr=False)
    isolated: np.ndarray = field(repr=False)

    def delay_or_inf(self) -> np.ndarray:
        """(B, E): the delay with a missed event as +inf (never detected), NaN for a diverged run."""
        return np.where(self.detected == 0, np.inf, self.delay)

    def mean_delay(self) -> np.ndarray:
        """(E,): mean delay over the finite runs that detected the event (NaN if none did)."""
        hit = self.detected == 1
        n = hit.sum(axis=0)
        return np.where(n > 0, np.where(hit, self.delay, 0.0).sum(axis=0) / np.maximum(n, 1), np.nan)

    def rate(self, which: str) -> np.ndarray:
        """(E,): share of the finite runs that detected (``"detected"``) or isolated (``"isolated"``) each event."""
        a = getattr(self, which)
        ok = np.isfinite(a)
        return np.where(ok.any(axis=0), np.nansum(a, axis=0) / np.maximum(ok.sum(axis=0), 1), np.nan)


def operating_point(t, rho_hat, rho_true, thresholds, events, *, label: str = "", far_target: float = np.nan,
                    startup: float = DEFAULT_STARTUP, settle: float = DEFAULT_SETTLE) -> OperatingPoint:
    """Eq. 20 flags at ``thresholds`` judged on the finite runs (``threshold_flags``, ``event_metrics``)."""
    rho_hat = np.asarray(rho_hat, dtype=float)
    ok = finite_runs(rho_hat)
    neg, pos = sample_masks(t, rho_true, startup=startup, settle=settle)
    B, E = rho_hat.shape[0], len(events)
    delay, detected, isolated = (np.full((B, E), np.nan) for _ in range(3))
    far, tpr = np.full(2, np.nan), np.full(2, np.nan)
    if ok.any():
        # an infinite threshold (a filter that could not be calibrated, D12) never flags: the largest float stands in;
        # so does a NaN one (no threshold could be found), whose FAR and TPR are then NaN
        flags = threshold_flags(rho_hat[ok], [v if np.isfinite(v) else np.finfo(float).max for v in thresholds])
        for i in range(2):
            known = not np.isnan(thresholds[i])
            far[i] = flags[:, neg[:, i], i].mean() if neg[:, i].any() and known else np.nan
            tpr[i] = flags[:, pos[:, i], i].mean() if pos[:, i].any() and known else np.nan
        if E:
            ev = event_metrics(t, flags, rho_hat[ok], rho_true, events, startup=startup, settle=settle)
            delay[ok], detected[ok], isolated[ok] = ev["delay"], ev["detected"], ev["isolated"]
    return OperatingPoint(label, float(far_target), tuple(float(v) for v in thresholds), far, tpr, delay, detected, isolated)


# -- the result -------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ROCResult:
    """Threshold-free diagnosis of one estimator over B runs; per actuator index 0, 1 (actuators 1, 2).

    ``fpr``/``tpr``/``thresholds``: scikit-learn's ``roc_curve`` per actuator (``y_score >= threshold`` counts
    as flagged there). ``auc`` (2,), ``auc_ci`` (2, 2) [[low, high] per actuator], ``auc_boot`` (n_boot, 2),
    ``boot_counts`` (n_boot, B) the resampled multiplicities. ``points``: operating points (FAR targets,
    then the given thresholds). ``finite`` (B,) bool; ``diverged`` the number of excluded runs.
    """

    name: str
    fpr: tuple[np.ndarray, np.ndarray] = field(repr=False)
    tpr: tuple[np.ndarray, np.ndarray] = field(repr=False)
    thresholds: tuple[np.ndarray, np.ndarray] = field(repr=False)
    auc: np.ndarray
    auc_ci: np.ndarray
    auc_boot: np.ndarray = field(repr=False)
    boot_counts: np.ndarray = field(repr=False)
    level: float
    n_negatives: np.ndarray
    n_positives: np.ndarray
    points: tuple[OperatingPoint, ...]
    finite: np.ndarray
    diverged: int

    @property
    def runs(self) -> int:
        return int(self.finite.size)

    def point(self, label: str) -> OperatingPoint:
        for p in self.points:
            if p.label == label:
                return p
        raise ConfigError("roc.point", label, f"one of {[p.label for p in self.points]}")


def far_label(far: float) -> str:
    return f"FAR {100 * far:g} %"


def fdd_roc(t, rho_hat, rho_true, events=(), *, name: str = "", far_targets=DEFAULT_FAR_TARGETS, fixed=None,
            n_boot: int = DEFAULT_BOOTSTRAP, seed: int = 0, level: float = DEFAULT_LEVEL,
            startup: float = DEFAULT_STARTUP, settle: float = DEFAULT_SETTLE) -> ROCResult:
    """ROC, AUC with a bootstrap CI over seeds, and operating points of one estimator (module docstring).

    ``t`` (N,), ``rho_hat`` (B, N, 2) the estimator's ρ̂ over B runs (seeds), ``rho_true`` (N, 2), ``events``
    the fault events (``fdd_metrics.FaultEvent``) judged at each operating point; ``far_targets`` the FARs
    whose thresholds are looked for (per actuator, on the pooled negatives); ``fixed`` ``{label: (Th1, Th2)}``
    thresholds to place on the curve (the paper's, the calibrated ones).
    """
    t = np.asarray(t, dtype=float)
    rho_hat = np.asarray(rho_hat, dtype=float)
    rho_true = np.asarray(rho_true, dtype=float)
    if rho_hat.ndim != 3 or rho_hat.shape[1:] != (t.size, 2) or rho_true.shape != (t.size, 2):
        raise ConfigError("roc.rho_hat", f"shape {rho_hat.shape}", f"(B, {t.size}, 2) with rho_true ({t.size}, 2)")
    if not (isinstance(level, (int, float, np.floating)) and 0 < level < 1):
        raise ConfigError("roc.level", level, "a confidence level in (0, 1)")
    ok = finite_runs(rho_hat)
    neg, pos = sample_masks(t, rho_true, startup=startup, settle=settle)
    B = rho_hat.shape[0]
    drawn = bootstrap_counts(max(int(ok.sum()), 1), n_boot, seed)
    counts = np.zeros((drawn.shape[0], B), dtype=int)
    if ok.any():  # the finite runs are resampled; a diverged run's multiplicity stays 0
        counts[:, ok] = drawn
    score = np.abs(rho_hat)
    fprs, tprs, ths, auc, boot = [], [], [], np.full(2, np.nan), np.full((counts.shape[0], 2), np.nan)
    n_neg, n_pos = neg.sum(axis=0) * ok.sum(), pos.sum(axis=0) * ok.sum()
    for i in range(2):
        if not (ok.any() and neg[:, i].any() and pos[:, i].any()):
            fprs.append(np.array([np.nan])), tprs.append(np.array([np.nan])), ths.append(np.array([np.nan]))
            continue
        negs, poss = score[ok][:, neg[:, i], i], score[ok][:, pos[:, i], i]
        y = np.r_[np.zeros(negs.size), np.ones(poss.size)]
        s = np.r_[negs.ravel(), poss.ravel()]
        f, tp, th = roc_curve(y, s)
        fprs.append(f), tprs.append(tp), ths.append(th)
        auc[i] = roc_auc_score(y, s)
        U = np.zeros((B, B))
        U[np.ix_(ok, ok)] = pair_counts(negs, poss)
        boot[:, i] = weighted_auc(U, pos[:, i].sum() * ok, neg[:, i].sum() * ok, counts)
    ci = np.array([percentile_interval(boot[:, i], level) for i in range(2)])

    points = []
    for far in far_targets:
        th = []
        for i in range(2):
            negs = score[ok][:, neg[:, i], i]
            th.append(far_threshold(negs, far) if negs.size else np.nan)  # NaN: no finite run or no healthy sample
        points.append(operating_point(t, rho_hat, rho_true, th, events, label=far_label(far), far_target=far,
                                      startup=startup, settle=settle))
    for label, th in (fixed or {}).items():
        points.append(operating_point(t, rho_hat, rho_true, th, events, label=label, startup=startup, settle=settle))
    return ROCResult(name, tuple(fprs), tuple(tprs), tuple(ths), auc, ci, boot, counts, float(level), n_neg, n_pos,
                     tuple(points), ok, int((~ok).sum()))


def auc_difference(a: ROCResult, b: ROCResult) -> tuple[np.ndarray, np.ndarray]:
    """``(a.auc − b.auc, [[low, high] per actuator])``: paired bootstrap (same resampled seeds) of the AUC difference.

    Paired only over the same finite runs: when the two diverged in different runs the interval is NaN.
    """
    if a.boot_counts.shape == b.boot_counts.shape and not np.array_equal(a.finite, b.finite):
        return a.auc - b.auc, np.full((2, 2), np.nan)
    if a.boot_counts.shape != b.boot_counts.shape or not np.array_equal(a.boot_counts, b.boot_counts):
        raise ConfigError("roc.auc_difference", f"{a.name} vs {b.name}", "results bootstrapped on the same runs and seed")
    d = a.auc_boot - b.auc_boot
    return a.auc - b.auc, np.array([percentile_interval(d[:, i], a.level) for i in range(2)])


# -- figure -------------------------------------------------------------------------------------------------------------


def roc_figure(results, *, title: str = ""):
    """ROC curves, one panel per actuator, each estimator's operating points marked: a captioned 800 px
    matplotlib Figure (fdd_ftc.figures conventions). ``results``: ROC results, or ``{name: result}``."""
    from matplotlib.lines import Line2D

    from ..figures.canvas import figure_style, new_figure

    results = list(results.values()) if isinstance(results, dict) else list(results)
    caption = title or ("Fault diagnosis without a chosen threshold: ROC of the Eq. 20 residual |ρ̂i| per actuator "
                        "(healthy samples after the start-up = negatives, faulty samples = positives); markers (legend "
                        "above): the paper's and the calibrated thresholds, and the thresholds at 1 % / 5 % false-alarm "
                        "rate.")
    with figure_style():
        fig = new_figure(400, caption=caption)
        axes = fig.subplots(1, 2, sharey=True)
        kinds = _draw_roc(axes, results)
        fig.legend(handles=[Line2D([], [], ls="none", marker=m, color="0.3", mfc="0.3" if filled else "none", ms=6,
                                   label=lab) for lab, (m, filled) in kinds.items()],
                   loc="outside upper center", ncol=len(kinds), fontsize=7)
    return fig


GIVEN_MARKERS = {"paper": "s", "calibrated": "D"}  # a given threshold: filled
TARGET_MARKERS = ("o", "^", "v", "P", "X")  # a FAR target (and any other point), open, in order of appearance


def _point_kinds(results) -> dict[str, tuple[str, bool]]:
    """``{label: (marker, filled)}`` of every operating point, in order of appearance: the figure legend's entries."""
    kinds: dict[str, tuple[str, bool]] = {}
    for r in results:
        for p in r.points:
            if p.label not in kinds:
                given = next((m for key, m in GIVEN_MARKERS.items() if key in p.label), None)
                open_used = sum(not filled for _, filled in kinds.values())
                kinds[p.label] = (given, True) if given else (TARGET_MARKERS[open_used % len(TARGET_MARKERS)], False)
    return kinds


def _draw_roc(axes, results) -> dict[str, tuple[str, bool]]:
    """Curves, operating points and the curves' legend per panel; returns the points' kinds (the figure legend:
    markers named once above the panels, where labels beside the points overlapped)."""
    from ..style import label, mpl_color

    kinds = _point_kinds(results)
    for i, ax in enumerate(axes):
        for k, r in enumerate(results):
            color = mpl_color(r.name)
            ax.plot(r.fpr[i], r.tpr[i], color=color, label=f"{label(r.name)} (AUC {r.auc[i]:.3f})")  # A-AEKF, as every figure
            for p in r.points:
                m, filled = kinds[p.label]
                ax.plot(p.far[i], p.tpr[i], m, color=color, mfc=color if filled else "none", ms=6)
        chance = np.r_[0.0, np.geomspace(1e-4, 1.0, 200)]  # the diagonal, sampled: the FAR axis is not linear
        ax.plot(chance, chance, ":", color="0.6", lw=0.8, label="chance")
        ax.set_xscale("symlog", linthresh=1e-3)
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1.02)
        ax.set_xlabel("false-alarm rate (healthy samples flagged)")
        ax.set_title(f"actuator {i + 1}: |ρ̂{i + 1}| (Eq. 20)")
        ax.legend(fontsize=7, loc="lower right")
    axes[0].set_ylabel("true-positive rate (faulty samples flagged)")
    return kinds
