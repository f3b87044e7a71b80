"""Scale-out: E1 Monte Carlo seeds per second on a Dask ``local:2`` cluster vs serially in one process.

The work is :func:`fdd_ftc.montecarlo_e1.e1_monte_carlo` (E1's closed loop and both filters, per-seed
Table 5 RMSE, streamed error band). Serially all seeds are one chunk (one vectorised batch); on ``local:2``
they are cut into one chunk per worker. The cluster is started once, outside the timing (its start-up, a few
seconds, is not part of a sweep's cost). ``benchmark.extra_info``: seeds per second of both and the ratio
``local:2 / serial`` (the speed-up; at most 2 on 2 cores). Short mode (``make test``, which passes
``--benchmark-max-time`` below 1 s): 64 seeds of 1 s and 2 rounds; otherwise 512 seeds of 2 s and 3 rounds.
Timings on a shared machine are noisy (the 1-minute load average is stored with them). In short mode the
batch is too small for two chunks to beat one (the closed loop's per-step cost hardly grows with the batch),
so its ratio is below 1 and measures the backend's overhead; the floor in ``floors.toml`` only catches a gross
regression of it (e.g. a cluster started per map).
"""

import os

import pytest
from harness import compare

from fdd_ftc.montecarlo_e1 import e1_monte_carlo
from fdd_ftc.parallel import _local_cluster, scheduler, sigint_shielded


@pytest.fixture(scope="module")
def local2():
    distributed = pytest.importorskip("distributed")
    with sigint_shielded():
        cluster = _local_cluster(distributed, 2)
    try:
        yield cluster.scheduler_address
    finally:
        cluster.close()


def test_seeds_per_second_local2_vs_serial(benchmark, request, local2):
    short = float(request.config.getoption("benchmark_max_time")) < 1.0
    # long mode: 384 seeds stay one chunk in serial at a 2 s horizon (416 fit the default budget) and split in two on local:2
    n, horizon, rounds = (64, 1.0, 2) if short else (384, 2.0, 3)
    seeds = list(range(n))

    def serial():  # the peer on the local backend even when compare() calls it inside the local:2 block below
        with scheduler(None):
            return e1_monte_carlo(seeds, horizon=horizon)

    with scheduler(local2):
        def on_local2():
            return e1_monte_carlo(seeds, horizon=horizon)

        assert on_local2().chunks == 2
        ratio = compare(benchmark, "scale_e1_seeds_local2_vs_serial", on_local2, serial, rounds=rounds)
    assert serial().chunks == 1
    ours_s = benchmark.extra_info["ours_us"] * 1e-6
    peer_s = benchmark.extra_info["peer_us"] * 1e-6
    benchmark.extra_info.update({"seeds": n, "horizon_s": horizon, "seeds_per_s_local2": n / ours_s,
                                 "seeds_per_s_serial": n / peer_s, "speedup": ratio,
                                 "load_average_1min": os.getloadavg()[0], "cores": os.cpu_count()})
