"""Scores of several futures (sfmgnet.evaluate.modes) on windows with known motion: minADE
picks the right future, the NLL is the mixture's density, calibration bins count what they
should, and the sampled constant-velocity baseline is the constant velocity at zero noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sfmgnet.evaluate.modes import (
    ModePrediction,
    SampledConstantVelocity,
    horizon_spread_m,
    score_modes,
)
from sfmgnet.evaluate.predictors import ConstantVelocity
from sfmgnet.evaluate.windows import build_windows
from tests.evaluate.test_metrics_and_baselines import straight_line_recording


@pytest.fixture(scope="module")
def windows():
    return build_windows(straight_line_recording(), "line")


def test_min_errors_find_the_true_future_among_wrong_ones(windows):
    truth = windows.future
    wrong = truth + np.array([1.0, 0.0])
    positions = np.stack([wrong, truth, wrong + 1.0], axis=2)
    shape = windows.agent_mask.shape
    probabilities = np.broadcast_to([0.5, 0.3, 0.2], (*shape, 3))
    scores = score_modes(ModePrediction(positions, probabilities, np.zeros(shape)), windows, 0.2)
    assert scores.min_ade == pytest.approx(0.0, abs=1e-12)
    assert scores.min_fde == pytest.approx(0.0, abs=1e-12)
    assert scores.windows == windows.n_windows
    # The mixture's density at the truth, by hand: the true mode contributes at distance 0,
    # the others at 1 m and 2 m from it at every step.
    sigma = horizon_spread_m(0.2, windows.step_s)
    def log_gauss(d: float) -> float:
        return float((-(d**2) / (2 * sigma**2) - np.log(2 * math.pi * sigma**2)).sum())
    expected = -np.log(0.5 * np.exp(log_gauss(1.0)) + 0.3 * np.exp(log_gauss(0.0))
                       + 0.2 * np.exp(log_gauss(2.0))) / 12
    assert scores.nll == pytest.approx(expected, rel=1e-9)
    # Calibration: the 0.3 modes were always best, the 0.5 and 0.2 never.
    bins = {round(b["low"], 1): b for b in scores.calibration}
    assert bins[0.3]["frequency"] == 1.0 and bins[0.5]["frequency"] == 0.0
    assert bins[0.2]["frequency"] == 0.0
    assert all(b["pairs"] == windows.n_windows for b in bins.values())


def test_probabilities_are_renormalised_over_the_modes_returned(windows):
    shape = windows.agent_mask.shape
    positions = np.stack([windows.future, windows.future + 1.0], axis=2)
    full = score_modes(ModePrediction(positions, np.broadcast_to([0.6, 0.4], (*shape, 2)),
                                      np.zeros(shape)), windows, 0.2)
    partial = score_modes(ModePrediction(positions, np.broadcast_to([0.3, 0.2], (*shape, 2)),
                                         np.full(shape, 0.5)), windows, 0.2)
    assert partial.nll == pytest.approx(full.nll)


def test_sampled_constant_velocity_without_noise_is_constant_velocity(windows):
    exact = ConstantVelocity("cv", 1).predict(windows).positions
    sampled = SampledConstantVelocity(heading_std_deg=0.0).predict_modes(windows, 4)
    for m in range(4):
        np.testing.assert_allclose(sampled.positions[:, :, m], exact, atol=1e-12)
    np.testing.assert_allclose(sampled.probabilities, 0.25)
    noisy = SampledConstantVelocity().predict_modes(windows, 4)
    again = SampledConstantVelocity().predict_modes(windows, 4)
    np.testing.assert_array_equal(noisy.positions, again.positions)  # seeded
    speed = np.linalg.norm(np.diff(noisy.positions, axis=3), axis=-1)
    exact_speed = np.linalg.norm(np.diff(exact, axis=2), axis=-1)[:, :, None]
    np.testing.assert_allclose(speed, np.broadcast_to(exact_speed, speed.shape), atol=1e-9)
    assert score_modes(noisy, windows, 0.2).min_ade > 0
