"""Interval type-2 fuzzy system for alpha (Eqs. 33-37, D17/D18)."""

import itertools
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fdd_ftc.errors import ConfigError
from fdd_ftc.optim.it2fs import (
    RULE_TABLE,
    IntervalType2FLS,
    karnik_mendel,
    normalised_magnitude,
    type_reduce_exhaustive,
)


@pytest.mark.parametrize("seed", range(20))
def test_karnik_mendel_equals_exhaustive_switch_search(seed):
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(1, 80)), int(rng.integers(1, 15))
    f_lo = rng.random((n, m)) * rng.random((n, 1))
    f_up = f_lo + rng.random((n, m))
    y_l = rng.normal(size=m)
    if seed % 3 == 0:
        y_l = np.round(y_l, 0)  # ties among consequents, as in the D18 rule base
    y_r = y_l + rng.random(m)
    yl, yr = karnik_mendel(f_lo, f_up, y_l, y_r)
    el, er = type_reduce_exhaustive(f_lo, f_up, y_l, y_r)
    np.testing.assert_allclose(yl, el, rtol=0, atol=1e-12)
    np.testing.assert_allclose(yr, er, rtol=0, atol=1e-12)
    assert np.all(yl <= yr + 1e-15)


def box_extremes(f_lo, f_up, y_l, y_r):
    """Independent reference: min / max of the weighted mean over every vertex of the firing box, in exact
    rational arithmetic (the extremes of a linear-fractional function over a box lie at vertices); vertices with
    a zero total weight are skipped; ``None`` if no vertex has a positive total."""
    lows, highs = [], []
    for lo_row, up_row in zip(f_lo, f_up):
        lo_row, up_row = [Fraction(float(v)) for v in lo_row], [Fraction(float(v)) for v in up_row]
        yl_, yr_ = [Fraction(float(v)) for v in y_l], [Fraction(float(v)) for v in y_r]
        best_l = best_r = None
        for pick in itertools.product((0, 1), repeat=len(lo_row)):
            w = [u if p else lo for p, lo, u in zip(pick, lo_row, up_row)]
            total = sum(w)
            if total == 0:
                continue
            l = sum(wi * yi for wi, yi in zip(w, yl_)) / total
            r = sum(wi * yi for wi, yi in zip(w, yr_)) / total
            best_l = l if best_l is None else min(best_l, l)
            best_r = r if best_r is None else max(best_r, r)
        lows.append(None if best_l is None else float(best_l))
        highs.append(None if best_r is None else float(best_r))
    return lows, highs


def assert_matches_box(f_lo, f_up, y_l, y_r, atol=1e-12):
    f_lo, f_up = np.atleast_2d(f_lo).astype(float), np.atleast_2d(f_up).astype(float)
    y_l, y_r = np.asarray(y_l, float), np.asarray(y_r, float)
    yl, yr = karnik_mendel(f_lo, f_up, y_l, y_r)
    lows, highs = box_extremes(f_lo, f_up, y_l, y_r)
    scale = max(1.0, float(np.max(np.abs(np.concatenate([y_l, y_r])))))
    for i, (lo, hi) in enumerate(zip(lows, highs)):
        if lo is None:  # no rule fires: the documented fallback, the mean of the consequents
            assert (yl[i], yr[i]) == pytest.approx((y_l.mean(), y_r.mean()), abs=1e-15)
        else:
            assert abs(yl[i] - lo) <= atol * scale, (i, yl[i], lo)
            assert abs(yr[i] - hi) <= atol * scale, (i, yr[i], hi)
        assert yl[i] <= yr[i]
    # the switch-point search agrees too
    el, er = type_reduce_exhaustive(f_lo, f_up, y_l, y_r)
    np.testing.assert_allclose(yl, el, rtol=0, atol=atol * scale)
    np.testing.assert_allclose(yr, er, rtol=0, atol=atol * scale)


Y_L = np.array([0.05, 0.05, 0.45, 0.45, 0.45, 0.45, 0.85, 0.85, 0.45])  # the D18 rule base's consequents
Y_R = Y_L + 0.1


@pytest.mark.parametrize(
    ("f_lo", "f_up", "y_l", "y_r"),
    [
        # all lower strengths zero (a tiny sigma_lower): yl = min y over the rules that can fire, yr = max
        ([[0] * 9, [0] * 9], [[0.3, 0.8, 0.4, 0, 0.1, 0.05, 0, 3e-4, 1e-4], [1, 0, 0, 0, 0, 0, 0, 0, 0]], Y_L, Y_R),
        # one rule
        ([[0.2], [0.0], [0.0]], [[0.7], [0.4], [0.0]], [0.3], [0.6]),
        # a single rule fires (upper strength > 0 for one rule only), with and without a lower strength
        ([[0, 0, 0.2, 0], [0] * 4], [[0, 0, 0.5, 0], [0, 0.9, 0, 0]], [0.1, 0.2, 0.3, 0.4], [0.2, 0.3, 0.4, 0.5]),
        # ties among the consequents, lower == upper (a type-1 firing), equal consequents
        ([[0.1, 0.1, 0.4, 0.4]], [[0.1, 0.5, 0.4, 0.9]], [0.2, 0.2, 0.2, 0.7], [0.3, 0.3, 0.3, 0.8]),
        ([[0.3, 0.6, 0.1]], [[0.3, 0.6, 0.1]], [0.1, 0.5, 0.9], [0.2, 0.6, 1.0]),
        ([[0.0, 0.2, 0.0], [0, 0, 0]], [[0.9, 0.4, 0.1], [0.5, 0, 0.2]], [0.5, 0.5, 0.5], [0.5, 0.5, 0.5]),
        # nothing fires at all
        ([[0, 0, 0]], [[0, 0, 0]], [0.1, 0.2, 0.3], [0.4, 0.5, 0.6]),
        # unsorted consequents, zeros everywhere but two rules
        ([[0, 0, 0, 0, 0]], [[0, 0.2, 0, 0.6, 0]], [0.9, 0.1, 0.5, 0.7, 0.3], [1.0, 0.4, 0.6, 0.8, 0.35]),
    ],
    ids=["lower-all-zero", "one-rule", "single-rule-fires", "ties", "type-1", "equal-consequents", "none-fires",
         "unsorted"],
)
def test_karnik_mendel_degenerate_cases_against_the_firing_box(f_lo, f_up, y_l, y_r):
    assert_matches_box(f_lo, f_up, y_l, y_r)


def test_karnik_mendel_lower_all_zero_is_exact():
    # Eq. 35 with every lower strength 0: the extremes are the smallest / largest consequent that can fire
    f_up = np.array([[0.0, 0.5, 0.2, 0.0, 0.1]])
    yl, yr = karnik_mendel(np.zeros_like(f_up), f_up, [0.1, 0.2, 0.3, 0.4, 0.5], [0.15, 0.25, 0.35, 0.45, 0.55])
    assert (yl[0], yr[0]) == (pytest.approx(0.2, abs=1e-15), pytest.approx(0.55, abs=1e-15))


def test_tiny_sigma_lower_fls_matches_the_firing_box():
    # issue 9: IntervalType2FLS(sigma_lower=0.005) passes validation and makes most lower strengths 0
    # (or subnormal), where the KM iteration used to return a wrong interval
    fls = IntervalType2FLS(sigma_lower=0.005)
    rng = np.random.default_rng(3)
    in1 = np.concatenate([rng.random(24), [0.0, 0.5, 0.4999, 0.013, 1e-3]])
    in2 = np.concatenate([rng.random(24), [1.0, 0.5, 0.5001, 0.987, 0.0]])
    f_lo, f_up = fls.firing(in1, in2)
    assert np.mean(f_lo.sum(axis=1) == 0) > 0.5  # the degenerate case really is exercised
    _, _, y_l, y_r = fls._rule_arrays
    assert_matches_box(f_lo, f_up, y_l, y_r)
    alpha = fls(in1, in2)
    assert np.all((alpha >= 0.05) & (alpha <= 0.95))


@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_karnik_mendel_property(data):
    """Any firing box, degenerate ones included, any consequents with ties: KM = the box's exact extremes."""
    m = data.draw(st.integers(1, 7))
    n = data.draw(st.integers(1, 3))
    rows_a = [data.draw(st.lists(st.one_of(st.just(0.0), st.floats(1e-6, 1.0)), min_size=m, max_size=m))
              for _ in range(n)]
    rows_b = [data.draw(st.lists(st.one_of(st.just(0.0), st.floats(1e-6, 1.0), st.just(1e-300)),
                                 min_size=m, max_size=m)) for _ in range(n)]
    a, b = np.array(rows_a), np.array(rows_b)
    f_lo, f_up = np.minimum(a, b), np.maximum(a, b)
    y_l = np.array(data.draw(st.lists(st.sampled_from([0.05, 0.45, 0.85, -1.0, 2.5]) | st.floats(-3, 3),
                                      min_size=m, max_size=m)))
    width = np.array(data.draw(st.lists(st.sampled_from([0.0, 0.1]) | st.floats(0, 1), min_size=m, max_size=m)))
    assert_matches_box(f_lo, f_up, y_l, y_l + width, atol=1e-11)


def test_karnik_mendel_on_the_rule_base():
    fls = IntervalType2FLS()
    rng = np.random.default_rng(0)
    in1, in2 = rng.random(500), rng.random(500)
    f_lo, f_up = fls.firing(in1, in2)
    _, _, y_l, y_r = fls._rule_arrays
    yl, yr = fls.type_reduce(in1, in2)
    el, er = type_reduce_exhaustive(f_lo, f_up, y_l, y_r)
    np.testing.assert_allclose(yl, el, atol=1e-12)
    np.testing.assert_allclose(yr, er, atol=1e-12)


def test_memberships_and_firing_intervals():
    fls = IntervalType2FLS()
    x = np.linspace(0, 1, 11)
    lo, up = fls.memberships(x)
    assert lo.shape == up.shape == (11, 3)
    assert np.all(lo <= up)
    np.testing.assert_allclose(up[[0, 5, 10], [0, 1, 2]], 1.0)  # each set peaks at its centre
    f_lo, f_up = fls.firing(x, x[::-1])
    assert f_lo.shape == (11, 9) and np.all(f_lo <= f_up) and np.all(f_lo > 0)
    # product t-norm: rule (In1 = M, In2 = B) is rule index 1 * 3 + 2
    np.testing.assert_allclose(f_up[:, 5], up[:, 1] * up[::-1, 2])


def test_rule_base_is_the_spec_table():
    assert RULE_TABLE == (("S", "S", "M"), ("M", "M", "M"), ("B", "B", "M"))


def test_alpha_follows_the_rules():
    fls = IntervalType2FLS()
    a = fls(np.array([0.0, 0.5, 1.0, 0.0, 1.0]), np.array([0.0, 0.0, 0.0, 1.0, 1.0]))
    assert a[0] < a[1] < a[2]  # far from the elite -> bigger step
    assert a[0] < 0.2 and a[2] > 0.8  # S and B dominate at the corners
    assert abs(a[3] - 0.5) < 0.05 and abs(a[4] - 0.5) < 0.05  # In2 big -> M
    rng = np.random.default_rng(1)
    a = IntervalType2FLS(gamma=2.0)(rng.random(1000), rng.random(1000))
    assert np.all((a >= 0.05 * 2.0) & (a <= 0.95 * 2.0))


def test_normalised_magnitude():
    np.testing.assert_allclose(normalised_magnitude([-2.0, 1.0, 0.0]), [1.0, 0.5, 0.0])
    np.testing.assert_allclose(normalised_magnitude([0.0, 0.0]), [0.0, 0.0])
    np.testing.assert_allclose(normalised_magnitude([np.inf, 2.0, 1.0]), [1.0, 1.0, 0.5])


def test_bad_configuration():
    with pytest.raises(ConfigError) as err:
        IntervalType2FLS(sigma_lower=0.3, sigma_upper=0.2)
    assert err.value.field == "sigma_lower"
    with pytest.raises(ConfigError) as err:
        IntervalType2FLS(gamma=0.0)
    assert err.value.field == "gamma"
    with pytest.raises(ConfigError) as err:
        IntervalType2FLS(rules=(("S", "S", "X"), ("M", "M", "M"), ("B", "B", "M")))
    assert err.value.field == "rules"
