"""The window resampler the evaluation, training and the service share."""

from __future__ import annotations

import numpy as np
import pytest

from sfmgnet.tracks import resample_windows


def test_straight_motion_at_irregular_timestamps_is_exact():
    times = np.array([0.0, 0.37, 0.41, 0.95, 1.3])
    velocity = np.array([1.1, -0.4])
    positions = np.array([2.0, 1.0]) + times[:, None] * velocity
    window = resample_windows(times, positions, np.ones(5, bool), now_s=1.3)
    expected_t = 1.3 - (9 - np.arange(10)) * 0.1
    np.testing.assert_allclose(window, np.array([2.0, 1.0]) + expected_t[:, None] * velocity,
                               atol=1e-12)


def test_gaps_interpolate_and_the_ends_extrapolate_at_constant_velocity():
    times = np.array([0.0, 0.4, 0.8, 1.2])
    positions = np.array([[0.0, 0.0], [9.0, 9.0], [1.0, 0.0], [2.0, 0.0]])
    known = np.array([False, False, True, True])  # only the last two count
    window = resample_windows(times[None], positions[None], known[None], now_s=1.3)[0]
    # 2.5 m/s along x from the last two; the sample 0.1 s after the last is extrapolated.
    np.testing.assert_allclose(window[:, 0], 2.0 + (np.arange(10) - 8) * 0.25, atol=1e-12)
    np.testing.assert_allclose(window[:, 1], 0.0, atol=1e-12)
    gap = np.array([True, False, True, True])
    window = resample_windows(times, positions, gap, now_s=1.2)
    # Between t = 0 (0, 0) and t = 0.8 (1, 0): linear through the unknown middle step.
    np.testing.assert_allclose(window[:4, 0], (np.arange(4) + 3) * 0.1 / 0.8, atol=1e-12)


def test_one_observation_is_not_enough():
    with pytest.raises(ValueError, match="at least 2"):
        resample_windows(np.array([0.0, 0.4]), np.zeros((2, 2)), np.array([True, False]), 0.4)
