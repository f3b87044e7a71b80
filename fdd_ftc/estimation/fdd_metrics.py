"""Fault detection and diagnosis metrics: pure, batched functions of arrays (E3, E5).

A fault *event* is one actuator's loss of effectiveness over ``[onset, end)`` (``end = None``: until the
end of the run). For each event and each run:

- ``detected``: the actuator's flag rises at some sample in ``[onset, end)``;
- ``delay``: time from the onset to that first flag (NaN when missed); ``missed = not detected``;
- ``isolated``: detected, and at the detection instant no *healthy* actuator is flagged (correct location);
- ``false_alarm_before``: time the actuator's flag is up in ``[startup, onset)`` while it is healthy;
- ``size_error``: mean ``ρ̂ − ρ`` on the event's steady window ``[onset + settle, end)`` (the fault size).

Plus per actuator over the whole run: ``false_alarm_time`` (flag up while healthy, after ``startup`` and
outside ``settle`` after any change of the true ρ) and the ρ̂ RMSE on steady windows (``rho_rmse_steady``).
``t`` is (N,), flags and ρ̂ are (B, N, 2), the true ρ is (N, 2). Times are in seconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DEFAULT_STARTUP = 2.0  # s, the filter's start-up transient (D12)
DEFAULT_SETTLE = 1.0  # s after each change of the true ρ excluded from "steady" windows


@dataclass(frozen=True)
class FaultEvent:
    actuator: int  # 1..n (1 or 2 on the paper's arm)
    onset: float
    end: float | None
    magnitude: float

    @property
    def label(self) -> str:
        end = "end" if self.end is None else f"{self.end:g} s"
        return f"ρ{self.actuator} = {self.magnitude:g} on [{self.onset:g} s, {end})"


def events_from_scenario(scenario) -> list[FaultEvent]:
    """Events of ``scenario.faults`` (``fdd_ftc.scenario.Fault``: step or interval; a ramp ends at its end)."""
    out = []
    for f in scenario.faults:
        end = f.end if f.kind == "interval" else None
        out.append(FaultEvent(int(f.actuator), float(f.start), None if end is None else float(end), float(f.magnitude)))
    return out


def _window(t: np.ndarray, start: float, end: float | None) -> np.ndarray:
    return (t >= start) & (t < (np.inf if end is None else end))


def steady_mask(t: np.ndarray, rho_true: np.ndarray, *, startup: float = DEFAULT_STARTUP, settle: float = DEFAULT_SETTLE):
    """(N, n) bool: after ``startup`` and at least ``settle`` after the last change of ρ_i (n actuators)."""
    t = np.asarray(t, dtype=float)
    rho_true = np.asarray(rho_true, dtype=float)
    n = rho_true.shape[-1]
    mask = np.repeat((t >= startup)[:, None], n, axis=1)
    for i in range(n):
        changes = t[1:][np.diff(rho_true[:, i]) != 0]
        for tc in changes:
            mask[(t >= tc) & (t < tc + settle), i] = False
    return mask


def healthy_mask(rho_true: np.ndarray) -> np.ndarray:
    return np.asarray(rho_true) == 0


def event_metrics(t, flags, rho_hat, rho_true, events, *, startup: float = DEFAULT_STARTUP, settle: float = DEFAULT_SETTLE):
    """Per-event metrics: a dict of arrays (B, n_events) (see the module docstring)."""
    t = np.asarray(t, dtype=float)
    flags = np.asarray(flags, dtype=bool)
    rho_hat = np.asarray(rho_hat, dtype=float)
    healthy = healthy_mask(rho_true)  # (N, n)
    dt = np.diff(t, append=t[-1] + (t[-1] - t[-2] if t.size > 1 else 1.0))
    B, E = flags.shape[0], len(events)
    out = {k: np.full((B, E), np.nan) for k in ("delay", "false_alarm_before", "size_error")}
    out["detected"] = np.zeros((B, E), dtype=bool)
    out["isolated"] = np.zeros((B, E), dtype=bool)
    for e, ev in enumerate(events):
        i = ev.actuator - 1
        win = _window(t, ev.onset, ev.end)
        idx = np.flatnonzero(win)
        f_i = flags[:, idx, i]  # (B, n_win)
        hit = f_i.any(axis=1)
        # no sample in the window (an onset after the run's end): nothing detected; k_det only has to index
        # (argmax of an empty window would raise)
        k_det = idx[np.where(hit, f_i.argmax(axis=1), 0)] if idx.size else np.zeros(B, dtype=int)
        out["detected"][:, e] = hit
        out["delay"][:, e] = np.where(hit, t[k_det] - ev.onset, np.nan)
        # isolation: at detection, no healthy actuator is flagged
        others_ok = np.ones(B, dtype=bool)
        for j in range(flags.shape[-1]):
            if j != i:
                others_ok &= ~(flags[np.arange(B), k_det, j] & healthy[k_det, j])
        out["isolated"][:, e] = hit & others_ok
        before = (t >= startup) & (t < ev.onset) & healthy[:, i]
        out["false_alarm_before"][:, e] = (flags[:, :, i] & before).astype(float) @ dt
        steady = _window(t, ev.onset + settle, ev.end)
        if steady.any():
            out["size_error"][:, e] = _time_mean(rho_hat[:, steady, i] - np.asarray(rho_true)[steady, i])
    return out


def _time_mean(x: np.ndarray) -> np.ndarray:
    """(B,): each run's mean over time of ``x`` (B, n), summed sample after sample whatever B (D39).

    ``x.mean(axis=1)`` would sum a batch of one pairwise but a larger batch (whose fancy-indexed rows come out
    strided) sample after sample, so a run's last bits depended on its batch, and E5's chunks of one seed differed
    from the one-batch numbers. The cumulative sum is sequential for every B: the ``mean`` of any batch of two or
    more runs, bit for bit (tests/test_fdd_metric_edges.py).
    """
    return np.cumsum(x, axis=1)[:, -1] / x.shape[1]


def false_alarm_time(t, flags, rho_true, *, startup: float = DEFAULT_STARTUP, settle: float = DEFAULT_SETTLE) -> np.ndarray:
    """(B, 2): seconds a healthy actuator is flagged, after ``startup`` and ``settle`` s after any change."""
    t = np.asarray(t, dtype=float)
    dt = np.diff(t, append=t[-1] + (t[-1] - t[-2] if t.size > 1 else 1.0))
    mask = steady_mask(t, rho_true, startup=startup, settle=settle) & healthy_mask(rho_true)  # (N, 2)
    flags = np.asarray(flags, dtype=bool)
    return np.einsum("bni,ni,n->bi", flags.astype(float), mask.astype(float), dt)


def rho_rmse_steady(t, rho_hat, rho_true, *, startup: float = DEFAULT_STARTUP, settle: float = DEFAULT_SETTLE) -> np.ndarray:
    """(B, 2): RMSE of ρ̂ − ρ over the steady windows (after start-up, ``settle`` s after each change)."""
    mask = steady_mask(t, rho_true, startup=startup, settle=settle)
    err = np.asarray(rho_hat, dtype=float) - np.asarray(rho_true, dtype=float)[None]
    sq = np.where(mask[None], err**2, 0.0)
    return np.sqrt(sq.sum(axis=1) / np.maximum(mask.sum(axis=0), 1))
