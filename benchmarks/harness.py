"""Benchmark harness: every result is a ratio against a peer timed in the same run.

``compare(benchmark, key, ours, peer, per=...)`` times ``ours`` with pytest-benchmark and ``peer`` with the
same best-of-rounds rule, stores both and the ratio ``peer / ours`` (higher is better) in
``benchmark.extra_info``, and fails when the ratio falls below the floor committed in
``benchmarks/floors.toml`` for ``key``. Floors are set with margin for this machine's noise.
"""

from __future__ import annotations

import time
import tomllib
import tracemalloc
from pathlib import Path

import numpy as np

FLOORS_FILE = Path(__file__).with_name("floors.toml")
TARGETS = tomllib.loads(Path(__file__).with_name("targets.toml").read_text())


def floors() -> dict[str, float]:
    if not FLOORS_FILE.exists():
        return {}
    return {k: float(v) for k, v in tomllib.loads(FLOORS_FILE.read_text()).get("floors", {}).items()}


def best_time(fn, *, rounds: int = 7, min_round_time: float = 0.02) -> float:
    """Seconds per call: the fastest of ``rounds`` rounds, each long enough to beat timer resolution."""
    fn()  # warm-up
    n = 1
    while True:
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        dt = time.perf_counter() - t0
        if dt >= min_round_time:
            break
        n *= 2
    best = dt / n
    for _ in range(rounds - 1):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def compare(benchmark, key: str, ours, peer, *, per: float = 1.0, peer_per: float = 1.0, rounds: int = 7,
            between=None) -> float:
    """Time ``ours`` (via pytest-benchmark) and ``peer``; record and check ``(peer / peer_per) / (ours / per)``.

    ``per`` and ``peer_per`` are the units of work one call does (e.g. 1000 run-steps for a batch of 1000,
    or the number of objective evaluations of an optimiser run), so both times are per unit. ``between``, if
    given, is called after ``ours`` is timed and before ``peer`` (e.g. to swap the cluster each one runs on).
    """
    benchmark.pedantic(ours, rounds=rounds, iterations=1, warmup_rounds=1)
    if between is not None:
        between()
    ours_s = float(benchmark.stats.stats.min) / per
    peer_s = best_time(peer, rounds=rounds) / peer_per
    ratio = peer_s / ours_s
    floor = floors().get(key)
    benchmark.extra_info.update(
        {"key": key, "ours_us": ours_s * 1e6, "peer_us": peer_s * 1e6, "ratio": ratio, "floor": floor}
    )
    if floor is not None:
        assert ratio >= floor, f"{key}: ratio {ratio:.3g} (ours {ours_s*1e6:.3g} µs, peer {peer_s*1e6:.3g} µs) below floor {floor}"
    return ratio


def filterpy_bare_step(dim_x: int = 6, dim_z: int = 2):
    """The peer: filterpy's ExtendedKalmanFilter, ``dim_x`` states (default 6, the 2-DoF A-AEKF's), ``dim_z``
    measurements (2), bare linear predict()+update()."""
    from filterpy.kalman import ExtendedKalmanFilter

    ekf = ExtendedKalmanFilter(dim_x=dim_x, dim_z=dim_z)
    ekf.F = np.eye(dim_x) + 1e-3 * np.eye(dim_x, k=dim_z)
    ekf.Q = 1e-6 * np.eye(dim_x)
    ekf.R = 1e-3 * np.eye(dim_z)
    H = np.hstack([np.eye(dim_z), np.zeros((dim_z, dim_x - dim_z))])
    z = np.linspace(0.1, -0.2, dim_z)
    jac = lambda x: H
    hx = lambda x: H @ x

    def step():
        ekf.predict()
        ekf.update(z, HJacobian=jac, Hx=hx)

    return step


def peak_memory(benchmark, key: str, call, run_steps: int, **extra):
    """``(peak, result)`` of one ``call()`` traced by tracemalloc (compile before: the compiler's allocations
    would be traced too). Records the peak per run-step (and ``extra``) in ``benchmark.extra_info`` and fails
    above ``bytes_max`` of ``targets.toml`` for ``key``."""
    def measured():
        tracemalloc.start()
        try:
            result = call()
            return tracemalloc.get_traced_memory()[1], result
        finally:
            tracemalloc.stop()

    peak, result = benchmark.pedantic(measured, rounds=1, iterations=1)
    per, bound = peak / run_steps, TARGETS[key]["bytes_max"]
    benchmark.extra_info.update({"key": key, "bytes_per_run_step": per, "bytes_max": bound, **extra})
    assert per <= bound, f"{per:.0f} bytes per run-step"
    return peak, result
