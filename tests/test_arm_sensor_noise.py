"""n-joint sensor events, time-varying noise and disturbance in `simulate` (issue 13, D35).

- n = 2 (the analytic arm as an `ArmScenario`) gives the 2-DoF loop's numbers for a noise schedule with a
  full covariance, bias/stuck/dropout events, random dropouts and spikes, and the D6 disturbance.
- UR5: a batch of seeds gives each seed's numbers alone with all of them on; the events act on the encoder
  and interval they name.
- The generalised disturbance has ‖d(t)‖ = dm at every t; TOML fields parse and bad ones name the field.
"""

import math

import numpy as np
import pytest

from fdd_ftc.arm import AnalyticArm
from fdd_ftc.arm_scenario import ArmScenario, load_arm
from fdd_ftc.control.ntsc import NTSC
from fdd_ftc.errors import ConfigError
from fdd_ftc.estimation.ekf import FilterConfig
from fdd_ftc.loop import simulate
from fdd_ftc.params import ArmParams
from fdd_ftc.plant import Plant
from fdd_ftc.reference import Reference
from fdd_ftc.scenario import Fault, NoiseSchedule, NoiseSegment, Scenario
from fdd_ftc.sensor import SensorConfig, SensorEvent

P = ArmParams()


def _sensor(n):
    ev = (SensorEvent(1, "bias", 0.05, 0.15, value=0.02, n_encoders=n), SensorEvent(2, "stuck", 0.1, 0.2, n_encoders=n),
          SensorEvent(n, "dropout", 0.22, 0.25, n_encoders=n))
    return SensorConfig(dropout_probability=0.02, spike_probability=0.01, spike_size=0.05, events=ev, n_encoders=n)


def test_n2_arm_path_equals_the_2dof_path_with_schedule_events_and_disturbance():
    seeds, horizon, dm = (0, 1, 2), 0.3, 0.1
    full = ((2e-6, 5e-7), (5e-7, 1e-6))
    segs = lambda n: NoiseSchedule((NoiseSegment(0.0, Q=1e-7, R=1e-4, n_joints=n),
                                    NoiseSegment(0.12, Q=full, R=(1e-3, 3e-4), n_joints=n)))
    faults = (Fault(1, 0.5, 0.1),)
    sc = Scenario(horizon=horizon, faults=faults, noise=segs(2), sensor=_sensor(2), disturbance=dm, seeds=seeds)
    asc = ArmScenario(arm_model=AnalyticArm(P), horizon=horizon, reference=sc.reference, x0=sc.x0, x_hat0=sc.x_hat0,
                      faults=faults, noise=segs(2), sensor=_sensor(2), disturbance=dm, u_max=200.0, seeds=seeds)

    def est(arm):
        return FilterConfig(name="a_aekf", arm=arm, Q0=1e-6, R0=1e-4).build()

    ref = simulate(sc, NTSC(P), estimator=est(None), feedback="estimate")
    gen = simulate(asc, NTSC(P, arm=asc.arm), estimator=est(asc.arm), feedback="estimate")
    np.testing.assert_array_equal(gen.y[:, 0], ref.y[:, 0])  # the same noise, spikes and dropouts at k = 0
    assert np.array_equal(np.isnan(gen.y), np.isnan(ref.y)) and np.isnan(gen.y).any()  # dropouts where the 2-DoF has them
    np.testing.assert_allclose(gen.y, ref.y, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(gen.x, ref.x, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(gen.x_hat, ref.x_hat, rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(gen.u_applied, ref.u_applied, rtol=1e-7, atol=1e-7)
    # the disturbance is D6's on two joints (to round-off: sin(2t + π/2) for cos 2t)
    t = np.linspace(0.0, 3.0, 301)
    np.testing.assert_allclose(asc.plant().disturbance(t), Plant(disturbance_amplitude=dm).disturbance(t), rtol=0, atol=1e-15)


@pytest.mark.parametrize("n", [3, 6, 7])
def test_disturbance_norm_is_dm_at_every_instant(n):
    from fdd_ftc.arm_scenario import ArmPlant

    arm = load_arm("ur5", None) if n == 6 else _FakeArm(n)  # the formula needs only the joint count
    d = ArmPlant(arm, np.full(n, np.inf), 0.3).disturbance(np.linspace(0.0, 10.0, 1001))
    assert d.shape == (1001, n)
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 0.3, rtol=1e-12)


class _FakeArm:
    def __init__(self, n):
        self.n = n


def _ur5_scenario(**kw):
    ref = Reference(amplitude=(0.3,) * 6, omega=(0.5, 0.6, 0.7, 0.8, 0.9, 1.0), phase=(0.0,) * 6,
                    offset=(0.0, -math.pi / 2, 0.0, -math.pi / 2, 0.0, 0.0))
    return ArmScenario(robot="ur5", horizon=0.04, reference=ref, **kw)


def test_ur5_batch_equals_each_seed_alone_with_events_schedule_and_disturbance():
    n = 6
    sensor = SensorConfig(dropout_probability=0.05, spike_probability=0.05, spike_size=0.1, n_encoders=n,
                          events=(SensorEvent(4, "stuck", 0.01, 0.02, n_encoders=n), SensorEvent(6, "bias", 0.0, value=0.1, n_encoders=n),
                                  SensorEvent(2, "dropout", 0.03, n_encoders=n)))
    noise = NoiseSchedule((NoiseSegment(0.0, Q=1e-7, R=1e-3, n_joints=n), NoiseSegment(0.02, Q=1e-6, R=[1e-4] * 3 + [1e-2] * 3, n_joints=n)))
    sc = _ur5_scenario(noise=noise, sensor=sensor, disturbance=0.5, seeds=(0, 1, 2))
    ur5 = sc.arm

    def run(seeds):
        return simulate(sc, NTSC(arm=ur5), estimator=FilterConfig(name="a_aekf", arm=ur5, Q0=1e-6, R0=1e-3).build(),
                            feedback="estimate", seeds=seeds)

    batch = run((0, 1, 2))
    for i, s in enumerate((0, 1, 2)):
        one = run((s,))
        for name in ("x", "y", "u_applied", "x_hat"):
            np.testing.assert_allclose(getattr(batch, name)[i], getattr(one, name)[0], rtol=1e-12, atol=1e-12, err_msg=name)
    t, y = batch.t, batch.y
    stuck = (t >= 0.01) & (t < 0.02)
    k0 = np.flatnonzero(stuck)[0]
    spiked_or_lost = np.isnan(y[:, :, 3])
    held = y[:, k0 - 1, 3][:, None]  # encoder 4 repeats its last output before the event
    assert np.all((y[:, stuck, 3] == held) | spiked_or_lost[:, stuck] | (np.abs(y[:, stuck, 3] - held) == pytest.approx(0.1)))
    assert np.isnan(y[:, t >= 0.03, 1]).all() and not np.isnan(y[:, t < 0.03, 1]).all()
    # encoder 6's bias: y − θ averages +0.1 over the run (noise 1e-3 .. 1e-2 variance, spikes ±0.1)
    err = y[:, :, 5] - batch.x[:, :, 5]
    assert abs(np.nanmean(err) - 0.1) < 0.05 and abs(np.nanmean(y[:, :, 4] - batch.x[:, :, 4])) < 0.05


def test_constant_noise_keeps_the_per_joint_numbers():
    """Per-joint Q, R (no schedule): v_k = √r_i z_i exactly as before D35, whatever the ordering of r."""
    R = (1e-3, 1e-5, 1e-4, 1e-2, 1e-6, 1e-3)
    sc = _ur5_scenario(R=R, seeds=(4,))
    res = simulate(sc, NTSC(arm=sc.arm))
    z = np.random.default_rng(4).standard_normal((256, 12))
    np.testing.assert_array_equal(res.y[0, 0], np.array(sc.x0[:6]) + np.sqrt(R) * z[0, 6:])


def test_toml_noise_sensor_and_disturbance(tmp_path):
    top, arm = 'horizon = 0.01\n', '[arm]\nrobot = "ur5"\n'  # TOML: top-level keys before the tables
    (tmp_path / "ok.toml").write_text(
        top + 'disturbance = 0.2\n' + arm + '[[noise]]\nstart = 0.0\nQ = 1e-7\nR = [1e-3, 1e-3, 1e-3, 1e-4, 1e-4, 1e-4]\n'
        '[[noise]]\nstart = 0.005\nQ = 1e-6\nR = 1e-2\n[sensor]\ndropout_probability = 0.01\n'
        '[[sensor.events]]\nencoder = 6\nkind = "stuck"\nstart = 0.002\n')
    sc = ArmScenario.from_toml(tmp_path / "ok.toml")
    assert sc.disturbance == 0.2 and len(sc.noise.segments) == 2 and sc.noise.segments[0].R[3][3] == 1e-4
    assert sc.sensor.dropout_probability == (0.01,) * 6 and sc.sensor.events[0].encoder == 6
    res = simulate(sc, NTSC(arm=sc.arm))
    assert res.y.shape == (1, 11, 6)
    bad = {
        top + 'Q = 1e-7\n' + arm + '[[noise]]\nstart = 0.0\nR = 1e-3\n': "noise",
        top + arm + '[[noise]]\nstart = 0.0\nR = [1e-3, 1e-3]\n': "noise[0].R",
        top + arm + '[[noise]]\nstart = 0.0\nR = 1e-3\nspeed = 1\n': "noise[0].speed",
        top + arm + '[[noise]]\nstart = 0.1\n': "noise[0].start",
        top + arm + '[sensor]\ndropout_probability = [0.1, 0.1]\n': "sensor.dropout_probability",
        top + arm + '[[sensor.events]]\nencoder = 7\nkind = "stuck"\n': "sensor.events[0].encoder",
        top + arm + '[[sensor.events]]\nencoder = 1\nkind = "melt"\n': "sensor.events[0].kind",
        top + 'disturbance = -1\n' + arm: "disturbance",
    }
    for text, field in bad.items():
        (tmp_path / "bad.toml").write_text(text)
        with pytest.raises(ConfigError) as err:
            ArmScenario.from_toml(tmp_path / "bad.toml")
        assert err.value.field == field, (text, err.value)
    with pytest.raises(ConfigError, match="encoder"):
        SensorEvent(3, "stuck")  # the paper's two encoders keep their check
    with pytest.raises(ConfigError) as err:
        ArmScenario(robot="ur5", horizon=0.01, sensor=SensorConfig())  # a 2-encoder sensor on the UR5
    assert err.value.field == "sensor"
