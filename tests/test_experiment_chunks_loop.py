"""E5 and E4 run their closed-loop Monte Carlo in chunks of seeds, one task per (variant, chunk)
(fdd_ftc.montecarlo.monte_carlo_groups, D39): chunked equals unchunked.

Two levels, as tests/test_experiment_chunks.py for E1-E3. (1) E5's reduced Monte Carlo: one chunk gives the numbers
E5 computed before it streamed (``simulate_variant`` over every seed, then ``window_metrics`` / ``diverged_at`` /
``event_metrics`` / ``false_alarm_time`` on the batch), and chunks of one seed give them bit for bit too. (2) The whole
experiment (quick profile, SPEC §3's untuned gains, 3 seeds, all recorded) in chunks of 2 seeds against one chunk:
tables, claims and the recording the same. E4 the same way, on a short horizon at level (1); E8 too (its parts: the
two recorded runs with the paper's filters, the two controllers, the three closed loops), level (1) on a 0.6 s horizon.
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from fdd_ftc.control.gains import NTSCGains
from fdd_ftc.estimation.decision import PAPER_THRESHOLDS
from fdd_ftc.estimation.fdd_metrics import event_metrics, events_from_scenario, false_alarm_time
from fdd_ftc.experiments import RunContext, run_experiment
from fdd_ftc.control import metrics as M
from fdd_ftc.experiments import e4_smc_vs_ntsc as e4
from fdd_ftc.experiments import e5_active_ftc as e5
from fdd_ftc.experiments import e8_ur5 as e8
from fdd_ftc.control.computed_torque import ComputedTorque
from fdd_ftc.control.ftc import FaultTolerant
from fdd_ftc.control.ntsc import NTSC
from fdd_ftc.estimation.decision import ThresholdDecision
from fdd_ftc.estimation.run import run_filter
from fdd_ftc.loop import simulate
from fdd_ftc.experiments.common import E5_PROFILES, diverged_at

_spec = importlib.util.spec_from_file_location("rrd_equal", Path(__file__).parents[1] / "tools" / "rrd_equal.py")
rrd_equal = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(rrd_equal)

UNTUNED = {"beta": 5.0, "mu": 0.05, "p": 5, "q": 3}  # SPEC §3's untuned gains (the conftest gains file holds the same)
GAINS = NTSCGains(**UNTUNED)
SEEDS = (0, 1, 2)
PROF = E5_PROFILES["quick"]
NAMES = ("ntsc", "ntsc_ftc")  # one variant without FDD, one with (ρ̂, flags, the ROC's scores)
THRESHOLDS = {"a_aekf": PAPER_THRESHOLDS}


def _e5_mc(size):
    sc = e5.scenario(PROF["horizon"], PROF["faults"], SEEDS)
    wins, events = e5.windows(sc, PROF["transient"]), events_from_scenario(sc)
    ctx = RunContext(profile="quick", contenders=(), log_seeds=2)
    return e5.variant_monte_carlo(ctx, sc, NAMES, GAINS, {}, THRESHOLDS, wins, events, PROF["transient"], size=size), sc


def _same_mc(a, b):
    assert a.keys() == b.keys()
    for n in a:
        assert np.array_equal(a[n].gone, b[n].gone)
        for w in a[n].wm:
            for k in a[n].wm[w]:
                assert np.array_equal(a[n].wm[w][k], b[n].wm[w][k]), (n, w, k)
        assert (a[n].fdd is None) == (b[n].fdd is None)
        for k in a[n].fdd or {}:
            assert np.array_equal(a[n].fdd[k], b[n].fdd[k], equal_nan=True), (n, k)
        assert (a[n].rho_hat is None and b[n].rho_hat is None) or np.array_equal(a[n].rho_hat, b[n].rho_hat)
        assert a[n].sim.seeds == b[n].sim.seeds == SEEDS[:2]
        for name in ("x", "y", "u_applied", "x_hat"):
            assert np.array_equal(getattr(a[n].sim, name), getattr(b[n].sim, name))


@pytest.fixture(scope="module")
def e5_one_chunk():
    return _e5_mc(len(SEEDS))


def test_e5_one_chunk_is_the_one_batch_computation(e5_one_chunk):
    """What E5 computed before it streamed: each variant's seeds in one simulate call, the metrics on the batch."""
    mcs, sc = e5_one_chunk
    wins, events, startup = e5.windows(sc, PROF["transient"]), events_from_scenario(sc), PROF["transient"]
    for n in NAMES:
        r = e5.simulate_variant(n, sc, GAINS, {}, THRESHOLDS)
        assert np.array_equal(mcs[n].gone, diverged_at(r.t, r.x, r.u_applied, r.x_hat))
        for w, per in e5.window_metrics(r, wins).items():
            for k, v in per.items():
                assert np.array_equal(mcs[n].wm[w][k], v), (n, w, k)
        if r.flags is None:
            assert mcs[n].fdd is None and mcs[n].rho_hat is None
            continue
        ev = event_metrics(r.t, r.flags, r.rho_hat, r.rho, events, startup=startup)
        assert list(mcs[n].fdd) == [*ev, "false_alarm"]
        for k, v in ev.items():
            assert np.array_equal(mcs[n].fdd[k], v, equal_nan=True), k
        assert np.array_equal(mcs[n].fdd["false_alarm"], false_alarm_time(r.t, r.flags, r.rho, startup=startup))
        assert np.array_equal(mcs[n].rho_hat, r.rho_hat)
        assert np.array_equal(mcs[n].sim.x, r.x[:2]) and np.array_equal(mcs[n].sim.flags, r.flags[:2])


def test_e5_chunks_of_one_seed_equal_one_chunk(e5_one_chunk):
    _same_mc(_e5_mc(1)[0], e5_one_chunk[0])


def _bodies(out: Path) -> dict[str, str]:
    return {p.name: "".join(l for l in p.read_text().splitlines(True) if not l.startswith("#"))
            for p in sorted((out / "tables").glob("*.csv"))}


def _run_sized(monkeypatch, module, eid, sizes, out_dir, gains):
    """Run ``eid`` once per chunk size (None: the size monte_carlo_groups picks); ``{size: out dir}``."""
    real = module.monte_carlo_groups
    outs = {}
    for size in sizes:
        chunks = []

        def sized(*args, _size=size, **kw):
            res = real(*args, **{**kw, "size": _size})
            chunks.append({k: (r.chunks, len(r.seeds)) for k, r in res.items()})
            return res

        monkeypatch.setattr(module, "monte_carlo_groups", sized)
        outs[size] = out_dir / f"size{size}"
        run_experiment(eid, RunContext(profile="quick", seeds=3, log_seeds=3, out_dir=outs[size], contenders=(),
                                       gains=gains))
        assert chunks and all(n == (-(-b // size) if size else 1) for c in chunks for n, b in c.values()), chunks
    return outs


def _same_outputs(eid, a: Path, b: Path):
    assert _bodies(a) == _bodies(b) != {}
    assert (a / "claims" / f"{eid}.json").read_text() == (b / "claims" / f"{eid}.json").read_text()
    assert rrd_equal.differences(str(a / "rrd" / f"{eid}.rrd"), str(b / "rrd" / f"{eid}.rrd")) == []


def test_e5_in_chunks_equals_one_chunk(tmp_path, monkeypatch, gains):
    outs = _run_sized(monkeypatch, e5, "e5", (2, None), tmp_path, gains)  # None: one chunk (3 seeds fit the budget)
    _same_outputs("e5", outs[2], outs[None])


# -- E4 ------------------------------------------------------------------------------------------------------

E4_KEYS = (("faults", "ntsc"), ("nominal", "smc"), ("noise_free", "ntsc"))  # a fault onset; SMC's s; the one-run pair
E4_HORIZON = 4.5  # s: past the ρ2 onset at 4 s


def _e4_mc(size):
    return e4.case_monte_carlo(RunContext(profile="quick", contenders=(), log_seeds=2), E4_KEYS, E4_HORIZON, SEEDS, GAINS,
                               size=size)


@pytest.fixture(scope="module")
def e4_one_chunk():
    return _e4_mc(len(SEEDS))


def test_e4_one_chunk_is_the_one_batch_computation(e4_one_chunk):
    """What E4 computed before it streamed: each (case, controller) in one simulate call, the metrics on the batch."""
    res, mets, gone = e4_one_chunk
    for case, c in E4_KEYS:
        r = e4._simulate_case(case, c, E4_HORIZON, SEEDS, GAINS)
        assert res[(case, c)].seeds == r.seeds[:2] and np.array_equal(res[(case, c)].x, r.x[:2])
        assert np.array_equal(gone[(case, c)], diverged_at(r.t, r.x, r.u_applied))
        for k, v in M.tracking_metrics(r.t, r.error, r.u_applied).items():
            assert np.array_equal(mets[(case, c, "all")][k], v, equal_nan=True), (case, c, k)
        _, e2, u2 = M.window(r.t, r.error, r.u_applied, t0=M.TRANSIENT)
        assert np.array_equal(mets[(case, c, "after")]["rmse"], M.rmse(e2))
        assert np.array_equal(mets[(case, c, "after")]["chattering"], M.chattering_index(u2))
        if case == "faults":
            onset = min(f.start for f in r.scenario.faults)
            assert np.array_equal(mets[(case, c, "fault")]["max_abs_after"], M.max_abs_after(r.t, r.error, onset))
        else:
            assert (case, c, "fault") not in mets
    assert len(gone[("noise_free", "ntsc")]) == 1


def test_e4_chunks_of_one_seed_equal_one_chunk(e4_one_chunk):
    res, mets, gone = _e4_mc(1)
    ores, omets, ogone = e4_one_chunk
    assert mets.keys() == omets.keys() and gone.keys() == ogone.keys()
    for k in mets:
        assert mets[k].keys() == omets[k].keys()
        for name in mets[k]:
            assert np.array_equal(mets[k][name], omets[k][name], equal_nan=True), (k, name)
    for k in gone:
        assert np.array_equal(gone[k], ogone[k])
        for name in ("x", "u_applied"):
            assert np.array_equal(getattr(res[k], name), getattr(ores[k], name))


def test_e4_in_chunks_equals_one_chunk(tmp_path, monkeypatch, gains):
    outs = _run_sized(monkeypatch, e4, "e4", (2, None), tmp_path, gains)
    _same_outputs("e4", outs[2], outs[None])


# -- E8 ------------------------------------------------------------------------------------------------------

E8_HORIZON = 0.6  # s: both faults (from 0.3 H and 0.5 H) inside
E8_TH = {"aekf": (0.1,) * 6, "a_aekf": (0.1,) * 6}


def _e8_mc(size):
    sc = e8.e8_scenario(E8_HORIZON, SEEDS)
    t = sc.times()
    u_ref = sc.arm.inverse_dynamics(*sc.reference.sample(t))
    u_ref_tv = M.chattering_index(u_ref[t >= e8.STARTUP * E8_HORIZON])
    ctx = RunContext(profile="quick", contenders=())
    return e8.e8_monte_carlo(ctx, E8_HORIZON, SEEDS, E8_TH, NTSCGains(), u_ref_tv, size=size), (sc, u_ref_tv)


@pytest.fixture(scope="module")
def e8_one_chunk():
    return _e8_mc(len(SEEDS))


def test_e8_one_chunk_is_the_one_batch_computation(e8_one_chunk):
    """What E8 computed before it streamed, for the faulty record and a closed loop: every seed in one simulate call."""
    (records, parts), (sc, _) = e8_one_chunk
    rec = simulate(sc, ComputedTorque(arm=sc.arm))
    assert records["fdd"].seeds == SEEDS[:1] and np.array_equal(records["fdd"].x, rec.x[:1])
    assert records["estimation"] is None  # no estimator contender: nothing of the fault-free record is kept
    for f in ("aekf", "a_aekf"):
        res = run_filter(e8._filter(f, sc, {}).build(), rec.u_applied, rec.y, Te=sc.Te, t=rec.t)
        flags, m = e8.fdd_metrics(sc, rec, res.rho_hat, E8_TH[f])
        red = parts["fdd"][f]
        assert np.array_equal(red.diverged_at, res.diverged_at) and np.array_equal(red.rho_hat, res.rho_hat)
        assert np.array_equal(red.kept, flags[:1])
        for k, v in m.items():
            if k != "labels":
                assert np.array_equal(red.m[k], v, equal_nan=True), (f, k)
    c = NTSC(gains=NTSCGains(), arm=sc.arm)
    r = simulate(sc, FaultTolerant(c), estimator=e8._filter("a_aekf", sc, {}).build(),
                 decision=ThresholdDecision(E8_TH["a_aekf"], n_actuators=sc.n), feedback="estimate")
    red = parts["ftc/ntsc_ftc"][""]
    assert np.array_equal(red.diverged_at, r.diverged_at) and np.array_equal(red.kept.x, r.x[:1])
    for lab, v in e8._windows_rmse(r, E8_HORIZON).items():
        assert np.array_equal(red.m[lab], v), lab


def test_e8_chunks_of_one_seed_equal_one_chunk(e8_one_chunk):
    (records, parts), _ = _e8_mc(1)
    (orecords, oparts), _ = e8_one_chunk
    assert records.keys() == orecords.keys() and parts.keys() == oparts.keys()
    assert np.array_equal(records["fdd"].x, orecords["fdd"].x) and np.array_equal(records["fdd"].y, orecords["fdd"].y)
    for p in parts:
        assert parts[p].keys() == oparts[p].keys(), p
        for f, red in parts[p].items():
            o = oparts[p][f]
            assert np.array_equal(red.diverged_at, o.diverged_at), (p, f)
            assert red.m.keys() == o.m.keys(), (p, f)
            for k in red.m:
                assert np.array_equal(red.m[k], o.m[k], equal_nan=True), (p, f, k)
            if isinstance(o.kept, np.ndarray):  # an FDD filter's flags of seed 0
                assert np.array_equal(red.kept, o.kept)
            elif o.kept is not None:  # a closed loop's run of seed 0
                assert red.kept.seeds == o.kept.seeds == SEEDS[:1]
                for name in ("x", "u_applied", "x_hat", "rho_hat", "flags"):
                    a, b = getattr(o.kept, name, None), getattr(red.kept, name, None)
                    assert (a is None and b is None) or np.array_equal(a, b), (p, name)


def test_e8_kept_seeds(monkeypatch):
    """Seed 0 of the faulty record and the loops (recording, figure); every run of both records for an estimator
    contender, which filters them all (D38/D39)."""
    ctx = RunContext(profile="quick", contenders=())
    assert e8.kept_seeds(ctx, [0, 1, 2]) == {p: (0,) if p == "fdd" or p.startswith("ftc/") else () for p in e8.PARTS}
    monkeypatch.setattr(e8, "has_estimator_contenders", lambda ctx: True)
    keep = e8.kept_seeds(ctx, [0, 1, 2])
    assert keep["estimation"] == keep["fdd"] == (0, 1, 2) and keep["ftc/ntsc"] == (0,) and keep["control/smc"] == ()


def test_e8_in_chunks_equals_one_chunk(tmp_path, monkeypatch, gains):
    outs = _run_sized(monkeypatch, e8, "e8", (2, None), tmp_path, gains)
    _same_outputs("e8", outs[2], outs[None])
