"""(e) Wall time of every experiment in the quick profile, run in process as `make reproduce PROFILE=quick`
does (``reproduce all`` order, 2 jobs), into a scratch folder. No peer: the target is absolute (2 minutes
for all of them); the paper profile's times come from `make reproduce` (``reports/timings/paper.json``) and
``compare.py --markdown`` puts both in one table. Full mode only (``make bench``), as it has no floor."""

import time

import pytest

from fdd_ftc.experiments import RunContext, run_experiment
from fdd_ftc.experiments.registry import run_order


def test_quick_profile_wall_time(benchmark, request, tmp_path):
    if float(request.config.getoption("benchmark_max_time")) < 1.0:
        # no floor reads it: in `make test` it only cost 2.7 min (every quick experiment is run by the tests)
        pytest.skip("full mode only (make bench): every experiment of the quick profile, ~3 min")
    ctx = RunContext(profile="quick", out_dir=tmp_path, jobs=2)
    per_experiment = {}

    def reproduce_all():
        for exp in run_order():
            start = time.perf_counter()
            run_experiment(exp.id, ctx)
            per_experiment[exp.id] = round(time.perf_counter() - start, 2)

    benchmark.pedantic(reproduce_all, rounds=1, iterations=1)
    total = float(benchmark.stats.stats.min)
    benchmark.extra_info.update({"key": "reproduce_quick_all", "seconds": total, "per_experiment": per_experiment})
    assert set(per_experiment) == {e.id for e in run_order()}
