"""`reproduce e1|e2|e3 --profile quick`: tables, claims and recordings that `rerun rrd verify` accepts."""

import json

import pandas as pd
import pytest

from fdd_ftc.cli import main
from fdd_ftc.recording import recorded_entities

TABLES = {
    "e1": ["table5_rmse_constant_noise", "e1_noise_estimates"],
    "e2": ["table6_rmse_varying_noise", "e2_rmse_by_noise_phase", "e2_noise_estimates"],
    "e3": ["table7_fault_schedule", "e3_fdd_events", "e3_fdd_summary", "e3_fdd_roc"],
}
ENTITIES = {
    "e1": ["truth/theta1", "ekf/estimate/theta1", "ekf/error/theta1", "a_ekf/estimate/dtheta2", "a_ekf/r_hat/y1",
           "a_ekf/q_hat/dtheta1", "a_ekf/innovation/y2", "noise/true/R/y1"],
    "e2": ["truth/dtheta1", "ekf/error/dtheta1", "a_ekf/error/theta2", "noise/true/Q/dtheta1", "events"],
    "e3": ["fdd/a_aekf/rho1", "fdd/aekf/rho2", "fdd/threshold/rho1", "fdd/a_aekf/flag1", "fdd/true/rho1", "events",
           "a_aekf/q_hat/rho1"],
}


@pytest.fixture(scope="module")
def quick_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("est_reproduce")
    for eid in ("e1", "e2", "e3"):  # in-process: one interpreter start for the three (the CLI code path is the same)
        assert main(["reproduce", eid, "--profile", "quick", "--out", str(out), "--no-progress"]) == 0
    return out


@pytest.mark.parametrize("eid", ["e1", "e2", "e3"])
def test_quick_profile_writes_tables_claims_and_recordings(quick_out, rerun_cli, eid):
    for name in TABLES[eid]:
        assert (quick_out / "tables" / f"{name}.md").exists()
        frame = pd.read_csv(quick_out / "tables" / f"{name}.csv", comment="#")
        assert len(frame) > 0
    claims = json.loads((quick_out / "claims" / f"{eid}.json").read_text())["claims"]
    assert claims and all({"id", "statement", "evidence", "measurements", "criterion", "verdict"} <= set(c) for c in claims)
    rrd = quick_out / "rrd" / f"{eid}.rrd"
    verify = rerun_cli("rrd", "verify", rrd)
    assert verify.returncode == 0, verify.stderr + verify.stdout
    assert set(ENTITIES[eid]) <= recorded_entities(rrd)


def test_rmse_tables_have_seed0_and_monte_carlo_columns(quick_out):
    frame = pd.read_csv(quick_out / "tables" / "table5_rmse_constant_noise.csv", comment="#")
    assert {"window", "state", "unit", "filter", "RMSE seed0", "RMSE mean", "RMSE std", "runs", "diverged runs"} <= set(frame.columns)
    assert set(frame["window"]) == {"whole horizon", "after 1 s (D24)"}
    assert set(frame["filter"]) == {"ekf", "a_ekf"}
    assert len(frame) == 16  # 2 windows x 4 states x 2 filters, long format
    assert frame["runs"].dtype.kind == "i" and frame["a_ekf lower (seeds)"].dropna().dtype.kind == "f"


def test_the_roc_table_is_long_and_its_far_operating_points_hold_their_target(quick_out):
    frame = pd.read_csv(quick_out / "tables" / "e3_fdd_roc.csv", comment="#")
    assert len(frame) == 2 * 2 * 4  # estimators x actuators x (FAR 1 %, FAR 5 %, paper Th, calibrated Th)
    assert set(frame["operating point"]) == {"FAR 1 %", "FAR 5 %", "paper Th", "calibrated Th"}
    assert {"AUC", "AUC CI low", "AUC CI high", "threshold", "FAR", "TPR", "delay mean [s]", "isolation rate", "runs",
            "diverged runs"} <= set(frame.columns)
    at = frame.dropna(subset=["FAR target"])
    assert (at["FAR"] <= at["FAR target"] + 1e-12).all()
    assert ((frame["AUC CI low"] <= frame["AUC"]) & (frame["AUC"] <= frame["AUC CI high"])).all()
    paper = frame[frame["operating point"] == "paper Th"]
    assert set(zip(paper["actuator"], paper["threshold"])) == {(1, 0.05), (2, 0.06)}


def test_same_seed_gives_identical_tables(quick_out, tmp_path):
    assert main(["reproduce", "e1", "--profile", "quick", "--out", str(tmp_path), "--no-progress"]) == 0
    strip = lambda p: [l for l in p.read_text().splitlines() if not l.startswith("# commit") and not l.startswith("- commit")]
    for name in TABLES["e1"]:
        assert strip(tmp_path / "tables" / f"{name}.csv") == strip(quick_out / "tables" / f"{name}.csv")
