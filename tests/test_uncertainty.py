"""The stated spread (sfmgnet.uncertainty): covariances that are symmetric positive definite,
turn with the scene, grow where the features say; a calibration that round-trips and refuses
what it cannot be; and scores that a Gaussian's own samples meet."""

from __future__ import annotations

import numpy as np
import pytest

from sfmgnet.contract import HORIZON_STEPS
from sfmgnet.evaluate.spread import spread_scores
from sfmgnet.evaluate.windows import WindowBatch
from sfmgnet.uncertainty import (
    SPREAD_FEATURES,
    SpreadCalibration,
    ellipse_radius_sq,
    gaussian_log_density,
    position_covariance,
    spread_features,
)


def calibration(seed: int = 0) -> SpreadCalibration:
    rng = np.random.default_rng(seed)
    shape = (HORIZON_STEPS, len(SPREAD_FEATURES))
    return SpreadCalibration(np.cumsum(rng.uniform(0.001, 0.05, shape), axis=0),
                             np.cumsum(rng.uniform(0.001, 0.02, shape), axis=0), 0.5, 0.2)


def walkers(n: int, seed: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(n, 29, 2) windows of turning walkers and (n, 12, 2) predictions ahead of them."""
    rng = np.random.default_rng(seed)
    t = np.arange(29) * 0.1
    heading = rng.uniform(-np.pi, np.pi, (n, 1)) + rng.normal(0, 0.3, (n, 1)) * t / 2.8
    speed = rng.uniform(0.0, 1.8, (n, 1))
    window = np.cumsum(np.stack([np.cos(heading), np.sin(heading)], -1) * speed[..., None]
                       * 0.1 * np.ones((n, 29, 1)), axis=1) + rng.normal(0, 0.02, (n, 29, 2))
    ahead = np.arange(1, HORIZON_STEPS + 1)[None, :, None] * 0.4
    positions = window[:, -1:] + ahead * speed[..., None] * np.stack(
        [np.cos(heading[:, -1:]), np.sin(heading[:, -1:])], -1)
    return window, positions


def test_covariances_are_symmetric_positive_definite_and_grow_with_the_horizon():
    window, positions = walkers(200)
    sigma = position_covariance(calibration(), window, positions)
    assert sigma.shape == (200, HORIZON_STEPS, 3)
    det = sigma[..., 0] * sigma[..., 2] - sigma[..., 1] ** 2
    assert (sigma[..., 0] > 0).all() and (det > 0).all()
    trace = sigma[..., 0] + sigma[..., 2]
    assert (np.diff(trace, axis=1) > 0).all()  # the coefficients grow with the step


def test_covariances_turn_and_move_with_the_scene():
    window, positions = walkers(50)
    angle = 0.7
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    shift = np.array([12.0, -3.0])
    sigma = position_covariance(calibration(), window, positions)
    turned = position_covariance(calibration(), window @ rotation.T + shift,
                                 positions @ rotation.T + shift)
    matrix = np.stack([np.stack([sigma[..., 0], sigma[..., 1]], -1),
                       np.stack([sigma[..., 1], sigma[..., 2]], -1)], -2)
    expected = rotation @ matrix @ rotation.T
    np.testing.assert_allclose(turned[..., 0], expected[..., 0, 0], atol=1e-12)
    np.testing.assert_allclose(turned[..., 1], expected[..., 0, 1], atol=1e-12)
    np.testing.assert_allclose(turned[..., 2], expected[..., 1, 1], atol=1e-12)


def test_a_faster_walker_is_less_certain_along_its_path():
    along = np.zeros((HORIZON_STEPS, len(SPREAD_FEATURES)))
    along[:, 0], along[:, 1] = 0.01, 0.05
    spread = SpreadCalibration(along, np.full_like(along, 0.001))
    window = np.zeros((2, 29, 2))
    positions = np.zeros((2, HORIZON_STEPS, 2))
    positions[0, :, 0] = 0.2 * np.arange(1, 13)  # 0.5 m/s along x
    positions[1, :, 0] = 0.6 * np.arange(1, 13)  # 1.5 m/s
    window[:, :, 0] = np.linspace(-1, 0, 29)[None]
    sigma = position_covariance(spread, window, positions)
    assert (sigma[1, :, 0] > sigma[0, :, 0]).all()  # along x: grows with speed
    np.testing.assert_allclose(sigma[:, :, 1], 0.0, atol=1e-15)  # the frame is the x axis
    features = spread_features(window, positions)
    np.testing.assert_allclose(features[:, 1], [0.25, 2.25])


def test_a_calibration_round_trips_and_refuses_what_it_cannot_be():
    spread = calibration()
    again = SpreadCalibration.from_dict(spread.to_dict())
    np.testing.assert_array_equal(again.along, spread.along)
    assert again.mode_variance_scale == spread.mode_variance_scale
    data = spread.to_dict()
    with pytest.raises(ValueError, match="along"):
        SpreadCalibration.from_dict({**data, "along": (-spread.along).tolist()})
    with pytest.raises(ValueError, match="across of shape"):
        SpreadCalibration.from_dict({**data, "across": [[0.1] * 4] * 3})
    with pytest.raises(ValueError, match="features"):
        SpreadCalibration.from_dict({**data, "features": ["floor"]})
    with pytest.raises(ValueError, match="mode_variance_scale"):
        SpreadCalibration.from_dict({**data, "mode_variance_scale": 0.0})


def test_samples_of_the_stated_gaussian_meet_its_coverage_and_density():
    rng = np.random.default_rng(3)
    n = 20000
    window, positions = walkers(n, seed=4)
    sigma = position_covariance(calibration(), window, positions)
    matrix = np.stack([np.stack([sigma[..., 0], sigma[..., 1]], -1),
                       np.stack([sigma[..., 1], sigma[..., 2]], -1)], -2)
    truth = positions + np.einsum("ntij,ntj->nti", np.linalg.cholesky(matrix),
                                  rng.standard_normal((n, HORIZON_STEPS, 2)))
    batch = _batch(truth)
    scores = spread_scores(positions[:, None], sigma[:, None], batch)
    for level, coverage in scores["coverage"].items():
        np.testing.assert_allclose(coverage, float(level), atol=0.015)
    # The mean NLL of a Gaussian's own samples is its entropy: 1 + log 2π + ½ log det Σ.
    entropy = 1 + np.log(2 * np.pi) + 0.5 * np.log(
        sigma[..., 0] * sigma[..., 2] - sigma[..., 1] ** 2)
    assert scores["nll"] == pytest.approx(float(entropy.mean()), abs=0.03)
    # Too narrow a spread covers less and scores worse.
    narrow = spread_scores(positions[:, None], 0.25 * sigma[:, None], batch)
    assert narrow["coverage"]["0.5"][0] < 0.3 and narrow["nll"] > scores["nll"]


def test_the_ellipse_radii_and_density_are_the_gaussian_s():
    assert ellipse_radius_sq(0.5) == pytest.approx(1.3863, abs=1e-4)
    assert ellipse_radius_sq(0.9) == pytest.approx(4.6052, abs=1e-4)
    sigma = np.array([2.0, 0.5, 1.0])
    r = np.array([0.3, -0.4])
    matrix = np.array([[2.0, 0.5], [0.5, 1.0]])
    expected = -0.5 * r @ np.linalg.solve(matrix, r) - 0.5 * np.log(
        np.linalg.det(matrix)) - np.log(2 * np.pi)
    assert gaussian_log_density(r, sigma) == pytest.approx(expected)


def _batch(truth: np.ndarray) -> WindowBatch:
    """Scenes of one target each whose futures are ``truth`` (N, 12, 2)."""
    n = len(truth)
    ones = np.ones((n, 1), bool)
    return WindowBatch(
        scene="gaussian", recording=np.full(n, "r"), start_frame=np.arange(n),
        agent_id=np.zeros((n, 1), np.int64), agent_mask=ones,
        history=np.zeros((n, 1, 8, 2)), history_mask=np.ones((n, 1, 8), bool),
        future=truth[:, None], future_mask=np.ones((n, 1, HORIZON_STEPS), bool),
        target_mask=ones, group_id=np.full((n, 1), -1), segments=np.zeros((n, 0, 2, 2)),
        segment_mask=np.zeros((n, 0), bool), circles=np.zeros((n, 0, 3)),
        circle_mask=np.zeros((n, 0), bool), destinations=np.zeros((n, 0, 2)),
        destination_mask=np.zeros((n, 0), bool), step_s=0.4)
