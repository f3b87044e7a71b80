"""The user-facing path: CLI, tables with provenance, atomic writes, valid and reproducible recordings."""

import numpy as np
import pandas as pd
import pytest

from fdd_ftc.experiments import RunContext, experiment, run_experiment
from fdd_ftc.experiments import registry
from fdd_ftc.recording import Recording, recorded_entities
from fdd_ftc.claims import Claim, Compare
from fdd_ftc.reports import Table

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def e0_twice(tmp_path_factory, fdd_ftc_cli):
    outs = []
    for name in ("a", "b"):
        out = tmp_path_factory.mktemp(name)
        done = fdd_ftc_cli("reproduce", "e0", "--profile", "quick", "--out", out, "--no-progress")
        assert done.returncode == 0, done.stderr
        outs.append(out)
    return outs


def test_e0_quick_writes_tables_with_provenance(e0_twice):
    out = e0_twice[0]
    frame = pd.read_csv(out / "tables/e0_example_tracking.csv", comment="#")
    assert set(frame.columns) >= {"joint", "metric", "seed0", "mean", "std"}
    md = (out / "tables/table4_arm_parameters.md").read_text()
    for key in ("profile: quick", "seeds: 0, 1", "commit:", "numpy", "rerun-sdk"):
        assert key in md
    t4 = pd.read_csv(out / "tables/table4_arm_parameters.csv", comment="#")
    assert dict(zip(t4.symbol, t4.value))["g0"] == 9.81


def test_e0_recording_is_valid_reproducible_and_named_per_spec(e0_twice, rerun_cli):
    a, b = (o / "rrd/e0.rrd" for o in e0_twice)
    verify = rerun_cli("rrd", "verify", a)
    assert verify.returncode == 0, verify.stderr
    compare = rerun_cli("rrd", "compare", a, b)
    assert compare.returncode == 0, compare.stdout + compare.stderr
    entities = recorded_entities(a)
    for path in ("truth/theta1", "truth/theta2", "tracking/computed_torque/e1", "control/computed_torque/u1",
                 "arm/computed_torque", "events", "reference/theta1"):
        assert path in entities
    # same seed -> identical tables
    for name in ("e0_example_tracking.csv", "table4_arm_parameters.md"):
        assert (e0_twice[0] / "tables" / name).read_text() == (e0_twice[1] / "tables" / name).read_text()


def test_chunk_order_does_not_depend_on_timing(tmp_path, rerun_cli):
    """Batched logs (properties, styles) and direct columns land in program order however slow the program is:
    one file written at full speed, one with pauses longer than the batcher's tick after every call."""
    import rerun as rr
    import time

    def write(path, pause):
        with Recording(path, "e99", properties={"profile": "quick"}) as rec:
            time.sleep(pause)
            rec.scalars("a", [0.0, 1.0], [1.0, 2.0], method="ekf")
            time.sleep(pause)
            rec.static("arm", rr.LineStrips2D.from_fields(colors=[(1, 2, 3)]))
            time.sleep(pause)
            rec.scalars("b", [0.0, 1.0], [3.0, 4.0])

    write(tmp_path / "fast.rrd", 0.0)
    write(tmp_path / "slow.rrd", 0.3)
    check = rerun_cli("rrd", "compare", tmp_path / "fast.rrd", tmp_path / "slow.rrd")
    assert check.returncode == 0, check.stdout + check.stderr


def test_list_prints_one_experiment_a_line(fdd_ftc_cli):
    done = fdd_ftc_cli("list")
    assert done.returncode == 0
    ids = [line.split("\t")[0] for line in done.stdout.splitlines()]
    numbered = [i for i in ids if i[1:].isdigit()]
    assert "e0" in ids and numbered == sorted(numbered, key=lambda s: int(s[1:]))
    assert ids[-1] == "readings"  # the study runs last: it re-judges every other experiment's claims


@pytest.mark.parametrize(
    "args, needle",
    [
        (("reproduce", "e99"), "unknown experiment 'e99'"),
        (("reproduce", "e0", "--profile", "huge"), "invalid choice"),
        (("reproduce", "e0", "--seeds", "0"), "must be >= 1"),
        (("simulate", "no/such/file.toml", "--out", "x.rrd"), "does not exist"),
    ],
)
def test_bad_input_gives_one_line_and_exit_code_2(fdd_ftc_cli, tmp_path, args, needle):
    done = fdd_ftc_cli(*args, cwd=tmp_path)
    assert done.returncode == 2
    assert needle in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr


def test_invalid_scenario_file_is_reported(fdd_ftc_cli, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("Te = -0.001\n")
    done = fdd_ftc_cli("simulate", bad, "--out", tmp_path / "x.rrd")
    assert done.returncode == 2 and "Te = -0.001" in done.stderr
    assert not (tmp_path / "x.rrd").exists()


def test_simulate_scenario_file(fdd_ftc_cli, rerun_cli, tmp_path):
    scen = tmp_path / "short.toml"
    scen.write_text((ROOT / "reproduce/scenarios/example.toml").read_text().replace("horizon = 20.0", "horizon = 1.0"))
    out = tmp_path / "short.rrd"
    done = fdd_ftc_cli("simulate", scen, "--out", out, "--seeds", "1", "--no-progress")
    assert done.returncode == 0, done.stderr
    assert rerun_cli("rrd", "verify", out).returncode == 0
    assert "truth/theta1" in recorded_entities(out)


@pytest.fixture
def scratch_registry(monkeypatch):
    """A copy of the full registry that test experiments can be added to; the real one is left untouched.
    Every module is loaded first, so none registers itself into the copy (and goes missing afterwards)."""
    registry.all_experiments()
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))


def test_a_failing_experiment_leaves_no_half_written_report(tmp_path, scratch_registry):
    (tmp_path / "tables").mkdir()
    good = tmp_path / "tables/tbroken.md"
    good.write_text("previous good table\n")

    @experiment("e98", title="fails midway", reproduces="-")
    def broken(ctx):
        with Recording(ctx.rrd_path("e98"), "e98") as rec:
            rec.scalars("x", [0.0, 1.0], [1.0, 2.0])
            raise RuntimeError("interrupted")

    with pytest.raises(RuntimeError):
        run_experiment("e98", RunContext(out_dir=tmp_path))
    assert good.read_text() == "previous good table\n"
    assert not (tmp_path / "rrd/e98.rrd").exists()
    assert not [p for p in tmp_path.rglob("*") if p.is_file() and p != good]  # no temp files left


def test_claims_are_collected_across_experiments(tmp_path, scratch_registry):

    def make(eid, reproduced):
        @experiment(eid, title=eid, reproduces="-")
        def run(ctx):
            table = Table(f"{eid}_t", eid, pd.DataFrame({"a": [1.0]}))
            claim = Claim(f"{eid}.c1", "s|x", {"v": 1.0 if reproduced else 0.0}, Compare("v", ">", 0.5), "v = {v}")
            return registry.ExperimentResult(tables=[table], claims=[claim], seeds=[0])

    make("e96", True)
    make("e97", False)
    run_experiment("e96", RunContext(out_dir=tmp_path))
    run_experiment("e97", RunContext(out_dir=tmp_path))
    md = (tmp_path / "claims.md").read_text()
    assert "Summary: 1 of 2 claims reproduced, 1 not reproduced, 0 not judged." in md
    assert "**REPRODUCED**" in md and "**NOT REPRODUCED**" in md and "s\\|x" in md


def test_format_array_keeps_small_entries_readable():
    from fdd_ftc.reports import format_array

    assert format_array([4.2e-4, 0.2]) == "[0.00042, 0.2]"
    assert format_array(np.array([[1.0, np.nan]])) == "[1, nan]"
    assert format_array(123456.0, digits=2) == "[1.2e+05]"


def test_a_quick_run_never_writes_over_the_paper_reports(tmp_path, fdd_ftc_cli):
    done = fdd_ftc_cli("reproduce", "e0", "--profile", "quick", "--seeds", "1", "--no-progress", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "reports/quick/tables/e0_example_tracking.md").is_file()
    assert not (tmp_path / "reports/tables").exists()


def test_timings_keep_named_parts_and_refuse_malformed_ones(tmp_path):
    import json

    from fdd_ftc.errors import ConfigError
    from fdd_ftc.reports import check_output_folder, read_timings_file, record_timing

    record_timing(tmp_path, "quick", "readings", 12.345, 2, {"e6: 3 cells, in process": 7.0, "a|b": 1.25})
    stored = read_timings_file(tmp_path / "timings/quick.json")["readings"]
    assert stored["seconds"] == 12.35 and stored["parts"] == {"e6: 3 cells, in process": 7.0, "a|b": 1.25}
    md = (tmp_path / "timings.md").read_text()
    assert "| quick | readings · e6: 3 cells, in process | 7.0 | | |" in md and "a\\|b" in md
    for bad in ({"x": "7"}, ["x"], {"x": True}):
        (tmp_path / "timings/quick.json").write_text(json.dumps({"e1": {"seconds": 1.0, "jobs": 1, "machine": "m", "parts": bad}}))
        with pytest.raises(ConfigError, match="timings file"):
            check_output_folder(tmp_path)
