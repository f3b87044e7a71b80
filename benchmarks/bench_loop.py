"""The closed loop of E5's active FTC scheme, per run-step, vs filterpy's bare EKF step (the peer).

Entry point (what a user calls): ``test_simulate_closed_loop`` times whole ``simulate(...)`` calls returning
their SimResult (default outputs) at batch 1, 100 and 1000: encoder sensor (D4), A-AEKF predict/update with
the previous applied torque (Algorithm 2 on the augmented model, Eqs. 16-19), decision (Eq. 20),
reconfigured NTSC-FTC on the estimate (Eq. 29, Fig. 1), saturation (D5), RK4 plant (D3), process noise (D4)
— and everything `simulate` adds: reference sampling, noise streams, result storage, divergence checks.
The per-run-step time is a call's time over runs x samples. ``test_simulate_peak_memory`` records the peak
traced memory (tracemalloc) of one ``simulate`` call per run-step (default outputs, batch 200 x 2 s) and
checks it against ``bytes_max`` in ``targets.toml``.

Component (not an entry point): ``test_closed_loop_step`` times the same blocks hand-assembled into one
sample step, without `simulate`'s storage and bookkeeping; the gap between the two is `simulate`'s own cost.

The peer is filterpy's ``ExtendedKalmanFilter`` with 6 states and 2 measurements doing a bare linear
``predict()`` + ``update()``, timed in the same run (harness.compare); ``benchmark.extra_info`` holds ours
and the peer's time per run-step and the ratio peer / ours.
"""

import numpy as np
import pytest
from harness import compare, filterpy_bare_step, peak_memory

from fdd_ftc.control.ftc import make_controller
from fdd_ftc.estimation.decision import ThresholdDecision
from fdd_ftc.experiments.e5_active_ftc import build_filter, scenario
from fdd_ftc.loop import covariance_factor, simulate
from fdd_ftc.paper_scenarios import E3_FAULTS

SAMPLES = 512  # one simulate call: a horizon of 0.511 s at Te = 1 ms (two noise chunks)
MEMORY_BATCH, MEMORY_SAMPLES = 200, 2001  # issue 15's memory case, 2 s instead of 20 s (the bound is per run-step)
WARMUP_STEPS = 5  # component step: past the filter's first (update-free) call


def closed_loop(batch: int, samples: int = SAMPLES):
    """``(call, run_steps)``: a call running E5's closed loop (estimate feedback) for ``batch`` runs via `simulate`."""
    sc = scenario((samples - 1) * 1e-3, E3_FAULTS, range(batch))
    blocks = dict(estimator=build_filter(sc), decision=ThresholdDecision(), feedback="estimate")
    controller = make_controller("ntsc_ftc", sc.arm)

    def run():
        return simulate(sc, controller, **blocks)

    return run, batch * (sc.n_steps + 1)


@pytest.mark.parametrize("batch", [1, 100, 1000])
def test_simulate_closed_loop(benchmark, batch):
    run, run_steps = closed_loop(batch)
    first = run()  # compiled, and healthy, before it is timed
    assert first.x.shape == (batch, SAMPLES, 4) and not first.diverged.any()
    ratio = compare(benchmark, f"simulate_closed_loop_batch{batch}", run, filterpy_bare_step(), per=run_steps)
    benchmark.extra_info["batch"] = batch
    assert np.isfinite(ratio)


def test_simulate_peak_memory(benchmark):
    run, run_steps = closed_loop(MEMORY_BATCH, samples=MEMORY_SAMPLES)
    run()  # compile outside the measurement
    peak, result = peak_memory(benchmark, "simulate_closed_loop_peak_memory", run, run_steps)
    stored = sum(a.nbytes for a in (result.x, result.y, result.u_applied, result.x_hat, result.rho_hat, result.flags,
                                    *result.extras.values()))
    benchmark.extra_info["stored_bytes_per_run_step"] = stored / run_steps
    assert peak >= stored  # the returned arrays were allocated inside the measurement: it traced them


def closed_loop_step(batch: int):
    """Component: a closure advancing ``batch`` E5 runs by one sample per call, the blocks wired by hand."""
    sc = scenario(20.0, E3_FAULTS, range(batch))
    plant = sc.plant()
    filt = build_filter(sc)
    decision = ThresholdDecision()
    controller = make_controller("ntsc_ftc", sc.arm)
    filt.reset(batch)
    controller.reset(batch)
    LQ = covariance_factor(np.array(sc.noise.segments[0].Q))
    LR = covariance_factor(np.array(sc.noise.segments[0].R))
    rng = np.random.default_rng(0)
    Te = sc.Te
    state = {"x": np.tile(np.array(sc.x0), (batch, 1)), "u": np.zeros((batch, 2)), "k": 0}

    def step():
        k = state["k"]
        t = k * Te
        x = state["x"]
        z = rng.standard_normal((batch, 4))
        y = x[:, :2] + z[:, 2:] @ LR.T  # sensor (D4)
        est = filt(state["u"], y)  # A-AEKF
        flags = decision(est.rho_hat)  # Eq. 20
        out = controller(t, est.x_hat, sc.reference.sample(t), est.rho_hat, flags)  # Eq. 29
        state["u"] = plant.saturate(out.u)
        nxt = plant.step(x, out.u, t, Te, sc.rho(t))  # RK4 (D3), saturation inside (D5)
        nxt[:, 2:] += z[:, :2] @ LQ.T  # process noise (D4)
        state["x"], state["k"] = nxt, k + 1

    for _ in range(WARMUP_STEPS):
        step()
    return step


@pytest.mark.parametrize("batch", [1, 1000])
def test_closed_loop_step(benchmark, batch):
    step = closed_loop_step(batch)
    ratio = compare(benchmark, f"closed_loop_step_batch{batch}", step, filterpy_bare_step(), per=batch)
    benchmark.extra_info["batch"] = batch
    assert np.isfinite(ratio)
