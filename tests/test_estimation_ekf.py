"""The batched EKF/A-EKF block: D9 agreement with filterpy, batching, the Estimator protocol, bad input."""

import warnings

import numpy as np
import pytest

from fdd_ftc.blocks import EstimateOutput, Estimator
from fdd_ftc.control import ComputedTorque
from fdd_ftc.errors import ConfigError
from fdd_ftc.estimation import AdaptiveEKF, ArmEulerModel, FilterConfig, make_filter, run_filter
from fdd_ftc.estimation.ekf import (ADAPT, DIVERGENCE_TOL, EXTRA_NAMES, FILTER_KINDS, GUARD_TRIGGERS, GUARDS, Q_SHAPES,
                                    SETTINGS, _floors, q_mask)
from fdd_ftc.estimation.filterpy_baseline import run_filterpy_ekf
from fdd_ftc.loop import simulate
from fdd_ftc.paper_scenarios import constant_noise
from fdd_ftc.scenario import Scenario


@pytest.fixture(scope="module")
def recorded():
    """1.5 s of computed-torque tracking with a fault at 0.5 s (the E3 set-up, shortened), 3 seeds."""
    from fdd_ftc.scenario import Fault

    sc = Scenario(
        name="est-test", horizon=1.5, noise=constant_noise(1e-6, 1e-4), seeds=(0, 1, 2),
        faults=(Fault(actuator=1, magnitude=0.5, start=0.5),),
    )
    res = simulate(sc, ComputedTorque(sc.arm))
    return sc, res


@pytest.mark.parametrize("name", ["ekf", "aekf"])
def test_project_filter_without_adaptation_equals_filterpy(recorded, name):
    """D9: same data, same model, same Q, R -> the same estimates and covariances to round-off."""
    sc, res = recorded
    settings = dict(Q0=1e-6, R0=1e-4)
    ours = run_filter(name, res.u_applied[:2], res.y[:2], Te=sc.Te, **settings)
    model = ArmEulerModel(Te=sc.Te, augmented=name == "aekf")
    xs, Ps = run_filterpy_ekf(model, res.u_applied[:2], res.y[:2], x0=np.zeros(model.n), P0=1.0, Q=1e-6, R=1e-4)
    np.testing.assert_allclose(ours.x_hat, xs, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ours.p_diag, np.diagonal(Ps, axis1=2, axis2=3), rtol=1e-9, atol=1e-18)


@pytest.mark.parametrize("name", ["ekf", "a_ekf", "aekf", "a_aekf"])
def test_a_batch_equals_the_runs_one_at_a_time(recorded, name):
    sc, res = recorded
    u, y = res.u_applied[:, :600], res.y[:, :600]
    batch = run_filter(name, u, y, Te=sc.Te)
    for b in range(u.shape[0]):
        one = run_filter(name, u[b], y[b], Te=sc.Te)
        np.testing.assert_allclose(one.x_hat[0], batch.x_hat[b], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(one.q_hat_diag[0], batch.q_hat_diag[b], rtol=1e-12, atol=1e-30)
        np.testing.assert_array_equal(one.guard_q[0], batch.guard_q[b])
        np.testing.assert_array_equal(one.guard_r[0], batch.guard_r[b])


def test_same_input_gives_identical_output(recorded):
    sc, res = recorded
    a = run_filter("a_aekf", res.u_applied, res.y, Te=sc.Te)
    b = run_filter("a_aekf", res.u_applied, res.y, Te=sc.Te)
    np.testing.assert_array_equal(a.x_hat, b.x_hat)


def test_estimator_protocol_in_the_closed_loop(recorded):
    """The block runs inside fdd_ftc.loop.simulate and equals the offline run on the recorded data."""
    sc, res = recorded
    block = make_filter("a_aekf", Te=sc.Te)
    assert isinstance(block, Estimator)
    closed = simulate(sc.with_(horizon=0.4), ComputedTorque(sc.arm), estimator=block, outputs="all")
    offline = run_filter("a_aekf", closed.u_applied, closed.y, Te=sc.Te)
    np.testing.assert_allclose(closed.x_hat, offline.states, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(closed.rho_hat, offline.rho_hat, rtol=1e-12, atol=1e-14)
    assert "estimator/q_hat_diag" in closed.extras and closed.extras["estimator/q_hat_diag"].shape[-1] == 6
    assert "estimator/guard_q_count" in closed.extras


def test_first_call_returns_the_initial_estimate():
    f = make_filter("aekf", x0=(0.1, 0.2, 0.3, 0.4, 0.0, 0.0))
    f.reset(2)
    out = f(np.ones((2, 2)), np.zeros((2, 2)))
    assert isinstance(out, EstimateOutput)
    np.testing.assert_array_equal(out.x_hat, [[0.1, 0.2, 0.3, 0.4]] * 2)
    np.testing.assert_array_equal(out.rho_hat, np.zeros((2, 2)))
    assert f.k == 0
    out = f(np.ones((2, 2)), np.zeros((2, 2)))
    assert f.k == 1 and not np.allclose(out.x_hat, [[0.1, 0.2, 0.3, 0.4]] * 2)
    assert make_filter("ekf")(np.zeros((1, 2)), np.zeros((1, 2))).rho_hat is None


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(b=1.0), "filter.b"),
        (dict(b=0.0), "filter.b"),
        (dict(b=-0.5), "filter.b"),
        (dict(Q0=-1e-3), "filter.Q0"),
        (dict(Q0=[[1.0, 2.0], [2.0, 1.0]]), "filter.Q0"),
        (dict(R0=[[1.0, 2.0], [2.0, 1.0]]), "filter.R0"),
        (dict(R0=0.0), "filter.R0"),
        (dict(P0=[[1, 0, 0, 0], [1, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]), "filter.P0"),
        (dict(Te=0.0), "filter.Te"),
        (dict(name="ukf"), "filter.name"),
        (dict(guard="sometimes"), "filter.guard"),
        (dict(x0=(0.0, 0.0)), "filter.x0"),
    ],
)
def test_bad_settings_raise_config_error_naming_the_field(kwargs, field):
    kwargs = {"name": "a_ekf", **kwargs}
    with pytest.raises(ConfigError) as err:
        FilterConfig(**kwargs)
    assert err.value.field == field and field in str(err.value)


def test_direct_construction_validates_too():
    model = ArmEulerModel()
    with pytest.raises(ConfigError, match="filter.b"):
        AdaptiveEKF(model, x0=np.zeros(4), b=1.5)
    with pytest.raises(ConfigError, match="filter.Q0"):
        AdaptiveEKF(model, x0=np.zeros(4), Q0=np.diag([1.0, 1.0, 1.0, -1.0]))
    with pytest.raises(ConfigError) as err:
        AdaptiveEKF(model, x0=np.zeros(4), guard_floor=-1.0)
    assert (err.value.field, err.value.value) == ("filter.guard_floor", -1.0)
    bad = ["a", 0.0, 0.0, 0.0]
    with pytest.raises(ConfigError) as err:
        AdaptiveEKF(model, x0=bad)
    assert (err.value.field, err.value.value, err.value.rule) == ("filter.x0", bad, "must be 4 finite numbers")
    for bad in (np.zeros(3), np.array([0.0, np.inf, 0.0, 0.0])):  # numbers, but not 4 finite ones
        with pytest.raises(ConfigError) as err:
            AdaptiveEKF(model, x0=bad)
        assert (err.value.field, err.value.rule) == ("filter.x0", "must be 4 finite numbers")
        np.testing.assert_array_equal(err.value.value, bad)


@pytest.mark.parametrize("field", ["P0", "Q0", "R0"])
def test_direct_construction_names_the_covariance_it_refuses(field):
    with pytest.raises(ConfigError) as err:
        AdaptiveEKF(ArmEulerModel(), x0=np.zeros(4), **{field: -1.0})
    assert (err.value.field, err.value.value) == (f"filter.{field}", -1.0)


def test_a_given_guard_floor_floors_both_noise_estimates():
    f = AdaptiveEKF(ArmEulerModel(), x0=np.zeros(4), guard_floor=1e-3, Q0=1e-6, R0=1e-4)
    assert tuple(f._floor_r) == (1e-3, 1e-3) and tuple(f._floor_q) == (1e-3,) * 4
    assert (f._eig_r, f._eig_q) == (1e-3, 1e-3)


def test_direct_construction_defaults_and_the_state_a_reset_gives():
    f = AdaptiveEKF(ArmEulerModel(augmented=True), x0=np.zeros(6))
    assert f.batch == 1 and f.x.shape == (1, 6) and f.P.shape == (1, 6, 6)  # built for one run until reset
    np.testing.assert_array_equal(f.P0, np.eye(6))  # P0 = 1.0, Q0 = R0 = 1e-20 (the signature's defaults)
    np.testing.assert_array_equal(f.Q0, 1e-20 * np.eye(6))
    np.testing.assert_array_equal(f.R0, 1e-20 * np.eye(2))
    f.reset(3)
    for name in ("guard_r_count", "guard_q_count", "updates", "diverged_k"):
        assert getattr(f, name).dtype == np.int64, name  # the kernels' counters
    assert f.guard_r.dtype == f.guard_q.dtype == np.bool_
    assert f.diverged_k.tolist() == [-1, -1, -1] and f.updates.tolist() == [0, 0, 0] and f.k == 0


def test_run_filter_checks_shapes_and_sample_period(recorded):
    sc, res = recorded
    with pytest.raises(ConfigError, match="y"):
        run_filter("ekf", res.u_applied, res.y[:, :10], Te=sc.Te)
    with pytest.raises(ConfigError, match="Te"):
        run_filter(make_filter("ekf", Te=2e-3), res.u_applied, res.y, Te=sc.Te)


# -- the Eq. 15 guard of the numpy reference, run by run (issue 17: survivors of `make mutants`) ---------------------

def _guard_inputs(X_last):
    """Three runs of 2x2 candidates (1 - Γ) X + Γ U with Γ = 1: run 0 indefinite (the guard fires), run 1
    positive definite (it does not), run 2 given by ``X_last`` through U."""
    U = np.array([[[-1.0, 0.0], [0.0, 2.0]], [[2.0, 0.5], [0.5, 1.0]], X_last])
    X = np.broadcast_to(np.eye(2), U.shape).copy()
    return X, U, np.zeros_like(U), np.zeros_like(U), np.ones((3, 1, 1))


def test_the_eig_clip_guard_clips_each_fired_run_and_leaves_a_non_finite_one_to_the_divergence_test():
    block = make_filter("a_aekf", guard="eig_clip")
    X, U, T, vv, g = _guard_inputs(np.eye(2))
    X[2, 0, 0] = np.inf  # run 2: (1 - Γ) X̂ = 0 · inf, a NaN candidate
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the reference computes on NaN without a warning (divergence is tested, not warned)
        new, fired = block._guarded(X, U, T, vv, g, 1e-9, 1e-6, None)
    assert fired.tolist() == [True, False, True]
    w = np.linalg.eigvalsh(new[0])
    assert (w > 0).all() and np.isclose(w[-1], 2.0)  # run 0 clipped to positive definite, its largest eigenvalue kept
    np.testing.assert_array_equal(new[1], U[1])  # not fired: the plain update
    np.testing.assert_array_equal(new[2], [[np.nan, 0.0], [0.0, 1.0]])  # fired, not finite: left as it is


def test_the_negative_diagonal_trigger_fires_below_zero_only():
    block = make_filter("a_aekf", guard="printed", guard_trigger="neg_diag")
    X, U, T, vv, g = _guard_inputs(np.array([[0.0, 0.0], [0.0, 1.0]]))  # run 2: a zero diagonal entry, not negative
    U[1] = [[1.0, 5.0], [5.0, 1.0]]  # indefinite but with a positive diagonal: this trigger lets it through
    _, fired = block._guarded(X, U, T, vv, g, 1e-9, 1e-6, None)
    assert fired.tolist() == [True, False, False]


def test_run_filter_refuses_settings_beside_a_ready_block():
    block = make_filter("a_ekf")
    u, y = np.zeros((1, 3, 2)), np.zeros((1, 3, 2))
    with pytest.raises(ConfigError) as err:
        run_filter(block, u, y, Te=block.model.Te, Q0=1.0, b=0.9)
    assert (err.value.field, err.value.value, err.value.rule) == (
        "settings", ["Q0", "b"], "cannot be combined with a ready filter block")


def _run_filter_refusal(filt, Te, **settings):
    u, y = np.zeros((1, 3, 2)), np.zeros((1, 3, 2))
    with pytest.raises(ConfigError) as err:
        run_filter(filt, u, y, Te=Te, **settings)
    return err.value.field, err.value.value, err.value.rule


def test_run_filter_checks_a_given_filter_against_its_own_sample_period():
    u, y = np.zeros((1, 3, 2)), np.zeros((1, 3, 2))
    block = make_filter("a_ekf", Te=2e-3)
    assert _run_filter_refusal(block, 1e-3) == ("Te", 1e-3, "must equal the filter model's sample period 0.002")
    assert _run_filter_refusal(block, 2e-3 * (1 + 1e-9)) == (  # 1e-9 apart: refused (the tolerance is 1e-12)
        "Te", 2e-3 * (1 + 1e-9), "must equal the filter model's sample period 0.002")
    run_filter(block, u, y, Te=2e-3 * (1 + 1e-13))  # round-off apart: accepted
    config = FilterConfig(name="ekf", Te=2e-3)
    assert _run_filter_refusal(config, 1e-3) == ("Te", 1e-3, "must equal the FilterConfig's Te = 0.002")
    assert _run_filter_refusal(config, 2e-3 * (1 + 1e-9))[0] == "Te"
    assert _run_filter_refusal(config, 2e-3, b=0.9, Q0=1.0) == ("settings", ["Q0", "b"], "cannot be combined with a FilterConfig")
    by_config = run_filter(config, u, y, Te=2e-3 * (1 + 1e-13))
    assert by_config.name == "ekf" and by_config.x_hat.shape == (1, 3, 4)


def test_run_filter_builds_a_named_filter_at_its_sample_period():
    rng = np.random.default_rng(4)
    u, y = rng.normal(0.0, 1.0, (2, 50, 2)), rng.normal(0.0, 1e-2, (2, 50, 2))
    by_name = run_filter("a_aekf", u, y, Te=2e-3, Q0=1e-8)
    by_block = run_filter(make_filter("a_aekf", Te=2e-3, Q0=1e-8), u, y, Te=2e-3)
    assert by_name.x_hat.tobytes() == by_block.x_hat.tobytes()  # Te = 2 ms reached the model, not the default 1 ms
    assert by_name.x_hat.tobytes() != run_filter("a_aekf", u, y, Te=1e-3, Q0=1e-8).x_hat.tobytes()
    field, value, rule = _run_filter_refusal("ekf", 1e-3, bogus=1)
    allowed = [s for s in SETTINGS if s != "Te"]  # Te is run_filter's own argument, not a setting
    assert (field, value, rule) == ("filter.bogus", 1, f"is not a filter setting; allowed: {', '.join(allowed)}")
    assert _run_filter_refusal(3.0, 1e-3) == ("filter", "3.0", "must be a filter name, a FilterConfig or an AdaptiveEKF")


@pytest.mark.parametrize("Te", [0, -1e-3, np.nan, np.inf, True, "1e-3", None, 1e-3 + 0j])
def test_run_filter_refuses_a_sample_period_that_is_not_a_positive_finite_number(Te):
    field, value, rule = _run_filter_refusal("ekf", Te)
    assert (field, rule) == ("Te", "sample period must be a finite number > 0 s")
    assert value is Te


@pytest.mark.parametrize("Te", [np.float32(1e-3), 1, np.int64(1)])
def test_run_filter_takes_any_real_positive_sample_period(Te):
    res = run_filter("ekf", np.zeros((1, 3, 2)), np.zeros((1, 3, 2)), Te=Te)
    np.testing.assert_array_equal(res.t, np.arange(3) * Te)


@pytest.mark.parametrize("name", ["u", "y"])
def test_run_filter_names_a_record_that_is_not_numbers(name):
    good, bad = np.zeros((1, 3, 2)), [[["a", "b"]] * 3]
    args = (bad, good) if name == "u" else (good, bad)
    with pytest.raises(ConfigError) as err:
        run_filter("ekf", *args, Te=1e-3)
    assert (err.value.field, err.value.rule) == (name, "must be an array of numbers, (B, N, ·) or (N, ·)")
    assert err.value.value is bad


def test_run_filter_records_of_integers_are_numbers():
    ints = run_filter("a_ekf", np.ones((2, 5, 2), dtype=int), np.zeros((2, 5, 2), dtype=int), Te=1e-3)
    floats = run_filter("a_ekf", np.ones((2, 5, 2)), np.zeros((2, 5, 2)), Te=1e-3)
    assert ints.x_hat.dtype == float and ints.x_hat.tobytes() == floats.x_hat.tobytes()


# -- every refusal of the filter settings, field, value and rule (issue 17: survivors of `make mutants`) ------------

_ONE_OF = "must be one of {}"
BAD_SETTINGS = [
    (dict(arm="x"), "filter.arm", "must be None (the paper's arm of params) or a fdd_ftc.arm.ArmModel"),
    (dict(name="kf"), "filter.name", _ONE_OF.format(tuple(FILTER_KINDS))),
    (dict(name=3), "filter.name", _ONE_OF.format(tuple(FILTER_KINDS))),
    *[(dict(Te=v), "filter.Te", "sample period must be a finite number > 0 s") for v in (0, -1.0, np.inf, True, "1")],
    *[(dict(b=v), "filter.b", "forgetting factor must be a number with 0 < b < 1 (D10)")
      for v in (0.0, 1.0, np.nan, True, np.bool_(True), "0.9")],
    (dict(guard="none"), "filter.guard", _ONE_OF.format(GUARDS)),
    (dict(guard_trigger="pd"), "filter.guard_trigger", _ONE_OF.format(GUARD_TRIGGERS)),
    (dict(q_shape="block"), "filter.q_shape", _ONE_OF.format(Q_SHAPES)),
    (dict(adapt="rq"), "filter.adapt", _ONE_OF.format(ADAPT)),
    *[(dict(guard_floor=v), "filter.guard_floor", "must be None (the initial Q̂0/R̂0) or a finite number > 0")
      for v in (0.0, -1e-9, np.nan, True)],
    *[(dict(block_extras=v), "filter.block_extras", f"must be a tuple of names from {EXTRA_NAMES}")
      for v in ("nis", {"nis"}, None)],
    (dict(block_extras=("nis", "x_hat")), "filter.block_extras", _ONE_OF.format(EXTRA_NAMES)),
    (dict(block_extras=("nis", "p_diag", "nis")), "filter.block_extras", "must not repeat a name"),
    (dict(params="arm"), "filter.params", "must be an ArmParams"),
    *[(dict(x0=v), "filter.x0", "must be 4 finite numbers") for v in ([0.0, 0.0], ["a"] * 4, [np.nan, 0, 0, 0], [[0.0] * 4])],
    (dict(name="aekf", x0=[0.0] * 4), "filter.x0", "must be 6 finite numbers"),
]


@pytest.mark.parametrize("settings, field, rule", BAD_SETTINGS)
def test_each_bad_filter_setting_is_refused_naming_field_value_and_rule(settings, field, rule):
    with pytest.raises(ConfigError) as err:
        FilterConfig(**settings)
    value = settings["x0"] if "x0" in settings else next(iter(settings.values()))
    assert (err.value.field, err.value.rule) == (field, rule)
    if field == "filter.block_extras" and rule.startswith("must be one of"):
        assert err.value.value == "x_hat"  # the one name that is not an extra
    else:
        assert err.value.value is value


def test_the_filter_settings_take_numpy_numbers_and_lists():
    c = FilterConfig(name="a_aekf", Te=np.float32(2e-3), b=np.float64(0.99), guard_floor=np.float32(1e-6),
                     block_extras=["nis", "p_diag"], x0=np.zeros(6, dtype=int))
    assert type(c.Te) is float and c.Te == float(np.float32(2e-3))
    assert c.block_extras == ("nis", "p_diag")
    block = c.build()
    assert block.model.Te == c.Te and block.block_extras == ("nis", "p_diag") and block.x.dtype == float
    assert FilterConfig(Te=np.int64(1)).build().model.Te == 1.0


def test_a_block_built_by_hand_names_itself_and_refuses_bad_sizes():
    from fdd_ftc.estimation import LinearModel

    model = LinearModel(A=np.eye(3), n_meas=2)
    assert AdaptiveEKF(model, x0=np.zeros(3), adaptive=False).name == "ekf"
    assert AdaptiveEKF(model, x0=np.zeros(3)).name == "a_ekf"
    assert AdaptiveEKF(model, x0=np.zeros(3), name="mine").name == "mine"
    for m in (0, 4):
        with pytest.raises(ConfigError) as err:
            AdaptiveEKF(LinearModel(A=np.eye(3), n_meas=m), x0=np.zeros(3))
        assert (err.value.field, err.value.value, err.value.rule) == ("model.n_meas", m, "must be in [1, n = 3]")
    for x0 in ([0.0, 0.0], ["a", "b", "c"], [0.0, np.inf, 0.0]):
        with pytest.raises(ConfigError) as err:
            AdaptiveEKF(model, x0=x0)
        assert (err.value.field, err.value.rule) == ("filter.x0", "must be 3 finite numbers")
    block = AdaptiveEKF(model, x0=np.zeros(3))
    for batch in (0, -1, True, np.bool_(True), 1.5, "2"):
        with pytest.raises(ConfigError) as err:
            block.reset(batch)
        assert (err.value.field, err.value.value, err.value.rule) == ("batch", batch, "must be an integer >= 1")
    block.reset(np.int64(3))
    assert block.batch == 3 and block.x.shape == (3, 3) and block.guard_r.dtype == bool
    assert block.diverged_k.tolist() == [-1, -1, -1] and np.isnan(block.nis).all() and block.k == 0


_U, _Y = np.zeros((2, 4, 2)), np.zeros((2, 4, 2))


@pytest.mark.parametrize("u, y, t, field, value, rule", [
    (np.zeros((2, 4, 3)), _Y, None, "u", (2, 4, 3), "must have shape (B, N, 2) or (N, 2)"),
    (np.zeros(4), _Y, None, "u", (4,), "must have shape (B, N, 2) or (N, 2)"),
    (_U, np.zeros((2, 4, 1)), None, "y", (2, 4, 1), "must have shape (B, N, 2) or (N, 2)"),
    (_U, np.zeros((2, 4)), None, "y", (1, 2, 4), "must have shape (B, N, 2) or (N, 2)"),  # (N, m): one run of 4 columns
    (_U, np.zeros(8), None, "y", (8,), "must have shape (B, N, 2) or (N, 2)"),
    (np.zeros((2, 3, 2)), _Y, None, "u", (2, 3, 2), "must have the same (B, N >= 1) as y (2, 4)"),
    (np.zeros((3, 4, 2)), _Y, None, "u", (3, 4, 2), "must have the same (B, N >= 1) as y (2, 4)"),
    (np.zeros((2, 0, 2)), np.zeros((2, 0, 2)), None, "u", (2, 0, 2), "must have the same (B, N >= 1) as y (2, 0)"),
    (np.where(np.arange(16).reshape(2, 4, 2) == 5, np.nan, 0.0), _Y, None, "u", "non-finite", "recorded inputs must be finite"),
    (_U, np.where(np.arange(16).reshape(2, 4, 2) == 5, -np.inf, 0.0), None, "y", "inf",
     "measurements must be finite or NaN (a dropout)"),
    (_U, _Y, np.arange(3) * 1e-3, "t", (3,), "must have shape (4,), one time per sample"),
])
def test_run_filter_refuses_records_of_the_wrong_shape_or_values(u, y, t, field, value, rule):
    with pytest.raises(ConfigError) as err:
        run_filter("a_ekf", u, y, Te=1e-3, t=t)
    assert (err.value.field, err.value.value, err.value.rule) == (field, value, rule)


def test_run_filter_takes_a_single_sample_and_a_model_without_inputs():
    one = run_filter("a_ekf", np.zeros((3, 1, 2)), np.zeros((3, 1, 2)), Te=1e-3)
    assert one.x_hat.shape == (3, 1, 4) and one.t.tolist() == [0.0]
    from fdd_ftc.estimation import LinearModel

    block = AdaptiveEKF(LinearModel(A=np.eye(3), n_meas=2), x0=np.zeros(3))  # no G: any number of input columns
    res = run_filter(block, np.zeros((1, 5, 7)), np.zeros((1, 5, 2)), Te=1e-3)
    assert res.x_hat.shape == (1, 5, 3)
    with pytest.raises(ConfigError) as err:
        run_filter(block, np.zeros(5), np.zeros((1, 5, 2)), Te=1e-3)
    assert (err.value.field, err.value.value, err.value.rule) == ("u", (5,), "must have shape (B, N, p) or (N, p)")


def test_run_filter_refuses_outputs_that_would_not_fit_before_filtering(monkeypatch):
    u, y = np.zeros((2, 50, 2)), np.zeros((2, 50, 2))
    width = make_filter("a_ekf").width
    need = 2 * 50 * (width * 8 + 2)  # the packed rows (float64) and the two guard flags per run-step
    monkeypatch.setenv("FDD_FTC_MAX_BYTES", str(need - 1))
    with pytest.raises(ConfigError) as err:
        run_filter("a_ekf", u, y, Te=1e-3)
    assert (err.value.field, err.value.value) == ("u/y", (2, 50, 2))
    assert err.value.rule.startswith("run_filter's outputs needs about ")
    monkeypatch.setenv("FDD_FTC_MAX_BYTES", str(need))
    assert run_filter("a_ekf", u, y, Te=1e-3).x_hat.shape == (2, 50, 4)


def test_a_record_of_two_samples_is_the_start_of_a_longer_one():
    rng = np.random.default_rng(8)
    u, y = rng.normal(0.0, 1.0, (2, 6, 2)), rng.normal(0.0, 1e-2, (2, 6, 2))
    long = make_filter("a_aekf").run(u, y)
    short = make_filter("a_aekf").run(u[:, :2], y[:, :2])
    assert short.shape == (2, 2, long.shape[2])
    np.testing.assert_array_equal(short, long[:, :2])


def test_a_step_names_the_input_whose_rows_do_not_match_the_runs():
    block = make_filter("a_ekf")
    block.reset(2)
    for u, y, field in ((np.zeros(3), np.zeros((2, 2)), "u_prev"), (np.zeros((2, 2)), np.zeros(3), "y")):
        with pytest.raises(ConfigError) as err:
            block.step(u, y)
        assert (err.value.field, err.value.value, err.value.rule) == (field, (3,), "must hold one row per run (batch 2)")
    block.step([[1, 2], [3, 4]], [[0, 0], [0, 0]])  # nested lists of integers: one row per run, as floats
    assert block.k == 1 and block.x.dtype == float and np.isfinite(block.x).all()


class _MinimalModel:
    """The least a model needs (n, n_meas, augmented, predict): no n_input, so u is not read."""

    n, n_meas, augmented = 2, 1, False

    def predict(self, x, u):
        return x.copy(), np.broadcast_to(np.eye(2), (x.shape[0], 2, 2)).copy()


def test_a_model_without_n_input_takes_any_input_columns():
    from fdd_ftc.estimation.single import SingleRunFilter

    block = AdaptiveEKF(_MinimalModel(), x0=np.zeros(2))
    res = run_filter(block, np.zeros((1, 3, 5)), np.zeros((1, 3, 1)), Te=1e-3)
    assert res.x_hat.shape == (1, 3, 2) and res.n_state == 2
    view = SingleRunFilter(AdaptiveEKF(_MinimalModel(), x0=np.zeros(2)))
    view.predict()  # no u: one zero input, which the model ignores
    np.testing.assert_array_equal(view.x, np.zeros((2, 1)))


def test_the_result_keeps_float_times_and_the_state_size_without_rho():
    res = run_filter("aekf", np.zeros((1, 3, 2)), np.zeros((1, 3, 2)), Te=1e-3, t=[0, 1, 2])
    assert res.t.dtype == float and res.t.tolist() == [0.0, 1.0, 2.0]
    assert res.n_state == 4 and res.states.shape == (1, 3, 4)  # x̂ holds 6 entries, the last 2 the ρ̂


# -- the settings reach the block; masks, floors, the numpy divergence test (issue 17: `make mutants` survivors) ------

def test_filter_config_builds_a_block_with_every_setting_it_holds():
    from fdd_ftc.params import ArmParams

    params = ArmParams(m1=1.5, m2=0.7)
    cfg = FilterConfig(name="a_aekf", Te=2e-3, b=0.97, x0=(0, 0, 1, 0, 0, 0), P0=2.0, Q0=1e-6, R0=1e-5, guard="biased",
                       guard_trigger="neg_diag", guard_floor=1e-7, q_shape="velocity", adapt="q",
                       block_extras=("nis",), params=params)
    f = cfg.build()
    assert (f.name, f.b, f.guard, f.guard_trigger, f.guard_floor, f.q_shape, f.adapt, f.block_extras) == \
        ("a_aekf", 0.97, "biased", "neg_diag", 1e-7, "velocity", "q", ("nis",))
    assert f.adaptive and f.augmented
    assert f.model.Te == 2e-3 and f.model.params == params
    assert f.x0.dtype == np.float64 and f.x0.tolist() == [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]  # integers given, floats kept
    np.testing.assert_array_equal(f.P0, 2.0 * np.eye(6))
    np.testing.assert_array_equal(f._q_mask, q_mask("velocity", 6, 2, True))
    np.testing.assert_array_equal(f._floor_q, np.full(6, 1e-7))
    from fdd_ftc.arm.analytic import analytic_arm

    on_arm = FilterConfig(name="ekf", Te=2e-3, arm=analytic_arm(params)).build()  # the EulerModel path
    assert on_arm.model.Te == 2e-3 and on_arm.name == "ekf" and not on_arm.adaptive


def test_q_masks_by_hand():
    assert q_mask("full", 6, 2, True) is None
    np.testing.assert_array_equal(q_mask("diagonal", 6, 2, True), np.eye(6))
    vel = np.zeros((6, 6))
    vel[2:4, 2:4] = 1.0  # velocities with each other
    vel[4:, 4:] = 1.0  # ρ with ρ; positions and the velocity-ρ cross terms stay at Q̂0
    np.testing.assert_array_equal(q_mask("velocity", 6, 2, True), vel)
    np.testing.assert_array_equal(q_mask("velocity", 4, 2, False), vel[:4, :4])
    for n, augmented, states in ((5, False, ""), (7, True, ", ρ (m)")):
        with pytest.raises(ConfigError) as err:
            q_mask("velocity", n, 2, augmented)
        assert (err.value.field, err.value.value) == ("filter.q_shape", "velocity")
        assert err.value.rule == (f"'velocity' needs states [positions (m), velocities (m){states}] with m = 2; "
                                  f"this model has n = {n}")


def test_guard_floors_from_the_setting_the_diagonal_or_the_smallest_eigenvalue():
    d, e = _floors(1e-7, np.diag([3.0, 1.0, 2.0]))
    assert d.dtype == np.float64 and d.tolist() == [1e-7] * 3 and e == 1e-7
    d, e = _floors(None, np.diag([3.0, 1.0, 2.0]))
    assert d.tolist() == [3.0, 1.0, 2.0] and e == 1.0
    d, e = _floors(None, np.array([[2.0, 1.0], [1.0, 2.0]]))  # not diagonal: eigenvalues 1 and 3
    assert d.tolist() == [2.0, 2.0] and e == pytest.approx(1.0, rel=1e-12)


def test_the_block_steps_through_the_compiled_kernel(monkeypatch):
    from fdd_ftc import kernels
    from fdd_ftc.estimation import ekf as ekf_module

    if not kernels.ENABLED:
        pytest.skip("FDD_FTC_NO_NUMBA=1: no compiled path")
    calls = []
    real = ekf_module.run_ekf_steps
    monkeypatch.setattr(ekf_module, "run_ekf_steps", lambda *a: (calls.append(a[16]), real(*a))[1])
    f = make_filter("a_aekf")
    f.reset(2)
    f.step(np.zeros((2, 2)), np.zeros((2, 2)))
    assert calls == [1]  # one sample, through the kernel (the numpy reference is the definition it is tested against)


def _reference_block(batch=3):
    f = make_filter("a_aekf")
    f.reset(batch)
    return f


@pytest.mark.parametrize("name, run", [("x", 1), ("P", 0), ("Q", 2), ("R", 1)])
def test_the_numpy_divergence_test_stops_a_run_with_any_non_finite_estimate(name, run):
    f = _reference_block()
    f.k = 5
    getattr(f, name)[run, 0, ...] = np.inf  # that run's first row of x, P, Q or R; the others stay finite
    f._stop_diverged(np.ones(3, dtype=bool))
    assert f.diverged_k.tolist() == [5 if b == run else -1 for b in range(3)]
    assert np.isnan(f.x[run]).all() and np.isfinite(np.delete(f.x, run, axis=0)).all()


def test_the_numpy_divergence_test_allows_a_relative_tolerance_on_p():
    f = _reference_block(2)
    f.k = 3
    f.P[0] = np.diag([1.0, 1.0, 1.0, 1.0, 1.0, -0.5 * DIVERGENCE_TOL])  # within τ · max P_ii of PD: kept
    f.P[1] = np.diag([1.0, 1.0, 1.0, 1.0, 1.0, -2.0 * DIVERGENCE_TOL])  # beyond it: stopped
    f._stop_diverged(np.ones(2, dtype=bool))
    assert f.diverged_k.tolist() == [-1, 3]


@pytest.mark.parametrize("where", ["state", "measurement"])
def test_the_numpy_step_stops_a_diverging_run_without_a_warning(monkeypatch, where):
    from fdd_ftc import kernels

    monkeypatch.setattr(kernels, "ENABLED", False)  # the numpy reference path (predict_reference, update_reference)
    f = _reference_block()
    y = np.zeros((3, 2))
    if where == "state":
        f.x[1, 0] = np.inf  # sin(inf) in the prediction
    else:
        y[1] = 1e300  # ξ ξᵀ overflows in R̂'s update
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        f.step(np.zeros((3, 2)), y)
        f.step(np.zeros((3, 2)), np.zeros((3, 2)))  # the stopped run computes on NaN, silently
    assert f.diverged_k[1] >= 1 and (f.diverged_k[[0, 2]] == -1).all()


def test_run_filter_keeps_a_models_own_state_count_and_float_times():
    from fdd_ftc.estimation.models import LinearModel

    A = np.array([[1.0, 0.01, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.9]])  # three states, one measured
    block = AdaptiveEKF(LinearModel(A=A, n_meas=1), x0=np.zeros(3), R0=1e-4)
    rng = np.random.default_rng(2)
    res = run_filter(block, np.zeros((2, 40, 1)), rng.normal(0.0, 1e-2, (2, 40, 1)), Te=0.01, t=np.arange(40))
    assert res.n_state == 3 and res.states.shape == (2, 40, 3) and res.rho_hat is None
    assert res.t.dtype == np.float64 and res.t[-1] == 39.0  # integer times are kept as floats
