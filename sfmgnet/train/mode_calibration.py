"""Fit the mode probabilities (sfmgnet.goals.modes.ModeCalibration) of a trained model on its
training scenes: every candidate goal of every target window rolled out, and the softmax's
1 + (H + 1) numbers chosen by maximum likelihood of which candidate is closest to the truth
(by ADE). ``sfmgnet calibrate-modes`` runs it; the result goes beside the weights
(``<model>.modes.json``) and from there into the exported graph's card."""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from sfmgnet.evaluate.modes import NetworkModes
from sfmgnet.evaluate.windows import WindowBatch
from sfmgnet.goals.modes import MIN_MU, ModeCalibration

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


def calibrate_modes(modes: NetworkModes, scenes: Mapping[str, WindowBatch]
                    ) -> tuple[ModeCalibration, dict[str, Any]]:
    """Fit on every target window of ``scenes``; returns the calibration and a report (per
    scene: windows and how often each rank was best)."""
    errors, mus, report = [], [], {}
    for name, windows in scenes.items():
        ade, mu = candidate_errors(modes, windows)
        errors.append(ade)
        mus.append(mu)
        best = np.bincount(ade.argmin(axis=1), minlength=ade.shape[1]) / max(len(ade), 1)
        report[name] = {"windows": len(ade), "best_by_rank": best.round(4).tolist()}
        logger.info("%s: %d windows, best by rank %s", name, len(ade), best.round(3).tolist())
    calibration = fit_mode_calibration(np.concatenate(errors), np.concatenate(mus))
    return calibration, report


def save_mode_calibration(path: Path, calibration: ModeCalibration, scenes: list[str],
                          report: dict[str, Any]) -> None:
    path.write_text(json.dumps({"mode_calibration": calibration.to_dict(),
                                "fitted_on_scenes": scenes, "report": report}, indent=2) + "\n")
