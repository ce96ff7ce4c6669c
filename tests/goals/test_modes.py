"""Goal modes (sfmgnet.goals.modes): candidates in rank order, calibrated probabilities that
sum to one with the remainder, the most probable first, and the refusals."""

from __future__ import annotations

import numpy as np
import pytest

from sfmgnet.goals.modes import ModeCalibration, goal_modes, mode_candidates


def candidates(n_tracks: int = 4, n_hyp: int = 9, seed: int = 0):
    rng = np.random.default_rng(seed)
    origin = rng.normal(0, 3, (n_tracks, 2))
    single = origin + np.array([10.0, 0.0])
    mu = rng.dirichlet(np.ones(n_hyp), n_tracks)
    hypotheses = origin[:, None] + rng.normal(0, 8, (n_tracks, n_hyp, 2))
    return origin, single, hypotheses, mu


def test_rank_zero_is_the_single_future_then_hypotheses_by_probability():
    origin, single, hypotheses, mu = candidates()
    found = mode_candidates(origin, single, origin, hypotheses, mu, 10.0)
    assert found.goal_points.shape == (4, 10, 2)
    np.testing.assert_allclose(found.goal_points[:, 0], single)
    assert (np.diff(found.ranked_mu, axis=1) <= 0).all()
    # Every hypothesis candidate lies 10 m from the origin, toward its hypothesis.
    distance = np.linalg.norm(found.goal_points[:, 1:] - origin[:, None], axis=-1)
    np.testing.assert_allclose(distance, 10.0)
    best = hypotheses[np.arange(4), mu.argmax(axis=1)] - origin
    towards = found.goal_points[:, 1] - origin
    cos = (best * towards).sum(-1) / np.linalg.norm(best, axis=-1) / 10.0
    np.testing.assert_allclose(cos, 1.0)


@pytest.mark.parametrize("n_modes", [1, 3, 9])
def test_modes_sum_to_one_with_the_remainder_most_probable_first(n_modes):
    origin, single, hypotheses, mu = candidates(seed=n_modes)
    calibration = ModeCalibration(tuple(np.linspace(0.5, -0.5, 10)), 0.7)
    modes = goal_modes(mode_candidates(origin, single, origin, hypotheses, mu, 10.0), n_modes,
                       calibration)
    assert modes.goal_points.shape == (4, n_modes, 2)
    np.testing.assert_allclose(modes.probabilities.sum(1) + modes.remainder, 1.0)
    assert (np.diff(modes.probabilities, axis=1) <= 0).all()
    assert (modes.remainder >= 0).all()
    # The probabilities are the calibration's softmax, read back by rank.
    every = calibration.probabilities(np.sort(mu, axis=1)[:, ::-1])
    np.testing.assert_allclose(modes.probabilities,
                               np.take_along_axis(every, modes.rank, axis=1))


def test_a_track_without_hypotheses_yet_has_its_single_future_only():
    origin, single, hypotheses, mu = candidates()
    ready = np.array([True, False, True, False])
    modes = goal_modes(mode_candidates(origin, single, origin, hypotheses, mu, 10.0), 3,
                       ModeCalibration.uncalibrated(9), ready)
    np.testing.assert_allclose(modes.probabilities[~ready], [[1.0, 0.0, 0.0]] * 2)
    np.testing.assert_allclose(modes.goal_points[~ready, 0], single[~ready])


def test_fewer_hypotheses_are_padded_and_never_outrank_a_real_one():
    origin, single, hypotheses, mu = candidates(n_hyp=3)
    found = mode_candidates(origin, single, origin, hypotheses, mu, 10.0)
    assert found.goal_points.shape == (4, 10, 2)
    modes = goal_modes(found, 6, ModeCalibration((0.0,) + (5.0,) * 9, 0.1))
    np.testing.assert_allclose(modes.probabilities[:, 4:], 0.0)  # 1 + 3 real candidates
    assert (modes.probabilities[:, :4] > 0).all()


def test_refusals():
    origin, single, hypotheses, mu = candidates()
    found = mode_candidates(origin, single, origin, hypotheses, mu, 10.0)
    with pytest.raises(ValueError, match="modes must be 1 to 10"):
        goal_modes(found, 11, ModeCalibration.uncalibrated(9))
    with pytest.raises(ValueError, match="modes must be 1 to 10"):
        goal_modes(found, 0, ModeCalibration.uncalibrated(9))
    with pytest.raises(ValueError, match="hypothesis ranks"):
        goal_modes(found, 2, ModeCalibration.uncalibrated(4))
    with pytest.raises(ValueError, match="rank_logits"):
        ModeCalibration.from_dict({"rank_logits": [0.0, float("nan")], "log_mu_weight": 1})
    calibration = ModeCalibration((0.0, 1.0, 2.0), 0.5)
    assert ModeCalibration.from_dict(calibration.to_dict()) == calibration
