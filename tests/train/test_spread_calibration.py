"""Fitting the spread: residuals drawn with a known variance structure give it back, scenes
count alike whatever their sizes, and the baseline's slope is its closed form."""

from __future__ import annotations

import numpy as np
import pytest

from sfmgnet.contract import HORIZON_STEPS
from sfmgnet.train.spread_calibration import SpreadSamples, calibrate_spread, fit_cv_spread
from sfmgnet.uncertainty import SPREAD_FEATURES

STEPS = np.arange(1, HORIZON_STEPS + 1)


def samples(n: int, floor: float, per_speed: float, seed: int) -> SpreadSamples:
    """Residuals of variance floor·k + per_speed·k·s² at step k, across half of that."""
    rng = np.random.default_rng(seed)
    speed_sq = rng.uniform(0, 3, n)
    features = np.stack([np.ones(n), speed_sq, rng.uniform(0, 0.01, n), np.zeros(n)], -1)
    variance = (floor + per_speed * speed_sq[:, None]) * STEPS[None]
    along = rng.normal(size=(n, HORIZON_STEPS)) * np.sqrt(variance)
    across = rng.normal(size=(n, HORIZON_STEPS)) * np.sqrt(0.5 * variance)
    cv_error_sq = (rng.normal(size=(n, HORIZON_STEPS, 2)) * 0.3 * 0.4 * STEPS[None, :, None]
                   ) ** 2
    return SpreadSamples(features, along, across, cv_error_sq.sum(-1))


def test_a_known_variance_structure_is_recovered():
    fitted = calibrate_spread({"a": samples(8000, 0.02, 0.03, 0)}, 0.4)
    assert fitted.along.shape == (HORIZON_STEPS, len(SPREAD_FEATURES))
    np.testing.assert_allclose(fitted.along[:, 0], 0.02 * STEPS, rtol=0.15, atol=0.004)
    np.testing.assert_allclose(fitted.along[:, 1], 0.03 * STEPS, rtol=0.15, atol=0.004)
    np.testing.assert_allclose(fitted.across[:, 1], 0.015 * STEPS, rtol=0.15, atol=0.004)
    assert fitted.scenes == ("a",)
    # σ_t = 0.3 m/s × t per axis: the closed form finds it.
    assert fitted.cv_spread_mps == pytest.approx(0.3, rel=0.03)


def test_scenes_count_alike_whatever_their_size():
    small = samples(2000, 0.02, 0.0, 1)
    large = samples(12000, 0.2, 0.0, 2)
    fitted = calibrate_spread({"small": small, "large": large}, 0.4)
    # Equal weights: the floor between the two scenes' (geometric-ish mean of 0.02 and 0.2),
    # not the large scene's own 0.2.
    floor = fitted.along[:, 0] / STEPS
    assert (floor < 0.15).all() and (floor > 0.03).all()


def test_the_baseline_slope_is_the_mean_over_scenes():
    a, b = samples(1000, 0.02, 0.0, 3), samples(1000, 0.02, 0.0, 4)
    t = 0.4 * STEPS
    expected = np.sqrt(np.mean([(s.cv_error_sq / (2 * t ** 2)).mean() for s in (a, b)]))
    assert fit_cv_spread([a, b], 0.4) == pytest.approx(expected)
