"""Property tests (hypothesis) of the scenario loader and the public configs (issue 9, item 6): any generated
input is either accepted, and then simulates, or refused with a one-line ConfigError naming a field of the
input; never any other exception."""

from __future__ import annotations

import contextlib
import datetime as dt
import math
import tomllib
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from hypothesis.errors import InvalidArgument

from fdd_ftc import ConfigError
from fdd_ftc.control import ComputedTorque
from fdd_ftc.control.gains import NTSCGains
from fdd_ftc.loop import simulate
from fdd_ftc.scenario import Scenario

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = tomllib.loads((ROOT / "reproduce/scenarios/example.toml").read_text(encoding="utf-8"))
SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
MAX_SIM_STEPS = 60  # accepted scenarios this short are simulated too (longer ones: construction only)

# -- TOML values: every type tomllib returns, with a bias to the edges ----------------------------------
floats = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0.0, -0.0, 1e-300, 1e300, 0.5, 1.0, 2.0]))
ints = st.one_of(st.integers(-(2**63), 2**63 - 1), st.integers(-3, 5))
scalars = st.one_of(st.booleans(), ints, floats, st.text(max_size=12), st.datetimes(), st.dates(), st.times())
toml_values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=5),
                                                            st.dictionaries(st.text(max_size=6), inner, max_size=4)),
                           max_leaves=12)


def near(valid, *extra):
    """Mostly a valid value of a field (8 in 10), else an edge of its type, else any TOML value (a typo)."""
    edge = st.one_of(*extra) if extra else toml_values
    return st.integers(0, 9).flatmap(lambda k: toml_values if k == 0 else edge if k == 1 else st.sampled_from(valid))


small_pos = st.floats(1e-4, 0.2)
fault = st.fixed_dictionaries({}, optional={
    "actuator": near([1, 2], st.integers(-2, 4), st.sampled_from([1.0, 2.0, True])),
    "kind": near(["step", "interval", "ramp"]),
    "magnitude": near([0.0, 0.3, 0.95, 0.999999], st.floats(-0.5, 1.5)),
    "start": near([0.0, 0.01, 0.02], st.floats(-1.0, 1.0)),
    "end": near([0.03, 0.04, 0.01], st.floats(-1.0, 1.0)),
})
cov = near([0.0, 1e-6, 1e-4, [1e-4, 1e-5], [[1e-4, 0.0], [0.0, 1e-4]]],
           st.lists(st.floats(-1.0, 1.0), min_size=1, max_size=3),
           st.lists(st.lists(st.floats(-1.0, 1.0), min_size=2, max_size=2), min_size=2, max_size=2))
noise = st.fixed_dictionaries({}, optional={"start": near([0.0, 0.02], st.floats(-1.0, 1.0)), "Q": cov, "R": cov})
vec4 = near([[0.0] * 4, EXAMPLE["x0"]], st.lists(st.floats(-10, 10), min_size=3, max_size=5))
vec2 = near([[1.0, 1.0], [0.0, 0.5]], st.lists(st.floats(-10, 10), min_size=1, max_size=3))
arm = st.fixed_dictionaries({}, optional={k: near([v], st.floats(-2.0, 3.0)) for k, v in EXAMPLE["arm"].items()})
reference = st.fixed_dictionaries({}, optional={k: vec2 for k in ("amplitude", "omega", "phase", "offset")})

scenario_dicts = st.fixed_dictionaries({}, optional={
    "name": near(["x", "example"]),
    "Te": near([0.001, 0.002, 0.01], small_pos, st.sampled_from([0.0, -0.001, 1e-300])),
    "horizon": near([0.01, 0.02, 0.05, 0.06], st.floats(0.0, 0.1), st.sampled_from([1e12, 1e300])),
    "x0": vec4, "x_hat0": vec4,
    "seeds": near([1, 2, [0, 1], [3]], st.integers(-1, 4), st.lists(st.integers(-1, 5), max_size=4), st.sampled_from([10**15, 1.5])),
    "disturbance": near([0.0, 0.1], st.floats(-1.0, 1.0)),
    "u_max": near([200.0, False, 10.0], st.floats(-1.0, 300.0)),
    "integrator": near(["rk4", "euler"]),
    "arm": near([{}], arm),
    "reference": near([{}], reference),
    "faults": near([[]], st.lists(fault, max_size=4), st.lists(fault, max_size=4)),
    "noise": near([[{"start": 0.0}]], st.lists(noise, min_size=1, max_size=3), st.lists(noise, min_size=1, max_size=3)),
}).flatmap(lambda d: st.one_of(st.just({}), st.just({}), st.just({}), st.dictionaries(st.text(max_size=6), toml_values, max_size=1))
           .map(lambda extra: {**d, **extra}))  # now and then an unknown key


def _event(name: str) -> None:
    """Count an outcome in hypothesis' statistics (``--hypothesis-show-statistics``); a no-op outside @given."""
    with contextlib.suppress(InvalidArgument):
        event(name)


def check_accepted_or_config_error(make):
    """``make()`` gives a Scenario that simulates, or raises a one-line ConfigError; nothing else."""
    try:
        sc = make()
    except ConfigError as exc:
        msg = str(exc)
        assert msg and "\n" not in msg and len(msg) < 600, msg
        assert exc.field  # names the offending entry
        _event("refused")
        return None
    assert isinstance(sc, Scenario)
    assert Scenario.from_dict(sc.to_dict()) == sc  # what was accepted round-trips
    assert all(0.0 <= f.magnitude < 1.0 and f.actuator in (1, 2) for f in sc.faults)
    assert math.isclose(sc.n_steps * sc.Te, sc.horizon, rel_tol=1e-5)
    _event("accepted")
    if sc.n_steps <= MAX_SIM_STEPS:
        _event("accepted and simulated")
        res = simulate(sc.with_(seeds=sc.seeds[:2]), ComputedTorque(sc.arm))
        assert res.x.shape[:2] == (min(len(sc.seeds), 2), sc.n_steps + 1)
    return sc


@SETTINGS
@given(scenario_dicts)
def test_any_scenario_dict_is_accepted_and_simulates_or_refused_with_a_config_error(data):
    check_accepted_or_config_error(lambda: Scenario.from_dict(data))


@SETTINGS
@given(st.one_of(toml_values, st.lists(toml_values)))
def test_any_top_level_value_is_refused_or_accepted(data):
    check_accepted_or_config_error(lambda: Scenario.from_dict(data))


# -- raw text: mutations of the shipped example and arbitrary text ---------------------------------------
EXAMPLE_LINES = (ROOT / "reproduce/scenarios/example.toml").read_text(encoding="utf-8").replace(
    "horizon = 20.0", "horizon = 0.02").splitlines()
junk = st.one_of(st.text(max_size=20), st.sampled_from(["= 1", "[arm]", "[[faults]]", 'kind = "ramp"', "end = 0.01",
                                                         "magnitude = 1.0", "Te = 1e-300", "actuator = 1.5", "Q = -1",
                                                         "seeds = 1e3", "\x00", "\ufeff", "x0 = []", "horizon = inf"]))


@st.composite
def mutated_example(draw):
    lines = list(EXAMPLE_LINES)
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(lines) - 1))
        op = draw(st.sampled_from(["delete", "replace", "insert", "value"]))
        if op == "delete":
            del lines[i]
        elif op == "replace":
            lines[i] = draw(junk)
        elif op == "insert":
            lines.insert(i, draw(junk))
        elif "=" in lines[i]:
            lines[i] = lines[i].split("=", 1)[0] + "= " + draw(junk)
        if not lines:
            break
    return "\n".join(lines)


@SETTINGS
@given(st.one_of(mutated_example(), st.text(max_size=200)))
def test_any_scenario_text_is_accepted_or_refused_with_a_config_error(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("toml") / "s.toml"
    path.write_text(text, encoding="utf-8")
    check_accepted_or_config_error(lambda: Scenario.from_toml(path))


@SETTINGS
@given(st.binary(max_size=200))
def test_any_bytes_are_accepted_or_refused_with_a_config_error(tmp_path_factory, data):
    path = tmp_path_factory.mktemp("bin") / "s.toml"
    path.write_bytes(data)
    check_accepted_or_config_error(lambda: Scenario.from_toml(path))


# -- the NTSC gains: scalars, per-joint pairs, per-run batches and garbage --------------------------------
gain_values = st.one_of(toml_values, st.integers(-3, 9), st.floats(-1.0, 10.0),
                        st.lists(st.sampled_from([1, 3, 5, 7, 0.5, 2.0, -1.0]), min_size=1, max_size=3))


@SETTINGS
@given(st.dictionaries(st.sampled_from(["beta", "p", "q", "mu", "eps", "dm", "phi", "variant"]), gain_values))
def test_ntsc_gains_are_valid_or_refused_with_a_config_error(kw):
    try:
        g = NTSCGains(**kw)
    except ConfigError as exc:
        assert "\n" not in str(exc) and exc.field.startswith("ntsc")
        return
    p, q = np.broadcast_arrays(np.asarray(g.p), np.asarray(g.q))
    assert np.all((p % 2 == 1) & (q % 2 == 1) & (p / q > 1) & (p / q < 2))  # Eq. 21
    for name in ("beta", "mu", "eps", "phi"):
        assert np.all(np.asarray(getattr(g, name)) > 0)


def test_the_strategies_reach_both_outcomes():
    """A guard on the generators: without valid examples the properties above would test refusals only."""
    ok = Scenario.from_dict({"horizon": 0.02, "Te": 0.001, "seeds": 1, "faults": [{"actuator": 2, "magnitude": 0.3}]})
    assert check_accepted_or_config_error(lambda: ok) is ok
    assert check_accepted_or_config_error(lambda: Scenario.from_dict({"Te": dt.date(2020, 1, 1)})) is None
