"""``IntervalType2FLS`` rejects each bad configuration with a one-line ConfigError naming the field and its rule,
and accepts the edges (a type-1 set: sigma_lower == sigma_upper; a point consequent: lower == upper);
``normalised_magnitude`` (D17) against its definition where the largest magnitude is below 1 and on float32."""

import numpy as np
import pytest

from fdd_ftc.errors import ConfigError
from fdd_ftc.optim.it2fs import CONSEQUENTS, RULE_TABLE, IntervalType2FLS, normalised_magnitude

ROWS_OF_TWO = (("S", "S"), ("M", "M", "M"), ("B", "B", "M"))


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"sigma_lower": 0.0}, "sigma_lower = (0.0, 0.25): 0 < sigma_lower <= sigma_upper"),
        ({"sigma_lower": 0.3, "sigma_upper": 0.2}, "sigma_lower = (0.3, 0.2): 0 < sigma_lower <= sigma_upper"),
        ({"gamma": 0.0}, "gamma = 0.0: a finite value > 0"),
        ({"gamma": np.inf}, "gamma = inf: a finite value > 0"),
        ({"centres": (0.0, 1.0)}, "rules = " + repr(RULE_TABLE) + ": a 3 x 3 table over the sets S, M, B"),
        ({"rules": ROWS_OF_TWO}, "rules = " + repr(ROWS_OF_TWO) + ": a 3 x 3 table over the sets S, M, B"),
        ({"rules": RULE_TABLE[:2]}, "rules = (('S', 'S', 'M'), ('M', 'M', 'M')): a 3 x 3 table over the sets S, M, B"),
        ({"rules": (("S", "S", "X"), ("M", "M", "M"), ("B", "B", "M"))}, "rules = 'X': a consequent among ['S', 'M', 'B']"),
        ({"consequents": (("S", 0.2, 0.1), *CONSEQUENTS[1:])}, "consequents[S] = (0.2, 0.1): an interval with lower <= upper"),
    ],
)
def test_bad_configuration_names_the_field_and_rule(kw, message):
    with pytest.raises(ConfigError) as err:
        IntervalType2FLS(**kw)
    assert str(err.value) == message


def test_type1_edges_are_accepted_and_give_a_point_alpha():
    # sigma_lower == sigma_upper and point consequents: a type-1 system; its alpha is the plain weighted mean
    points = tuple((name, (lo + hi) / 2, (lo + hi) / 2) for name, lo, hi in CONSEQUENTS)
    fls = IntervalType2FLS(sigma_lower=0.2, sigma_upper=0.2, consequents=points)
    x1, x2 = np.array([0.1, 0.7, 1.0]), np.array([0.0, 0.4, 0.9])
    yl, yr = fls.type_reduce(x1, x2)
    np.testing.assert_allclose(yl, yr, rtol=1e-14)
    w = np.exp(-0.5 * ((x1[:, None] - np.repeat([0, 0.5, 1], 3)) ** 2 + (x2[:, None] - np.tile([0, 0.5, 1], 3)) ** 2) / 0.04)
    y = np.array([dict((n, lo) for n, lo, _ in points)[o] for row in RULE_TABLE for o in row])
    np.testing.assert_allclose(fls(x1, x2), (w * y).sum(1) / w.sum(1), rtol=1e-13)


def test_normalised_magnitude_divides_by_the_largest_even_below_one():
    np.testing.assert_allclose(normalised_magnitude([0.2, -0.1, 0.05]), [1.0, 0.5, 0.25], rtol=1e-15)
    np.testing.assert_array_equal(normalised_magnitude([np.inf, -np.inf]), [1.0, 1.0])  # no finite entry


def test_normalised_magnitude_on_float32_is_computed_in_float64():
    v = np.array([0.3, -7.1, 2.2], dtype=np.float32)
    out = normalised_magnitude(v)
    assert out.dtype == np.float64
    np.testing.assert_array_equal(out, normalised_magnitude(v.astype(np.float64)))
