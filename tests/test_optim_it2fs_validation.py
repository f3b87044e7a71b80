"""``IntervalType2FLS`` rejects each bad configuration with a one-line ConfigError naming the field and its rule,
and accepts the edges (a type-1 set: sigma_lower == sigma_upper; a point consequent: lower == upper);
``normalised_magnitude`` (D17) against its definition where the largest magnitude is below 1 and on float32."""

import numpy as np
import pytest

from fdd_ftc.errors import ConfigError
from fdd_ftc.optim.it2fs import CONSEQUENTS, RULE_TABLE, IntervalType2FLS, normalised_magnitude, type_reduce_exhaustive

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


def test_exhaustive_type_reduction_computes_in_float64_whatever_the_input_dtype():
    # float32 strengths and consequents (a user's arrays) give the float64 answer of the same values: sums of
    # float32 weights or a float32 mean of the consequents (the row where no rule fires) would round differently
    rng = np.random.default_rng(5)
    f_lo = (rng.random((6, 9)) * 0.5).astype(np.float32)
    f_up = (f_lo + rng.random((6, 9))).astype(np.float32)
    f_lo[2], f_up[2] = 0.0, 0.0  # no rule fires: the mean of the consequents
    y_l = rng.normal(size=9).astype(np.float32)
    y_r = (y_l + rng.random(9)).astype(np.float32)
    want = type_reduce_exhaustive(*(a.astype(float) for a in (f_lo, f_up, y_l, y_r)))
    got = type_reduce_exhaustive(f_lo, f_up, y_l, y_r)
    for g, w in zip(got, want):
        assert g.dtype == np.float64
        np.testing.assert_array_equal(g, w)


def test_type_reduction_of_a_row_does_not_depend_on_the_other_rows():
    # each row's strengths are scaled by its own power of two: a row of subnormal strengths beside a row of
    # O(1) ones keeps the precision it has alone (scaled by the batch's largest it would stay subnormal and
    # lose ~3e-13 here); equal to round-off only, 4e-16 measured: numpy's sums take another order on 2 rows
    rng = np.random.default_rng(7)
    big = rng.random((1, 9)) + 0.1
    tiny = (rng.random((1, 9)) + 0.1) * 1e-310
    y_l = np.sort(rng.normal(size=9))
    y_r = y_l + rng.random(9)
    both = type_reduce_exhaustive(np.vstack([big, tiny]), np.vstack([big, tiny]) * 1.5, y_l, y_r)
    alone = type_reduce_exhaustive(tiny, tiny * 1.5, y_l, y_r)
    for b, a in zip(both, alone):
        np.testing.assert_allclose(b[1:], a, rtol=1e-14, atol=0)
