"""The filters' cost against filterpy's bare EKF step (6 states, 2 measurements), same run.

Entry point (what a user calls): ``run_filter(name, u, y, Te=...)`` over a recorded sequence, with the
``FilterResult`` it returns, per run-step, for the EKF and the A-AEKF at batch 1 (2000 samples) and batch 1000
(200 samples), vs filterpy's bare step (its time per step; issue 15).

Component (one kernel call per step through the closed-loop block's ``step``):

- one A-AEKF step for one run (nonlinear Euler model + analytic Jacobian, Joseph update, Algorithm 2
  noise adaptation with the Eq. 15 positive-definiteness tests) vs filterpy's linear predict() + update();
- one A-AEKF step for a batch of 1000 runs, per run-step, vs the same peer.
Ratios (peer time / our time, higher is better) are stored in ``benchmark.extra_info`` by the harness.
"""

import numpy as np
import pytest
from harness import compare, filterpy_bare_step, peak_memory

from fdd_ftc.estimation import make_filter, run_filter

TE = 1e-3
ENTRY_SAMPLES = {1: 2000, 1000: 200}  # batch -> samples of the record (20 MB of outputs at batch 1000)
MEMORY_BATCH, MEMORY_SAMPLES = 200, 2001  # as simulate's memory case (bench_loop.py)


def _record(batch: int, samples: int):
    """Torques and noisy angle measurements of a slow swing (B, N, 2) each, seeded."""
    rng = np.random.default_rng(1)
    t = np.arange(samples)[None, :, None] * TE
    u = 5.0 * np.sin(2 * np.pi * t + rng.uniform(0, 1, (batch, 1, 2))) + 10.0
    y = 0.3 * np.sin(np.pi * t + rng.uniform(0, 1, (batch, 1, 2))) + 0.01 * rng.standard_normal((batch, samples, 2))
    return u, y


@pytest.mark.parametrize("batch", [1, 1000])
@pytest.mark.parametrize("name", ["ekf", "a_aekf"])
def test_run_filter_entry_point_per_run_step(benchmark, name, batch):
    samples = ENTRY_SAMPLES[batch]
    u, y = _record(batch, samples)
    settings = dict(Q0=1e-6, R0=1e-4)
    res = run_filter(name, u, y, Te=TE, **settings)
    assert np.isinf(res.diverged_at).all()  # a benchmark of a diverged filter would time the wrong work
    compare(benchmark, f"run_filter_{name}_batch{batch}", lambda: run_filter(name, u, y, Te=TE, **settings),
            filterpy_bare_step(), per=batch * (samples - 1))


def test_run_filter_peak_memory(benchmark):
    """Peak traced memory (tracemalloc) of one ``run_filter`` call, A-AEKF, per run-step: the packed outputs
    (``FilterResult``'s arrays are views of them, the guard flags two bools) are what it must hold."""
    u, y = _record(MEMORY_BATCH, MEMORY_SAMPLES)
    run_filter("a_aekf", u, y, Te=TE)  # compile outside the measurement, the split over threads included (D42)
    run_steps = MEMORY_BATCH * MEMORY_SAMPLES
    outputs = make_filter("a_aekf").width * 8 + 2  # bytes per run-step of the packed rows and the two guard flags
    peak, result = peak_memory(benchmark, "run_filter_peak_memory", lambda: run_filter("a_aekf", u, y, Te=TE),
                               run_steps, outputs_bytes_per_run_step=outputs)
    assert peak >= outputs * run_steps  # the returned arrays were allocated inside the measurement: it traced them
    assert result.x_hat.base is not None  # a view of the packed rows, not a copy


def _stepping_filter(batch: int, name: str = "a_aekf"):
    f = make_filter(name, Q0=1e-6, R0=1e-3)
    f.reset(batch)
    rng = np.random.default_rng(0)
    u = rng.normal(size=(batch, 2)) * 20.0
    y = rng.normal(size=(batch, 2)) * 0.03
    for _ in range(5):  # past Γ_1 = 1 and the first guarded updates
        f.step(u, y)
    return lambda: f.step(u, y)


# -- component benchmarks: one step of the block ---------------------------------------------------------


def test_a_aekf_step_one_run(benchmark):
    compare(benchmark, "a_aekf_step_batch1", _stepping_filter(1), filterpy_bare_step())


def test_a_aekf_step_batch_1000_per_run(benchmark):
    compare(benchmark, "a_aekf_step_batch1000", _stepping_filter(1000), filterpy_bare_step(), per=1000)


@pytest.mark.parametrize("name", ["ekf", "aekf"])
def test_fixed_noise_filters_one_run(benchmark, name):
    compare(benchmark, f"{name}_step_batch1", _stepping_filter(1, name), filterpy_bare_step())
