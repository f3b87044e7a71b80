"""The scenarios shipped under reproduce/scenarios/ load, simulate (whole horizon) and do what their comments say."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fdd_ftc.cli import main
from fdd_ftc.control import ComputedTorque
from fdd_ftc.loop import simulate
from fdd_ftc.recording import recorded_entities
from fdd_ftc.scenario import Scenario

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = sorted((ROOT / "reproduce/scenarios").glob("*.toml"))
NEW = ("near_total_loss", "simultaneous_faults", "fault_during_noise_change", "sensor_dropouts")


def load(name: str) -> Scenario:
    return Scenario.from_toml(ROOT / f"reproduce/scenarios/{name}.toml")


@pytest.fixture(scope="module")
def runs():
    """One seed of each new scenario over its whole horizon (computed torque on the true state, as `simulate`)."""
    out = {}
    for name in NEW:
        sc = load(name)
        out[name] = simulate(sc, ComputedTorque(sc.arm), seeds=sc.seeds[:1])
    return out


def test_every_shipped_scenario_loads_and_round_trips():
    assert {p.stem for p in SHIPPED} >= {"example", *NEW}
    for path in SHIPPED:
        sc = Scenario.from_toml(path)
        assert sc.name == path.stem
        assert Scenario.from_dict(sc.to_dict()) == sc


@pytest.mark.parametrize("name", NEW)
def test_each_new_scenario_simulates_its_whole_horizon_finitely(runs, name):
    sc, res = load(name), runs[name]
    assert res.x.shape == (1, sc.n_steps + 1, 4) and res.t[-1] == pytest.approx(sc.horizon)
    assert np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.u_applied))
    np.testing.assert_array_equal(res.rho, sc.rho(res.t))  # the plant saw the scenario's fault schedule


def _index(sc: Scenario, t: float) -> int:
    return int(round(t / sc.Te))


def test_near_total_loss_keeps_five_percent_of_actuator_1(runs):
    sc, res = load("near_total_loss"), runs["near_total_loss"]
    k = _index(sc, 5.0)
    np.testing.assert_array_equal(res.rho[:k, 0], 0.0)
    np.testing.assert_array_equal(res.rho[k:, 0], 0.95)
    np.testing.assert_array_equal(res.rho[:, 1], 0.0)
    e = res.x[0, :, 0] - res.theta_d[:, 0]
    before, after = np.sqrt(np.mean(e[1000:k] ** 2)), np.sqrt(np.mean(e[k + 1000:] ** 2))
    assert after > 10 * before  # 5 % of the torque cannot hold the reference: the loss is felt


def test_simultaneous_faults_start_on_the_same_sample(runs):
    sc, res = load("simultaneous_faults"), runs["simultaneous_faults"]
    first = [int(np.argmax(res.rho[:, j] > 0)) for j in range(2)]
    assert first[0] == first[1] == _index(sc, 8.0)
    assert res.rho[_index(sc, 14.0) - 1, 1] == 0.6 and res.rho[_index(sc, 14.0), 1] == 0.0
    assert res.rho[-1, 0] == 0.5


def test_fault_during_noise_change_hits_the_change_and_the_noise_follows_the_schedule(runs):
    sc, res = load("fault_during_noise_change"), runs["fault_during_noise_change"]
    seg = sc.noise.segment_index(res.t)
    k = _index(sc, 5.0)
    assert int(np.argmax(seg == 1)) == k == int(np.argmax(res.rho[:, 1] > 0))  # the step falls on the change
    assert 0.0 < res.rho[k, 0] < 0.6 and res.rho[k, 0] == pytest.approx(0.3)  # the ramp is halfway through it
    v = res.y[0] - res.x[0, :, :2]  # the measurement noise drawn (y = θ + v, D4)
    for (a, b), r in (((0.0, 5.0), 1e-6), ((5.0, 15.0), 1e-3), ((15.0, 20.0), 1e-6)):
        part = v[_index(sc, a):_index(sc, b)]
        # sample variance of >= 5000 normal draws: relative standard error sqrt(2/n) <= 2 %; 10 % is 5 sigma
        np.testing.assert_allclose(part.var(axis=0), r, rtol=0.10)


def test_a_shipped_scenario_through_the_cli(tmp_path, capsys):
    short = tmp_path / "simultaneous_faults.toml"
    text = (ROOT / "reproduce/scenarios/simultaneous_faults.toml").read_text(encoding="utf-8")
    short.write_text(text.replace("horizon = 20.0", "horizon = 9.0"), encoding="utf-8")  # past the faults
    out = tmp_path / "sim.rrd"
    assert main(["simulate", str(short), "--out", str(out), "--seeds", "1", "--no-progress"]) == 0, capsys.readouterr().err
    assert "truth/theta1" in recorded_entities(out)


def test_sensor_dropouts_reach_the_filter_as_missing_samples():
    """The dropout scenario loses samples (NaN in y; encoder 2 out on [6, 7) s). The AEKF in the loop (true R,
    Q̂0 = 1e-6) predicts through them: random dropouts cost it almost nothing before the fault, and it still
    diagnoses ρ1 = 0.5 after it as well as with a perfect sensor."""
    from fdd_ftc.estimation import make_filter
    from fdd_ftc.sensor import SensorConfig

    sc = load("sensor_dropouts")

    def run(s):
        est = make_filter("aekf", Te=s.Te, x0=(*s.x_hat0, 0.0, 0.0), Q0=1e-6, R0=1e-3, params=s.arm)
        return simulate(s, ComputedTorque(s.arm), seeds=s.seeds[:1], estimator=est)

    full, plain = run(sc), run(sc.with_(sensor=SensorConfig()))
    random_only = run(sc.with_(sensor=SensorConfig(dropout_probability=sc.sensor.dropout_probability)))
    lost = np.isnan(full.y[0])
    out = (full.t >= 6.0) & (full.t < 7.0)
    assert lost[out, 1].all() and not lost[out, 0].all()
    assert 0.005 < lost[~out].mean() < 0.04  # ~2 % at random elsewhere
    assert np.all(np.isfinite(full.x_hat)) and not full.diverged.any()
    pre = (full.t > 1.0) & (full.t < 10.0)
    angle_err = lambda r: np.abs(r.x_hat[0, :, :2] - r.x[0, :, :2])[pre].max()
    assert angle_err(random_only) < 1.2 * angle_err(plain) + 1e-3
    assert angle_err(full) < 0.3  # rad, through the outage and the spikes
    late = full.t > 12.0
    for r in (full, plain):
        assert np.abs(r.rho_hat[0] - r.rho)[late].max() < 0.05


def test_shipped_arm_scenario_loads_and_does_what_its_comments_say():
    """reproduce/scenarios/arms/ur5_example.toml: a UR5 scenario (issue 13) with the faults its comments name,
    run by the same `simulate`; the exact-tracking torque of its reference stays within each URDF limit."""
    from fdd_ftc.arm_scenario import ArmScenario

    path = ROOT / "reproduce/scenarios/arms/ur5_example.toml"
    sc = ArmScenario.from_toml(path)
    assert sc.name == path.stem and sc.n == 6 and sc.n_steps == 4000
    rho = sc.rho([1.0, 1.5, 2.5, 3.5])
    np.testing.assert_array_equal(rho[:, 1], [0.0, 0.0, 0.7, 0.7])  # shoulder lift: 70 % from 2 s on
    np.testing.assert_array_equal(rho[:, 2], [0.0, 0.4, 0.4, 0.0])  # elbow: 40 % in [1.2, 3.2) s
    q, dq, ddq = sc.reference.sample(sc.times()[::10])
    assert (np.abs(sc.arm.inverse_dynamics(q, dq, ddq)) < sc.tau_max).all()
    res = simulate(sc.with_(horizon=0.05), ComputedTorque(arm=sc.arm), seeds=[0])
    assert res.x.shape == (1, 51, 12) and np.isfinite(res.x).all()
