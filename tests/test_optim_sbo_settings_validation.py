"""``SBOSettings`` rejects each bad value with a one-line ConfigError naming the field and its rule, and accepts
the edges of each allowed range (alpha > 0, p_mutation in [0, 1], sigma_frac >= 0)."""

import numpy as np
import pytest

from fdd_ftc.errors import ConfigError
from fdd_ftc.optim.it2fs import IntervalType2FLS
from fdd_ftc.optim.sbo import SBOSettings


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("alpha", 0.0, "alpha = 0.0: a finite value > 0"),
        ("alpha", -1.0, "alpha = -1.0: a finite value > 0"),
        ("alpha", np.inf, "alpha = inf: a finite value > 0"),
        ("alpha", True, "alpha = True: a finite value > 0"),
        ("alpha", "0.9", "alpha = '0.9': a finite value > 0"),
        ("p_mutation", 1.5, "p_mutation = 1.5: a probability in [0, 1]"),
        ("p_mutation", -0.1, "p_mutation = -0.1: a probability in [0, 1]"),
        ("p_mutation", np.nan, "p_mutation = nan: a probability in [0, 1]"),
        ("sigma_frac", -0.01, "sigma_frac = -0.01: a finite value >= 0"),
        ("sigma_frac", np.inf, "sigma_frac = inf: a finite value >= 0"),
        ("mutation", "swap", "mutation = 'swap': one of additive, replace (D28)"),
        ("fls", 3, "fls = 3: an IntervalType2FLS"),
    ],
)
def test_bad_value_names_the_field_and_rule(field, value, message):
    with pytest.raises(ConfigError) as err:
        SBOSettings(**{field: value})
    assert str(err.value) == message
    assert err.value.field == field


@pytest.mark.parametrize(
    "kw",
    [{"alpha": 1e-12}, {"alpha": 5}, {"p_mutation": 0.0}, {"p_mutation": 1.0}, {"p_mutation": 1},
     {"sigma_frac": 0.0}, {"mutation": "replace"}, {"fls": IntervalType2FLS()}],
)
def test_edges_of_the_allowed_ranges_are_accepted(kw):
    s = SBOSettings(**kw)
    (name, value), = kw.items()
    assert getattr(s, name) is value
