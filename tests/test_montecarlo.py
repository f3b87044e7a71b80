"""Monte Carlo in chunks (fdd_ftc.montecarlo, E1's task fdd_ftc.montecarlo_e1): chunked equals unchunked,
whatever the chunk size and the backend (serial, local pool, a Dask LocalCluster of 2 workers), and the
memory of a run does not grow with the number of seeds."""

import tracemalloc

import numpy as np
import pytest

from fdd_ftc.errors import ConfigError
from fdd_ftc.estimation.evaluation import filter_runs, rmse
from fdd_ftc.experiments.e1_ekf_constant_noise import ASSUMED, FILTERS, scenario
from fdd_ftc.montecarlo import chunk_size, monte_carlo, plan
from fdd_ftc.montecarlo_e1 import e1_bytes_per_seed, e1_chunk, e1_monte_carlo
from fdd_ftc.parallel import scheduler
from fdd_ftc.streaming import SEED_BLOCK, Moments

HORIZON = 1.0  # s: the shortest horizon with both of Table 5's windows (D24)
SEEDS = list(range(3, 3 + 2 * SEED_BLOCK + 5))  # 37 seeds: two full blocks and a partial one
KEEP = (4, 3 + 2 * SEED_BLOCK + 1)


def _same(a, b, *, moments_exact=True):
    assert a.seeds == b.seeds
    assert a.metrics.keys() == b.metrics.keys() and a.reduced.keys() == b.reduced.keys()
    for k in a.metrics:
        assert np.array_equal(a.metrics[k], b.metrics[k]), k
    for k, ra in a.reduced.items():
        rb = b.reduced[k]
        if isinstance(ra, Moments):
            if moments_exact:
                assert np.array_equal(ra.mean, rb.mean) and np.array_equal(ra.var(), rb.var()), k
            else:
                # atol: at t = 0 every seed's error is 0 up to rounding (variance ~1e-31)
                np.testing.assert_allclose(ra.mean, rb.mean, rtol=1e-12, atol=1e-15)
                np.testing.assert_allclose(ra.var(), rb.var(), rtol=1e-10, atol=1e-26)
        else:
            assert np.array_equal(ra.min, rb.min) and np.array_equal(ra.max, rb.max), k
    assert a.kept.keys() == b.kept.keys()
    for s in a.kept:
        for name in a.kept[s]:
            assert np.array_equal(a.kept[s][name], b.kept[s][name])


@pytest.fixture(scope="module")
def unchunked():
    return e1_monte_carlo(SEEDS, horizon=HORIZON, keep=KEEP, size=len(SEEDS))


def test_unchunked_agrees_with_e1s_own_computation(unchunked):
    """The task's per-seed RMSE is E1's (one batch through filter_runs and rmse, as e1 computes Table 5)."""
    sim, results = filter_runs(scenario(HORIZON, SEEDS), FILTERS, Q0=ASSUMED, R0=ASSUMED)
    for f, r in results.items():
        err = r.states - sim.x
        assert np.array_equal(unchunked.metrics[f"rmse/{f}"], rmse(err))
        assert np.array_equal(unchunked.metrics[f"rmse_after_1s/{f}"], rmse(err, sim.t >= 1.0))
        np.testing.assert_allclose(unchunked.reduced[f"abs_error/{f}"].mean, np.abs(err).mean(axis=0), rtol=1e-12)
        np.testing.assert_allclose(unchunked.reduced[f"abs_error/{f}"].std(), np.abs(err).std(axis=0, ddof=1),
                                   rtol=1e-9, atol=1e-13)  # atol: at t = 0 every seed's error is 0 up to rounding
        assert np.array_equal(unchunked.reduced[f"abs_error_extrema/{f}"].max, np.abs(err).max(axis=0))
        i = SEEDS.index(KEEP[1])
        assert np.array_equal(unchunked.kept[KEEP[1]][f], r.x_hat[i])
    assert unchunked.chunks == 1


@pytest.mark.parametrize("size", [SEED_BLOCK, 2 * SEED_BLOCK])
def test_chunked_equals_unchunked_bit_for_bit(unchunked, size):
    chunked = e1_monte_carlo(SEEDS, horizon=HORIZON, keep=KEEP, size=size)
    assert chunked.chunks == -(-len(SEEDS) // size) > 1
    _same(chunked, unchunked)


def test_unaligned_chunks_equal_per_seed_metrics_and_moments_to_rounding(unchunked):
    chunked = e1_monte_carlo(SEEDS, horizon=HORIZON, keep=KEEP, size=7)
    _same(chunked, unchunked, moments_exact=False)


def test_budget_sets_aligned_chunks_and_backends_agree(unchunked, dask_address):
    """A budget of 1.5 blocks of seeds gives one-block chunks; local pool of 2 and a Dask cluster of 2 agree."""
    budget = 1.5 * SEED_BLOCK * e1_bytes_per_seed(HORIZON)
    pooled = e1_monte_carlo(SEEDS, horizon=HORIZON, keep=KEEP, budget=budget, jobs=2)
    assert pooled.chunk_size == SEED_BLOCK and pooled.chunks == 3
    _same(pooled, unchunked)
    with scheduler(dask_address):
        on_dask = e1_monte_carlo(SEEDS, horizon=HORIZON, keep=KEEP, budget=budget)
    assert on_dask.chunk_size == SEED_BLOCK
    _same(on_dask, unchunked)


def test_memory_does_not_grow_with_the_number_of_seeds():
    """Peak traced memory of a serial run: 4 chunks of 16 seeds take about what 1 chunk does (not 4x), and a
    chunk stays within the estimate e1_bytes_per_seed (the bound the chunk size is computed from)."""
    peaks = {}
    for n in (SEED_BLOCK, 4 * SEED_BLOCK):
        tracemalloc.start()
        try:
            e1_monte_carlo(list(range(n)), horizon=HORIZON, size=SEED_BLOCK)
            peaks[n] = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
    assert peaks[SEED_BLOCK] <= SEED_BLOCK * e1_bytes_per_seed(HORIZON)
    assert peaks[4 * SEED_BLOCK] <= 1.25 * peaks[SEED_BLOCK]


def test_chunk_size_rules():
    assert chunk_size(10_000, 1e6, budget=100e6) == 96  # 100 fit, rounded down to the block
    assert chunk_size(10_000, 1e6, budget=10e6) == 10  # less than a block fits: what fits
    assert chunk_size(40, 1.0, budget=1e9, workers=2) == 32  # 20 per worker, rounded up to the block
    assert chunk_size(5, 1.0) == 5
    chunks = plan(list(range(10)), 4, keep=[5, 9])
    assert [c.seeds for c in chunks] == [(0, 1, 2, 3), (4, 5, 6, 7), (8, 9)]
    assert [c.keep for c in chunks] == [(), (5,), (9,)] and chunks[1].keep_positions == (1,)


@pytest.mark.parametrize(
    "kwargs, field",
    [(dict(seeds=[]), "seeds"), (dict(seeds=[1, 1]), "seeds"), (dict(seeds=[-1]), "seeds"),
     (dict(keep=[99]), "keep"), (dict(size=0), "size"), (dict(budget=-1), "budget"), (dict(horizon=0.5), "horizon"),
     (dict(horizon=float("nan")), "horizon")],
)
def test_bad_input_names_the_field(kwargs, field):
    kw = {"seeds": [0, 1], "horizon": HORIZON, **kwargs}
    seeds = kw.pop("seeds")
    with pytest.raises(ConfigError) as err:
        e1_monte_carlo(seeds, **kw)
    assert err.value.field == field


def _wrong_rows(chunk):
    return {"m": np.zeros(len(chunk.seeds) + 1)}, {}


def test_a_task_with_wrong_rows_is_refused():
    with pytest.raises(ConfigError, match="first axis"):
        monte_carlo(_wrong_rows, [0, 1, 2], bytes_per_seed=1.0)


def test_what_every_seed_keeps_to_the_end_is_checked_before_any_work(monkeypatch):
    """D41: the per-seed share that grows with the seeds (a pooled ROC's ρ̂) is refused before the first chunk."""
    from functools import partial

    monkeypatch.setenv("FDD_FTC_MAX_BYTES", str(10_000))
    ran = []
    fn = partial(_toy_logged, log=ran)
    with pytest.raises(ConfigError, match=r"keeping every seed's per-sample results of 200 seeds.*D41") as err:
        monte_carlo(fn, list(range(200)), bytes_per_seed=1.0, held_bytes_per_seed=51.0, in_process=True)
    assert err.value.field == "seeds" and not ran
    out = monte_carlo(fn, list(range(200)), bytes_per_seed=1.0, held_bytes_per_seed=49.0, in_process=True)
    assert ran and len(out.metrics["x"]) == 200
    for bad in (-1.0, float("nan"), "1"):
        with pytest.raises(ConfigError, match="held_bytes_per_seed"):
            monte_carlo(fn, [0], bytes_per_seed=1.0, held_bytes_per_seed=bad)


def _toy_logged(chunk, log):
    log.append(chunk.seeds)
    return _toy(chunk, 1.0)


def _toy(chunk, scale):
    """A per-seed draw from each seed's own stream, and the kept seeds' whole 'runs'."""
    draws = np.array([np.random.default_rng(s).normal() * scale for s in chunk.seeds])
    return {"x": draws, "sq": Moments.of(draws[:, None] ** 2)}, {s: {"run": np.full(3, s * scale)} for s in chunk.keep}


def test_groups_are_separate_monte_carlos_in_one_map():
    """E4/E5's form: each group's result is its own monte_carlo's, with its own seeds and kept runs."""
    from functools import partial

    from fdd_ftc.montecarlo import monte_carlo_groups

    fns = {"a": partial(_toy, scale=1.0), "b": partial(_toy, scale=2.0)}
    out = monte_carlo_groups(fns, {"a": [0, 1, 2, 3, 4], "b": [7, 8]}, bytes_per_seed=1.0, size=2, keep={"a": [0, 3]})
    alone = {"a": monte_carlo(fns["a"], [0, 1, 2, 3, 4], bytes_per_seed=1.0, size=2, keep=[0, 3]),
             "b": monte_carlo(fns["b"], [7, 8], bytes_per_seed=1.0, size=2)}
    for k in fns:
        _same(out[k], alone[k])
        assert (out[k].seeds, out[k].chunks, out[k].chunk_size) == (alone[k].seeds, alone[k].chunks, alone[k].chunk_size)
    assert out["a"].chunks == 3 and out["b"].chunks == 1 and out["b"].kept == {}
    assert np.array_equal(out["b"].metrics["x"], [2.0 * np.random.default_rng(s).normal() for s in (7, 8)])
    with pytest.raises(ConfigError) as err:
        monte_carlo_groups(fns, [0, 1], bytes_per_seed=1.0, keep={"b": [5]})
    assert err.value.field == "keep"
