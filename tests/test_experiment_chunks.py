"""E1, E2 and E3 run their Monte Carlo in chunks of seeds (fdd_ftc.experiments.filter_monte_carlo): chunked equals
unchunked.

Two levels. (1) The reduced Monte Carlo of each experiment on many seeds with a short horizon: chunks of
``SEED_BLOCK`` seeds give every per-seed number, every streamed band and every kept run bit for bit as one chunk
of all seeds; unaligned chunks the same per-seed numbers and the bands to rounding; and the one-chunk numbers are
the one-batch computation E1-E3 did before they streamed (``filter_runs`` + ``rmse`` / ``diverged_at`` /
``rms_band`` on every run). (2) Each whole experiment (quick profile, 3 seeds, all recorded) with chunks of 2
seeds against one chunk: tables, claims and the recording the same (the fold block set to 2 in both, so the
streamed bands are folded alike; level 1 shows the fold does not depend on the chunking).
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from fdd_ftc import streaming
from fdd_ftc.bands import rms_band
from fdd_ftc.estimation.evaluation import filter_runs, rmse
from fdd_ftc.experiments import RunContext, run_experiment
from fdd_ftc.experiments import e1_ekf_constant_noise as e1
from fdd_ftc.experiments import e2_ekf_varying_noise as e2
from fdd_ftc.experiments import e3_fault_diagnosis as e3
from fdd_ftc.experiments import filter_monte_carlo as fmc
from fdd_ftc.experiments.common import diverged_at, noise_metrics
from fdd_ftc.streaming import SEED_BLOCK

_spec = importlib.util.spec_from_file_location("rrd_equal", Path(__file__).parents[1] / "tools" / "rrd_equal.py")
rrd_equal = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(rrd_equal)

HORIZON = {"e1": 1.0, "e2": 5.5, "e3": 1.5}  # s: E2 reaches its noise change at 5 s; E3 has no fault yet (ρ̂ still runs)
MODULES = {"e1": e1, "e2": e2, "e3": e3}
SEEDS = list(range(SEED_BLOCK + 4))  # one full block and a partial one
KEEP = 3


def _settings(eid, sc):
    base = {"Q0": MODULES[eid].ASSUMED, "R0": MODULES[eid].ASSUMED}
    return {**base, "params": sc.arm} if eid == "e3" else base


def _mc(eid, seeds, **kw):
    mod = MODULES[eid]
    sc = mod.scenario(HORIZON[eid], seeds)
    return mod.monte_carlo(RunContext(profile="quick", contenders=()), sc, _settings(eid, sc), keep=KEEP, **kw), sc


def _arrays_equal(a, b, exact=True):
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            _arrays_equal(a[k], b[k], exact)
    elif exact:
        assert np.array_equal(a, b, equal_nan=True)
    else:
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=0)


def _same(a, b, *, bands_exact=True):
    assert a.seeds == b.seeds
    for name in ("t", "rmse", "signal", "diverged", "noise", "rho_hat"):
        _arrays_equal(getattr(a, name), getattr(b, name))
    assert a.bands.keys() == b.bands.keys()
    for f in a.bands:
        assert a.bands[f].runs == b.bands[f].runs == len(a.seeds)
        for edge in ("center", "lower", "upper"):
            _arrays_equal(getattr(a.bands[f], edge), getattr(b.bands[f], edge), bands_exact)
    assert a.sim.seeds == b.sim.seeds == tuple(a.seeds[:KEEP])
    for name in ("x", "y", "u_applied"):
        _arrays_equal(getattr(a.sim, name), getattr(b.sim, name))
    for f in a.results:
        for name in ("x_hat", "innovation", "q_hat_diag", "r_hat_diag", "p_diag", "guard_r", "guard_q", "diverged_at"):
            _arrays_equal(getattr(a.results[f], name), getattr(b.results[f], name))


@pytest.fixture(scope="module", params=["e1", "e2", "e3"])
def unchunked(request):
    mc, sc = _mc(request.param, SEEDS, size=len(SEEDS))
    assert mc.chunks == 1
    return request.param, mc, sc


def test_one_chunk_is_the_one_batch_computation(unchunked):
    """What E1-E3 computed before they streamed: one batch of every seed through filter_runs."""
    eid, mc, sc = unchunked
    sim, results = filter_runs(sc, MODULES[eid].FILTERS, **_settings(eid, sc))
    windows = MODULES[eid].rmse_windows(sim.t) if eid != "e3" else {}
    for f, r in results.items():
        for w, mask in windows.items():
            assert np.array_equal(mc.rmse[w][f], rmse(r.states - sim.x, mask)), (w, f)
            assert np.array_equal(mc.signal[w], np.sqrt(np.mean(sim.x[:, mask] ** 2, axis=1)))
        assert np.array_equal(mc.diverged[f], diverged_at(sim.t, r.x_hat))
        _arrays_equal(mc.noise[f], noise_metrics(r))
        band = rms_band(r.states - sim.x)  # numpy over all the runs at once; the stream folds two blocks
        np.testing.assert_allclose(mc.bands[f].upper, band.upper, rtol=1e-12, atol=0)
        if eid == "e3":
            assert np.array_equal(mc.rho_hat[f], r.rho_hat)
        assert np.array_equal(mc.results[f].x_hat, r.x_hat[:KEEP])
    assert np.array_equal(mc.sim.x, sim.x[:KEEP])


def test_one_block_of_seeds_gives_numpys_band_bits():
    """Up to SEED_BLOCK seeds (the paper profile's 30) the streamed band is rms_band's numpy sum, bit for bit."""
    mc, sc = _mc("e1", SEEDS[:SEED_BLOCK])
    sim, results = filter_runs(sc, e1.FILTERS, **_settings("e1", sc))
    for f, r in results.items():
        band = rms_band(r.states - sim.x)
        assert mc.chunks == 1 and np.array_equal(mc.bands[f].upper, band.upper, equal_nan=True)


def test_aligned_chunks_equal_one_chunk_bit_for_bit(unchunked):
    eid, whole, _ = unchunked
    chunked, _ = _mc(eid, SEEDS, size=SEED_BLOCK)
    assert chunked.chunks == 2 and chunked.chunk_size == SEED_BLOCK
    _same(chunked, whole)


def test_unaligned_chunks_equal_per_seed_numbers_and_bands_to_rounding(unchunked):
    eid, whole, _ = unchunked
    chunked, _ = _mc(eid, SEEDS, size=2)  # the kept seeds 0, 1, 2 come from two chunks
    assert chunked.chunks == len(SEEDS) // 2
    _same(chunked, whole, bands_exact=False)


def _bodies(out: Path) -> dict[str, str]:
    return {p.name: "".join(l for l in p.read_text().splitlines(True) if not l.startswith("#"))
            for p in sorted((out / "tables").glob("*.csv"))}


@pytest.mark.parametrize("eid", ["e1", "e2", "e3"])
def test_experiment_in_chunks_equals_one_chunk(eid, tmp_path, monkeypatch):
    monkeypatch.setattr(streaming, "SEED_BLOCK", 2)  # both runs fold the bands in blocks of 2 seeds
    real = fmc.monte_carlo
    outs = {}
    for size in (2, None):  # None: one chunk (3 seeds fit the default budget)
        sizes = []

        def sized(*args, _size=size, **kw):
            res = real(*args, **{**kw, "size": _size})
            sizes.append(res.chunks)
            return res

        monkeypatch.setattr(fmc, "monte_carlo", sized)
        outs[size] = tmp_path / f"size{size}"
        run_experiment(eid, RunContext(profile="quick", seeds=3, log_seeds=3, out_dir=outs[size], contenders=()))
        assert sizes == ([2] if size == 2 else [1])
    assert _bodies(outs[2]) == _bodies(outs[None]) != {}
    assert (outs[2] / "claims" / f"{eid}.json").read_text() == (outs[None] / "claims" / f"{eid}.json").read_text()
    assert rrd_equal.differences(str(outs[2] / "rrd" / f"{eid}.rrd"), str(outs[None] / "rrd" / f"{eid}.rrd")) == []
