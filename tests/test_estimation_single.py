"""The filterpy-style single-run view (`fdd_ftc.estimation.single`) against filterpy's ExtendedKalmanFilter,
against the batched ``run_filter``, and the NIS diagnostic."""

import math

import numpy as np
import pytest

from fdd_ftc.control import ComputedTorque
from fdd_ftc.errors import ConfigError
from fdd_ftc.estimation import AdaptiveEKF, ArmEulerModel, LinearModel, make_filter, run_filter
from fdd_ftc.estimation.filterpy_baseline import ModelEKF
from fdd_ftc.estimation.single import SingleRunFilter
from fdd_ftc.loop import simulate
from fdd_ftc.paper_scenarios import constant_noise
from fdd_ftc.scenario import Fault, Scenario

Q0, R0 = 1e-6, 1e-4
STEPS = 400


@pytest.fixture(scope="module")
def recorded():
    sc = Scenario(name="single-test", horizon=0.5, noise=constant_noise(1e-6, 1e-4), seeds=(0, 1),
                  faults=(Fault(actuator=2, magnitude=0.4, start=0.2),))
    res = simulate(sc, ComputedTorque(sc.arm))
    y = res.y.copy()
    y[:, 100:110] = np.nan  # a dropout: update(None)
    y[:, 250::7] = np.nan
    return sc, res.u_applied, y


def _filterpy_step(fp, model, u, z):
    """filterpy's EKF with the project's model (D9): predict(u) with F at (x̂⁺, u), then update(z or None)."""
    x_next, F = model.predict(fp.x.reshape(1, -1), np.asarray(u, dtype=float).reshape(1, -1))
    fp._x_next, fp.F = x_next.reshape(-1, 1), F[0]
    fp.predict(u=u)
    H = fp._H
    fp.update(None if np.isnan(z).any() else z.reshape(-1, 1), HJacobian=lambda x: H, Hx=lambda x: H @ x)


def _close(a, b, what, k):
    scale = max(float(np.max(np.abs(b))), 1e-300)
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-10 * scale, err_msg=f"{what} at step {k}")


@pytest.mark.parametrize("name", ["ekf", "a_ekf", "aekf", "a_aekf"])
def test_single_run_view_agrees_with_filterpy(recorded, name):
    """Same data, same model: x, P, K, y, S, log_likelihood, mahalanobis agree with filterpy to round-off.
    For the adaptive filters filterpy is given the view's Q̂_{k−1}, R̂_{k−1} before each step, and the view's
    new Q̂_k, R̂_k are checked against Algorithm 2 (or Eq. 15 where the guard fired) computed from filterpy's
    own innovation, gain and covariances."""
    sc, u, y = recorded
    model = ArmEulerModel(Te=sc.Te, augmented=name in ("aekf", "a_aekf"))
    f = SingleRunFilter(name, Te=sc.Te, Q0=Q0, R0=R0)
    fp = ModelEKF(model, x0=np.zeros(model.n), P0=1.0, Q=Q0, R=R0)
    adaptive = name.startswith("a_")
    fired = 0
    for k in range(1, STEPS):
        Qk, Rk, Pk = f.Q, f.R, fp.P.copy()
        fp.Q, fp.R = Qk, Rk
        f.predict(u[0, k - 1])
        _filterpy_step(fp, model, u[0, k - 1], y[0, k])
        f.update(None if k % 2 and np.isnan(y[0, k]).any() else y[0, k])  # None and NaN both skip
        _close(f.x, fp.x, "x", k)
        _close(f.P, fp.P, "P", k)
        _close(f.F, fp.F, "F", k)
        _close(f.x_prior, fp.x_prior, "x_prior", k)
        for attr in ("K", "y", "S"):
            _close(getattr(f, attr), getattr(fp, attr), attr, k)
        if np.isnan(y[0, k]).any():
            assert f.z[0, 0] is None and math.isnan(f.nis)
            np.testing.assert_array_equal(f.Q, Qk)
            continue
        assert f.log_likelihood == pytest.approx(fp.log_likelihood, rel=1e-9, abs=1e-9)
        assert f.mahalanobis == pytest.approx(fp.mahalanobis, rel=1e-9)
        assert f.nis == pytest.approx(fp.mahalanobis**2, rel=1e-9)
        if adaptive:
            g = f.block.gamma(int(f.block.updates[0]))
            yy = fp.y @ fp.y.T
            HPH = fp.P_prior[:2, :2]
            R_expected = Rk + g * HPH if f.guard_r else (1 - g) * Rk + g * (yy - HPH)
            FPF = fp.P_prior - Qk  # F P⁺_{k−1} Fᵀ
            Ky = fp.K @ fp.y
            Q_expected = Qk + g * FPF if f.guard_q else (1 - g) * Qk + g * (Ky @ Ky.T + fp.P - FPF)
            _close(f.R, R_expected, "R̂", k)
            _close(f.Q, Q_expected, "Q̂", k)
            fired += f.guard_r + f.guard_q
            del Pk
    if adaptive:
        assert fired > 0  # both branches of the check were used


@pytest.mark.parametrize("enabled", [True, False], ids=["compiled", "numpy"])
@pytest.mark.parametrize("name", ["ekf", "a_ekf", "aekf", "a_aekf"])
def test_single_run_view_equals_run_filter(monkeypatch, recorded, name, enabled):
    """The view and the batched filter to round-off (Q̂0 = 1e-6, R̂0 = 1e-4; with the paper's 1e-20 the
    posterior P is numerically singular and the two paths' round-off differs visibly, see the next test)."""
    from fdd_ftc import kernels

    monkeypatch.setattr(kernels, "ENABLED", enabled)
    sc, u, y = recorded
    res = run_filter(name, u[1, :STEPS], y[1, :STEPS], Te=sc.Te, Q0=Q0, R0=R0)
    f = SingleRunFilter(name, Te=sc.Te, Q0=Q0, R0=R0)
    for k in range(1, STEPS):
        f.predict_update(y[1, k], u[1, k - 1])
        np.testing.assert_allclose(f.x[:, 0], res.x_hat[0, k], rtol=1e-10, atol=1e-13, err_msg=f"step {k}")
        np.testing.assert_allclose(np.diag(f.Q), res.q_hat_diag[0, k], rtol=1e-8, atol=1e-30, err_msg=f"step {k}")
        assert f.guard_r == res.guard_r[0, k] and f.guard_q == res.guard_q[0, k]
        if math.isnan(res.nis[0, k]):
            assert math.isnan(f.nis)
        else:
            assert f.nis == pytest.approx(res.nis[0, k], rel=1e-7)


@pytest.mark.parametrize("name", ["a_ekf", "a_aekf"])
def test_single_run_view_is_the_numpy_path_bit_for_bit(monkeypatch, recorded, name):
    """With the paper's Q̂0 = R̂0 = 1e-20 too: the view runs exactly the reference arithmetic."""
    from fdd_ftc import kernels

    monkeypatch.setattr(kernels, "ENABLED", False)
    sc, u, y = recorded
    res = run_filter(name, u[1, :STEPS], y[1, :STEPS], Te=sc.Te)
    f = SingleRunFilter(name, Te=sc.Te)
    for k in range(1, STEPS):
        f.predict(u[1, k - 1])
        f.update(y[1, k])
        np.testing.assert_array_equal(f.x[:, 0], res.x_hat[0, k])
        np.testing.assert_array_equal(np.diag(f.P), res.p_diag[0, k])


def test_nis_of_a_well_tuned_filter_is_chi_square_with_m_degrees_of_freedom():
    """On a linear system with the true Q, R the NIS is χ²(m): mean m, variance 2m (m = 2)."""
    rng = np.random.default_rng(11)
    A = np.array([[1.0, 0.0, 0.1, 0.0], [0.0, 1.0, 0.0, 0.1], [0.0, 0.0, 0.95, 0.0], [0.0, 0.0, 0.0, 0.9]])
    Q, R = np.diag([0.0, 0.0, 1e-2, 2e-2]) + 1e-9 * np.eye(4), np.diag([1e-2, 3e-2])
    runs, N = 20, 600
    x = np.zeros((runs, N, 4))
    for k in range(1, N):
        x[:, k] = x[:, k - 1] @ A.T + rng.standard_normal((runs, 4)) @ np.linalg.cholesky(Q).T
    y = x[:, :, :2] + rng.standard_normal((runs, N, 2)) @ np.linalg.cholesky(R).T
    filt = AdaptiveEKF(LinearModel(A=A), x0=np.zeros(4), P0=1e-9, Q0=Q, R0=R, adaptive=False)
    res = run_filter(filt, np.zeros((runs, N, 1)), y, Te=1.0)
    nis = res.nis[:, 100:].ravel()
    assert abs(nis.mean() - 2.0) < 0.06  # standard error sqrt(4 / 10000) = 0.02
    assert abs(nis.var() - 4.0) < 0.4
    assert np.isnan(res.nis[:, 0]).all()


def test_single_run_view_errors():
    f = SingleRunFilter("a_ekf")
    with pytest.raises(ConfigError, match="predict"):
        f.update([0.0, 0.0])
    f.predict([0.0, 0.0])
    with pytest.raises(ConfigError, match="z"):
        f.update([0.0, np.inf])
    with pytest.raises(ConfigError, match="filter.guard"):
        SingleRunFilter("a_ekf", guard="nope")
    with pytest.raises(ConfigError, match="x"):
        f.x = [1.0, 2.0]


def test_predict_twice_is_a_dropout_and_setting_x_changes_the_prediction():
    f, g = SingleRunFilter("ekf"), SingleRunFilter("ekf")
    u = [1.0, 2.0]
    f.predict(u)
    f.predict(u)
    g.predict(u)
    g.update(None)
    g.predict(u)
    np.testing.assert_array_equal(f.x, g.x)
    np.testing.assert_array_equal(f.P, g.P)
    f.x = np.full(4, 0.1)
    f.update([0.1, 0.1])
    np.testing.assert_allclose(f.y, 0.0, atol=1e-15)  # the measurement equals the (new) prediction


def _refused(call):
    with pytest.raises(ConfigError) as err:
        call()
    return err.value.field, err.value.value, err.value.rule


def test_the_default_filter_is_the_a_ekf():
    f, g = SingleRunFilter(), SingleRunFilter("a_ekf")
    assert (f.block.name, f.block.adaptive, f.dim_x) == (g.block.name, g.block.adaptive, g.dim_x) == ("a_ekf", True, 4)


def test_a_ready_block_is_used_as_it_is_reset_to_one_run():
    block = make_filter("aekf", Q0=Q0, R0=R0)
    block.reset(3)
    f = SingleRunFilter(block)
    assert f.block is block and block.x.shape == (1, 6) and (f.dim_x, f.dim_z) == (6, 2)
    assert _refused(lambda: SingleRunFilter(block, Q0=1.0, b=0.99)) == (
        "settings", ["Q0", "b"], "cannot be combined with a ready filter block")


def test_a_filter_that_is_neither_a_name_nor_a_block_is_refused():
    assert _refused(lambda: SingleRunFilter(3)) == ("filter", "3", "must be a filter name or an AdaptiveEKF")


def test_x_accepts_filterpys_column_and_stores_floats():
    f = SingleRunFilter("ekf")
    f.x = np.array([[1], [2], [3], [4]])  # filterpy keeps x as an (n, 1) column, here of ints
    assert f.x.dtype == float and f.block.x.dtype == float
    np.testing.assert_array_equal(f.x, [[1.0], [2.0], [3.0], [4.0]])


@pytest.mark.parametrize("value", [[1.0, 2.0], [1.0, 2.0, np.nan, 4.0], "abcd", [[1.0, 2.0], [3.0]]])
def test_a_bad_x_is_refused_naming_the_field_and_the_size(value):
    f = SingleRunFilter("ekf")
    field, got, rule = _refused(lambda: setattr(f, "x", value))
    assert (field, rule) == ("x", "must be 4 finite numbers") and got is value


@pytest.mark.parametrize("name, k", [("P", 4), ("Q", 4), ("R", 2)])
def test_the_covariances_take_a_square_finite_matrix_as_floats(name, k):
    f = SingleRunFilter("a_ekf")
    setattr(f, name, 2 * np.eye(k, dtype=int))
    got = getattr(f, name)
    assert got.dtype == float and getattr(f.block, name).dtype == float
    np.testing.assert_array_equal(got, 2.0 * np.eye(k))
    rule = f"must be a {k}x{k} matrix of finite numbers"
    for bad in (np.eye(k + 1), np.where(np.eye(k) > 0, np.inf, 0.0), [["a"] * k] * k, [[1.0] * k, [1.0]]):
        field, value, why = _refused(lambda: setattr(f, name, bad))
        assert (field, why) == (name, rule) and value is bad
    np.testing.assert_array_equal(getattr(f, name), 2.0 * np.eye(k))  # a refused value changes nothing


def test_a_fresh_view_has_filterpys_attributes_and_shapes():
    f = SingleRunFilter("a_ekf")
    for name, want in (("K", np.zeros((4, 2))), ("y", np.zeros((2, 1))), ("S", np.zeros((2, 2))),
                       ("SI", np.zeros((2, 2))), ("F", np.eye(4))):
        got = getattr(f, name)
        assert isinstance(got, np.ndarray) and got.dtype == float, name
        np.testing.assert_array_equal(got, want, err_msg=name)
    assert f.z.shape == (2, 1) and all(v is None for v in f.z[:, 0])  # filterpy's "no measurement yet"
    assert isinstance(f.nis, float) and math.isnan(f.nis)
    assert f.x_prior.shape == f.x_post.shape == (4, 1) and f.P_prior.shape == f.P_post.shape == (4, 4)


def test_predict_without_u_is_a_zero_input_and_u_may_be_a_column():
    views = [SingleRunFilter("a_aekf") for _ in range(3)]
    views[0].predict()
    views[1].predict([0.0, 0.0])
    views[2].predict(np.zeros((2, 1)))  # filterpy users keep u as a column
    for v in views[1:]:
        np.testing.assert_array_equal(v.x, views[0].x)
        np.testing.assert_array_equal(v.P, views[0].P)
    g = SingleRunFilter("a_aekf")
    g.predict(np.array([[3.0], [-1.0]]))
    h = SingleRunFilter("a_aekf")
    h.predict([3.0, -1.0])
    np.testing.assert_array_equal(g.F, h.F)  # the prediction is pending until the update: compare after it
    for v in (g, h):
        v.update([0.01, -0.02])
    assert not np.array_equal(h.x, views[0].x)  # the input moved the prediction
    np.testing.assert_array_equal(g.x, h.x)
    np.testing.assert_array_equal(g.P, h.P)


@pytest.mark.parametrize("u", [[np.inf, 0.0], [None, 0.0], [np.nan, 1.0]])
def test_an_input_that_is_not_finite_is_refused(u):
    f = SingleRunFilter("a_ekf")
    field, value, rule = _refused(lambda: f.predict(u))
    assert (field, rule) == ("u", "inputs must be finite")
    np.testing.assert_array_equal(value, np.asarray(u, dtype=float))


def test_update_before_predict_and_a_bad_measurement_are_refused():
    f = SingleRunFilter("a_ekf")
    assert _refused(lambda: f.update([0.0, 0.0])) == ("update", "no prediction", "call predict(u) before update(z)")
    f.predict()
    for z in ([0.0, np.inf], [0.0, 1.0, 2.0]):
        field, value, rule = _refused(lambda: f.update(z))
        assert (field, rule) == ("z", "must be 2 finite numbers, NaN (a dropout) or None") and value is z


def test_a_measurement_may_be_a_column_and_a_missing_entry_is_a_dropout():
    col, flat, gap, nan = (SingleRunFilter("a_ekf") for _ in range(4))
    for f in (col, flat, gap, nan):
        f.predict([1.0, -1.0])
    col.update(np.array([[0.01], [-0.02]]))
    flat.update([0.01, -0.02])
    assert col.z.shape == (2, 1) and col.z.dtype == float
    np.testing.assert_array_equal(col.z, [[0.01], [-0.02]])
    for name in ("x", "P", "y", "K", "S", "z"):
        np.testing.assert_array_equal(getattr(col, name), getattr(flat, name), err_msg=name)
    assert col.y.shape == (2, 1)
    gap.update([None, 0.01])  # None inside z: that entry is missing, the sample a dropout (as NaN would be)
    nan.update([np.nan, 0.01])
    np.testing.assert_array_equal(gap.x, nan.x)
    np.testing.assert_array_equal(gap.x, gap.x_prior)
    assert all(v is None for v in gap.z[:, 0]) and math.isnan(gap.nis)


def test_the_linear_model_adds_its_input_term():
    A = np.array([[1, 2], [0, 1]])  # integers: the model works in floats
    G = np.array([[0.5], [2.0]])
    model = LinearModel(A=A, G=G, n_meas=1)
    x = np.array([[1.0, -1.0], [0.0, 2.0]])
    u = np.array([[2.0], [-3.0]])
    x_next, F = model.predict(x, u)
    np.testing.assert_array_equal(x_next, [[1 - 2 + 1.0, -1 + 4.0], [4.0 - 1.5, 2.0 - 6.0]])
    assert F.dtype == float and F.shape == (2, 2, 2)
    np.testing.assert_array_equal(F, np.broadcast_to(A, (2, 2, 2)))
    assert model.n_input == 1 and LinearModel(A=A).n_input is None


def test_the_block_reports_its_current_estimate_as_its_call_did():
    block = make_filter("a_aekf", Q0=Q0, R0=R0)
    block.reset(2)
    block(np.zeros((2, 2)), np.zeros((2, 2)))  # k = 0: the initial estimate
    out = block(np.ones((2, 2)), np.full((2, 2), 0.01))
    again = block.output()
    np.testing.assert_array_equal(again.x_hat, out.x_hat)
    np.testing.assert_array_equal(again.rho_hat, out.rho_hat)
    assert list(again.extras) == list(out.extras)
    for key in out.extras:
        np.testing.assert_array_equal(again.extras[key], out.extras[key], err_msg=key)
    for bad, field in (((np.zeros(3), np.zeros((2, 2))), "u_prev"), ((np.zeros((2, 2)), np.zeros(3)), "y")):
        assert _refused(lambda: block(*bad))[0] == field
