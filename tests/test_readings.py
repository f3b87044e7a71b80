"""Readings as data (fdd_ftc.readings), the study's cells against runs by hand, and the claims' deciding comparison."""

import numpy as np
import pytest

from fdd_ftc.claims import AllOf, AnyOf, Compare, Measurement, Not, deciding
from fdd_ftc.errors import ConfigError
from fdd_ftc.experiments import RunContext, run_experiment
from fdd_ftc.experiments.readings_study import _claims, robustness, study_plan
from fdd_ftc.reports import read_claims_file
from fdd_ftc.readings import AXES, AXIS_BY_NAME, LITERAL, Reading, filter_cross_product, one_at_a_time


def test_every_axis_has_exactly_one_literal_option_with_a_source():
    for ax in AXES:
        assert sum(o.literal for o in ax.options) == 1, ax.name
        assert len({o.name for o in ax.options}) == len(ax.options), ax.name
        assert all(o.source.strip() for o in ax.options), ax.name


def test_parse_label_round_trip_and_canonical_form():
    r = Reading.parse("b=0.99, guard=forgetting_abs")
    assert r.label == "guard=forgetting_abs,b=0.99"  # axis order, whatever the order typed
    assert Reading.parse(r.label) == r
    assert Reading.parse("guard=printed,b=0.999") == LITERAL  # literal choices drop out
    assert Reading.parse(None) == Reading.parse("") == Reading.parse("literal") == LITERAL
    assert LITERAL.label == "literal" and LITERAL.literal


@pytest.mark.parametrize("text, field", [
    ("gaurd=printed", "reading"), ("guard=nope", "reading guard"), ("guard", "--reading"), ("b=0.9,b=0.99", "reading b"),
])
def test_bad_readings_name_the_field(text, field):
    with pytest.raises(ConfigError) as err:
        Reading.parse(text)
    assert err.value.field == field
    if field == "--reading":  # a malformed text: the error shows it and the allowed form (issue 17: a survivor)
        assert err.value.value == text and err.value.rule.startswith("must be axis=option[,axis=option...]")


def test_overrides_only_carry_what_a_reading_changes():
    assert all(LITERAL.overrides(t) == {} for t in ("filter", "ntsc", "thresholds", "sbo", "baselines"))
    r = Reading.parse("noise0=1e-6,ntsc_phi=0.1")
    assert r.overrides("filter") == {"Q0": 1e-6, "R0": 1e-6}
    assert r.overrides("ntsc") == {"phi": 0.1}
    assert r.settings("filter")["guard"] == "printed"  # the full settings keep the literal options of other axes
    assert r.affects("e4") and r.affects("e1") and not r.affects("e6")


def test_plan_sizes():
    n_one = sum(len(ax.options) - 1 for ax in AXES)
    assert len(one_at_a_time()) == n_one
    assert len(filter_cross_product()) == 5 * 3 * 5
    plan = study_plan()
    readings = [r for r, _, _ in plan]
    assert len(set(readings)) == len(readings)  # nothing tried twice
    assert LITERAL not in readings
    singles = {r for r in one_at_a_time() if r.choices[0][0] in ("guard", "q_shape", "b")}
    assert len(plan) == n_one + 75 - 1 - len(singles)
    for r, kind, exps in plan:  # every reading runs on the experiments its axes can affect
        assert set(exps) <= {e for a, _ in r.choices for e in AXIS_BY_NAME[a].affects}


def _stored_claims(out, eid):
    _, claims = read_claims_file(out / "claims" / f"{eid}.json")
    return {c.id: c for c in claims}


@pytest.mark.parametrize("eid, text", [("e1", "b=0.95"), ("e4", "ntsc_exponent=printed")])
def test_a_matrix_cell_equals_the_experiment_run_by_hand(tmp_path, eid, text):
    """A study cell (study mode: shared records, extras skipped) gives the verdicts and numbers of
    ``reproduce ID --reading R`` (normal mode)."""
    reading = Reading.parse(text)
    by_hand = RunContext(profile="quick", out_dir=tmp_path / "hand", reading=reading)
    run_experiment(eid, by_hand)
    want = _stored_claims(tmp_path / "hand", eid)
    study = RunContext(profile="quick", out_dir=tmp_path / "study")
    got = {c.id: c for c in _claims(study, eid, reading, str(tmp_path / "tmp"))}
    assert set(got) == set(want)
    for cid, c in got.items():
        assert c.verdict == want[cid].verdict, cid
        for name, m in c.measurements.items():
            np.testing.assert_array_equal(m.array, want[cid].measurements[name].array, err_msg=f"{cid}.{name}")


def test_a_reading_changes_the_numbers_it_should(tmp_path):
    """E4 under the printed NTSC exponent is a different controller: its claim numbers must move."""
    a = {c.id: c for c in _claims(RunContext(profile="quick"), "e4", LITERAL, str(tmp_path))}
    b = {c.id: c for c in _claims(RunContext(profile="quick"), "e4", Reading.parse("ntsc_exponent=printed"), str(tmp_path))}
    moved = [cid for cid in a if any(not np.array_equal(a[cid].measurements[k].array, b[cid].measurements[k].array)
                                     for k in a[cid].measurements)]
    assert moved, "the printed exponent left every E4 number unchanged: the reading is not applied"


def test_deciding_names_the_comparison_that_decides():
    ms = {"a": Measurement(0.1), "b": Measurement(0.2), "c": Measurement(np.array([1.0, np.nan]))}
    assert deciding(Compare("a", "<", "b"), ms) == "a 0.1 < b 0.2"
    assert deciding(AllOf((Compare("a", "<", "b"), Compare("b", "<", 0.15))), ms) == "b 0.2 < 0.15"  # the false term
    assert deciding(AnyOf((Compare("a", ">", "b"), Compare("a", "<", 1))), ms) == "a 0.1 < 1"  # the true term
    assert deciding(AllOf((Compare("a", "<", "b"), Compare("c", ">", 0))), ms).startswith("c [1, nan]")  # the unknown term
    assert deciding(Not(Compare("a", "<", "b")), ms) == "not a 0.1 < b 0.2"


def test_robustness_flags_flips_including_not_judged():
    import pandas as pd

    cells = pd.DataFrame([
        {"claim": "x", "reading": "literal", "kind": "literal", "verdict": "REPRODUCED", "flips": False},
        {"claim": "x", "reading": "b=0.95", "kind": "one axis", "verdict": "NOT JUDGED", "flips": True},
        {"claim": "y", "reading": "literal", "kind": "literal", "verdict": "NOT REPRODUCED", "flips": False},
        {"claim": "y", "reading": "b=0.95", "kind": "one axis", "verdict": "NOT REPRODUCED", "flips": False},
    ])
    s = robustness(cells, {"x": "X", "y": "Y"}).set_index("claim")
    assert s.loc["x", "status"] == "reading-dependent" and "b=0.95 → NOT JUDGED" in s.loc["x", "flipped by"]
    assert s.loc["y", "status"] == "robust" and s.loc["y", "not reproduced"] == 1


def test_ekf_is_scale_invariant():
    """Scaling Q̂, R̂ and P0 by the same c leaves the EKF's gain, hence its estimates, unchanged (Tables 5/6 notes);
    the A-EKF, whose Sage-Husa update adds the unscaled ξξᵀ, is not (so the property is not vacuous)."""
    from fdd_ftc.estimation import run_filter
    from fdd_ftc.estimation.evaluation import record_runs
    from fdd_ftc.experiments.e1_ekf_constant_noise import scenario

    sim = record_runs(scenario(1.0, [0, 1]))
    run = lambda name, c: run_filter(name, sim.u_applied, sim.y, Te=sim.scenario.Te, Q0=c * 1e-4, R0=c * 1e-3, P0=c * 1.0).x_hat
    ref = run("ekf", 1.0)
    for c in (1e-12, 1e6):
        np.testing.assert_allclose(run("ekf", c), ref, rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(run("a_ekf", 1e-12) - run("a_ekf", 1.0))) > 1e-6


def test_recordings_name_their_reading(tmp_path):
    """Every recording carries the run's profile and reading as its ``fdd_ftc`` property (issue 10)."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    from fdd_ftc.recording import Recording

    ctx = RunContext(profile="quick", reading="b=0.95")
    path = tmp_path / "r.rrd"
    with Recording(path, "e1", seed=0, properties=ctx.recording_properties) as rec:
        rec.scalars("x", np.arange(3.0), np.zeros(3))
    rerun = shutil.which("rerun", path=str(Path(sys.executable).parent))
    printed = subprocess.run([rerun, "rrd", "print", "-vvv", str(path)], capture_output=True, text=True, check=True).stdout
    assert "/__properties/fdd_ftc" in printed
    assert "b=0.95" in printed and "quick" in printed


def test_study_cells_in_worker_processes_equal_cells_in_process(tmp_path):
    """The study spreads its E1-E5 cells over worker processes (fdd_ftc.parallel): each cell's claims equal the
    same cell judged in this process, numbers included."""
    from fdd_ftc.experiments.readings_study import _judge_all

    work = [(Reading.parse("b=0.95"), "one axis", "e1"), (Reading.parse("ntsc_phi=0.1"), "one axis", "e4")]
    ctx = RunContext(profile="quick", jobs=2)
    remote, seconds = _judge_all(ctx, work, str(tmp_path))  # no tuned gains handed on: the worker's E4 tunes them itself
    assert len(seconds) == len(work) and all(s > 0 for s in seconds)  # each cell's wall time, for timings.md
    local = [_claims(RunContext(profile="quick"), eid, r, str(tmp_path)) for r, _, eid in work]
    for got, want in zip(remote, local):
        assert [c.id for c in got] == [c.id for c in want]
        for a, b in zip(got, want):
            assert a.verdict == b.verdict
            for k in a.measurements:
                np.testing.assert_array_equal(a.measurements[k].array, b.measurements[k].array, err_msg=f"{a.id}.{k}")


def test_reading_errors_name_the_value_and_what_is_allowed():
    """Issue 17 (survivors of `make mutants`): each error carries the bad value and the allowed names."""
    def error(text):
        with pytest.raises(ConfigError) as err:
            Reading.parse(text)
        return err.value.field, err.value.value, err.value.rule

    assert error("gaurd=printed") == ("reading", "gaurd", f"unknown axis; allowed: {', '.join(a.name for a in AXES)}")
    guard = AXIS_BY_NAME["guard"]
    assert error("guard=nope") == ("reading guard", "nope", f"unknown option; allowed: {', '.join(o.name for o in guard.options)}")
    first, second = guard.options[0].name, guard.options[1].name
    assert error(f"guard={first},guard={second}") == ("reading guard", second, "names the axis twice")
