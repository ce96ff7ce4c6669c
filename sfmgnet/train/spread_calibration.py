"""Fit a model's position covariances (:class:`sfmgnet.uncertainty.SpreadCalibration`) on its
training scenes: the single future's along- and across-path variances by the Gaussian
likelihood of the truth, each scene weighted alike (univ's 28,000 windows do not drown eth's
1,100); a mode's variance scale by the mixture's likelihood; and the constant-velocity
baseline's σ_t = c t by its own likelihood (closed form). ``sfmgnet calibrate-spread`` runs
it; the result goes beside the weights (``<model>.spread.json``) and from there into the
exported graph's card."""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from sfmgnet.contract import HORIZON_STEPS
from sfmgnet.evaluate.modes import mixture_log_density
from sfmgnet.evaluate.predictors import ConstantVelocity, Prediction
from sfmgnet.evaluate.windows import WindowBatch
from sfmgnet.uncertainty import (
    SPREAD_FEATURES,
    VARIANCE_FLOOR_M2,
    SpreadCalibration,
    gaussian_log_density,
    path_frame,
    position_covariance,
    spread_features,
    spread_path_for,
)

__all__ = ["calibrate_spread", "choose_mode_scale", "save_spread_calibration",
           "spread_path_for", "spread_samples"]

logger = logging.getLogger(__name__)

#: Mode variance scales tried (a mode's spread is narrower than the single future's: the
#: modes themselves carry the heading uncertainty).
MODE_SCALES = tuple(float(s) for s in np.round(np.exp(np.linspace(np.log(0.05), 0.0, 25)), 4))


@dataclass(frozen=True)
class SpreadSamples:
    """One scene's targets: features (N, 4), residuals along and across the predicted path
    (N, 12) each [m], and the constant-velocity baseline's squared errors (N, 12) [m²]."""

    features: np.ndarray
    along: np.ndarray
    across: np.ndarray
    cv_error_sq: np.ndarray


def spread_samples(window: np.ndarray, prediction: Prediction, windows: WindowBatch
                   ) -> SpreadSamples:
    """The samples of one scene from the graph-format ``window`` (S, A, n, 2) the prediction
    started from."""
    target = windows.target_mask
    positions, truth, seen = prediction.positions[target], windows.future[target], window[target]
    residual = truth - positions
    frame = path_frame(seen, positions)
    along = (residual * frame).sum(-1)
    across = residual[..., 1] * frame[..., 0] - residual[..., 0] * frame[..., 1]
    cv = ConstantVelocity().predict(windows).positions[target]
    return SpreadSamples(spread_features(seen, positions), along, across,
                         ((truth - cv) ** 2).sum(-1))


def fit_axis(features: Sequence[np.ndarray], residuals: Sequence[np.ndarray]) -> np.ndarray:
    """(12, 4) non-negative coefficients of one axis's variance, by the mean over the scenes of
    each scene's mean Gaussian NLL of its residuals."""
    x = [torch.as_tensor(f, dtype=torch.float64) for f in features]
    r2 = [torch.as_tensor(r, dtype=torch.float64) ** 2 for r in residuals]
    # Start near a plain floor of (0.1 m × step)² and small feature terms.
    start = np.full((HORIZON_STEPS, len(SPREAD_FEATURES)), 1e-3)
    start[:, 0] = (0.1 * np.arange(1, HORIZON_STEPS + 1)) ** 2
    raw = torch.tensor(np.log(np.expm1(start)), dtype=torch.float64, requires_grad=True)
    optimiser = torch.optim.LBFGS([raw], max_iter=500, line_search_fn="strong_wolfe")

    def loss() -> torch.Tensor:
        optimiser.zero_grad()
        theta = torch.nn.functional.softplus(raw)
        total = torch.zeros((), dtype=torch.float64)
        for xs, rs in zip(x, r2, strict=True):
            variance = xs @ theta.T + VARIANCE_FLOOR_M2
            total = total + 0.5 * (torch.log(variance) + rs / variance).mean()
        value = total / len(x)
        value.backward()
        return value

    optimiser.step(loss)
    return torch.nn.functional.softplus(raw).detach().numpy()


def fit_cv_spread(samples: Sequence[SpreadSamples], step_s: float) -> float:
    """c of the isotropic σ_t = c t that maximises the baseline's likelihood, scenes alike:
    c² = mean over scenes of mean(|e_t|² / (2 t²)) [m/s]."""
    t = step_s * np.arange(1, HORIZON_STEPS + 1)
    return float(np.sqrt(np.mean([(s.cv_error_sq / (2 * t ** 2)).mean() for s in samples])))


def mixture_nll(window: np.ndarray, modes: Any, windows: WindowBatch,
                calibration: SpreadCalibration, scale: float) -> float:
    """Mean −log density per position of the truth under the modes' mixture [nats]."""
    target = windows.target_mask
    positions = modes.positions[target]  # (N, M, 12, 2)
    weight = modes.probabilities[target]
    weight = weight / np.maximum(weight.sum(axis=1, keepdims=True), 1e-300)
    seen = np.broadcast_to(window[target][:, None], (*positions.shape[:2], *window.shape[2:]))
    covariance = position_covariance(calibration, seen, positions, scale)
    log_density = gaussian_log_density(windows.future[target][:, None] - positions,
                                       covariance).sum(-1)
    return float(-mixture_log_density(weight, log_density).mean() / positions.shape[2])


def calibrate_spread(samples: Mapping[str, SpreadSamples], step_s: float
                     ) -> SpreadCalibration:
    """The single future's calibration and the baseline's slope from every scene's samples."""
    values = list(samples.values())
    along = fit_axis([s.features for s in values], [s.along for s in values])
    across = fit_axis([s.features for s in values], [s.across for s in values])
    return SpreadCalibration(along, across, cv_spread_mps=fit_cv_spread(values, step_s),
                             scenes=tuple(samples))


def choose_mode_scale(calibration: SpreadCalibration,
                      per_scene: Sequence[tuple[np.ndarray, Any, WindowBatch]]
                      ) -> tuple[SpreadCalibration, dict[str, float]]:
    """The mode variance scale of ``MODE_SCALES`` with the lowest mean mixture NLL over the
    scenes ((window, ModePrediction, windows) each); returns the calibration with it and
    every scale's NLL."""
    scores = {scale: float(np.mean([mixture_nll(w, m, b, calibration, scale)
                                    for w, m, b in per_scene])) for scale in MODE_SCALES}
    best = min(scores, key=scores.__getitem__)
    return replace(calibration, mode_variance_scale=best), scores


def save_spread_calibration(path: Path, calibration: SpreadCalibration,
                            report: Mapping[str, Any]) -> None:
    path.write_text(json.dumps({"spread_calibration": calibration.to_dict(),
                                "report": dict(report)}, indent=2) + "\n")
