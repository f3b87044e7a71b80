"""Claims as data: the three-valued evaluator, the JSON form, and files read back from an output folder."""

import json
import math

import numpy as np
import pytest

from fdd_ftc.claims import (
    NOT_JUDGED, NOT_REPRODUCED, REPRODUCED, AllOf, AnyOf, Claim, Compare, Measurement, Not, claim_from_json, claim_to_json,
    describe, judge, render,
)
from fdd_ftc.errors import ConfigError
from fdd_ftc.reports import Provenance, check_claims_folder, claims_markdown, write_claims


def ms(**values):
    return {k: Measurement(v, k) for k, v in values.items()}


@pytest.mark.parametrize("value, op, threshold, verdict", [
    (0.4, "<", 0.5, REPRODUCED), (0.5, "<", 0.5, NOT_REPRODUCED), (0.5, "<=", 0.5, REPRODUCED),
    (0.6, "<=", 0.5, NOT_REPRODUCED), (0.6, ">", 0.5, REPRODUCED), (0.5, ">", 0.5, NOT_REPRODUCED),
    (0.5, ">=", 0.5, REPRODUCED), (1.0, "==", 1.0, REPRODUCED), (0.0, "==", 1.0, NOT_REPRODUCED),
    (math.nan, "<", 0.5, NOT_JUDGED), (math.inf, ">", 1e300, REPRODUCED), (-math.inf, "<", -1e300, REPRODUCED),
])
def test_a_comparison_decides_on_either_side_of_its_threshold(value, op, threshold, verdict):
    assert judge(Compare("x", op, threshold), ms(x=value)) == verdict


def test_arrays_reduce_with_all_or_any_and_an_unknown_entry_never_passes():
    assert judge(Compare("x", "<", 1.0), ms(x=[0.1, 0.2])) == REPRODUCED
    assert judge(Compare("x", "<", 1.0), ms(x=[0.1, 2.0])) == NOT_REPRODUCED
    assert judge(Compare("x", "<", 1.0), ms(x=[0.1, np.nan])) == NOT_JUDGED  # a diverged run: not a pass
    assert judge(Compare("x", "<", 1.0), ms(x=[2.0, np.nan])) == NOT_REPRODUCED  # a known failure decides
    assert judge(Compare("x", "<", 1.0, over="any"), ms(x=[2.0, 0.1])) == REPRODUCED
    assert judge(Compare("x", "<", 1.0, over="any"), ms(x=[2.0, np.nan])) == NOT_JUDGED
    assert judge(Compare("x", "<", 1.0, over="any"), ms(x=[0.1, np.nan])) == REPRODUCED
    assert judge(Compare("x", "<=", "y"), ms(x=[1.0, 2.0], y=[1.0, 3.0])) == REPRODUCED  # elementwise against a measurement
    assert judge(Compare("x", "<=", "y"), ms(x=[1.0, 4.0], y=[1.0, 3.0])) == NOT_REPRODUCED


def test_three_valued_logic_of_all_any_not():
    t, f, u = Compare("a", "<", 1), Compare("b", "<", 1), Compare("c", "<", 1)
    m = ms(a=0.0, b=2.0, c=np.nan)
    table = {
        AllOf((t, t)): REPRODUCED, AllOf((t, f)): NOT_REPRODUCED, AllOf((t, u)): NOT_JUDGED, AllOf((f, u)): NOT_REPRODUCED,
        AnyOf((f, f)): NOT_REPRODUCED, AnyOf((f, t)): REPRODUCED, AnyOf((f, u)): NOT_JUDGED, AnyOf((t, u)): REPRODUCED,
        Not(t): NOT_REPRODUCED, Not(f): REPRODUCED, Not(u): NOT_JUDGED,
    }
    for criterion, verdict in table.items():
        assert judge(criterion, m) == verdict, criterion


def test_a_missing_measurement_is_not_judged_and_a_criterion_must_name_real_measurements():
    assert judge(Compare("missing", "<", 1.0), ms(x=0.0)) == NOT_JUDGED
    with pytest.raises(ConfigError, match="names no measurement"):
        Claim("c", "s", ms(x=1.0), Compare("y", "<", 1.0))
    with pytest.raises(ConfigError, match="names no measurement"):
        Claim("c", "s", ms(x=1.0), Compare("x", "<", 1.0), "value {y}")
    with pytest.raises(ConfigError, match="criterion.op"):
        Compare("x", "=<", 1.0)


def test_evidence_is_rendered_from_the_numbers_and_states_the_criterion():
    c = Claim("c", "s", {"rmse": Measurement([0.0123, 4.56e-5], "NTSC RMSE", "rad"), "n": Measurement(20, "seeds")},
              Compare("rmse", "<", 0.05), "RMSE {rmse} rad over {n:d} seeds")
    assert c.evidence == "RMSE [0.0123, 4.56e-05] rad over 20 seeds. Criterion: every NTSC RMSE < 0.05."
    assert c.verdict == REPRODUCED and c.reproduced
    bad = c.with_measurements(rmse=[np.nan, 0.01])
    assert bad.verdict == NOT_JUDGED and "Not judged: rmse is not finite in 1 of 2 entries." in bad.evidence
    assert render("{n:d} / {rmse:.2e}", c.measurements) == "20 / [1.23e-02, 4.56e-05]"
    assert describe(AllOf((Compare("n", ">", 5), Not(Compare("rmse", ">", 1)))), c.measurements) == \
        "(seeds > 5 and not every NTSC RMSE > 1)"


def test_json_round_trip_keeps_numbers_and_verdicts_and_uses_no_nonstandard_json():
    c = Claim("c", "s", {"x": Measurement([1.5, np.nan, np.inf], "x", "s"), "y": Measurement(-np.inf)},
              AnyOf((Compare("x", ">", 1.0, over="any"), Not(Compare("y", "<", 0.0)))), "x = {x}")
    d = claim_to_json(c)
    text = json.dumps(d, allow_nan=False)  # NaN -> null, inf -> "inf": strict JSON
    back = claim_from_json(json.loads(text))
    assert back.verdict == c.verdict == REPRODUCED
    np.testing.assert_array_equal(back.measurements["x"].array, [1.5, np.nan, np.inf])
    assert back.criterion == c.criterion and back.evidence == c.evidence


def test_a_planted_or_malformed_claim_record_is_refused():
    c = Claim("c", "s", ms(x=2.0), Compare("x", "<", 1.0))
    d = claim_to_json(c)
    assert d["verdict"] == NOT_REPRODUCED
    with pytest.raises(ConfigError, match="does not follow from its own measurements"):
        claim_from_json({**d, "verdict": REPRODUCED})
    for broken in ({**d, "criterion": {"bogus": 1}}, {k: v for k, v in d.items() if k != "measurements"},
                   {**d, "measurements": {"x": {"value": "two"}}}):
        with pytest.raises(ConfigError, match="not a valid claim record|not a claim record of this fdd-ftc"):
            claim_from_json(broken)
    with pytest.raises(ConfigError, match="older version"):  # a record without measurements: an older format
        claim_from_json({k: v for k, v in d.items() if k != "measurements"})


def _store(out, eid, claims, profile="quick"):
    prov = Provenance(eid, profile, (0,), "abc")
    write_claims(eid, claims, out, prov)


def test_claims_md_counts_only_this_profile_and_refuses_a_planted_file(tmp_path):
    good = Claim("e1-x", "s", ms(x=0.0), Compare("x", "<", 1.0))
    _store(tmp_path, "e1", [good])
    _store(tmp_path, "e2", [good], profile="paper")
    md = claims_markdown(tmp_path, "quick")
    assert "Summary: 1 of 1 claims reproduced, 0 not reproduced, 0 not judged." in md
    assert "Not included (stored by a run of another profile in this folder): e2 (profile paper)" in md
    planted = json.loads((tmp_path / "claims/e1.json").read_text())
    planted["claims"][0]["measurements"]["x"]["value"] = 5.0  # numbers changed, verdict kept: REPRODUCED no longer follows
    (tmp_path / "claims/e3.json").write_text(json.dumps({**planted, "provenance": {**planted["provenance"], "experiment": "e3"}}))
    with pytest.raises(ConfigError, match="claims file .*e3.json.*does not follow"):
        check_claims_folder(tmp_path)
    (tmp_path / "claims/e3.json").write_text("{ truncated")
    with pytest.raises(ConfigError, match="cannot be read as JSON"):
        check_claims_folder(tmp_path)


def test_a_malformed_file_in_out_fails_before_anything_is_computed(tmp_path, fdd_ftc_cli):
    (tmp_path / "claims").mkdir()
    (tmp_path / "claims" / "e6.json").write_text('{"provenance": {}, "claims": []}')
    done = fdd_ftc_cli("reproduce", "e0", "--profile", "quick", "--seeds", "1", "--out", tmp_path, "--no-progress")
    assert done.returncode == 2
    assert "claims file" in done.stderr and "e6.json" in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "tables").exists()  # nothing computed, nothing written
    (tmp_path / "claims" / "e6.json").unlink()
    (tmp_path / "timings").mkdir()
    (tmp_path / "timings" / "quick.json").write_text('{"e0": {"seconds": "fast"}}')
    done = fdd_ftc_cli("reproduce", "e0", "--profile", "quick", "--seeds", "1", "--out", tmp_path, "--no-progress")
    assert done.returncode == 2 and "timings file" in done.stderr


def _strip(path):
    return [l for l in path.read_text(encoding="utf-8").splitlines() if "commit" not in l]


def test_a_run_never_changes_with_what_an_earlier_run_left_in_out(tmp_path, fdd_ftc_cli):
    fresh, used = tmp_path / "fresh", tmp_path / "used"
    # an earlier run of e7 with other seeds leaves different tuned gains in `used`
    done = fdd_ftc_cli("reproduce", "e7", "--profile", "quick", "--seed", "5", "--out", used, "--no-progress")
    assert done.returncode == 0, done.stderr
    for out in (fresh, used):
        done = fdd_ftc_cli("reproduce", "e4", "--profile", "quick", "--out", out, "--no-progress")
        assert done.returncode == 0, done.stderr
    for name in ("tables/e4_smc_vs_ntsc.md", "tables/e4_smc_vs_ntsc.csv"):
        assert _strip(fresh / name) == _strip(used / name)
    a, b = (json.loads((o / "claims/e4.json").read_text())["claims"] for o in (fresh, used))
    assert a == b
    # asked for explicitly, the earlier file is used and named in the header
    done = fdd_ftc_cli("reproduce", "e4", "--profile", "quick", "--out", tmp_path / "asked", "--gains", used / "tuned_gains.json",
                       "--no-progress")
    assert done.returncode == 0, done.stderr
    md = (tmp_path / "asked/tables/e4_smc_vs_ntsc.md").read_text()
    assert f"input NTSC gains: file {used / 'tuned_gains.json'} (tuned by e7, profile quick, seeds 5, 6" in md
    assert _strip(tmp_path / "asked/tables/e4_smc_vs_ntsc.csv") != _strip(fresh / "tables/e4_smc_vs_ntsc.csv")
    (tmp_path / "bad.json").write_text('{"ntsc": {"beta": -1, "mu": 0.05}, "provenance": {"experiment": "e7", '
                                       '"profile": "quick", "seeds": [0], "commit": "x"}}')
    done = fdd_ftc_cli("reproduce", "e4", "--profile", "quick", "--out", tmp_path / "bad", "--gains", tmp_path / "bad.json",
                       "--no-progress")
    assert done.returncode == 2 and "beta" in done.stderr and len(done.stderr.strip().splitlines()) == 1


def test_survivors_of_mutation_testing_any_all_known_false_reasons_and_shape_errors():
    """Gaps `make mutants` found in the evaluator: an 'any' comparison with every entry known and none holding
    is false (not unknown); the reasons of an unknown verdict name the non-finite measurement and only that;
    mismatched operand shapes are a ConfigError naming the criterion."""
    from fdd_ftc.claims import evaluate

    assert judge(Compare("x", "<", 1.0, over="any"), ms(x=[2.0, 3.0])) == NOT_REPRODUCED
    t, u = Compare("a", "<", 1), Compare("c", "<", 1)
    value, why = evaluate(AllOf((t, u)), ms(a=0.0, c=[np.nan, 0.0]))
    assert value is None and why == ["c is not finite in 1 of 2 entries"]
    assert evaluate(AllOf((t, t)), ms(a=0.0))[1] == []
    assert evaluate(Compare("x", "<", 1.0), {})[1] == ["x not measured"]
    with pytest.raises(ConfigError) as err:
        judge(Compare("x", "<", "y"), ms(x=[1.0, 2.0], y=[1.0, 2.0, 3.0]))
    assert err.value.field == "criterion" and err.value.value == "x < y" and "(2,) and (3,)" in err.value.rule


@pytest.mark.parametrize("build, field, value", [
    (lambda: Compare("x", "~", 1.0), "criterion.op", "~"),
    (lambda: Compare("x", "<", 1.0, over="most"), "criterion.over", "most"),
    (lambda: AllOf(()), "criterion", "AllOf()"),
    (lambda: AnyOf(()), "criterion", "AnyOf()"),
])
def test_a_malformed_criterion_is_an_error_naming_its_field(build, field, value):
    with pytest.raises(ConfigError) as err:
        build()
    assert err.value.field == field and err.value.value == value


def test_measurements_keep_scalars_scalar_and_arrays_as_lists():
    assert Measurement(True).value == 1.0 and isinstance(Measurement(np.float32(0.5)).value, float)
    assert Measurement(np.array([[1, 2], [3, 4]])).value == [[1.0, 2.0], [3.0, 4.0]]


# -- issue 17: tests written against the survivors of `make mutants` (group claims) ---------------------------------


def test_deciding_shows_long_arrays_as_their_range_and_says_any_for_an_any_comparison():
    """A measurement of more than 4 entries is shown as [min .. max] (4 or fewer: every entry); ``any`` is
    written for an ``over="any"`` comparison of an array, never for a scalar; a number side with 4 digits."""
    from fdd_ftc.claims import deciding

    m = {"four": Measurement([1.0, 2.0, 3.0, 4.0]), "five": Measurement([5.0, 1.0, 2.0, 3.0, 4.0]),
         "one": Measurement([0.5]), "s": Measurement(0.5)}
    assert deciding(Compare("four", ">", 0.123456), m) == "four [1, 2, 3, 4] > 0.1235"
    assert deciding(Compare("five", ">", 0), m) == "five [1 .. 5] > 0"
    assert deciding(Compare("five", ">", 4.5, over="any"), m) == "any five [1 .. 5] > 4.5"
    assert deciding(Compare("one", ">", 0, over="any"), m) == "one [0.5] > 0"  # one entry: no "any"
    assert deciding(Compare("s", ">", "absent"), m) == "s 0.5 > absent (missing)"
    assert deciding(Compare("s", "<", 1.5e-7), m) == "s 0.5 < 1.5e-07"


def test_deciding_follows_the_deciding_term_down_nested_criteria():
    """Inside a nested criterion the deciding comparison is the one that gives the inner verdict (not its first
    term), through Not as well: the value handed down must be the inner term's own."""
    from fdd_ftc.claims import deciding

    m = {"p": Measurement(1.0), "q": Measurement(2.0), "u": Measurement(math.nan)}
    p_true, q_false = Compare("p", "<", 5), Compare("q", ">", 5)
    assert deciding(AnyOf((AllOf((p_true, q_false)),)), m) == "q 2 > 5"  # the false term of the false AllOf
    assert deciding(Not(AllOf((p_true, q_false))), m) == "not q 2 > 5"
    assert deciding(Not(AnyOf((q_false, p_true))), m) == "not p 1 < 5"  # the true term of the true AnyOf
    assert deciding(Not(AllOf((p_true, Compare("u", ">", 0)))), m) == "not u nan > 0"  # unknown stays unknown
    assert deciding(AllOf((AnyOf((q_false, p_true)), q_false)), m) == "q 2 > 5"


def test_with_measurements_replaces_only_the_values_named():
    """Everything but the named values is the original claim's: id, statement, criterion, evidence template,
    notes, extra, the labels and units; a name the claim does not measure is an error naming it."""
    c = Claim("X1", "x is small", {"x": Measurement(0.1, "the x", "m"), "y": Measurement(2.0, "the y", "s")},
              Compare("x", "<", "y"), "x = {x}", notes="settings", extra={"table": 3})
    d = c.with_measurements(x=[3.0, 4.0])
    assert (d.id, d.statement, d.criterion, d.evidence_template, d.notes, d.extra) == (
        "X1", "x is small", c.criterion, "x = {x}", "settings", {"table": 3})
    assert d.measurements["x"] == Measurement([3.0, 4.0], "the x", "m") and d.measurements["y"] == c.measurements["y"]
    assert (c.verdict, d.verdict) == (REPRODUCED, NOT_REPRODUCED)
    with pytest.raises(ConfigError) as err:
        c.with_measurements(z=1.0)
    assert (err.value.field, err.value.value) == ("measurement", "z") and "not a measurement of claim X1" in err.value.rule


def test_the_shorthands_build_the_same_criteria_and_measurements():
    from fdd_ftc.claims import all_of, any_of, measure

    a, b = Compare("x", "<", 1), Compare("x", ">", 0)
    assert all_of(a, b) == AllOf((a, b)) and any_of(a, b) == AnyOf((a, b))
    assert measure([1, 2], "the x", "m") == Measurement([1.0, 2.0], "the x", "m")
    assert measure(0.5) == Measurement(0.5, "", "")


def test_any_of_keeps_its_terms_as_a_tuple_and_an_empty_one_says_why():
    a = Compare("x", "<", 1)
    assert AnyOf([a]).terms == (a,) and isinstance(AnyOf([a]).terms, tuple) and hash(AnyOf([a])) == hash(AnyOf((a,)))
    with pytest.raises(ConfigError) as err:
        AnyOf(())
    assert (err.value.field, err.value.value, err.value.rule) == ("criterion", "AnyOf()", "needs at least one term")


def test_evidence_fields_take_their_format_spec_and_attributes():
    """``{x:.1f}`` formats a scalar measurement with that spec; ``{x.label:>6}`` formats the attribute (a str)."""
    m = {"x": Measurement(0.123456, "xl")}
    assert render("{x:.1f} | {x} | {x.label:>6}", m) == "0.1 | 0.123 |     xl"


def test_json_form_of_a_nested_claim_field_by_field_and_back():
    """Every key of the JSON record, the compact expression of a nested criterion, and the record read back equal
    to the claim (labels, units, notes, the ``over`` of each comparison); a record without ``over`` means all, without
    label or unit means empty."""
    from fdd_ftc.claims import criterion_from_json, criterion_to_json, expression

    crit = AllOf((Compare("x", "<", 0.1234567, over="any"), AnyOf((Compare("x", ">", "y"), Not(Compare("y", "<", -1))))))
    c = Claim("N1", "nested", {"x": Measurement([0.1, math.inf], "the x", "m"), "y": Measurement(-math.inf, "the y", "s")},
              crit, "x = {x}", notes="why")
    d = claim_to_json(c)
    assert d["measurements"] == {"x": {"value": [0.1, "inf"], "label": "the x", "unit": "m"},
                                 "y": {"value": "-inf", "label": "the y", "unit": "s"}}
    assert d["criterion"] == {"all": [{"compare": ["x", "<", 0.1234567], "over": "any"},
                                      {"any": [{"compare": ["x", ">", "y"], "over": "all"},
                                               {"not": {"compare": ["y", "<", -1], "over": "all"}}]}]}
    assert d["criterion_expression"] == expression(crit) == "any(x < 0.123457) and (all(x > y) or not (all(y < -1)))"
    assert (d["criterion_text"], d["notes"], d["evidence"], d["verdict"]) == (
        describe(crit, c.measurements), "why", c.evidence, c.verdict)
    back = claim_from_json(json.loads(json.dumps(d)))
    assert (back.id, back.statement, back.measurements, back.criterion, back.notes, back.evidence_template) == (
        c.id, c.statement, c.measurements, c.criterion, c.notes, c.evidence_template)
    assert criterion_from_json({"compare": ["x", "<", 1]}) == Compare("x", "<", 1, "all")
    assert criterion_from_json(criterion_to_json(AnyOf((Compare("x", "<", 1),)))) == AnyOf((Compare("x", "<", 1),))
    bare = dict(d, measurements={"x": {"value": [0.1, "inf"]}, "y": {"value": "-inf"}})
    assert {k: (m.label, m.unit) for k, m in claim_from_json(bare).measurements.items()} == {"x": ("", ""), "y": ("", "")}


@pytest.mark.parametrize("bad", [
    {"compare": [1, "<", 2]}, {"compare": ["x", "<", True]}, {"compare": ["x", "<", None]}, {"every": []},
    {"all": {"compare": ["x", "<", 1]}}, [], {"compare": ["x", "<", 1], "not": {}},
])
def test_a_malformed_criterion_record_is_a_value_error_saying_what(bad):
    from fdd_ftc.claims import criterion_from_json

    with pytest.raises(ValueError) as err:
        criterion_from_json(bad)
    assert str(err.value).startswith(("not a criterion: ", "bad comparison ["))


def test_number_formatting_for_the_prose():
    from fdd_ftc.claims import format_number

    assert [format_number(v) for v in (math.inf, -math.inf, math.nan, 0.000123456, 1234567.0)] == [
        "inf", "-inf", "nan", "0.000123", "1.23e+06"]
    assert (format_number(0.1234, ".1%"), format_number(2.6, "d"), format_number(2.4, "int"), format_number(3.14159, ".2f")) == (
        "12.3%", "3", "2", "3.14")


def test_describe_words_a_criterion_with_labels_quantifiers_and_brackets():
    m = {"x": Measurement([1.0, 2.0], "the x"), "s": Measurement(1.0), "y": Measurement(1.0, "the y")}
    assert describe(Compare("s", "<", 0.000123456), m) == "s < 0.0001235"
    assert describe(Compare("x", "<", "y"), m) == "every the x < the y"
    assert describe(Compare("x", "<", 3, over="any"), m) == "some the x < 3"
    assert describe(Compare("s", "<", "nowhere"), m) == "s < nowhere"
    assert describe(AnyOf((Compare("s", "<", 1), Compare("s", ">", 2))), m) == "(s < 1 or s > 2)"
    assert describe(AllOf((Compare("s", "<", 1),)), m) == "s < 1"  # one term: no brackets
    assert describe(Not(AllOf((Compare("s", "<", 1), Compare("y", ">", 2)))), m) == "not (s < 1 and the y > 2)"


def test_a_missing_or_diverged_operand_is_named_in_the_reasons():
    from fdd_ftc.claims import deciding, evaluate

    m = {"a": Measurement([1.0, math.nan, math.nan]), "b": Measurement(1.0)}
    assert evaluate(Compare("a", ">", 0), m) == (None, ["a is not finite in 2 of 3 entries"])
    assert evaluate(Compare("b", "<", "a", over="any"), m) == (None, ["a is not finite in 2 of 3 entries"])
    assert evaluate(Compare("p", "<", "q"), m) == (None, ["p, q not measured"])
    assert deciding(Compare("absent", ">", 0), m) == "absent (missing) > 0"


def test_errors_of_claims_and_records_name_field_value_and_rule():
    def error(f, *a):
        with pytest.raises(ConfigError) as err:
            f(*a)
        return err.value.field, err.value.value, err.value.rule

    assert error(Compare, "x", "~", 1) == ("criterion.op", "~", "must be one of ('<', '<=', '>', '>=', '==', '!=')")
    assert error(Compare, "x", "<", 1, "most") == ("criterion.over", "most", "must be one of ('all', 'any')")
    assert error(Claim, "C7", "s", {"x": 1.0}, Compare("z", "<", 1)) == ("claim C7.criterion", "z", "names no measurement of this claim")
    assert error(render, "{q}", {}) == ("evidence", "q", "names no measurement of this claim")
    good = claim_to_json(Claim("C8", "s", {"x": 1.0}, Compare("x", "<", 2)))
    field, value, rule = error(claim_from_json, {k: v for k, v in good.items() if k != "statement"})
    assert (field, value) == ("claim", "no 'statement'") and rule.endswith("remove the file or choose another --out")
    field, value, rule = error(claim_from_json, dict(good, measurements={"x": {"value": "one"}}))
    assert (field, value) == ("claim", "ValueError") and rule == "is not a valid claim record ('one' is not a number)"
    assert error(claim_from_json, dict(good, verdict=NOT_REPRODUCED), "f.json")[:2] == ("f.json", NOT_REPRODUCED)
    assert error(claim_from_json, dict(good, measurements={"x": {"value": True}}))[2] == "is not a valid claim record (True is not a number)"
    back = claim_from_json({k: v for k, v in good.items() if k not in ("evidence_template", "notes")})
    assert (back.evidence_template, back.notes) == ("", "")


def test_a_measurement_holds_floats_and_a_claim_wraps_plain_numbers():
    assert Measurement(True).value == 1.0 and isinstance(Measurement(True).value, float)
    assert Measurement([1, 2]).value == [1.0, 2.0] and all(isinstance(v, float) for v in Measurement([1, 2]).value)
    assert Measurement([3.0]).value == [3.0]  # a one-entry array stays a list
    c = Claim("C9", "s", {"x": 1, "y": Measurement(2.0, "the y")}, Compare("x", "<", "y"))
    assert c.measurements == {"x": Measurement(1.0), "y": Measurement(2.0, "the y")}
