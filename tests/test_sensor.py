"""The sensor and process-noise blocks: D4 noise, dropouts, spikes, sensor events, plugging user blocks."""

import numpy as np
import pytest

from fdd_ftc import ConfigError, simulate
from fdd_ftc.blocks import SensorOutput
from fdd_ftc.control import ComputedTorque
from fdd_ftc.estimation import make_filter
from fdd_ftc.noise import CHUNK, ProcessNoise, WhiteNoise, apply_factor, covariance_factor
from fdd_ftc.paper_scenarios import constant_noise, example
from fdd_ftc.scenario import NoiseSchedule, NoiseSegment, Scenario
from fdd_ftc.sensor import EncoderSensor, SensorConfig, SensorEvent

SC = example().with_(horizon=0.8, seeds=(0, 1, 2, 3))


def _measurement_noise(r):
    return r.y - r.x[..., :2]


def test_element_wise_factor_product_is_the_matrix_product():
    rng = np.random.default_rng(0)
    A = rng.standard_normal((2, 2))
    L = covariance_factor(A @ A.T + 0.1 * np.eye(2))
    np.testing.assert_allclose(L @ L.T, A @ A.T + 0.1 * np.eye(2), rtol=1e-12)
    z = rng.standard_normal((3, 5, 2))
    v = apply_factor(np.broadcast_to(L, (5, 2, 2)), z)
    np.testing.assert_allclose(v, np.swapaxes(z @ L.T, 0, 1), rtol=1e-14, atol=1e-15)


def test_full_covariance_noise_does_not_depend_on_the_batch():
    """BLAS would give a run last-bit different noise in a batch of 1 and of 4; the element-wise product does not."""
    sc = SC.with_(noise=NoiseSchedule((NoiseSegment(0.0, Q=((2e-4, 1e-4), (1e-4, 3e-4)), R=((1e-4, -5e-5), (-5e-5, 2e-4))),)))
    batch = simulate(sc, ComputedTorque())
    for i, s in enumerate(sc.seeds):
        one = simulate(sc, ComputedTorque(), seeds=[s])
        np.testing.assert_array_equal(batch.y[i], one.y[0])
        np.testing.assert_array_equal(batch.x[i], one.x[0])


def test_own_and_shared_white_noise_give_the_same_numbers():
    shared = simulate(SC, ComputedTorque())
    own = simulate(SC, ComputedTorque(), sensor=EncoderSensor.from_scenario(SC), process_noise=ProcessNoise.from_scenario(SC))
    np.testing.assert_array_equal(shared.y, own.y)
    np.testing.assert_array_equal(shared.x, own.x)
    w = WhiteNoise([0])
    w.chunk(0)
    with pytest.raises(RuntimeError, match="in order"):
        w.chunk(2)


def test_random_dropouts_have_the_rate_and_leave_the_noise_unchanged():
    p = 0.1
    plain = simulate(SC, ComputedTorque())
    lossy = simulate(SC.with_(sensor=SensorConfig(dropout_probability=(p, 0.0))), ComputedTorque())
    lost = np.isnan(lossy.y)
    n = lost[..., 0].size
    assert abs(lost[..., 0].mean() - p) < 5 * np.sqrt(p * (1 - p) / n)  # binomial, 5 sigma
    assert not lost[..., 1].any()
    np.testing.assert_array_equal(lossy.y[~lost], plain.y[~lost])  # the noise values did not move
    np.testing.assert_array_equal(lossy.x, plain.x)  # computed torque on the true state never sees y


def test_spikes_have_the_size_the_rate_and_do_not_move_with_dropouts():
    cfg = SensorConfig(spike_probability=0.05, spike_size=(0.5, 0.25))
    plain = simulate(SC, ComputedTorque())
    spiky = simulate(SC.with_(sensor=cfg), ComputedTorque())
    d = spiky.y - plain.y
    hit = d != 0
    np.testing.assert_allclose(np.abs(d[..., 0][hit[..., 0]]), 0.5, rtol=1e-9)
    np.testing.assert_allclose(np.abs(d[..., 1][hit[..., 1]]), 0.25, rtol=1e-9)
    n = hit[..., 0].size
    for i in range(2):
        assert abs(hit[..., i].mean() - 0.05) < 5 * np.sqrt(0.05 * 0.95 / n)
        signs = np.sign(d[..., i][hit[..., i]])
        assert abs(signs.mean()) < 5 / np.sqrt(signs.size)
    both = simulate(SC.with_(sensor=SensorConfig(spike_probability=0.05, spike_size=(0.5, 0.25), dropout_probability=0.2)),
                    ComputedTorque())
    kept = ~np.isnan(both.y)
    np.testing.assert_array_equal(both.y[kept], spiky.y[kept])


def test_events_bias_stuck_and_planned_dropout():
    Te = SC.Te
    cfg = SensorConfig(events=(
        SensorEvent(1, "bias", start=0.1, end=0.3, value=0.02),
        SensorEvent(2, "stuck", start=0.2, end=0.5),
        SensorEvent(1, "dropout", start=0.6),
    ))
    plain = simulate(SC, ComputedTorque())
    r = simulate(SC.with_(sensor=cfg), ComputedTorque())
    t = r.t
    on = (t >= 0.1) & (t < 0.3)
    np.testing.assert_allclose((r.y - plain.y)[:, on, 0], 0.02, rtol=1e-9)
    k_stuck = int(round(0.2 / Te))
    stuck = (t >= 0.2) & (t < 0.5)
    np.testing.assert_array_equal(r.y[:, stuck, 1], np.repeat(plain.y[:, k_stuck - 1 : k_stuck, 1], stuck.sum(), 1))
    np.testing.assert_array_equal(r.y[:, ~stuck, 1], plain.y[:, ~stuck, 1])
    assert np.isnan(r.y[:, t >= 0.6, 0]).all() and not np.isnan(r.y[:, t < 0.6]).any()
    assert not r.diverged.any()  # a NaN measurement is not divergence


class StuckEncoder:
    """A user-defined sensor: exact encoders, encoder ``i`` frozen at its value at time ``at``."""

    def __init__(self, i, at):
        self.i, self.at = i, at

    def reset(self, seeds):
        self.held = None

    def __call__(self, t, x):
        y = x[:, :2].copy()
        if t >= self.at:
            if self.held is None:
                self.held = y[:, self.i].copy()
            y[:, self.i] = self.held
        return SensorOutput(y, extras={"stuck": np.full((len(y), 1), float(t >= self.at))})


def test_a_user_sensor_block_plugs_into_simulate():
    sc = SC.with_(seeds=(0, 1))
    plain = simulate(sc, ComputedTorque())
    r = simulate(sc, ComputedTorque(), sensor=StuckEncoder(0, 0.3), estimator=make_filter("a_aekf"),
                 outputs=("x", "y", "x_hat", "sensor/*"))
    k = int(round(0.3 / sc.Te))
    assert np.all(r.y[:, k:, 0] == r.y[:, k : k + 1, 0]) and np.all(np.diff(r.x[:, k:, 0], axis=1) != 0)
    np.testing.assert_array_equal(r.y[:, :, 1], r.x[:, :, 1])  # the other encoder is exact (no noise)
    np.testing.assert_array_equal(r.x, plain.x)  # the controller on the true state is not affected
    assert r.extras["sensor/stuck"][:, k:].all() and not r.extras["sensor/stuck"][:, :k].any()
    # the estimator sees the frozen encoder: its θ̂1 drifts away from the truth while θ̂2 does not
    err = np.abs(r.x_hat - r.x)[:, -1]
    assert np.all(err[:, 0] > 10 * err[:, 1])


def test_sensor_table_from_toml_and_round_trip(tmp_path):
    toml = tmp_path / "s.toml"
    toml.write_text(
        'horizon = 0.2\n[sensor]\ndropout_probability = [0.01, 0.02]\nspike_probability = 0.001\nspike_size = 0.1\n'
        '[[sensor.events]]\nencoder = 2\nkind = "bias"\nstart = 0.05\nvalue = 0.01\n'
    )
    sc = Scenario.from_toml(toml)
    assert sc.sensor.dropout_probability == (0.01, 0.02) and sc.sensor.spike_size == (0.1, 0.1)
    assert sc.sensor.events == (SensorEvent(2, "bias", 0.05, None, 0.01),)
    assert Scenario.from_dict(sc.to_dict()) == sc
    assert Scenario.from_dict(Scenario().to_dict()).sensor == SensorConfig()


@pytest.mark.parametrize("table, field", [
    ({"dropout_probability": 1.5}, "sensor.dropout_probability"),
    ({"dropout_probability": [0.1]}, "sensor.dropout_probability"),
    ({"spike_probability": True}, "sensor.spike_probability"),
    ({"spike_size": -1}, "sensor.spike_size"),
    ({"bogus": 1}, "sensor.bogus"),
    ({"events": {"encoder": 1}}, "sensor.events"),
    ({"events": [{"encoder": 3, "kind": "bias"}]}, "sensor.events[0].encoder"),
    ({"events": [{"encoder": 1, "kind": "frozen"}]}, "sensor.events[0].kind"),
    ({"events": [{"encoder": 1, "kind": "bias", "start": 2.0, "end": 1.0}]}, "sensor.events[0].end"),
    ({"events": [{"encoder": 1, "kind": "stuck", "value": 0.1}]}, "sensor.events[0].value"),
    ({"events": [{"kind": "stuck"}]}, "sensor.events[0]"),
    ({"events": [{"encoder": 1, "kind": "stuck", "colour": 1}]}, "sensor.events[0].colour"),
    ([1, 2], "sensor"),
])
def test_bad_sensor_tables_name_the_field(table, field):
    with pytest.raises(ConfigError) as err:
        Scenario.from_dict({"sensor": table})
    assert err.value.field == field
    with pytest.raises(ConfigError) as err:
        Scenario(sensor={"dropout_probability": 0.1})
    assert err.value.field == "sensor"


def test_measurement_noise_covariance_per_segment_across_chunks():
    """R switches inside the second noise chunk; each segment's sample covariance matches its R."""
    start = (CHUNK + 37) * 1e-3
    sc = Scenario(horizon=2.5 * CHUNK * 1e-3, noise=NoiseSchedule((NoiseSegment(0.0, R=1e-4), NoiseSegment(start, R=9e-4))),
                  x0=(0.0, 1.0, 0.0, 0.0), seeds=tuple(range(8)))
    r = simulate(sc, ComputedTorque())
    v = _measurement_noise(r)
    for mask, var in ((r.t < start, 1e-4), (r.t >= start, 9e-4)):
        s = v[:, mask].reshape(-1, 2)
        np.testing.assert_allclose(s.var(axis=0), var, rtol=5 * np.sqrt(2 / len(s)))
    assert np.all(constant_noise(0.0, 1e-4).segments[0].R == ((1e-4, 0.0), (0.0, 1e-4)))
