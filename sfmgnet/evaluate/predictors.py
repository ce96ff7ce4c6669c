"""The predictor interface every model plugs into, and the constant-velocity baselines cv and
cv3 (the physics baselines sfmg and sfmg-heading, in torch, are in ``sfmg_baseline``).

A predictor takes a whole :class:`~sfmgnet.evaluate.windows.WindowBatch` (every scene of a
recording at once) and returns future positions of every agent, plus the per-force breakdown
where it has one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sfmgnet.evaluate.windows import HORIZON_STEPS, OBSERVED_STEPS, WindowBatch
from sfmgnet.uncertainty import isotropic_covariance


@dataclass(frozen=True)
class Prediction:
    """What a predictor returns for a batch of S scenes with A agent slots.

    Attributes:
        positions: (S, A, 12, 2) float64 predicted positions at the 12 future steps [m].
        forces: (S, A, 12, 5, 2) float64 accelerations [m/s²] in ``PREDICTED_FORCES`` order
            (goal, obstacle, pedestrian, group, total) at each predicted step, or None.
        covariance: (S, A, 12, 3) float64 σxx, σxy, σyy of each predicted position [m²]
            (sfmgnet.uncertainty), or None: the predictor states no spread.
        noise_sums: (S, 2) each scene's second-difference sums [m²] (the graph's
            ``noise_sums``: what a session pools into later scenes' noise statistic), or None:
            the predictor has no such statistic.
    """

    positions: np.ndarray
    forces: np.ndarray | None = None
    covariance: np.ndarray | None = None
    noise_sums: np.ndarray | None = None


class Predictor(Protocol):
    """Anything with a name that predicts a WindowBatch."""

    name: str

    def predict(self, windows: WindowBatch) -> Prediction: ...


def observed_displacements(windows: WindowBatch, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Mean of the last ``n`` observed one-step displacements per agent [m per step].

    Only displacements between two annotated steps count; agents with fewer use what they have
    (every agent of a scene has at least the last one).

    Returns:
        (mean displacement (S, A, 2), count used (S, A)).
    """
    steps = windows.history[:, :, OBSERVED_STEPS - n - 1:]
    mask = windows.history_mask[:, :, OBSERVED_STEPS - n - 1:]
    valid = mask[:, :, 1:] & mask[:, :, :-1]
    displacement = np.where(valid[..., None], np.diff(steps, axis=2), 0.0)
    count = valid.sum(axis=2)
    return displacement.sum(axis=2) / np.maximum(count, 1)[..., None], count


@dataclass(frozen=True)
class ConstantVelocity:
    """Constant velocity from the mean of the last ``n_displacements`` observed displacements.

    ``cv`` uses one (the last), ``cv3`` three: annotation noise makes the second much stronger
    on eth and weaker on zara. With ``spread_mps`` each position carries the isotropic
    σ_t = ``spread_mps`` × t (``cv-spread``: the slope fitted on a model's training scenes,
    sfmgnet.train.spread_calibration).
    """

    name: str = "cv"
    n_displacements: int = 1
    spread_mps: float | None = None

    def predict(self, windows: WindowBatch) -> Prediction:
        step, _ = observed_displacements(windows, self.n_displacements)
        now = windows.history[:, :, OBSERVED_STEPS - 1]
        ahead = np.arange(1, HORIZON_STEPS + 1)[None, None, :, None]
        covariance = None if self.spread_mps is None else isotropic_covariance(
            self.spread_mps * windows.step_s * np.arange(1, HORIZON_STEPS + 1),
            windows.agent_mask.shape)
        return Prediction(now[:, :, None, :] + ahead * step[:, :, None, :],
                          covariance=covariance)


def constant_velocity_baselines() -> dict[str, ConstantVelocity]:
    """cv and cv3 by name."""
    return {"cv": ConstantVelocity("cv", 1), "cv3": ConstantVelocity("cv3", 3)}
