"""Bounded memory (issue 14): E1's peak memory with 10,000 seeds against 1,000, each in a fresh process.

The work is E1's own Monte Carlo (``experiments.e1_ekf_constant_noise.monte_carlo``, what ``reproduce e1`` runs:
chunks of seeds through the closed loop and both filters, per-seed Table 5 RMSE, divergence times and noise
estimates, the streamed ±RMS bands, seed 0 kept whole), on one process (the local backend, ``--jobs 1``). E1 has
no horizon option on the command line, so the benchmark builds E1's scenario (``e1.scenario``) with a short
horizon: 2 s (2,001 samples; the default budget of 512 MiB then holds chunks of 416 seeds). Short mode
(``make test``, ``--benchmark-max-time`` below 1 s): 192 against 960 seeds of 1 s with a budget of 64 MiB (chunks
of 96 seeds), so both sizes run several chunks in a few seconds.

Measured: the peak resident set (``VmHWM`` of ``/proc/self/status``: what the machine had to give, numpy's and
numba's memory included) of a child process that imports the package and runs the Monte Carlo, and its resident
set after the imports. Asserted: the peak at the larger seed count is at most 2 GiB (the issue's target) and
exceeds the smaller one's by at most 10 % (independent of the number of seeds beyond the chunk: what grows is
only the per-seed numbers, 336 bytes a seed, 3.4 MB at 10,000 seeds).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

KEY = "e1_monte_carlo_peak_memory"
TARGET = tomllib.loads(Path(__file__).with_name("targets.toml").read_text())[KEY]
PEAK_MAX = TARGET["peak_max"]  # bytes: issue 14's target for 10,000 seeds, 2 GiB
GROWTH_MAX = TARGET["growth_max"]  # the larger run's peak at most 10 % above the smaller one's

PROBE = r"""
import json, sys, time
def rss(field):
    for line in open("/proc/self/status"):
        if line.startswith(field + ":"):
            return int(line.split()[1]) * 1024
from fdd_ftc.experiments import RunContext
from fdd_ftc.experiments import e1_ekf_constant_noise as e1
from fdd_ftc.parallel import scheduler
n, horizon, budget = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
ctx = RunContext(profile="quick", contenders=())
imported = rss("VmRSS")
t0 = time.perf_counter()
with scheduler(None):
    mc = e1.monte_carlo(ctx, e1.scenario(horizon, range(n)), {"Q0": e1.ASSUMED, "R0": e1.ASSUMED}, keep=1, budget=budget)
assert mc.rmse["whole horizon"]["a_ekf"].shape == (n, 4)
print(json.dumps({"seeds": n, "chunks": mc.chunks, "chunk_size": mc.chunk_size, "seconds": time.perf_counter() - t0,
                  "imported_rss": imported, "peak_rss": rss("VmHWM")}))
"""


def probe(n: int, horizon: float, budget: float) -> dict:
    """Run E1's Monte Carlo on ``n`` seeds in a fresh process; its peak RSS and what it did."""
    out = subprocess.run([sys.executable, "-c", PROBE, str(n), str(horizon), str(budget)], capture_output=True, text=True,
                         check=False)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(not os.path.exists("/proc/self/status"), reason="reads the peak RSS from /proc (Linux)")
def test_e1_peak_memory_does_not_grow_with_seeds(benchmark, request):
    short = float(request.config.getoption("benchmark_max_time")) < 1.0
    (small, large), horizon, budget = ((192, 960), 1.0, 64 * 2**20) if short else ((1000, 10000), 2.0, 512 * 2**20)
    few = probe(small, horizon, budget)
    many = benchmark.pedantic(probe, args=(large, horizon, budget), rounds=1, iterations=1)
    assert few["chunk_size"] == many["chunk_size"] and many["chunks"] > few["chunks"] > 1
    growth = many["peak_rss"] / few["peak_rss"] - 1.0
    benchmark.extra_info.update({
        "key": KEY, "peak_rss_bytes": many["peak_rss"], "peak_rss_bytes_few": few["peak_rss"], "growth": growth,
        "seeds": large, "seeds_few": small, "horizon_s": horizon, "budget_bytes": budget, "chunk_size": many["chunk_size"],
        "chunks": many["chunks"], "imported_rss_bytes": many["imported_rss"], "seconds": many["seconds"],
        "seconds_few": few["seconds"], "peak_max": PEAK_MAX, "growth_max": GROWTH_MAX,
        "load_average_1min": os.getloadavg()[0], "cores": os.cpu_count()})
    assert many["peak_rss"] <= PEAK_MAX, f"{many['peak_rss'] / 2**20:.0f} MiB for {large} seeds"
    assert growth <= GROWTH_MAX, (f"peak {few['peak_rss'] / 2**20:.0f} MiB at {small} seeds, "
                                  f"{many['peak_rss'] / 2**20:.0f} MiB at {large}")
