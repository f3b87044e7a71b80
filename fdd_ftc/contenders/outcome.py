"""Running a contender so that nothing it does stops the paper's methods (issue 16, item 4).

:func:`run_estimator` calls ``estimate`` and checks what comes back: an exception becomes the row text
``"error: <Type>: <message>"``, a wrong shape ``"error: returned shape ..., expected ..."``; non-finite samples
mark the run diverged from that sample on (the rows say ``"diverged at t = ..."`` as for the paper's filters).
"""

from __future__ import annotations

import time
import traceback
from dataclasses import dataclass

import numpy as np


def error_text(exc: BaseException) -> str:
    """``"error: ValueError: message"``, the first line of the message, at most 200 characters."""
    msg = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    text = f"error: {type(exc).__name__}" + (f": {msg}" if msg else "")
    return text if len(text) <= 200 else text[:197] + "..."


@dataclass(frozen=True, eq=False)
class EstimatorRun:
    """One estimator contender on one experiment's runs: ``x_hat`` (B, N, 4 or 6) with every sample from a run's
    divergence on NaN, ``diverged_at`` (B,) (inf: ran to the end), or ``error`` (then ``x_hat`` is None)."""

    name: str
    x_hat: np.ndarray | None
    diverged_at: np.ndarray | None
    error: str | None = None
    seconds: float = 0.0
    where: str = ""  # the traceback's last line of the contender's code, for the report
    n_state: int = 4  # [θ, θ̇]: 4 on the paper's arm, 2n on an n-joint arm (E8)

    @property
    def ok(self) -> bool:
        return self.error is None

    @property
    def states(self) -> np.ndarray:
        return self.x_hat[:, :, : self.n_state]

    @property
    def rho_hat(self) -> np.ndarray | None:
        k = self.n_state
        return self.x_hat[:, :, k:] if self.x_hat is not None and self.x_hat.shape[-1] == k + k // 2 else None

    @property
    def status(self) -> str:
        """The row text: the error, the divergence, or "ran"."""
        if self.error is not None:
            return self.error
        d = self.diverged_at
        gone = np.flatnonzero(np.isfinite(d))
        if gone.size:
            return f"diverged at t = {d[gone].min():.4g} s in {gone.size}/{d.size} runs"
        return "ran"


def run_estimator(contender, problem) -> EstimatorRun:
    """``contender.estimate(problem)``, checked (module docstring); never raises for the contender's faults."""
    B, N = problem.y.shape[:2]
    start = time.perf_counter()
    try:
        with np.errstate(all="ignore"):
            out = contender.estimate(problem)
        x = np.array(out, dtype=float)  # a copy: the contender keeps no handle on what is judged
    except Exception as exc:
        tb = traceback.extract_tb(exc.__traceback__)
        where = f"{tb[-1].filename}:{tb[-1].lineno}" if tb else ""
        return EstimatorRun(contender.name, None, None, error_text(exc), time.perf_counter() - start, where, problem.n_state)
    seconds = time.perf_counter() - start
    allowed = [(B, N, problem.n_state)] + ([(B, N, problem.n)] if problem.fault else [])
    if x.shape not in allowed:
        return EstimatorRun(contender.name, None, None, f"error: returned shape {x.shape}, expected "
                            + " or ".join(str(s) for s in allowed), seconds, n_state=problem.n_state)
    bad = ~np.isfinite(x).all(axis=2)  # (B, N)
    first = np.argmax(bad, axis=1)
    gone = bad.any(axis=1)
    diverged = np.where(gone, problem.t[first], np.inf)
    for b in np.flatnonzero(gone):
        x[b, first[b]:] = np.nan  # as the paper's filters: a diverged run is NaN from its first bad sample on
    return EstimatorRun(contender.name, x, diverged, None, seconds, n_state=problem.n_state)


class CheckedController:
    """A contender's controller block whose torque must have the arm's shape ``(B, n)``: a wrong shape is a
    ValueError naming both shapes (the contender's rows say it), not a broadcast deep inside the plant."""

    def __init__(self, block, n: int):
        self.block, self.n, self.batch = block, int(n), 0

    def reset(self, batch: int) -> None:
        self.batch = int(batch)
        self.block.reset(batch)

    def __call__(self, t, x, ref, rho_hat, flags):
        out = self.block(t, x, ref, rho_hat, flags)
        shape = np.shape(getattr(out, "u", None))
        if shape != (self.batch, self.n):
            raise ValueError(f"controller returned u of shape {shape}, expected {(self.batch, self.n)} ({self.n} joints)")
        return out
