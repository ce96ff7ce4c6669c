"""The mode calibration's fit recovers the softmax that generated which candidate was best."""

from __future__ import annotations

import numpy as np
import pytest

from sfmgnet.goals.modes import ModeCalibration
from sfmgnet.train.mode_calibration import choose_uniform_weight, fit_mode_calibration


def test_the_fit_recovers_the_generating_softmax():
    rng = np.random.default_rng(0)
    truth = ModeCalibration((0.0, 0.8, 0.3, -0.2, -0.6, -1.0), 0.6)
    ranked_mu = -np.sort(-rng.dirichlet(np.ones(5) * 0.7, 40_000), axis=1)
    probability = truth.probabilities(ranked_mu)
    best = (probability.cumsum(1) > rng.random((len(probability), 1))).argmax(1)
    ade = rng.uniform(1.0, 2.0, probability.shape)
    ade[np.arange(len(best)), best] = 0.5  # the drawn candidate is the closest
    fitted = fit_mode_calibration(ade, ranked_mu)
    np.testing.assert_allclose(fitted.rank_logits, truth.rank_logits, atol=0.08)
    assert abs(fitted.log_mu_weight - truth.log_mu_weight) < 0.05
    # Calibrated in the sense the evaluation checks: predicted against observed by bin.
    p = fitted.probabilities(ranked_mu)
    is_best = np.zeros_like(p, bool)
    is_best[np.arange(len(best)), best] = True
    for low in np.arange(0.0, 1.0, 0.1):
        members = (p >= low) & (p < low + 0.1)
        if members.sum() >= 1000:
            assert abs(p[members].mean() - is_best[members].mean()) < 0.02


def drawn(calibration: ModeCalibration, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(ade, ranked μ) of n targets whose best candidate is drawn from ``calibration``."""
    rng = np.random.default_rng(seed)
    ranked_mu = -np.sort(-rng.dirichlet(np.ones(5) * 0.7, n), axis=1)
    probability = calibration.probabilities(ranked_mu)
    best = (probability.cumsum(1) > rng.random((n, 1))).argmax(1)
    ade = rng.uniform(1.0, 2.0, probability.shape)
    ade[np.arange(n), best] = 0.5
    return ade, ranked_mu


@pytest.mark.slow
def test_the_uniform_weight_is_what_scenes_that_differ_need_and_none_when_they_agree():
    sharp = ModeCalibration((0.0, 1.5, 0.5, -0.5, -1.5, -2.5), 1.0)
    flat = ModeCalibration((0.0, 0.2, 0.1, 0.0, -0.1, -0.2), 0.1)
    alike, _ = choose_uniform_weight([drawn(sharp, 20_000, 1), drawn(sharp, 20_000, 2)])
    apart, scores = choose_uniform_weight([drawn(sharp, 20_000, 3), drawn(flat, 20_000, 4)])
    assert alike <= 0.05 < apart
    assert scores[apart]["largest_gap"] < scores[0.0]["largest_gap"]
    mixed = ModeCalibration(sharp.rank_logits, sharp.log_mu_weight, apart)
    ranked = -np.sort(-np.random.default_rng(5).dirichlet(np.ones(5), 100), axis=1)
    ranked[:, -1] = 0.0  # a padding hypothesis stays impossible
    p = mixed.probabilities(ranked)
    np.testing.assert_allclose(p.sum(1), 1.0)
    assert (p[:, -1] == 0).all() and (p[:, :-1] >= apart / 5 - 1e-12).all()
