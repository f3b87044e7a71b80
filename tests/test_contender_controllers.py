"""Issue 16: a controller contender runs in E4's cases beside SMC and NTSC; a broken one is reported, not fatal."""


import numpy as np
import pandas as pd
import pytest

from fdd_ftc.contenders import ControllerContender, check_contender
from fdd_ftc.control import ComputedTorque
from fdd_ftc.experiments import RunContext, run_experiment


class CT:
    """Computed torque on the true state (the controller E1-E3 record with) as a contender."""

    name, kind = "computed_torque", "controller"

    def controller(self, arm, Te):
        return ComputedTorque(arm)


class Breaks:
    name, kind = "breaks", "controller"

    def controller(self, arm, Te):
        raise RuntimeError("no controller today")


@pytest.fixture(scope="module")
def e4(tmp_path_factory, gains):
    out = tmp_path_factory.mktemp("e4")
    res, _, _ = run_experiment("e4", RunContext(profile="quick", seeds=2, out_dir=out, gains=gains, contenders=(CT(), Breaks())))
    return out, res


def test_protocol():
    assert isinstance(check_contender(CT()), ControllerContender)


def test_controller_contender_rows_and_findings(e4):
    out, res = e4
    t = pd.read_csv(out / "tables" / "e4_smc_vs_ntsc.csv", comment="#")
    ct = t[t["controller"] == "computed_torque"]
    assert set(ct["case"]) == {"nominal", "disturbance", "faults"} and set(ct["contender status"]) == {"ran"}
    rmse = ct[(ct["case"] == "nominal") & (ct["metric"] == "RMSE e after 2 s [rad]")]["mean"].to_numpy()
    assert rmse.shape == (2,) and np.all(rmse < 0.05)  # the arm tracks θd under computed torque
    broken = t[t["controller"] == "breaks"]
    assert len(broken) == 3 and set(broken["contender status"]) == {"error: RuntimeError: no controller today"}
    assert {c.id for c in res.claims} >= {"e4-accuracy"}  # the paper's claims are still judged
    verdicts = [f for f in res.contenders if f.contender == "computed_torque" and f.versus == "ntsc"]
    assert len(verdicts) == 6 and all(f.claim.startswith("e4-") for f in verdicts)
    assert "no controller today" in (out / "tables" / "contenders.md").read_text()


def test_controller_contender_in_the_ftc_loop_of_e5(tmp_path, gains):
    res, _, _ = run_experiment("e5", RunContext(profile="quick", out_dir=tmp_path, gains=gains, contenders=(CT(), Breaks())))
    t = pd.read_csv(tmp_path / "tables" / "e5_active_ftc.csv", comment="#")
    ct = t[t["variant"] == "computed_torque"]
    paper = t[t["variant"] == "ntsc_ftc"]
    assert len(ct) == len(paper) > 0 and list(ct["window"]) == list(paper["window"])
    assert set(t.loc[t["variant"] == "breaks", "contender status"]) == {"error: RuntimeError: no controller today"}
    assert {f.versus for f in res.contenders if f.contender == "computed_torque"} == {"ntsc_ftc", "smc_ftc"}
    assert {c.id for c in res.claims} >= {"e5-ntsc-vs-smc-ftc"}
