"""Batches split over threads (D42, `fdd_ftc.kernels.threads`): the same numbers, bit for bit, as the serial
kernels for any number of slices, and splitting only where it is safe."""

import dataclasses
import os
import threading

import numpy as np
import pytest

import fdd_ftc.kernels.closed_loop as closed_loop
import fdd_ftc.kernels.ekf_step as ekf_step
from fdd_ftc import simulate
from fdd_ftc.control.ftc import make_controller
from fdd_ftc.estimation import run_filter
from fdd_ftc.estimation.decision import ThresholdDecision
from fdd_ftc.experiments.e5_active_ftc import build_filter, scenario
from fdd_ftc.kernels import threads
from fdd_ftc.noise import CHUNK
from fdd_ftc.scenario import Fault

FAULTS = (Fault(actuator=1, magnitude=0.7, start=0.15), Fault(actuator=2, magnitude=0.4, start=0.1, end=0.3, kind="interval"))
RUNS = 7  # slices of 3 and 4 runs (2 threads), or of 1 and 2 (forced to 7 threads below)


@pytest.fixture
def split_counts(monkeypatch):
    """Force splitting at any size (MIN_RUN_STEPS_PER_PART = 1) and count each split kernel's slices."""
    monkeypatch.setattr(threads, "MIN_RUN_STEPS_PER_PART", 1)
    monkeypatch.setattr(threads, "_single", False)
    monkeypatch.setattr(threads, "_pool_pid", None)  # whatever ran before in this process (a fork of a test runner)
    seen = []
    for module, name in ((ekf_step, "ekf_steps_split"), (closed_loop, "closed_loop_split")):
        real = getattr(module, name)
        monkeypatch.setattr(module, name, lambda n, *a, _real=real, _name=name: (seen.append((_name, n)), _real(n, *a))[1])
    return seen


def _serial(monkeypatch, call):
    with monkeypatch.context() as m:
        m.setattr(threads, "_single", True)
        return call()


def _records(seed=0):
    rng = np.random.default_rng(seed)
    u = rng.normal(0.0, 2.0, (RUNS, 300, 2))
    y = rng.normal(0.0, 1e-2, (RUNS, 300, 2))
    y[:, 40:45] = np.nan  # a dropout in every run
    y[5, 120:] *= 1e155  # run 5 diverges: its slice stops it, the others go on
    return u, y


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("name, settings", [("ekf", {}), ("a_ekf", {}), ("aekf", {}), ("a_aekf", {}),
                                            ("a_aekf", {"guard": "eig_clip", "q_shape": "diagonal"})])
def test_run_filter_split_over_threads_equals_the_serial_kernel(monkeypatch, split_counts, name, settings):
    u, y = _records()
    split = run_filter(name, u, y, Te=1e-3, **settings)
    assert split_counts and all(n >= 2 for _, n in split_counts)
    serial = _serial(monkeypatch, lambda: run_filter(name, u, y, Te=1e-3, **settings))
    assert split.diverged.tolist() == serial.diverged.tolist() and split.diverged[5]
    for field in dataclasses.fields(serial):
        a, b = getattr(split, field.name), getattr(serial, field.name)
        if isinstance(b, np.ndarray):
            assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), field.name  # bit for bit, NaN included


@pytest.mark.parametrize("slices", [2, RUNS])
def test_the_closed_loop_split_over_threads_equals_the_serial_kernel(monkeypatch, split_counts, slices):
    monkeypatch.setattr(threads.numba, "get_num_threads", lambda: slices)  # more slices than threads: still correct
    sc = scenario(0.3, FAULTS, range(RUNS))
    kw = dict(decision=ThresholdDecision(), feedback="estimate", outputs=("x", "y", "u", "u_applied", "x_hat", "rho_hat",
                                                                          "flags", "control/psi", "control/rho_used"))

    def run():
        return simulate(sc, make_controller("ntsc_ftc", sc.arm), estimator=build_filter(sc), **kw)

    split = run()
    assert set(split_counts) == {("closed_loop_split", slices)}  # the compiled loop, split: no filter call of its own
    serial = _serial(monkeypatch, run)
    assert split.flags.any()  # faults flagged and the torque reconfigured: the case is not trivial
    for name in ("x", "y", "u", "u_applied", "x_hat", "rho_hat", "flags"):
        assert getattr(split, name).tobytes() == getattr(serial, name).tobytes(), name
    for key in serial.extras:
        assert split.extras[key].tobytes() == serial.extras[key].tobytes(), key


def test_the_compiled_loop_splits_each_chunk_by_its_own_samples_and_a_single_run_not_at_all(monkeypatch, split_counts):
    asked = []
    real = threads.parts
    monkeypatch.setattr(threads, "parts", lambda runs, steps: (asked.append((runs, steps)), real(runs, steps))[1])
    kw = dict(decision=ThresholdDecision(), feedback="estimate")
    sc = scenario(0.3, FAULTS, range(RUNS))
    simulate(sc, make_controller("ntsc_ftc", sc.arm), estimator=build_filter(sc), **kw)
    n = sc.n_steps + 1  # samples 0..N in chunks of CHUNK: the last one shorter
    assert asked == [(RUNS, min(CHUNK, n - k0)) for k0 in range(0, n, CHUNK)] and len(asked) == 2
    assert split_counts == [("closed_loop_split", 2)] * 2
    split_counts.clear()
    one = scenario(0.3, FAULTS, range(1))
    simulate(one, make_controller("ntsc_ftc", one.arm), estimator=build_filter(one), **kw)
    assert split_counts == []  # one run: the serial kernel, the split kernel never entered


def test_small_calls_and_single_runs_stay_serial(monkeypatch):
    monkeypatch.setattr(threads, "_single", False)
    monkeypatch.setattr(threads, "_pool_pid", None)
    monkeypatch.setattr(threads.numba, "get_num_threads", lambda: 8)
    step = threads.MIN_RUN_STEPS_PER_PART
    assert threads.parts(1, 10**9) == 1  # one run cannot be split
    assert threads.parts(2, step - 1) == 1  # 2 x (step - 1) run-steps: less than two slices' worth
    assert threads.parts(2, step) == 2
    assert threads.parts(3, 10 * step) == 3  # never more slices than runs
    assert threads.parts(100, 10 * step) == 8  # nor than threads


def test_no_split_in_a_pool_worker_or_off_the_main_thread(monkeypatch):
    monkeypatch.setattr(threads, "_single", False)
    monkeypatch.setattr(threads, "_pool_pid", None)
    monkeypatch.setattr(threads.numba, "get_num_threads", lambda: 2)
    big = (1000, 1000)
    assert threads.parts(*big) == 2
    seen = []
    worker = threading.Thread(target=lambda: seen.append(threads.parts(*big)))
    worker.start()
    worker.join()
    assert seen == [1]  # a Dask worker's task thread, or any other thread: numba's pool is not thread-safe
    threads.single_threaded()
    assert threads._single and threads.parts(*big) == 1


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_no_split_in_a_child_forked_after_the_pool_started(monkeypatch):
    monkeypatch.setattr(threads, "_single", False)
    monkeypatch.setattr(threads, "_pool_pid", None)
    monkeypatch.setattr(threads.numba, "get_num_threads", lambda: 2)
    assert threads.parts(1000, 1000) == 2 and threads._pool_pid == os.getpid()
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: report its answer through the pipe, never return into pytest
        os.write(write, bytes([threads.parts(1000, 1000)]))
        os._exit(0)
    os.close(write)
    answer = os.read(read, 1)
    os.waitpid(pid, 0)
    assert answer == bytes([1])


def test_run_filter_splits_its_runs_not_its_states_and_a_single_run_not_at_all(monkeypatch, split_counts):
    monkeypatch.setattr(threads.numba, "get_num_threads", lambda: 16)
    u, y = _records()
    run_filter("a_aekf", u, y, Te=1e-3)  # 7 runs of 6 states: one slice per run (16 threads), not per state
    assert split_counts == [("ekf_steps_split", RUNS)]
    split_counts.clear()
    run_filter("a_aekf", u[:1], y[:1], Te=1e-3)  # one run: the serial kernel, the split kernel never entered
    assert split_counts == []


def test_the_slice_count_is_a_whole_number(monkeypatch):
    monkeypatch.setattr(threads, "_single", False)
    monkeypatch.setattr(threads, "_pool_pid", None)
    monkeypatch.setattr(threads.numba, "get_num_threads", lambda: 8)
    n = threads.parts(10, threads.MIN_RUN_STEPS_PER_PART // 4)  # 2.5 slices' worth of run-steps: 2 slices
    assert n == 2 and isinstance(n, int)
