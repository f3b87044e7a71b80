"""The saved `make mutants` results (tools/mutants_results.py): exit codes survive the compact layout exactly."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
import mutants_results  # noqa: E402


def test_exit_codes_round_trip_through_the_per_function_layout():
    codes = {"fdd_ftc.plant.x_step__mutmut_1": 1, "fdd_ftc.plant.x_step__mutmut_2": 0,
             "fdd_ftc.plant.x_step__mutmut_3": None, "fdd_ftc.plant.x_step__mutmut_4": -6,
             "fdd_ftc.plant.xǁArmǁ__call____mutmut_1": 36, "fdd_ftc.plant.xǁArmǁ__call____mutmut_2": -11}
    encoded = mutants_results._encode(codes)
    assert encoded == {"fdd_ftc.plant.x_step": [1, 0, None, -6], "fdd_ftc.plant.xǁArmǁ__call__": [36, -11]}
    assert mutants_results._decode(encoded) == codes


def test_a_gap_in_a_functions_numbering_is_refused_not_filled():
    with pytest.raises(ValueError, match="numbered \\[1, 3\\]"):
        mutants_results._encode({"m.x_f__mutmut_1": 1, "m.x_f__mutmut_3": 1})
    with pytest.raises(ValueError, match="not a mutmut mutant name"):
        mutants_results._encode({"m.x_f": 1})
