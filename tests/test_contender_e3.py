"""Issue 16: fault-estimating contenders in E3, judged like the A-AEKF at the paper thresholds and by ROC."""

import numpy as np
import pandas as pd
import pytest

from fdd_ftc.estimation.run import run_filter
from fdd_ftc.experiments import RunContext, run_experiment


class MirrorAAEKF:
    """The project's A-AEKF through the contender door: its E3 rows must equal the A-AEKF's (an identity)."""

    name, kind = "mirror_aaekf", "estimator"

    def estimate(self, problem):
        assert problem.fault and problem.model.augmented
        return run_filter("a_aekf", problem.u, problem.y, Te=problem.Te, t=problem.t, params=problem.params,
                          Q0=problem.Q0, R0=problem.R0, P0=problem.P0).x_hat


class StatesOnly:
    name, kind = "states_only", "estimator"

    def estimate(self, problem):
        return np.zeros(problem.y.shape[:2] + (4,))


@pytest.fixture(scope="module")
def e3(tmp_path_factory):
    out = tmp_path_factory.mktemp("e3")
    res, _, _ = run_experiment("e3", RunContext(profile="quick", seeds=2, out_dir=out, contenders=(MirrorAAEKF(), StatesOnly())))
    return out, res


def _csv(out, name):
    return pd.read_csv(out / "tables" / f"{name}.csv", comment="#")


def test_mirror_rows_equal_the_a_aekf_rows(e3):
    out, _ = e3
    ev = _csv(out, "e3_fdd_events")
    cols = ["fault", "detected runs", "isolated runs", "delay seed0 [s]", "delay mean [s]", "size error mean"]
    a = ev[(ev["filter"] == "a_aekf") & (ev["thresholds"] == "paper")][cols].reset_index(drop=True)
    m = ev[ev["filter"] == "mirror_aaekf"][cols].reset_index(drop=True)
    pd.testing.assert_frame_equal(a, m)
    roc = _csv(out, "e3_fdd_roc")
    auc = lambda f: roc[roc["estimator"] == f].groupby("actuator")["AUC"].first().to_numpy()
    np.testing.assert_array_equal(auc("a_aekf"), auc("mirror_aaekf"))


def test_findings_and_a_contender_without_fault_estimate(e3):
    out, res = e3
    ident = [f for f in res.contenders if f.contender == "mirror_aaekf" and f.claim == "e3-a-aekf-identifies"]
    assert len(ident) == 1 and ident[0].contender_value == ident[0].versus_value  # the same verdict as the A-AEKF
    auc = [f for f in res.contenders if f.contender == "mirror_aaekf" and f.claim == "e3-roc-auc"]
    assert len(auc) == 1 and auc[0].verdict == "not better"  # equal AUC is not a higher one
    rmse = [f for f in res.contenders if f.contender == "mirror_aaekf" and f.versus == "a_aekf" and "RMSE" in f.measure]
    assert rmse and {f.verdict for f in rmse} == {"no significant difference"}
    assert any(f.contender == "states_only" and "no fault estimate" in f.verdict for f in res.contenders)
    assert "states_only" not in set(_csv(out, "e3_fdd_events")["filter"])
