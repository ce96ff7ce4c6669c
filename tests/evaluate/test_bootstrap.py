"""The block bootstrap over start frames (sfmgnet.evaluate.bootstrap)."""

from __future__ import annotations

import numpy as np
import pytest

from sfmgnet.evaluate.bootstrap import BLOCK_ENTRIES, ratio_interval


def test_identical_predictors_have_a_ratio_of_exactly_one():
    rng = np.random.default_rng(0)
    entry = np.repeat(np.arange(300), 3)
    ade = rng.uniform(0.2, 1.0, len(entry))
    interval = ratio_interval(entry, ade, ade, 300)
    assert interval.ratio == interval.low == interval.high == 1.0
    assert not interval.excludes_one()


def test_a_clear_gain_excludes_one_and_noise_does_not():
    rng = np.random.default_rng(1)
    entry = np.repeat(np.arange(400), 4)
    base = rng.uniform(0.2, 1.0, len(entry))
    better = ratio_interval(entry, 0.9 * base, base, 400)
    assert better.ratio == pytest.approx(0.9) and better.high < 1.0
    noisy = ratio_interval(entry, base * rng.normal(1.0, 0.2, len(entry)), base, 400)
    assert noisy.low < 1.0 < noisy.high


def test_overlapping_windows_widen_the_interval():
    """Windows of consecutive start frames share their errors (here: blocks of 20 entries
    with one common error each): resampling blocks sees that, so the interval is wider than
    that of as many independent windows."""
    rng = np.random.default_rng(2)
    n = 2000
    entry = np.arange(n)
    base = np.ones(n)
    shared = np.repeat(rng.normal(1.0, 0.1, n // BLOCK_ENTRIES), BLOCK_ENTRIES)
    independent = rng.normal(1.0, 0.1, n)
    wide = ratio_interval(entry, shared, base, n)
    narrow = ratio_interval(entry, independent, base, n)
    assert (wide.high - wide.low) > 2.5 * (narrow.high - narrow.low)


def test_bad_arguments_name_the_problem():
    with pytest.raises(ValueError, match="lengths"):
        ratio_interval(np.arange(3), np.ones(3), np.ones(2), 3)
    with pytest.raises(ValueError, match="no windows"):
        ratio_interval(np.arange(0), np.ones(0), np.ones(0), 3)
