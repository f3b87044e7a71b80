"""Claims as data: each claim of the paper is its measured numbers, a criterion and the verdict they give.

A :class:`Claim` holds

- ``measurements``: named numbers (scalars or arrays, e.g. one value per seed or per joint), each with a
  label and a unit;
- ``criterion``: a tree of comparisons (:class:`Compare`, :class:`AllOf`, :class:`AnyOf`, :class:`Not`) over those names;
- ``evidence``: a template (``str.format`` fields name measurements) from which the prose is rendered.

The verdict is computed, never stored by hand: :func:`judge` evaluates the criterion in three-valued logic.
``Not`` negates (unknown stays unknown). A comparison whose operands hold a non-finite entry (NaN: a diverged run, a metric that does not exist)
is *unknown*; ``AllOf`` is false if any term is false, else unknown if any is unknown; ``AnyOf`` is true if
any term is true, else unknown if any is unknown. True gives REPRODUCED, false NOT REPRODUCED, unknown
NOT JUDGED: a missing or diverged measurement can never make a claim pass. ``±inf`` compares as a number.

The JSON form (``reports/claims/<experiment>.json``) stores measurements, criterion and verdict; reading it
back (:func:`claims_from_json`) re-judges every claim and refuses a file whose stored verdict does not follow
from its own numbers (a hand-edited or planted file).
"""

from __future__ import annotations

import math
import string
from dataclasses import dataclass, field
from typing import Mapping, Union

import numpy as np

from .errors import ConfigError

REPRODUCED, NOT_REPRODUCED, NOT_JUDGED = "REPRODUCED", "NOT REPRODUCED", "NOT JUDGED"
VERDICTS = (REPRODUCED, NOT_REPRODUCED, NOT_JUDGED)
OPS = {"<": np.less, "<=": np.less_equal, ">": np.greater, ">=": np.greater_equal, "==": np.equal, "!=": np.not_equal}
OVER = ("all", "any")


# -- measurements ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Measurement:
    """A measured number or array (e.g. per seed, per joint) with a label and a unit for the prose."""

    value: object
    label: str = ""
    unit: str = ""

    def __post_init__(self) -> None:
        arr = np.asarray(self.value, dtype=float)  # bools become 0/1
        object.__setattr__(self, "value", float(arr) if arr.ndim == 0 else arr.tolist())

    @property
    def array(self) -> np.ndarray:
        return np.asarray(self.value, dtype=float)


def measure(value, label: str = "", unit: str = "") -> Measurement:
    return Measurement(value, label, unit)


# -- criteria ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Compare:
    """``left op right`` elementwise; ``left`` names a measurement, ``right`` is a number or another name.

    ``over="all"``: every element must satisfy it; ``"any"``: at least one element.
    """

    left: str
    op: str
    right: Union[float, str]
    over: str = "all"

    def __post_init__(self) -> None:
        if self.op not in OPS:
            raise ConfigError("criterion.op", self.op, f"must be one of {tuple(OPS)}")
        if self.over not in OVER:
            raise ConfigError("criterion.over", self.over, f"must be one of {OVER}")


@dataclass(frozen=True)
class AllOf:
    terms: tuple

    def __post_init__(self) -> None:
        object.__setattr__(self, "terms", tuple(self.terms))
        if not self.terms:
            raise ConfigError("criterion", "AllOf()", "needs at least one term")


@dataclass(frozen=True)
class AnyOf:
    terms: tuple

    def __post_init__(self) -> None:
        object.__setattr__(self, "terms", tuple(self.terms))
        if not self.terms:
            raise ConfigError("criterion", "AnyOf()", "needs at least one term")


@dataclass(frozen=True)
class Not:
    """The negation of a criterion (unknown stays unknown)."""

    term: object


Criterion = Union[Compare, AllOf, AnyOf, Not]


def all_of(*terms) -> AllOf:
    return AllOf(terms)


def any_of(*terms) -> AnyOf:
    return AnyOf(terms)


# -- three-valued evaluation ------------------------------------------------------------------------------

TRUE, FALSE, UNKNOWN = True, False, None


def _operand(x, measurements: Mapping[str, Measurement]) -> np.ndarray | None:
    if isinstance(x, str):
        m = measurements.get(x)
        return None if m is None else m.array
    return np.asarray(float(x))


def _compare(c: Compare, measurements) -> tuple[object, list[str]]:
    a, b = _operand(c.left, measurements), _operand(c.right, measurements)
    missing = [n for n, v in ((c.left, a), (c.right, b)) if v is None]
    if missing:
        return UNKNOWN, [f"{', '.join(map(str, missing))} not measured"]
    try:
        a, b = np.broadcast_arrays(a, b)
    except ValueError:
        raise ConfigError("criterion", f"{c.left} {c.op} {c.right}", f"operand shapes {a.shape} and {b.shape} do not match") from None
    known = ~(np.isnan(a) | np.isnan(b))
    holds = OPS[c.op](np.where(known, a, 0.0), np.where(known, b, 0.0))
    if a.size == 0:
        return UNKNOWN, [f"{c.left} is empty"]
    if c.over == "all":
        if np.any(known & ~holds):
            return FALSE, []
        value = TRUE if known.all() else UNKNOWN
    else:
        if np.any(known & holds):
            return TRUE, []
        value = FALSE if known.all() else UNKNOWN
    why = [] if value is not UNKNOWN else [f"{c.left if np.isnan(a).any() else c.right} is not finite in {int((~known).sum())} of {a.size} entries"]
    return value, why


def evaluate(criterion: Criterion, measurements: Mapping[str, Measurement]) -> tuple[object, list[str]]:
    """``(True | False | None, reasons for unknown)`` of ``criterion`` over ``measurements``."""
    if isinstance(criterion, Compare):
        return _compare(criterion, measurements)
    if isinstance(criterion, Not):
        value, why = evaluate(criterion.term, measurements)
        return (UNKNOWN, why) if value is UNKNOWN else (not value, [])
    results = [evaluate(t, measurements) for t in criterion.terms]
    values = [v for v, _ in results]
    reasons = [r for v, rs in results if v is UNKNOWN for r in rs]
    if isinstance(criterion, AllOf):
        if any(v is FALSE for v in values):
            return FALSE, []
        return (UNKNOWN, reasons) if any(v is UNKNOWN for v in values) else (TRUE, [])
    if any(v is TRUE for v in values):
        return TRUE, []
    return (UNKNOWN, reasons) if any(v is UNKNOWN for v in values) else (FALSE, [])


def judge(criterion: Criterion, measurements: Mapping[str, Measurement]) -> str:
    value, _ = evaluate(criterion, measurements)
    return REPRODUCED if value is TRUE else NOT_REPRODUCED if value is FALSE else NOT_JUDGED


# -- prose -----------------------------------------------------------------------------------------------


def format_number(v: float, spec: str = ".3g") -> str:
    if math.isnan(v):
        return "nan"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    if spec.endswith("%"):
        return format(v, spec)
    if spec in ("d", "int"):
        return str(int(round(v)))
    return format(v, spec)


def format_measurement(m: Measurement, spec: str = "") -> str:
    """A scalar as ``0.123``, an array as ``[0.123, 4.56]`` (flattened), each entry with ``spec`` (default .3g)."""
    spec = spec or ".3g"
    arr = m.array
    if arr.ndim == 0:
        return format_number(float(arr), spec)
    return "[" + ", ".join(format_number(float(v), spec) for v in arr.ravel()) + "]"


class _Formatter(string.Formatter):
    def __init__(self, measurements):
        self.measurements = measurements

    def get_value(self, key, args, kwargs):
        if key not in self.measurements:
            raise ConfigError("evidence", key, "names no measurement of this claim")
        return self.measurements[key]

    def format_field(self, value, format_spec):
        return format_measurement(value, format_spec) if isinstance(value, Measurement) else format(value, format_spec)


def render(template: str, measurements: Mapping[str, Measurement]) -> str:
    return _Formatter(measurements).format(template)


def describe(criterion: Criterion, measurements: Mapping[str, Measurement]) -> str:
    """The criterion in words, from the measurement labels (``label`` or the name)."""
    if isinstance(criterion, Compare):
        name = lambda x: (measurements[x].label or x) if isinstance(x, str) and x in measurements else (
            x if isinstance(x, str) else format_number(float(x), ".4g"))
        quant = "" if _size(criterion.left, measurements) <= 1 else ("every " if criterion.over == "all" else "some ")
        return f"{quant}{name(criterion.left)} {criterion.op} {name(criterion.right)}"
    if isinstance(criterion, Not):
        return f"not {describe(criterion.term, measurements)}"
    joiner = " and " if isinstance(criterion, AllOf) else " or "
    inner = joiner.join(describe(t, measurements) for t in criterion.terms)
    return f"({inner})" if len(criterion.terms) > 1 else inner


def expression(criterion: Criterion) -> str:
    """The criterion as a compact formula over measurement names, e.g. ``all(ntsc_tv <= 1.5) and any(x > 2)``."""
    if isinstance(criterion, Compare):
        right = criterion.right if isinstance(criterion.right, str) else format_number(float(criterion.right), ".6g")
        return f"{criterion.over}({criterion.left} {criterion.op} {right})"
    if isinstance(criterion, Not):
        return f"not ({expression(criterion.term)})"
    joiner = " and " if isinstance(criterion, AllOf) else " or "
    return joiner.join(expression(t) if isinstance(t, (Compare, Not)) else f"({expression(t)})" for t in criterion.terms)


def deciding(criterion: Criterion, measurements: Mapping[str, Measurement]) -> str:
    """The comparison that decides the verdict, with its numbers, e.g. ``a_mean 0.0123 < e_mean 0.0456``.

    For ``AllOf`` the first term that is false (else unknown, else the first); for ``AnyOf`` the first term
    that is true (else unknown, else the first); through ``Not`` the negated term's. A compact cell for the
    claims × readings matrix (fdd_ftc.experiments.readings_study).
    """
    value, _ = evaluate(criterion, measurements)
    return _deciding(criterion, measurements, value)


def _deciding(c: Criterion, measurements, value) -> str:
    if isinstance(c, Compare):
        def side(x):
            if not isinstance(x, str):
                return format_number(float(x), ".4g")
            m = measurements.get(x)
            if m is None:
                return f"{x} (missing)"
            arr = m.array.ravel()
            shown = format_measurement(m) if arr.size <= 4 else f"[{format_number(float(arr.min()))} .. {format_number(float(arr.max()))}]"
            return f"{x} {shown}"
        return f"{'' if c.over == 'all' or _size(c.left, measurements) <= 1 else 'any '}{side(c.left)} {c.op} {side(c.right)}"
    if isinstance(c, Not):
        return "not " + _deciding(c.term, measurements, None if value is UNKNOWN else not value)
    for t in c.terms:
        v, _ = evaluate(t, measurements)
        if v is value:
            return _deciding(t, measurements, v)
    return _deciding(c.terms[0], measurements, evaluate(c.terms[0], measurements)[0])


def _size(name, measurements) -> int:
    m = measurements.get(name)
    return 0 if m is None else m.array.size


# -- the claim ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Claim:
    """A claim of the paper: its measurements, criterion and evidence template; the verdict is derived."""

    id: str
    statement: str
    measurements: Mapping[str, Measurement]
    criterion: Criterion
    evidence_template: str = ""
    notes: str = ""  # context that is not a measurement (settings, what a number means)
    extra: dict = field(default_factory=dict, compare=False)  # free-form data for tables, not judged

    def __post_init__(self) -> None:
        ms = {k: (v if isinstance(v, Measurement) else Measurement(v)) for k, v in dict(self.measurements).items()}
        object.__setattr__(self, "measurements", ms)
        for name in _names(self.criterion):
            if name not in ms:
                raise ConfigError(f"claim {self.id}.criterion", name, "names no measurement of this claim")
        render(self.evidence_template, ms)  # every field must name a measurement

    @property
    def verdict(self) -> str:
        return judge(self.criterion, self.measurements)

    @property
    def reproduced(self) -> bool:
        return self.verdict == REPRODUCED

    @property
    def reasons(self) -> list[str]:
        return evaluate(self.criterion, self.measurements)[1]

    @property
    def evidence(self) -> str:
        text = render(self.evidence_template, self.measurements)
        parts = [text.rstrip()] if text.strip() else []
        if self.notes:
            parts.append(self.notes.rstrip())
        parts.append(f"Criterion: {describe(self.criterion, self.measurements)}.")
        if self.verdict == NOT_JUDGED:
            parts.append("Not judged: " + "; ".join(self.reasons) + ".")
        return " ".join(p if p.endswith((".", ")")) else p + "." for p in parts)

    def with_measurements(self, **values) -> "Claim":
        """A copy with some measurement values replaced (labels kept): for tests of a criterion."""
        ms = dict(self.measurements)
        for k, v in values.items():
            if k not in ms:
                raise ConfigError("measurement", k, f"not a measurement of claim {self.id}")
            ms[k] = Measurement(v, ms[k].label, ms[k].unit)
        return Claim(self.id, self.statement, ms, self.criterion, self.evidence_template, self.notes, self.extra)


def _names(c: Criterion) -> list[str]:
    if isinstance(c, Compare):
        return [c.left] + ([c.right] if isinstance(c.right, str) else [])
    if isinstance(c, Not):
        return _names(c.term)
    return [n for t in c.terms for n in _names(t)]


# -- JSON ------------------------------------------------------------------------------------------------------


def _num_to_json(v):
    if isinstance(v, list):
        return [_num_to_json(x) for x in v]
    if isinstance(v, float) and math.isnan(v):
        return None
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return v


def _num_from_json(v):
    if isinstance(v, list):
        return [_num_from_json(x) for x in v]
    if v is None:
        return float("nan")
    if v in ("inf", "-inf"):
        return float(v)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"{v!r} is not a number")
    return float(v)


def criterion_to_json(c: Criterion) -> dict:
    if isinstance(c, Compare):
        return {"compare": [c.left, c.op, c.right], "over": c.over}
    if isinstance(c, Not):
        return {"not": criterion_to_json(c.term)}
    return {"all" if isinstance(c, AllOf) else "any": [criterion_to_json(t) for t in c.terms]}


def criterion_from_json(d) -> Criterion:
    if not isinstance(d, dict) or len(set(d) - {"over"}) != 1:
        raise ValueError(f"not a criterion: {d!r}")
    if "compare" in d:
        left, op, right = d["compare"]
        if not isinstance(left, str) or not isinstance(right, (str, int, float)) or isinstance(right, bool):
            raise ValueError(f"bad comparison {d['compare']!r}")
        return Compare(left, op, right, d.get("over", "all"))
    if "not" in d:
        return Not(criterion_from_json(d["not"]))
    key = next(iter(d))
    if key not in ("all", "any") or not isinstance(d[key], list):
        raise ValueError(f"not a criterion: {d!r}")
    terms = tuple(criterion_from_json(t) for t in d[key])
    return AllOf(terms) if key == "all" else AnyOf(terms)


def claim_to_json(c: Claim) -> dict:
    return {
        "id": c.id,
        "statement": c.statement,
        "measurements": {k: {"value": _num_to_json(m.value), "label": m.label, "unit": m.unit} for k, m in c.measurements.items()},
        "criterion": criterion_to_json(c.criterion),
        "criterion_text": describe(c.criterion, c.measurements),
        "criterion_expression": expression(c.criterion),
        "evidence_template": c.evidence_template,
        "notes": c.notes,
        "evidence": c.evidence,
        "verdict": c.verdict,
    }


def claim_from_json(d: dict, where: str = "claim") -> Claim:
    """A claim read back and re-judged; ConfigError (naming ``where``) if malformed or its verdict is not its own."""
    try:
        ms = {k: Measurement(_num_from_json(v["value"]), str(v.get("label", "")), str(v.get("unit", "")))
              for k, v in d["measurements"].items()}
        claim = Claim(str(d["id"]), str(d["statement"]), ms, criterion_from_json(d["criterion"]),
                      str(d.get("evidence_template", "")), str(d.get("notes", "")))
        stored = d["verdict"]
    except ConfigError:
        raise
    except KeyError as exc:
        raise ConfigError(where, f"no {exc}", "is not a claim record of this fdd-ftc (written by an older version, or by "
                                              "hand?); remove the file or choose another --out") from None
    except (TypeError, ValueError, AttributeError) as exc:
        raise ConfigError(where, type(exc).__name__, f"is not a valid claim record ({exc})") from None
    if stored != claim.verdict:
        raise ConfigError(where, stored, f"the stored verdict does not follow from its own measurements and criterion "
                                         f"(they give {claim.verdict}): the file was edited or planted")
    return claim
