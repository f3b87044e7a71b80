"""Streaming reductions (fdd_ftc.streaming) against numpy on the whole array, for chunkings of the seed axis."""

import numpy as np
import pytest

from fdd_ftc.errors import ConfigError
from fdd_ftc.streaming import SEED_BLOCK, Counts, Extrema, Histogram, Moments


def _data(seeds=5 * SEED_BLOCK, shape=(7, 3), seed=1):  # the cuts below reach 4 blocks
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((seeds, *shape)) * 10.0 ** rng.integers(-3, 4, size=shape)  # mixed scales
    x[3, 2, 1] = np.nan  # a diverged sample (skipped and not counted)
    x[:, 5, 0] = np.nan  # an element no seed has
    return x


def _merge(cls, x, cuts, **kw):
    parts = np.split(x, cuts)
    out = cls.of(parts[0], **kw)
    for p in parts[1:]:
        out = out.merge(cls.of(p, **kw))
    return out


@pytest.mark.parametrize("cuts", [[SEED_BLOCK], [SEED_BLOCK, 3 * SEED_BLOCK], [2 * SEED_BLOCK, 4 * SEED_BLOCK]])
def test_moments_bit_identical_for_block_aligned_chunks(cuts):
    x = _data()
    whole, merged = Moments.of(x), _merge(Moments, x, cuts)
    for a, b in [(whole.mean, merged.mean), (whole.var(), merged.var()), (whole.count, merged.count)]:
        assert np.array_equal(a, b, equal_nan=True)


def test_moments_agree_with_numpy_and_unaligned_chunks_to_rounding():
    x = _data()
    with np.errstate(all="ignore"), pytest.warns(RuntimeWarning):
        mean, var = np.nanmean(x, axis=0), np.nanvar(x, axis=0, ddof=1)
    for m in (Moments.of(x), _merge(Moments, x, [5, 23, 61])):
        np.testing.assert_allclose(m.mean, mean, rtol=1e-12, atol=0, equal_nan=True)
        np.testing.assert_allclose(m.var(), var, rtol=1e-12, atol=0, equal_nan=True)
        assert np.array_equal(m.count, np.isfinite(x).sum(axis=0))
    assert np.isnan(Moments.of(x).mean[5, 0])


def test_extrema_counts_histogram_exact_for_any_chunking():
    x = _data()
    cuts = [1, 17, 50]
    e = _merge(Extrema, x, cuts)
    with pytest.warns(RuntimeWarning):
        assert np.array_equal(e.min, np.nanmin(x, axis=0), equal_nan=True)
        assert np.array_equal(e.max, np.nanmax(x, axis=0), equal_nan=True)
    flags = np.nan_to_num(x) > 0.5
    c = _merge(Counts, flags, cuts)
    assert np.array_equal(c.true, flags.sum(axis=0)) and c.seeds == x.shape[0]
    edges = np.linspace(-1, 1, 21)
    h = _merge(Histogram, x, cuts, edges=edges)
    v = x[np.isfinite(x)]
    assert np.array_equal(h.counts, np.histogram(v, bins=edges)[0])
    assert (h.below, h.above, h.nan) == (np.sum(v < -1), np.sum(v > 1), np.isnan(x).sum())
    assert h.total == x.size


def test_histogram_quantile_within_a_bin_width():
    rng = np.random.default_rng(3)
    v = rng.uniform(0, 1, size=(50, 400))
    edges = np.linspace(0, 1, 101)
    h = _merge(Histogram, v, [10, 30], edges=edges)
    for q in (0.05, 0.5, 0.95):
        assert abs(h.quantile(q) - np.quantile(v, q)) <= edges[1] - edges[0]


def test_bad_input_names_the_field():
    with pytest.raises(ConfigError, match="Counts input dtype"):
        Counts.of(np.zeros((3, 2)))
    with pytest.raises(ConfigError, match="Moments shape"):
        Moments.of(np.zeros((3, 2))).merge(Moments.of(np.zeros((3, 4))))
    with pytest.raises(ConfigError, match="Histogram edges"):
        Histogram.of(np.zeros(3), [1.0, 0.0])
    with pytest.raises(ConfigError, match="q"):
        Histogram.of(np.zeros(3), [0.0, 1.0]).quantile(1.5)
