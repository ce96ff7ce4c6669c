"""Fit the mode probabilities (sfmgnet.goals.modes.ModeCalibration) of a trained model on its
training scenes: every candidate goal of every target window rolled out, and the softmax's
1 + (H + 1) numbers chosen by maximum likelihood of which candidate is closest to the truth
(by ADE). ``sfmgnet calibrate-modes`` runs it; the result goes beside the weights
(``<model>.modes.json``) and from there into the exported graph's card."""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from sfmgnet.evaluate.modes import NetworkModes, calibration_bins, largest_calibration_gap
from sfmgnet.evaluate.windows import WindowBatch
from sfmgnet.goals.modes import MIN_MU, ModeCalibration, ModeCandidates, goal_modes

logger = logging.getLogger(__name__)


def candidate_errors(modes: NetworkModes, windows: WindowBatch
                     ) -> tuple[np.ndarray, np.ndarray]:
    """ADE of every candidate of every target, (N, H + 1) [m], and the targets' hypothesis
    μ sorted decreasing, (N, H)."""
    inputs, candidates = modes.candidates(windows)
    positions = modes.rollouts(inputs, candidates.goal_points)  # (S, A, H + 1, 12, 2)
    target = windows.target_mask
    error = np.sqrt(((positions[target] - windows.future[target][:, None]) ** 2).sum(-1))
    n_hyp = candidates.ranked_mu.shape[1]
    return error.mean(axis=2), candidates.ranked_mu.reshape(*target.shape, n_hyp)[target]


def fit_mode_calibration(ade: np.ndarray, ranked_mu: np.ndarray) -> ModeCalibration:
    """The calibration that maximises Σ log P(best candidate) over the targets.

    Args:
        ade: (N, H + 1) each candidate's ADE [m]; ranked_mu: (N, H).
    """
    best = torch.as_tensor(ade.argmin(axis=1))
    log_mu = torch.as_tensor(np.log(np.maximum(ranked_mu, MIN_MU)), dtype=torch.float64)
    mu_term = torch.cat([torch.zeros(len(log_mu), 1, dtype=torch.float64), log_mu], dim=1)
    absent = torch.as_tensor(np.concatenate([np.zeros((len(ranked_mu), 1), bool),
                                             ranked_mu <= 0], axis=1))
    rank_logits = torch.zeros(ade.shape[1], dtype=torch.float64, requires_grad=True)
    weight = torch.ones(1, dtype=torch.float64, requires_grad=True)
    optimiser = torch.optim.LBFGS([rank_logits, weight], max_iter=200,
                                  line_search_fn="strong_wolfe")

    def loss() -> torch.Tensor:
        optimiser.zero_grad()
        logits = (rank_logits[None] + weight * mu_term).masked_fill(absent, -torch.inf)
        value = torch.nn.functional.cross_entropy(logits, best)
        value.backward()
        return value

    optimiser.step(loss)
    logits = (rank_logits - rank_logits[0]).detach().numpy()  # only differences matter
    return ModeCalibration(tuple(float(v) for v in logits), float(weight.item()))


#: Uniform weights tried across the training scenes.
UNIFORM_WEIGHTS = tuple(round(0.05 * k, 2) for k in range(13))
#: Modes whose calibration gap chooses the uniform weight (what ``make loso-modes`` scores).
CHOICE_MODES = 5
#: Target windows per scene the calibration is fitted on at most (every k-th start frame).
MAX_CALIBRATION_WINDOWS = 4000


def best_candidate_nll(calibration: ModeCalibration, ade: np.ndarray, ranked_mu: np.ndarray
                       ) -> float:
    """Mean −log P(the candidate closest to the truth) under ``calibration`` [nats]."""
    probability = calibration.probabilities(ranked_mu)[np.arange(len(ade)), ade.argmin(axis=1)]
    return float(-np.log(np.maximum(probability, 1e-300)).mean())


def mode_calibration_gap(calibration: ModeCalibration, ade: np.ndarray, ranked_mu: np.ndarray,
                         n_modes: int = CHOICE_MODES) -> float:
    """The largest calibration gap (sfmgnet.evaluate.modes) of the ``n_modes`` most probable
    candidates under ``calibration``, as ``sfmgnet evaluate --modes`` scores them: their
    probabilities renormalised over the M, best by ADE among them."""
    placeholder = ModeCandidates(np.zeros((*ade.shape, 2)), ranked_mu)
    modes = goal_modes(placeholder, n_modes, calibration)
    rows = np.arange(len(ade))[:, None]
    weight = modes.probabilities / np.maximum(modes.probabilities.sum(axis=1, keepdims=True),
                                              1e-300)
    return largest_calibration_gap(calibration_bins(weight, ade[rows, modes.rank]))


def choose_uniform_weight(per_scene: list[tuple[np.ndarray, np.ndarray]]
                          ) -> tuple[float, dict[str, dict[str, float]]]:
    """The uniform weight that transfers best between the training scenes: for every ordered
    pair, fit on one and score the other; the weight whose largest calibration gap over the
    pairs is smallest (the gap is what a left-out scene is judged by; the best-candidate NLL,
    the criterion before, chose 0.6 for the zara01 fold from eth and univ and left zara01 a
    gap of 0.16). One scene: 0 (nothing to transfer to). Returns it and, per weight, the
    largest transfer gap and the mean transfer NLL."""
    if len(per_scene) < 2:
        return 0.0, {}
    pairs = [(i, j) for i in range(len(per_scene)) for j in range(len(per_scene)) if i != j]
    fitted = {i: fit_mode_calibration(*per_scene[i]) for i in {i for i, _ in pairs}}
    scores = {w: {"largest_gap": max(mode_calibration_gap(replace(fitted[i], uniform_weight=w),
                                                          *per_scene[j]) for i, j in pairs),
                  "mean_nll": float(np.mean([best_candidate_nll(
                      replace(fitted[i], uniform_weight=w), *per_scene[j]) for i, j in pairs]))}
              for w in UNIFORM_WEIGHTS}
    return min(scores, key=lambda w: scores[w]["largest_gap"]), scores


def subsampled(windows: WindowBatch, at_most: int = MAX_CALIBRATION_WINDOWS) -> WindowBatch:
    """Every k-th start frame of ``windows``, k the smallest that leaves at most ``at_most``
    target windows or so (univ's 28,000 windows × 10 candidate rollouts would take half an
    hour for 11 numbers and a weight)."""
    stride = -(-windows.n_windows // at_most)
    return windows if stride <= 1 else windows.select(np.arange(0, windows.n_scenes, stride))


def calibrate_modes(modes: NetworkModes, scenes: Mapping[str, WindowBatch]
                    ) -> tuple[ModeCalibration, dict[str, Any]]:
    """Fit on every target window of ``scenes``, the uniform weight chosen across them;
    returns the calibration and a report (per scene: windows and how often each rank was
    best; the held-out NLL of each uniform weight)."""
    per_scene, report = [], {}
    for name, windows in scenes.items():
        ade, mu = candidate_errors(modes, subsampled(windows))
        per_scene.append((ade, mu))
        best = np.bincount(ade.argmin(axis=1), minlength=ade.shape[1]) / max(len(ade), 1)
        report[name] = {"windows": len(ade), "best_by_rank": best.round(4).tolist()}
        logger.info("%s: %d windows, best by rank %s", name, len(ade), best.round(3).tolist())
    weight, scores = choose_uniform_weight(per_scene)
    report["uniform_weight_held_out"] = {f"{w:g}": v for w, v in scores.items()}
    calibration = fit_mode_calibration(np.concatenate([a for a, _ in per_scene]),
                                       np.concatenate([m for _, m in per_scene]))
    return replace(calibration, uniform_weight=weight), report


def save_mode_calibration(path: Path, calibration: ModeCalibration, scenes: list[str],
                          report: dict[str, Any]) -> None:
    path.write_text(json.dumps({"mode_calibration": calibration.to_dict(),
                                "fitted_on_scenes": scenes, "report": report}, indent=2) + "\n")
