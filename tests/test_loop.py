"""The closed loop: determinism, batch = single runs, noise statistics, block wiring."""

import numpy as np
import pytest

from fdd_ftc import ConfigError, simulate
from fdd_ftc.blocks import EstimateOutput
from fdd_ftc.control import ComputedTorque
from fdd_ftc.paper_scenarios import constant_noise, example
from fdd_ftc.scenario import Scenario

SHORT = example().with_(horizon=0.5)


def test_batch_equals_runs_one_at_a_time():
    batch = simulate(SHORT, ComputedTorque(), seeds=[0, 1, 2], outputs="all")
    for i, seed in enumerate([0, 1, 2]):
        single = simulate(SHORT, ComputedTorque(), seeds=[seed], outputs="all")
        np.testing.assert_array_equal(batch.x[i], single.x[0])
        np.testing.assert_array_equal(batch.y[i], single.y[0])
        np.testing.assert_array_equal(batch.u[i], single.u[0])


def test_same_seed_same_result_different_seed_different_noise():
    a = simulate(SHORT, ComputedTorque(), seeds=[5])
    b = simulate(SHORT, ComputedTorque(), seeds=[5])
    c = simulate(SHORT, ComputedTorque(), seeds=[6])
    np.testing.assert_array_equal(a.x, b.x)
    assert not np.array_equal(a.y, c.y)


def test_measurement_noise_has_the_scheduled_covariance():
    s = Scenario(horizon=2.0, noise=constant_noise(0.0, 4e-4), x0=(0.0, 1.0, 1.0, 0.0))
    r = simulate(s, ComputedTorque(), seeds=[0, 1])
    v = (r.y - r.x[..., :2]).reshape(-1, 2)  # 8002 samples
    cov = np.cov(v.T)
    # sample variance of n normals: relative std sqrt(2/n) ~ 1.6 %; allow 5 sigma
    np.testing.assert_allclose(np.diag(cov), 4e-4, rtol=5 * np.sqrt(2 / len(v)))
    assert abs(cov[0, 1]) < 5 * 4e-4 / np.sqrt(len(v))
    # Q = 0: the plant is deterministic, so two seeds give the same true state
    np.testing.assert_array_equal(r.x[0], r.x[1])


def test_noise_free_tracking_converges_and_faults_follow_the_schedule():
    s = example().with_(horizon=4.0, noise=constant_noise(0.0, 0.0), faults=())
    r = simulate(s, ComputedTorque(), seeds=[0])
    assert np.abs(r.error[0, -1]).max() < 1e-3  # computed torque on the exact model: e -> 0
    assert r.rho.shape == (r.t.size, 2) and np.all(r.rho == 0)


class _Recorder:
    """An estimator that returns the measurement as θ̂ and records what it was fed."""

    def reset(self, batch):
        self.inputs = []

    def __call__(self, u_prev, y):
        self.inputs.append(u_prev.copy())
        return EstimateOutput(x_hat=np.concatenate([y, np.zeros_like(y)], 1), rho_hat=np.full_like(y, 0.2), extras={"k": np.ones((len(y), 1))})


def test_estimator_and_decision_are_wired_in_order():
    est = _Recorder()
    r = simulate(SHORT.with_(u_max=10.0), ComputedTorque(), estimator=est, decision=lambda rho: rho > 0.1, seeds=[0],
                 outputs=("x", "u_applied", "rho_hat", "flags", "estimator/*"))
    # the estimator is fed the torque applied at the previous sample (zero first), saturated (D5)
    np.testing.assert_array_equal(est.inputs[0], 0.0)
    np.testing.assert_array_equal(np.array(est.inputs[1:])[:, 0], r.u_applied[0, :-1])
    assert np.abs(r.u_applied).max() <= 10.0
    assert r.flags.all() and np.all(r.rho_hat == 0.2)
    assert r.extras["estimator/k"].shape == (1, r.t.size, 1)


def test_bad_loop_options():
    with pytest.raises(ConfigError, match="feedback"):
        simulate(SHORT, ComputedTorque(), feedback="estimate")
    with pytest.raises(ConfigError, match="feedback"):
        simulate(SHORT, ComputedTorque(), feedback="oracle")


def _simulate_chunk(seeds):
    return simulate(SHORT, ComputedTorque(), seeds=seeds)


def test_parallel_chunks_equal_one_batch():
    from fdd_ftc.loop import concat_results
    from fdd_ftc.parallel import map_chunks, split

    for n, jobs in [(5, 2), (7, 3), (1, 4), (30, 2)]:
        chunks = split(list(range(n)), jobs)
        assert sum(chunks, []) == list(range(n)) and len(chunks) == min(n, jobs)
        assert max(map(len, chunks)) - min(map(len, chunks)) <= 1
    one = _simulate_chunk([0, 1, 2])
    two = concat_results(map_chunks(_simulate_chunk, [0, 1, 2], jobs=2))
    assert two.seeds == (0, 1, 2)
    np.testing.assert_array_equal(one.x, two.x)
    np.testing.assert_array_equal(one.u_applied, two.u_applied)


def test_map_tasks_keeps_task_order_for_any_jobs():
    from fdd_ftc.parallel import map_tasks

    tasks = [(3, 1), (0, 2), (5, 5), (1, 7)]
    assert map_tasks(divmod, tasks, jobs=2) == map_tasks(divmod, tasks, jobs=1) == [divmod(*t) for t in tasks]
    with pytest.raises(ConfigError) as err:
        map_tasks(divmod, tasks, jobs=0)
    assert err.value.field == "jobs"


def _worker_state(_):
    import os
    import sys
    import threading

    return os.getpid(), os.getppid(), "fdd_ftc.experiments.e4_smc_vs_ntsc" in sys.modules, threading.active_count()


def test_local_workers_are_forked_from_one_clean_server_that_imported_the_experiments():
    """D40: every map's workers are forked from the same fork server (not from this process, not spawned anew),
    which imported the experiments before forking; a worker runs one thread, as a spawned one would."""
    import os

    from fdd_ftc.parallel import map_items

    first, second = (list(map_items(_worker_state, range(4), 2)) for _ in range(2))
    pids = {pid for pid, _, _, _ in first + second}
    parents = {ppid for _, ppid, _, _ in first + second}
    assert os.getpid() not in pids | parents and len(parents) == 1
    assert {pid for pid, _, _, _ in first}.isdisjoint({pid for pid, _, _, _ in second})  # each map its own workers
    assert all(imported and threads == 1 for _, _, imported, threads in first + second)


# -- the loop against a plain per-sample reference --------------------------------------------------------


def _reference_loop(sc, controller, estimator=None, decision=None, feedback="true"):
    """The loop as first written: one draw of 4 standard normals per seed and sample (columns 0-1 process,
    2-3 encoder noise), BLAS products with the eigen-factors, direct per-sample storage."""
    from fdd_ftc.noise import covariance_factor

    seeds = sc.seeds
    B, N, Te = len(seeds), sc.n_steps, sc.Te
    plant, t = sc.plant(), sc.times()
    rho = sc.rho(t)
    ref = sc.reference.sample(t)
    seg = sc.noise.segment_index(t)
    LQ = [covariance_factor(np.array(s.Q)) for s in sc.noise.segments]
    LR = [covariance_factor(np.array(s.R)) for s in sc.noise.segments]
    z_all = np.stack([np.random.default_rng(s).standard_normal((N + 1, 4)) for s in seeds])
    x, y, ua = np.empty((B, N + 1, 4)), np.empty((B, N + 1, 2)), np.empty((B, N + 1, 2))
    x_hat, rho_hat = np.empty((B, N + 1, 4)), np.empty((B, N + 1, 2))
    x[:, 0] = sc.x0
    u_prev = np.zeros((B, 2))
    controller.reset(B)
    if estimator is not None:
        estimator.reset(B)
    for k in range(N + 1):
        z = z_all[:, k]
        y[:, k] = x[:, k, :2] + z[:, 2:] @ LR[seg[k]].T
        rho_k, flags, fb = np.zeros((B, 2)), np.zeros((B, 2), bool), x[:, k]
        if estimator is not None:
            est = estimator(u_prev, y[:, k])
            x_hat[:, k], rho_hat[:, k] = est.x_hat, est.rho_hat
            rho_k, fb = est.rho_hat, (est.x_hat if feedback == "estimate" else fb)
        if decision is not None:
            flags = decision(rho_k)
        out = controller(t[k], np.ascontiguousarray(fb), tuple(r[k] for r in ref), rho_k, flags)
        ua[:, k] = u_prev = plant.saturate(out.u)
        if k < N:
            nxt = plant.advance(np.ascontiguousarray(x[:, k]), u_prev, t[k], Te, np.broadcast_to(rho[k], (B, 2)))
            nxt[:, 2:] += z[:, :2] @ LQ[seg[k]].T
            x[:, k + 1] = nxt
    return x, y, ua, x_hat, rho_hat


def test_closed_loop_is_bit_identical_to_the_per_sample_reference():
    """E5's loop (NTSC-FTC + A-AEKF + decision on the estimate) and a noise change mid-run: the staged,
    chunked loop gives exactly the numbers of the plain per-sample loop (diagonal covariances: the
    element-wise noise product equals BLAS's)."""
    from fdd_ftc.control.ftc import make_controller
    from fdd_ftc.estimation import make_filter
    from fdd_ftc.estimation.decision import ThresholdDecision
    from fdd_ftc.paper_scenarios import E3_FAULTS
    from fdd_ftc.scenario import NoiseSchedule, NoiseSegment

    noise = NoiseSchedule((NoiseSegment(0.0, Q=1e-7, R=1e-3), NoiseSegment(0.7, Q=(1e-5, 2e-6), R=1e-4)))
    sc = Scenario(horizon=1.3, faults=E3_FAULTS, noise=noise, seeds=(0, 3), disturbance=0.1)  # > 1 noise chunk
    blocks = lambda: dict(controller=make_controller("ntsc_ftc", sc.arm), estimator=make_filter("a_aekf", Te=sc.Te),
                          decision=ThresholdDecision())
    r = simulate(sc, **blocks(), feedback="estimate")
    ref = _reference_loop(sc, **blocks(), feedback="estimate")
    for name, want in zip(("x", "y", "u_applied", "x_hat", "rho_hat"), ref):
        np.testing.assert_array_equal(getattr(r, name), want, err_msg=name)
    assert not r.diverged.any()


# -- divergence -----------------------------------------------------------------------------------------------


class _Kick:
    """Process noise of the scenario, plus an infinite kick to run ``seed``'s velocity at time ``at``."""

    def __init__(self, sc, seed, at):
        from fdd_ftc.noise import ProcessNoise

        self.base, self.seed, self.at = ProcessNoise.from_scenario(sc), seed, at

    def reset(self, seeds):
        self.base.reset(seeds)
        self.hit = np.array([s == self.seed for s in seeds])

    def __call__(self, t):
        w = self.base(t).copy()
        if abs(t - self.at) < 1e-9:
            w[self.hit] = np.inf
        return w


def test_a_diverging_run_is_stopped_and_the_others_continue_unchanged():
    sc = SHORT.with_(seeds=(0, 1, 2))
    both = simulate(sc, ComputedTorque(), process_noise=_Kick(sc, seed=1, at=0.2), outputs="all")
    alone = simulate(sc, ComputedTorque(), process_noise=_Kick(sc, seed=1, at=0.2), seeds=[0, 2], outputs="all")
    k = int(round(0.2 / sc.Te)) + 1  # the kick lands in x at the next sample
    np.testing.assert_array_equal(both.diverged_at, [np.inf, both.t[k], np.inf])
    assert list(both.diverged) == [False, True, False]
    for name in ("x", "y", "u", "u_applied"):
        np.testing.assert_array_equal(getattr(both, name)[[0, 2]], getattr(alone, name), err_msg=name)
        assert np.all(np.isfinite(getattr(both, name)[1, :k])), name
        assert np.all(np.isnan(getattr(both, name)[1, k + 1 :])), name
    assert np.isinf(both.x[1, k]).any()  # the first bad sample is kept as it was
    assert np.all(np.isnan(both.extras["control/e"][1, k + 1 :]))


class _NaNFilter:
    """An estimator that returns the measurement, then NaN from sample ``k_bad`` on."""

    def __init__(self, k_bad):
        self.k_bad = k_bad

    def reset(self, batch):
        self.k = 0

    def __call__(self, u_prev, y):
        x_hat = np.concatenate([y, np.zeros_like(y)], 1)
        if self.k >= self.k_bad:
            x_hat[:] = np.nan
        self.k += 1
        return EstimateOutput(x_hat=x_hat, rho_hat=np.zeros_like(y))


def test_a_filter_returning_nan_stops_the_run_at_that_sample():
    r = simulate(SHORT, ComputedTorque(), estimator=_NaNFilter(123), decision=lambda rho: rho > 0.1)
    np.testing.assert_array_equal(r.diverged_at, r.t[123])
    assert np.all(np.isfinite(r.x[:, :124])) and np.all(np.isnan(r.x[:, 124:]))
    assert r.flags[:, 124:].all()  # flags after the stop are raised, as for a NaN residual (Eq. 20)


def test_a_diverging_plant_from_toml_warns_and_still_writes_the_recording(tmp_path, capsys):
    from fdd_ftc.cli import main
    from fdd_ftc.recording import recorded_entities

    toml = tmp_path / "div.toml"
    toml.write_text('name = "div"\nhorizon = 0.5\nseeds = [0, 1]\n[[noise]]\nstart = 0.0\nQ = 1e6\nR = 1e-5\n')
    r = simulate(Scenario.from_toml(toml), ComputedTorque())
    assert r.diverged.all() and np.all(r.diverged_at < 0.1)
    out = tmp_path / "div.rrd"
    assert main(["simulate", str(toml), "--out", str(out), "--no-progress"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all("diverged at t = " in line for line in err)
    assert "seed 1" in err[1]
    assert "events/divergence" in recorded_entities(out)


def test_a_coarse_sample_period_diverges_with_one_warning_per_run_and_exit_0(tmp_path, capsys):
    """Te = 0.5 s: the RK4 plant under computed torque blows up. Decision: `fdd-ftc simulate` exits 0 (the
    recording is written and is the output), warns on stderr once per run with its seed and diverged_at,
    and logs the recorded run's divergence as an event."""
    from fdd_ftc.cli import main
    from fdd_ftc.recording import recorded_entities

    toml = tmp_path / "te.toml"
    toml.write_text('name = "te"\nhorizon = 20.0\nTe = 0.5\nseeds = [3, 7]\n')
    r = simulate(Scenario.from_toml(toml), ComputedTorque())
    assert r.diverged.all()
    k = np.round(r.diverged_at / 0.5).astype(int)  # a sample time, before the horizon
    np.testing.assert_array_equal(r.diverged_at, r.t[k])
    for b in range(2):  # finite up to diverged_at, NaN after it
        assert np.all(np.isfinite(r.x[b, : k[b]])) and not np.all(np.isfinite(r.x[b, k[b]]))
        assert np.all(np.isnan(r.x[b, k[b] + 1 :]))
    out = tmp_path / "te.rrd"
    assert main(["simulate", str(toml), "--out", str(out), "--no-progress"]) == 0
    captured = capsys.readouterr()
    assert captured.out.strip() == str(out) and out.exists()
    err = captured.err.strip().splitlines()
    assert err == [f"fdd-ftc: warning: run {b} (seed {s}) diverged at t = {r.diverged_at[b]:g} s: state, estimate or "
                   "torque not finite; later samples are NaN" for b, s in enumerate((3, 7))]
    assert "events/divergence" in recorded_entities(out)


def test_a_healthy_simulation_prints_no_warning(tmp_path, capsys):
    from fdd_ftc.cli import main

    toml = tmp_path / "ok.toml"
    toml.write_text('name = "ok"\nhorizon = 0.2\nseeds = [0, 1]\n')
    assert main(["simulate", str(toml), "--out", str(tmp_path / "ok.rrd"), "--no-progress"]) == 0
    assert capsys.readouterr().err == ""


def test_many_diverged_runs_give_one_summary_line(tmp_path, capsys):
    from fdd_ftc.cli import main

    toml = tmp_path / "div.toml"
    toml.write_text('name = "div"\nhorizon = 0.1\nseeds = 8\n[[noise]]\nstart = 0.0\nQ = 1e6\nR = 0.0\n')
    assert main(["simulate", str(toml), "--out", str(tmp_path / "d.rrd"), "--no-progress"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("fdd-ftc: warning: 8 of 8 runs diverged")


# -- inputs, outputs and memory -------------------------------------------------------------------------------


@pytest.mark.parametrize("kwargs, field", [
    (dict(controller=None), "controller"),
    (dict(controller=lambda *a: None), "controller"),
    (dict(estimator=object()), "estimator"),
    (dict(decision=3), "decision"),
    (dict(sensor=lambda t, x: x[:, :2]), "sensor"),
    (dict(process_noise=np.zeros(2)), "process_noise"),
    (dict(outputs=("x", "bogus")), "outputs"),
    (dict(outputs=("planner/*",)), "outputs"),
    (dict(outputs=5), "outputs"),
    (dict(seeds=[0, 1.5]), "seeds"),
    (dict(seeds=[2, 2]), "seeds"),
    (dict(seeds=[]), "seeds"),
    (dict(seeds=[True]), "seeds"),
])
def test_wrong_blocks_and_options_are_config_errors(kwargs, field):
    args = {"controller": ComputedTorque(), **kwargs}
    with pytest.raises(ConfigError) as err:
        simulate(SHORT, args.pop("controller"), **args)
    assert err.value.field == field
    with pytest.raises(ConfigError) as err:
        simulate("example.toml", ComputedTorque())
    assert err.value.field == "scenario"


def test_a_huge_batch_is_refused_before_anything_is_allocated(monkeypatch):
    import tracemalloc

    tracemalloc.start()
    with pytest.raises(ConfigError) as err:
        simulate(SHORT.with_(horizon=20.0), ComputedTorque(), seeds=range(10**9))
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert err.value.field == "seeds" and "needs about" in str(err.value) and peak < 10**7
    monkeypatch.setenv("FDD_FTC_MAX_BYTES", "1e5")
    with pytest.raises(ConfigError, match="simulate"):
        simulate(SHORT, ComputedTorque())


def test_fields_not_stored_fail_loudly_and_all_stores_the_same_numbers():
    from fdd_ftc.estimation import make_filter
    from fdd_ftc.loop import OutputNotStoredError

    default = simulate(SHORT, ComputedTorque(), estimator=make_filter("a_aekf"))
    every = simulate(SHORT, ComputedTorque(), estimator=make_filter("a_aekf"), outputs="all")
    with pytest.raises(OutputNotStoredError, match="outputs="):
        default.u
    assert "estimator/p_diag" not in default.extras and "estimator/p_diag" in every.extras
    with pytest.raises(OutputNotStoredError):
        default.extras["estimator/p_diag"]
    with pytest.raises(KeyError):
        default.extras["estimator/never_produced"]
    for name in ("x", "y", "u_applied", "x_hat", "rho_hat"):
        np.testing.assert_array_equal(getattr(default, name), getattr(every, name))
    assert default.flags is None  # no decision block: absent, not "not stored"
    np.testing.assert_array_equal(every.u_applied, np.clip(every.u, -200, 200))
    only = simulate(SHORT, ComputedTorque(), outputs=("u_applied",))
    np.testing.assert_array_equal(only.u_applied, default.u_applied)
    with pytest.raises(OutputNotStoredError):
        only.x
    assert only.run(1).u_applied.shape == (1, SHORT.n_steps + 1, 2)


def test_peak_memory_per_run_step_of_the_closed_loop_is_bounded():
    """E5's closed loop with the default outputs holds at most 200 bytes per run-step (issue 15's target)."""
    import tracemalloc

    from fdd_ftc.control.ftc import make_controller
    from fdd_ftc.estimation import make_filter
    from fdd_ftc.estimation.decision import ThresholdDecision

    sc = example().with_(horizon=2.0, seeds=tuple(range(40)))
    blocks = dict(estimator=make_filter("a_aekf"), decision=ThresholdDecision(), feedback="estimate")
    # compile outside the measurement, the batch split over threads included (D42: 40 runs x a 256-sample chunk)
    simulate(sc.with_(horizon=0.3), make_controller("ntsc_ftc"), **blocks)
    tracemalloc.start()
    r = simulate(sc, make_controller("ntsc_ftc"), **blocks)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    stored = sum(a.nbytes for a in (r.x, r.y, r.u_applied, r.x_hat, r.rho_hat, r.flags, *r.extras.values()))
    per = peak / (len(r.seeds) * r.t.size)
    assert stored / (len(r.seeds) * r.t.size) == 146  # x, y, u_applied, x̂, ρ̂, flags, ψ, ρ̃
    assert per <= 200, per
