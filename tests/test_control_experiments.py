"""`reproduce e4|e5 --profile quick` end to end: tables, claims and recordings that rerun accepts."""

import json

import pandas as pd

from fdd_ftc.recording import recorded_entities


def _reproduce(fdd_ftc_cli, rerun_cli, eid, tmp_path):
    out = tmp_path / eid
    proc = fdd_ftc_cli("reproduce", eid, "--profile", "quick", "--out", out, "--no-progress")
    assert proc.returncode == 0, proc.stderr
    rrd = out / "rrd" / f"{eid}.rrd"
    verify = rerun_cli("rrd", "verify", rrd)
    assert verify.returncode == 0, verify.stderr + verify.stdout
    claims = json.loads((out / "claims" / f"{eid}.json").read_text())["claims"]
    assert claims and all({"id", "statement", "evidence", "measurements", "criterion", "verdict"} <= set(c) for c in claims)
    return out, rrd, claims


def test_reproduce_e4_quick(fdd_ftc_cli, rerun_cli, tmp_path):
    out, rrd, claims = _reproduce(fdd_ftc_cli, rerun_cli, "e4", tmp_path)
    frame = pd.read_csv(out / "tables" / "e4_smc_vs_ntsc.csv", comment="#")
    assert set(frame["controller"]) >= {"smc", "ntsc"}
    assert set(frame["case"]) >= {"nominal", "disturbance", "faults"}
    assert {"seed0", "mean", "std"} <= set(frame.columns)
    md = (out / "tables" / "e4_smc_vs_ntsc.md").read_text()
    assert "input NTSC gains: tuned by e7, profile quick" in md  # provenance of the gains in the header
    entities = recorded_entities(rrd)
    for e in ("nominal/tracking/ntsc/e1", "nominal/tracking/smc/e1", "faults/control/ntsc/u1",
              "nominal/surface/ntsc/psi1", "nominal/surface/smc/s1", "nominal/arm/ntsc", "nominal/arm/smc"):
        assert e in entities
    assert {c["id"] for c in claims} >= {"e4-chattering-law", "e4-accuracy"}


def test_reproduce_e5_quick(fdd_ftc_cli, rerun_cli, tmp_path):
    out, rrd, claims = _reproduce(fdd_ftc_cli, rerun_cli, "e5", tmp_path)
    frame = pd.read_csv(out / "tables" / "e5_active_ftc.csv", comment="#")
    assert set(frame["variant"]) >= {"ntsc", "ntsc_ftc_ideal", "ntsc_ftc", "smc_ftc"}
    assert frame["window"].str.contains("fault-free").any() and frame["window"].str.contains("ρ = ").any()
    assert (out / "tables" / "e5_fdd_in_loop.csv").exists()
    roc = pd.read_csv(out / "tables" / "e5_fdd_roc.csv", comment="#")
    assert set(roc["estimator"]) == {"ntsc_ftc", "smc_ftc"}  # the quick profile's variants with a filter in the loop
    entities = recorded_entities(rrd)
    for e in ("fault/true/rho1", "fdd/threshold/rho1", "fdd/ntsc_ftc/rho_hat1", "fdd/ntsc_ftc/flag1",
              "reconfig/ntsc_ftc/rho_used1", "tracking/ntsc_ftc/e1", "control/smc_ftc/u2", "arm/ntsc_ftc", "events"):
        assert e in entities
    assert {c["id"] for c in claims} >= {"e5-ftc-keeps-tracking", "e5-close-to-ideal"}
