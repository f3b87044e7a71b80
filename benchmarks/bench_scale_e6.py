"""Scale-out: E6 (Table 3's optimiser runs) on a Dask ``local:2`` cluster vs ``local:1`` (issue 14).

The work is what ``fdd-ftc reproduce e6 --profile quick --scheduler local:N`` does once its cluster is up:
``run_experiment("e6")`` in this process, its (function, algorithm, run) tasks on the cluster's workers, then the
tables, claims, figure and recording written here (the part that does not parallelise). Each cluster is started
once, outside the timing, as for E1 in ``bench_scale.py``, and alone, as the command line has it
(:class:`OneClusterAtATime`): start-up (about 3 s for the cluster, plus this process's imports) is paid once per
invocation, not per map, and is the same for any number of workers; the command-line wall time with it is in the
note of issue 14. ``benchmark.extra_info``: both wall times and the ratio ``local:1 / local:2`` (the speed-up; at
most 2 on 2 cores). Full mode: the quick profile's 60 runs (4 functions x 5 algorithms x 3 runs), 3 rounds
(``make bench``, about 2 min). Skipped in short mode (``make test``): its four E6 runs took 40 s, and a gross
regression of the Dask backend (a cluster per map, tasks serialised) already fails ``bench_scale.py``'s floor there.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest
from harness import compare

from fdd_ftc.experiments.registry import RunContext
from fdd_ftc.experiments.runner import run_experiment
from fdd_ftc.parallel import _local_cluster, scheduler, sigint_shielded


class OneClusterAtATime:
    """``local:N`` clusters started one at a time, as ``--scheduler local:N`` has it. An idle second cluster (its
    worker and nanny processes, its scheduler in this process) takes about 4 % of a core (measured, issue 14's
    note), from the cluster being timed, most from local:2's two busy cores."""

    def __init__(self, distributed):
        self._distributed, self._cluster = distributed, None

    def start(self, n: int) -> None:
        self.close()
        with sigint_shielded():
            self._cluster = _local_cluster(self._distributed, n)

    @property
    def address(self) -> str:
        return self._cluster.scheduler_address

    def close(self) -> None:
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None


@pytest.fixture
def clusters():
    one = OneClusterAtATime(pytest.importorskip("distributed"))
    try:
        yield one
    finally:
        one.close()


def e6_on(clusters: OneClusterAtATime, seeds: int | None = None):
    """E6 quick, start to written report, with its tasks on the cluster up at the time of the call."""
    def run():
        with scheduler(clusters.address), tempfile.TemporaryDirectory() as out:
            ctx = RunContext(profile="quick", seeds=seeds, out_dir=Path(out), contenders=())
            result, _, _ = run_experiment("e6", ctx)
        return result
    return run


def test_e6_quick_local2_vs_local1(benchmark, request, clusters):
    if float(request.config.getoption("benchmark_max_time")) < 1.0:
        pytest.skip("full mode only (make bench): four E6 runs, 40 s even at one run per cell")
    clusters.start(2)
    ratio = compare(benchmark, "scale_e6_quick_local2_vs_local1", e6_on(clusters), e6_on(clusters), rounds=3,
                    between=lambda: clusters.start(1))
    benchmark.extra_info.update({"seconds_local2": benchmark.extra_info["ours_us"] * 1e-6,
                                 "seconds_local1": benchmark.extra_info["peer_us"] * 1e-6, "speedup": ratio,
                                 "load_average_1min": os.getloadavg()[0], "cores": os.cpu_count()})
