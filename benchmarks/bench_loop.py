"""`simulate` itself, the entry point a user calls, per run-step, vs filterpy's bare EKF step (the peer).

The closed loop is E5's active FTC scheme with estimate feedback: encoder sensor (D4), A-AEKF predict/update
with the previous applied torque (Algorithm 2 on the augmented model, Eqs. 16-19), decision (Eq. 20),
reconfigured NTSC-FTC on the estimate (Eq. 29, Fig. 1), saturation (D5), RK4 plant (D3), process noise
(D4) — and everything `simulate` adds: reference sampling, noise streams, result storage, divergence
checks. Each timed call is a whole ``simulate(...)`` returning its SimResult (default outputs), at batch
1, 100 and 1000; the per-run-step time is the call's time over runs x samples. The peer is filterpy's
``ExtendedKalmanFilter`` with 6 states and 2 measurements doing a bare linear ``predict()`` + ``update()``,
timed in the same run (harness.compare); ``benchmark.extra_info`` holds ours and the peer's time and the
ratio peer / ours.

``test_simulate_peak_memory`` records the peak traced memory of one ``simulate`` call per run-step
(tracemalloc, default outputs, batch 200 x 2 s) and checks it against ``bytes_max`` in ``targets.toml``.
"""

import tomllib
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from harness import compare, filterpy_bare_step

from fdd_ftc.control.ftc import make_controller
from fdd_ftc.estimation.decision import ThresholdDecision
from fdd_ftc.experiments.e5_active_ftc import build_filter, scenario
from fdd_ftc.loop import simulate
from fdd_ftc.paper_scenarios import E3_FAULTS

SAMPLES = 512  # two noise chunks; a horizon of 0.511 s at Te = 1 ms
TARGETS = tomllib.loads(Path(__file__).with_name("targets.toml").read_text())


def closed_loop(batch: int, samples: int = SAMPLES):
    """A call running E5's closed loop (NTSC-FTC + A-AEKF + decision, estimate feedback) for ``batch`` runs."""
    sc = scenario((samples - 1) * 1e-3, E3_FAULTS, range(batch))
    blocks = dict(estimator=build_filter(sc), decision=ThresholdDecision(), feedback="estimate")
    controller = make_controller("ntsc_ftc", sc.arm)

    def run():
        return simulate(sc, controller, **blocks)

    return run, batch * (sc.n_steps + 1)


@pytest.mark.parametrize("batch", [1, 100, 1000])
def test_simulate_closed_loop(benchmark, batch):
    run, run_steps = closed_loop(batch)
    assert not run().diverged.any()  # compiled and healthy before it is timed
    ratio = compare(benchmark, f"simulate_closed_loop_batch{batch}", run, filterpy_bare_step(), per=run_steps)
    benchmark.extra_info["batch"] = batch
    assert np.isfinite(ratio)


def test_simulate_peak_memory(benchmark):
    run, run_steps = closed_loop(200, samples=2001)
    run()

    def measured():
        tracemalloc.start()
        try:
            run()
            return tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()

    peak = benchmark.pedantic(measured, rounds=1, iterations=1)
    per = peak / run_steps
    key = "simulate_closed_loop_peak_memory"
    benchmark.extra_info.update({"key": key, "bytes_per_run_step": per, "bytes_max": TARGETS[key]["bytes_max"]})
    assert per <= TARGETS[key]["bytes_max"], f"{per:.0f} bytes per run-step"
