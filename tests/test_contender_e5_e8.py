"""Issue 16: contenders in E5's ROC table and figure, and on the UR5 in E8 (estimators, controllers, broken ones)."""


import numpy as np
import pandas as pd
import pytest

from fdd_ftc import style
from fdd_ftc.arm.model import ArmModel
from fdd_ftc.blocks import ControlOutput
from fdd_ftc.control.computed_torque import ComputedTorque
from fdd_ftc.estimation.ekf import FilterConfig
from fdd_ftc.estimation.run import run_filter
from fdd_ftc.experiments import RunContext, run_experiment


class Mirror:
    """The project's A-EKF / A-AEKF through the contender door: its rows must equal theirs (an identity)."""

    name, kind = "mirror", "estimator"

    def estimate(self, problem):
        name = "a_aekf" if problem.fault else "a_ekf"
        if problem.arm is None:
            return run_filter(name, problem.u, problem.y, Te=problem.Te, t=problem.t, params=problem.params,
                              Q0=problem.Q0, R0=problem.R0, P0=problem.P0).x_hat
        assert problem.model.n == problem.n == (3 if problem.fault else 2) * problem.arm.n  # the arm's Euler map
        cfg = FilterConfig(name=name, Te=problem.Te, arm=problem.arm, x0=tuple(problem.x0), Q0=problem.Q0, R0=problem.R0,
                           P0=problem.P0)
        return run_filter(cfg.build(), problem.u, problem.y, Te=problem.Te, t=problem.t).x_hat


class StatesOnly:
    name, kind = "states_only", "estimator"

    def estimate(self, problem):
        return np.zeros(problem.y.shape[:2] + (problem.n_state,))


class Raises:
    name, kind = "raises", "estimator"

    def estimate(self, problem):
        raise RuntimeError("no estimate today")


class CT:
    """Computed torque on whichever arm it is given (the 2-DoF ArmParams or an n-joint ArmModel)."""

    name, kind = "computed_torque", "controller"

    def controller(self, arm, Te):
        return ComputedTorque(arm=arm) if isinstance(arm, ArmModel) else ComputedTorque(arm)


class TwoJoint:
    """A controller written for the paper's arm: two torques whatever the arm."""

    name, kind = "two_joint", "controller"

    def controller(self, arm, Te):
        class Block:
            def reset(self, batch):
                self.batch = batch

            def __call__(self, t, x, ref, rho_hat, flags):
                return ControlOutput(np.zeros((self.batch, 2)))

        return Block()


def _csv(out, name):
    return pd.read_csv(out / "tables" / f"{name}.csv", comment="#")


def _rows(t, col, name, drop=("contender status",)):
    return t[t[col] == name].drop(columns=[col, *[c for c in drop if c in t]]).reset_index(drop=True)


@pytest.fixture(scope="module")
def e5(tmp_path_factory, gains):
    out = tmp_path_factory.mktemp("e5")
    res, _, _ = run_experiment("e5", RunContext(profile="quick", out_dir=out, gains=gains,
                                                contenders=(Mirror(), StatesOnly(), Raises(), CT())))
    return out, res


@pytest.fixture(scope="module")
def e8(tmp_path_factory):
    out = tmp_path_factory.mktemp("e8")
    res, _, _ = run_experiment("e8", RunContext(profile="quick", out_dir=out, contenders=(Mirror(), Raises(), CT(), TwoJoint())))
    return out, res


def test_e5_roc_rows_of_a_replayed_mirror_equal_the_loops_filter(e5):
    out, res = e5
    roc = _csv(out, "e5_fdd_roc")
    mine, paper = _rows(roc, "estimator", "mirror"), _rows(roc, "estimator", "ntsc_ftc")
    paper = paper[paper["operating point"] != "calibrated Th"].reset_index(drop=True)
    assert len(mine) == len(paper) > 0 and list(mine["operating point"]) == list(paper["operating point"])
    num = mine.select_dtypes("number").columns
    np.testing.assert_allclose(mine[num].to_numpy(float), paper[num].to_numpy(float), rtol=1e-9, atol=1e-12, equal_nan=True)
    status = dict(zip(roc["estimator"], roc["contender status"].fillna("")))
    assert status["mirror"] == "ran" and status["raises"] == "error: RuntimeError: no estimate today"
    assert status["states_only"] == "no fault estimate (returns the states only): not judged"
    assert _rows(roc, "estimator", "states_only")["AUC"].isna().all()
    roc_f = [f for f in res.contenders if f.contender == "mirror" and f.claim.startswith("e5-roc")]
    assert {f.claim for f in roc_f} == {"e5-roc-auc", "e5-roc-faster-1pct"} and {f.versus for f in roc_f} == {"ntsc_ftc"}
    said = {f.contender: f.verdict for f in res.contenders if f.measure == "run status"}
    assert said["raises"].startswith("error: RuntimeError") and said["states_only"].startswith("no fault estimate")


def test_e5_figure_and_recording_hold_the_contenders(e5, rerun_cli):
    out, res = e5
    fig = res.figures["e5_active_ftc"]
    labels = [t.get_text() for lg in fig.legends for t in lg.get_texts()]
    assert style.label("computed_torque") in labels and len(fig.axes) == 2 * (1 + 4 + 1)  # four paper variants + the contender
    printed = rerun_cli("rrd", "print", out / "rrd" / "e5.rrd")
    if printed.returncode != 0:
        pytest.skip(f"rerun rrd print unavailable: {printed.stderr[:200]}")
    assert "/fdd/mirror/rho_hat1" in printed.stdout and "/tracking/computed_torque/e1" in printed.stdout
    assert "/fdd/states_only/" not in printed.stdout and "/raises/" not in printed.stdout


def test_e8_mirror_rows_equal_the_paper_filters_and_failures_are_rows(e8):
    out, res = e8
    est, fdd, ctl, setup = (_csv(out, n) for n in ("e8_estimation", "e8_fdd", "e8_control", "e8_setup"))
    pd.testing.assert_frame_equal(_rows(est, "filter", "mirror"), _rows(est, "filter", "a_ekf"))
    pd.testing.assert_frame_equal(_rows(fdd, "filter", "mirror"), _rows(fdd, "filter", "a_aekf"))
    np.testing.assert_array_equal(setup["mirror threshold"], setup["A-AEKF threshold"])  # calibrated as D12 calibrates it
    status = {n: s for n, s in zip(ctl["controller"], ctl["contender status"].fillna(""))}
    assert status["computed_torque"] == "ran" and status["smc"] == ""
    assert status["two_joint"] == "error: ValueError: controller returned u of shape (2, 2), expected (2, 6) (6 joints)"
    rm = ctl[(ctl["controller"] == "computed_torque") & (ctl["quantity"] == "RMSE after start-up [rad]")]["mean"]
    assert len(rm) == 6 and np.all(rm < 0.05)  # computed torque tracks on the UR5 (the recorded runs' controller)
    assert set(est.loc[est["filter"] == "raises", "contender status"]) == {"error: RuntimeError: no estimate today"}
    assert {c.id for c in res.claims} >= {"e8-estimation", "e8-fdd", "e8-ntsc-vs-smc", "e8-generalises"}
    claims = {f.claim for f in res.contenders if f.contender in ("mirror", "computed_torque") and f.measure != "run status"}
    assert claims == {"e8-estimation", "e8-fdd", "e8-fdd-adaptive", "e8-ntsc-vs-smc"}
    assert "controller returned u of shape" in (out / "tables" / "contenders.md").read_text()


@pytest.mark.parametrize("augmented", [False, True])
def test_the_ukfs_state_map_on_the_ur5_is_the_filters_euler_map(augmented):
    from fdd_ftc.arm.euler_model import EulerModel
    from fdd_ftc.contenders.ukf import state_map
    from fdd_ftc.experiments.e8_ur5 import e8_scenario

    sc = e8_scenario(0.01, (0,))
    model = EulerModel(arm=sc.arm, Te=sc.Te, augmented=augmented)
    rng = np.random.default_rng(3)
    X = np.concatenate([rng.normal(0, 0.5, (7, 12)), rng.uniform(0, 0.9, (7, 6 * augmented))], axis=1)
    U = rng.normal(0, 20, (7, 6))
    np.testing.assert_allclose(state_map(model)(X, U), model.predict(X, U)[0], rtol=1e-12, atol=1e-12)


def test_on_the_ur5_the_ukf_agrees_with_the_ekf_in_the_linear_limit():
    """The shipped UKF needs no 2-DoF model (D37): on the UR5's Euler map, small angles (gravity compensated), tiny
    noise and P0 = 1e-4 (test_contender_ukf's linear limit on 6 joints), it agrees with the n-joint EKF far below
    the EKF's own error."""
    from fdd_ftc.arm.euler_model import EulerModel
    from fdd_ftc.contenders.protocols import EstimationProblem
    from fdd_ftc.contenders.ukf import UKFContender
    from fdd_ftc.experiments.e8_ur5 import e8_scenario

    arm, Te, N = e8_scenario(0.01, (0,)).arm, 1e-3, 400
    model, rng = EulerModel(arm=arm, Te=Te), np.random.default_rng(1)
    x = np.zeros((1, N, 12))
    x[:, 0, :6] = 0.01 * rng.choice([-1.0, 1.0], 6)
    u = np.zeros((1, N, 6))
    for k in range(N - 1):
        u[:, k] = arm.gravity(x[:, k, :6]) + 1e-3 * rng.normal(size=(1, 6))
        x[:, k + 1] = model.predict(x[:, k], u[:, k])[0]
        x[:, k + 1, 6:] += 1e-6 * rng.normal(size=(1, 6))
    y = x[:, :, :6] + 1e-5 * rng.normal(size=(1, N, 6))
    assert np.abs(x[..., :6]).max() < 0.02  # the premise: small angles
    Q, R = [1e-14] * 6 + [1e-12] * 6, 1e-10
    p = EstimationProblem(u, y, np.arange(N) * Te, Te, Q0=Q, R0=R, P0=1e-4, arm=arm)
    assert p.model.n == 12 and p.n_state == 12
    xu = UKFContender().estimate(p)
    cfg = FilterConfig(name="ekf", Te=Te, arm=arm, x0=(0.0,) * 12, Q0=Q, R0=R, P0=1e-4)
    xe = run_filter(cfg.build(), u, y, Te=Te).x_hat
    diff = np.abs(xu - xe).max(axis=(0, 1))
    ekf_err = np.abs(xe - x)[:, 200:].max(axis=(0, 1))
    assert np.all(diff < 0.1 * ekf_err), (diff, ekf_err)
