"""The claim evaluator's prose and bookkeeping at their edges (issue 17, survivors of `make mutants`):

- a decided comparison carries no "not judged" reason; an undecided one says which operand is not finite;
- ``deciding`` marks an ``any`` comparison over more than one entry, and names a missing measurement;
- ``describe`` and ``expression`` print small numbers in the lower-case exponent form of format(v, "g");
- a criterion that names a measurement the claim lacks (on either side) is refused;
- a claim record without a key is refused with the exact rule;
- ``one_at_a_time(experiment)`` keeps exactly the axes that can affect that experiment.
"""

import pytest

from fdd_ftc.claims import (AllOf, AnyOf, Claim, Compare, Measurement, claim_from_json, claim_to_json, deciding, describe,
                            evaluate, expression)
from fdd_ftc.errors import ConfigError
from fdd_ftc.readings import AXES, Reading, one_at_a_time


def _m(**values):
    return {k: Measurement(v) for k, v in values.items()}


def test_a_decided_comparison_gives_no_reason_and_an_undecided_one_names_the_non_finite_operand():
    ms = _m(x=[0.5, 0.25, 0.125], y=[0.5, float("nan"), 0.125])
    assert evaluate(Compare("x", "<", 1.0), ms) == (True, [])  # every entry holds
    assert evaluate(Compare("x", ">", 1.0, over="any"), ms) == (False, [])  # no entry holds
    assert evaluate(Compare("y", "<", 1.0), ms) == (None, ["y is not finite in 1 of 3 entries"])
    assert evaluate(Compare("x", "<=", "y"), ms) == (None, ["y is not finite in 1 of 3 entries"])


def test_deciding_marks_any_over_several_entries_and_names_a_missing_measurement():
    ms = _m(x=[0.5, 2.0], s=3.0)
    assert deciding(Compare("x", "<", 1.0, over="any"), ms) == "any x [0.5, 2] < 1"
    assert deciding(Compare("x", "<", 1.0), ms) == "x [0.5, 2] < 1"  # over all: no mark
    assert deciding(Compare("s", "<", 1.0, over="any"), ms) == "s 3 < 1"  # one entry: no mark
    assert deciding(Compare("z", "<", 1.0, over="any"), ms) == "z (missing) < 1"
    assert describe(Compare("z", "<", 1.0, over="any"), ms) == "z < 1"  # a missing name: no quantifier


def test_small_thresholds_are_printed_in_lower_case_exponent_form():
    ms = {"x": Measurement([1.0, 2.0], label="error")}
    assert describe(Compare("x", "<", 2.5e-7), ms) == "every error < 2.5e-07"
    assert expression(Compare("x", "<", 2.5e-7, over="any")) == "any(x < 2.5e-07)"
    assert expression(Compare("x", ">=", 1.23456789e12)) == "all(x >= 1.23457e+12)"


@pytest.mark.parametrize("criterion", [Compare("a", "<", "b"), Compare("b", "<", "a")])
def test_a_criterion_naming_a_measurement_the_claim_lacks_is_refused(criterion):
    with pytest.raises(ConfigError) as exc:
        Claim("c1", "s", {"a": 1.0}, criterion)
    assert str(exc.value) == "claim c1.criterion = 'b': names no measurement of this claim"


def test_a_claim_record_without_a_key_is_refused_with_the_rule():
    record = claim_to_json(Claim("c1", "s", {"a": 1.0}, Compare("a", "<", 2.0)))
    del record["verdict"]
    with pytest.raises(ConfigError) as exc:
        claim_from_json(record, "e9.json")
    assert str(exc.value) == ("e9.json = \"no 'verdict'\": is not a claim record of this fdd-ftc (written by an older "
                              "version, or by hand?); remove the file or choose another --out")


def test_one_at_a_time_of_an_experiment_keeps_the_axes_that_affect_it():
    every = one_at_a_time()
    for eid in ("e1", "e4", "e6"):
        got = one_at_a_time(eid)
        affecting = {ax.name for ax in AXES if eid in ax.affects}
        assert {r.choices[0][0] for r in got} == affecting
        assert got == [r for r in every if r.choices[0][0] in affecting]
    assert one_at_a_time("no_such_experiment") == []


@pytest.mark.parametrize("node", [AllOf, AnyOf])
def test_all_of_and_any_of_hold_their_terms_as_a_tuple_and_refuse_none(node):
    a, b = Compare("x", "<", 1.0), Compare("y", ">", 0.0)
    c = node([a, b])  # a list is stored as the tuple it becomes (frozen and hashable)
    assert c.terms == (a, b) and isinstance(c.terms, tuple)
    with pytest.raises(ConfigError) as err:
        node([])
    assert (err.value.field, err.value.rule) == ("criterion", "needs at least one term")
    assert f"{node.__name__}()" in str(err.value)


def test_reading_parse_splits_at_the_first_equals_sign_and_refuses_an_empty_side():
    with pytest.raises(ConfigError) as err:
        Reading.parse("b=0.99=1")  # axis "b", option "0.99=1" (unknown): the axis is found, its option refused
    assert err.value.field == "reading b"
    for text in ("b=", "=0.99", "b"):
        with pytest.raises(ConfigError) as err:
            Reading.parse(text)
        assert err.value.field == "--reading"
