"""Every bad input is one line on stderr and exit code 2, with no traceback and nothing written (issue 9).

The CLI cases call ``fdd_ftc.cli.main(argv)`` in this process (``capsys`` holds stderr); the library cases
check that the same inputs raise :class:`ConfigError` naming the field, never a numpy or Python error.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest

from fdd_ftc import ConfigError
from fdd_ftc.cli import EXIT_USAGE, main
from fdd_ftc.control.gains import NTSCGains
from fdd_ftc.params import ArmParams
from fdd_ftc.reference import Reference
from fdd_ftc.scenario import Fault, NoiseSchedule, NoiseSegment, Scenario

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = (ROOT / "reproduce/scenarios/example.toml").read_text(encoding="utf-8")


def short_example(**replace: str) -> str:
    """The shipped example at 0.05 s, with ``old=new`` text replacements (keys are the old text)."""
    text = EXAMPLE.replace("horizon = 20.0", "horizon = 0.05")
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    return text


def files_in(folder: Path) -> set[Path]:
    return {p for p in folder.rglob("*") if p.is_file()}


def one_line_error(capsys, argv, *needles: str) -> str:
    """Run the CLI; assert exit 2 and one ``fdd-ftc: error:`` line on stderr holding every needle."""
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert code == EXIT_USAGE, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fdd-ftc: error: "), err
    assert "Traceback" not in err
    for n in needles:
        assert n in lines[0], (n, lines[0])
    assert len(lines[0]) < 400  # values are shortened (short_repr)
    return lines[0]


# -- scenario files given to `simulate` ----------------------------------------------------------------
SCENARIO_CASES = {
    "float actuator index": ({"actuator = 1\n": "actuator = 1.0\n"}, ("faults[0].actuator", "1.0", "integer 1 or 2")),
    "bool actuator index": ({"actuator = 1\n": "actuator = true\n"}, ("faults[0].actuator", "True")),
    "tiny Te": ({"Te = 0.001": "Te = 1e-300"}, ("horizon", "1e-300")),
    "negative Te": ({"Te = 0.001": "Te = -0.001"}, ("Te = -0.001", "> 0")),
    "Te as a string": ({"Te = 0.001": 'Te = "0.001"'}, ("Te = '0.001'",)),
    "horizon as a bool": ({"horizon = 0.05": "horizon = true"}, ("horizon = True",)),
    "huge horizon": ({"horizon = 0.05": "horizon = 1e12"}, ("horizon", "needs", "shorter horizon")),
    "horizon not a whole number of samples": ({"horizon = 0.05": "horizon = 0.0505"}, ("horizon", "whole number of samples")),
    "mass as a bool": ({"m1 = 1.0": "m1 = true"}, ("arm.m1 = True", "finite number")),
    "mass as a string": ({"m1 = 1.0": 'm1 = "1"'}, ("arm.m1",)),
    "unknown top-level key": ({'name = "example"': 'name = "example"\nhorizn = 3.0'}, ("horizn", "unknown")),
    "unknown fault key": ({"kind = \"step\"": "kind = \"step\"\nmagnitud = 0.5"}, ("faults[0].magnitud", "unknown field")),
    "unknown arm key": ({"m1 = 1.0": "m1 = 1.0\nm3 = 1.0"}, ("arm.m3", "unknown field")),
    "rho = 1": ({"magnitude = 0.7": "magnitude = 1.0"}, ("faults[0].magnitude = 1.0", "[0, 1)")),
    "rho < 0": ({"magnitude = 0.7": "magnitude = -0.1"}, ("faults[0].magnitude = -0.1", "[0, 1)")),
    "rho as a string": ({"magnitude = 0.7": 'magnitude = "0.7"'}, ("faults[0].magnitude",)),
    "negative Q": ({"Q = 1e-4": "Q = -1e-4"}, ("noise[0].Q",)),
    "Q not symmetric": ({"Q = 1e-4": "Q = [[1e-4, 1e-5], [0.0, 1e-4]]"}, ("noise[0].Q",)),
    "R indefinite": ({"R = 1e-5": "R = [[1e-5, 1.0], [1.0, 1e-5]]"}, ("noise[0].R",)),
    "Q as a string": ({"Q = 1e-4": 'Q = "small"'}, ("noise[0].Q",)),
    "x0 too short": ({"x0 = [0.5, 0.5, 1.5707963267948966, 3.141592653589793]": "x0 = [0.5, 0.5]"}, ("x0",)),
    "float seed": ({"seeds = [0, 1, 2]": "seeds = [0, 1.5]"}, ("seeds",)),
    "huge seed count": ({"seeds = [0, 1, 2]": "seeds = 1000000000000000"}, ("seeds", "needs")),
    "seeds whose batch cannot fit": ({"seeds = [0, 1, 2]": "seeds = 100000000", "horizon = 0.05": "horizon = 20.0"},
                                     ("seeds = 100000000", "the scenario's seeds", "needs")),
    "repeated seed": ({"seeds = [0, 1, 2]": "seeds = [0, 0]"}, ("seeds", "repeat")),
    "unknown integrator": ({'integrator = "rk4"': 'integrator = "rk5"'}, ("integrator = 'rk5'",)),
    "not TOML": ({"[arm]": "[arm"}, ("scenario file", "not valid TOML")),
}


@pytest.mark.parametrize("case", sorted(SCENARIO_CASES))
def test_bad_scenario_file_is_one_line_and_writes_nothing(case, tmp_path, capsys):
    """Each refused at once (a size is estimated, never allocated: 10 s would mean it was built)."""
    replace, needles = SCENARIO_CASES[case]
    start = time.monotonic()
    scen = tmp_path / "bad.toml"
    scen.write_text(short_example(**replace), encoding="utf-8")
    out = tmp_path / "out" / "x.rrd"
    line = one_line_error(capsys, ["simulate", scen, "--out", out, "--no-progress"], *needles)
    assert time.monotonic() - start < 10.0
    if case != "not TOML":
        assert "bad.toml: " in line  # the file is named in front of the field
    assert files_in(tmp_path) == {scen} and not (tmp_path / "out").exists()


def test_faults_given_as_a_table_not_a_list(tmp_path, capsys):
    scen = tmp_path / "bad.toml"
    scen.write_text("horizon = 0.05\n[faults]\nactuator = 1\nmagnitude = 0.5\n", encoding="utf-8")
    one_line_error(capsys, ["simulate", scen, "--out", tmp_path / "x.rrd"], "bad.toml: faults")
    assert files_in(tmp_path) == {scen}


def test_the_short_example_itself_simulates(tmp_path, capsys):
    """The control case of the table above: the unmodified short example runs and writes its recording."""
    scen = tmp_path / "ok.toml"
    scen.write_text(short_example(), encoding="utf-8")
    assert main(["simulate", str(scen), "--out", str(tmp_path / "ok.rrd"), "--no-progress", "--seeds", "1"]) == 0
    assert (tmp_path / "ok.rrd").stat().st_size > 0


# -- paths ---------------------------------------------------------------------------------------------
def test_simulate_on_a_folder(tmp_path, capsys):
    one_line_error(capsys, ["simulate", tmp_path, "--out", tmp_path / "x.rrd"], "is a folder")
    assert not files_in(tmp_path)


def test_simulate_on_a_non_utf8_file(tmp_path, capsys):
    scen = tmp_path / "latin1.toml"
    scen.write_bytes(short_example().encode("utf-8").replace(b'"example"', b'"ex\xe9mple"'))  # é in Latin-1
    one_line_error(capsys, ["simulate", scen, "--out", tmp_path / "x.rrd"], "not UTF-8", "0xe9")
    assert files_in(tmp_path) == {scen}


def test_simulate_on_a_binary_file(tmp_path, capsys):
    scen = tmp_path / "binary.toml"
    scen.write_bytes(bytes(range(256)) * 4)
    one_line_error(capsys, ["simulate", scen, "--out", tmp_path / "x.rrd"], "scenario file")


def test_simulate_out_must_be_an_rrd_file_not_a_folder(tmp_path, capsys):
    scen = tmp_path / "ok.toml"
    scen.write_text(short_example(), encoding="utf-8")
    (tmp_path / "d.rrd").mkdir()
    one_line_error(capsys, ["simulate", scen, "--out", tmp_path / "d.rrd"], "--out", "existing folder")
    one_line_error(capsys, ["simulate", scen, "--out", tmp_path / "x.txt"], "--out", "must end in .rrd")
    assert files_in(tmp_path) == {scen}


def test_simulate_more_seeds_than_the_scenario_has(tmp_path, capsys):
    scen = tmp_path / "ok.toml"
    scen.write_text(short_example(), encoding="utf-8")
    one_line_error(capsys, ["simulate", scen, "--out", tmp_path / "x.rrd", "--seeds", "10"], "--seeds = 10", "lists 3 seeds")
    assert files_in(tmp_path) == {scen}


def test_reproduce_out_naming_an_existing_file(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("keep me\n")
    one_line_error(capsys, ["reproduce", "e0", "--profile", "quick", "--out", f], "--out", "existing file")
    one_line_error(capsys, ["reproduce", "e0", "--profile", "quick", "--out", f / "sub"], "--out", "is a file")
    assert f.read_text() == "keep me\n" and files_in(tmp_path) == {f}


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes in read-only folders")
def test_reproduce_out_in_an_unwritable_folder(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        one_line_error(capsys, ["reproduce", "e0", "--profile", "quick", "--out", ro / "out"], "--out", "cannot write")
        assert not list(ro.iterdir())
    finally:
        ro.chmod(0o700)


def test_reproduce_out_under_proc_is_unwritable(capsys):
    """/proc refuses new files even for root: the check writes a probe file, it does not trust permissions."""
    if not Path("/proc/self").is_dir():
        pytest.skip("no /proc")
    one_line_error(capsys, ["reproduce", "e0", "--profile", "quick", "--out", "/proc/fdd-ftc-out"], "--out")


# -- other CLI arguments -------------------------------------------------------------------------------
@pytest.mark.parametrize("argv, needles", [
    (["reproduce", "e99"], ("unknown experiment 'e99'",)),
    (["reproduce", "e0", "e99"], ("e99",)),  # a typo in any id is caught before the first runs
    (["reproduce", "all", "e99"], ("e99",)),  # also next to 'all' (found by tools/probe_inputs.py: it ran all)
    (["reproduce", "e0", "--seeds", "0"], ("must be >= 1",)),
    (["reproduce", "e0", "--seeds", "2.5"], ("'2.5' is not an integer",)),
    (["reproduce", "e0", "--seeds", str(10**15)], ("--seeds", "needs")),
    (["reproduce", "e0", "--seeds", str(10**7)], ("--seeds", "runs of at least 1001 samples")),
    (["reproduce", "e0", "--seed", "-1"], ("must be >= 0",)),
    (["reproduce", "e0", "--jobs", "0"], ("must be >= 1",)),
    (["reproduce", "e0", "--profile", "huge"], ("invalid choice",)),
    (["reproduce", "e0", "--reading", "nonsense"], ("--reading",)),
    (["frobnicate"], ("invalid choice",)),
    ([], ("required",)),
])
def test_bad_cli_arguments(argv, needles, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    one_line_error(capsys, [*argv, "--no-progress"] if argv and argv[0] == "reproduce" else argv, *needles)
    assert not files_in(tmp_path)


def test_gains_file_that_is_not_json(tmp_path, capsys):
    g = tmp_path / "g.json"
    g.write_bytes(b"\xff\xfe not json")
    one_line_error(capsys, ["reproduce", "e4", "--profile", "quick", "--gains", g, "--out", tmp_path / "o", "--no-progress"],
                   "--gains")
    assert files_in(tmp_path) == {g}


# -- the same rules in the library -------------------------------------------------------------------
@pytest.mark.parametrize("make, field", [
    (lambda: Fault(1.0, 0.5), "faults[?].actuator"),
    (lambda: Fault(True, 0.5), "faults[?].actuator"),
    (lambda: Fault(1, 1.0), "faults[?].magnitude"),
    (lambda: Fault(1, np.nan), "faults[?].magnitude"),
    (lambda: Fault(1, 0.5, kind="bogus"), "faults[?].kind"),
    (lambda: Fault(1, 0.5, 2.0, 1.0, kind="interval"), "faults[?].end"),
    (lambda: Fault(1, 0.5, 1.0, kind="ramp"), "faults[?].end"),
    (lambda: Scenario(Te=1e-300), "horizon"),
    (lambda: Scenario(Te="0.001"), "Te"),
    (lambda: Scenario(horizon=1e15), "horizon"),
    (lambda: Scenario(seeds=[0, 1.0]), "seeds"),
    (lambda: Scenario(seeds=10**15), "seeds"),
    (lambda: Scenario(faults=("bogus",)), "faults[0]"),
    (lambda: Scenario(faults=Fault(1, 0.5)), "faults"),
    (lambda: Scenario(faults=tuple(Fault(1, 0.99) for _ in range(20))), "faults on actuator 1"),
    (lambda: Scenario(x0=np.zeros(200_000)), "x0"),
    (lambda: Scenario(arm=None), "arm"),
    (lambda: Scenario().with_(horizn=3.0), "horizn"),
    (lambda: ArmParams(m1=True), "arm.m1"),
    (lambda: ArmParams(m1=-1.0), "arm.m1"),
    (lambda: Reference(amplitude=(1.0, "a")), "reference.amplitude"),
    (lambda: NoiseSchedule((NoiseSegment(0.0, Q=-1.0),)), "noise[?].Q"),
    (lambda: NoiseSchedule((NoiseSegment(0.0, R=[[1.0, 2.0], [2.0, 1.0]]),)), "noise[?].R"),
    (lambda: NoiseSchedule(("bogus",)), "noise"),
    (lambda: Scenario.from_dict([1, 2]), "scenario"),
    (lambda: Scenario.from_dict({"faults": [{"actuator": 1}]}), "faults[0]"),
])
def test_library_refuses_with_a_config_error_naming_the_field(make, field):
    with pytest.raises(ConfigError) as info:
        make()
    assert info.value.field == field
    msg = str(info.value)
    assert "\n" not in msg and len(msg) < 400


@pytest.mark.parametrize("kw, field", [
    ({"p": 4, "q": 3}, "p"),      # p even
    ({"p": 5, "q": 4}, "q"),      # q even
    ({"p": 7, "q": 3}, "p/q"),    # p/q > 2
    ({"p": 3, "q": 3}, "p/q"),    # p/q = 1
    ({"p": 3.0, "q": 5.0}, "p/q"),  # p/q < 1
    ({"p": 5.5, "q": 3}, "p"),    # not an integer
    ({"beta": 0.0}, "beta"),
    ({"beta": True}, "beta"),
    ({"mu": "5"}, "mu"),
    ({"mu": 1j}, "mu"),
    ({"eps": -1.0}, "eps"),
    ({"variant": "typo"}, "variant"),
])
def test_ntsc_gains_refuse_bad_values(kw, field):
    with pytest.raises(ConfigError) as info:
        NTSCGains(**{"beta": 1.0, "mu": 1.0, **kw})
    assert info.value.field.endswith(field), info.value.field


def test_valid_numpy_inputs_are_accepted_and_normalised():
    sc = Scenario(Te=np.float64(0.01), horizon=np.float32(1.0), x0=np.array([0, 0, 1, 1]), seeds=np.arange(3),
                  faults=(Fault(np.int64(2), np.float64(0.5), 0.2),))
    assert sc.x0 == (0.0, 0.0, 1.0, 1.0) and all(type(v) is float for v in sc.x0)
    assert sc.seeds == (0, 1, 2) and all(type(s) is int for s in sc.seeds)
    assert type(sc.faults[0].actuator) is int and sc.n_steps == 100
    assert ArmParams(m1=np.float64(2.0)).m1 == 2.0


def test_compound_rho_just_below_one_is_accepted_and_equal_to_the_product():
    faults = (Fault(1, 0.9), Fault(1, 0.5, 1.0, 2.0, kind="interval"))
    sc = Scenario(horizon=3.0, faults=faults)
    rho = sc.rho(np.array([0.5, 1.5, 2.5]))
    np.testing.assert_allclose(rho[:, 0], [0.9, 1 - 0.1 * 0.5, 0.9], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(rho[:, 1], 0.0)
