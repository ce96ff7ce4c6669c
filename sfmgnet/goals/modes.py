"""Several futures per person: the single-future goal and the goal tracker's hypotheses as
rollout modes, with calibrated probabilities. numpy only; the service and ``sfmgnet evaluate
--modes`` both go through :func:`goal_modes`.

Candidates of a track, in rank order: rank 0 is the single-future goal (the one a request
without modes rolls out: the model card's goal source), ranks 1 … H the IMM's hypotheses g_k
by decreasing μ_k, each as a goal point ``distance_m`` from the track's last position along
the direction from the IMM's position estimate to g_k.

Probabilities: the IMM's μ is not a calibrated probability of a future (on eth its most
probable hypothesis is best in 28% of windows at a mean μ of 0.48), so a candidate's
probability is a softmax over the candidates of ``rank_logit[r] + log_mu_weight · log μ``
(rank 0 has no μ term), whose 1 + (H + 1) numbers are fitted by maximum likelihood of which
candidate is closest to the truth on the model's training scenes
(:mod:`sfmgnet.train.mode_calibration`), mixed with a share ``uniform_weight`` of the
uniform distribution over the candidates (chosen across the training scenes), and stored in
the model card. The M modes returned
are the M most probable candidates, most probable first; the remainder is the probability of
the rest.

How modes of different people combine: mode m rolls out every person of a scene toward their
own m-th mode, so M modes are M copies of the scene in one batched engine call; each person's
probabilities are their own (the modes of two people are not a joint distribution).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from sfmgnet.contract import MAX_MODES

__all__ = ["MAX_MODES", "GoalModes", "ModeCalibration", "ModeCandidates", "goal_modes",
           "mode_candidates"]

#: μ below this is taken as this in log μ.
MIN_MU = 1e-6


@dataclass(frozen=True)
class ModeCalibration:
    """Candidate probabilities as a softmax of ``rank_logits[r] + log_mu_weight · log μ``.

    Attributes:
        rank_logits: one per candidate rank (0: the single-future goal, 1 … H: hypotheses).
        log_mu_weight: weight of the hypotheses' log μ.
    """

    rank_logits: tuple[float, ...]
    log_mu_weight: float
    #: Weight of the uniform distribution over a track's candidates mixed into the softmax:
    #: what a calibration fitted on some scenes must concede on others (chosen by fitting on
    #: one training scene and scoring on another, sfmgnet.train.mode_calibration).
    uniform_weight: float = 0.0

    @classmethod
    def uncalibrated(cls, n_hypotheses: int) -> ModeCalibration:
        """The IMM's μ as it is, the single-future goal given the top hypothesis's logit."""
        return cls((0.0,) * (n_hypotheses + 1), 1.0)

    def to_dict(self) -> dict[str, Any]:
        return {"rank_logits": list(self.rank_logits), "log_mu_weight": self.log_mu_weight,
                "uniform_weight": self.uniform_weight}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ModeCalibration:
        logits = tuple(float(v) for v in data["rank_logits"])
        if len(logits) < 2 or not all(np.isfinite(logits)):
            raise ValueError(f"mode calibration: rank_logits {data['rank_logits']!r}")
        uniform = float(data.get("uniform_weight", 0.0))
        if not 0.0 <= uniform <= 1.0:
            raise ValueError(f"mode calibration: uniform_weight {uniform} outside [0, 1]")
        return cls(logits, float(data["log_mu_weight"]), uniform)

    def logits(self, ranked_mu: np.ndarray) -> np.ndarray:
        """(N, H + 1) candidate logits from the hypotheses' μ sorted decreasing, (N, H)."""
        n_hyp = ranked_mu.shape[1]
        if n_hyp + 1 > len(self.rank_logits):
            raise ValueError(f"mode calibration has {len(self.rank_logits) - 1} hypothesis "
                             f"ranks, the tracker {n_hyp}")
        log_mu = np.log(np.maximum(ranked_mu, MIN_MU))
        mu_term = np.concatenate([np.zeros((len(ranked_mu), 1)), log_mu], axis=1)
        logits = np.asarray(self.rank_logits[:n_hyp + 1])[None] + self.log_mu_weight * mu_term
        # A padding hypothesis (μ = 0: a track with fewer hypotheses) is never a mode.
        absent = np.concatenate([np.zeros((len(ranked_mu), 1), bool), ranked_mu <= 0], axis=1)
        return np.where(absent, -np.inf, logits)

    def probabilities(self, ranked_mu: np.ndarray) -> np.ndarray:
        """(N, H + 1) candidate probabilities, summing to 1 per track."""
        logits = self.logits(ranked_mu)
        weights = np.exp(logits - logits.max(axis=1, keepdims=True))
        softmax = weights / weights.sum(axis=1, keepdims=True)
        if self.uniform_weight <= 0.0:
            return softmax
        real = np.isfinite(logits)
        uniform = real / real.sum(axis=1, keepdims=True)
        return (1.0 - self.uniform_weight) * softmax + self.uniform_weight * uniform


@dataclass(frozen=True)
class ModeCandidates:
    """Every candidate of N tracks in rank order: goal_points (N, H + 1, 2) [m] and the
    hypotheses' μ sorted decreasing (N, H), H = ``max_hypotheses`` of
    :func:`mode_candidates`."""

    goal_points: np.ndarray
    ranked_mu: np.ndarray


def mode_candidates(origin: np.ndarray, single_goal: np.ndarray, imm_position: np.ndarray,
                    hypotheses: np.ndarray, mu: np.ndarray, distance_m: float,
                    max_hypotheses: int = MAX_MODES) -> ModeCandidates:
    """The candidates of N tracks (see the module docstring).

    Args:
        origin: (N, 2) each track's last position, from which goal points are measured [m].
        single_goal: (N, 2) the single-future goal point [m].
        imm_position: (N, 2) the IMM's position estimate [m]; hypotheses: (N, H, 2) [m];
            mu: (N, H) their probabilities. A hypothesis at the IMM's position (no direction)
            takes the single-future direction.
        max_hypotheses: only the most probable this many hypotheses are candidates (a
            session's destinations add hypotheses; the calibration has a fixed rank count);
            fewer are padded with μ = 0, which are never modes.
    """
    if mu.shape[1] < max_hypotheses:
        pad = max_hypotheses - mu.shape[1]
        mu = np.concatenate([mu, np.zeros((len(mu), pad))], axis=1)
        hypotheses = np.concatenate([hypotheses, np.repeat(imm_position[:, None], pad, 1)], 1)
    order = np.argsort(-mu, axis=1, kind="stable")[:, :max_hypotheses]  # ties: tracker order
    rows = np.arange(len(origin))[:, None]
    offset = hypotheses[rows, order] - imm_position[:, None, :]
    length = np.sqrt((offset**2).sum(-1, keepdims=True))
    single = single_goal - origin
    single_length = np.sqrt((single**2).sum(-1, keepdims=True))
    single_direction = single / np.maximum(single_length, 1e-12)
    direction = np.where(length > 1e-9, offset / np.maximum(length, 1e-12),
                         single_direction[:, None, :])
    goals = np.concatenate([single_goal[:, None], origin[:, None] + distance_m * direction],
                           axis=1)
    return ModeCandidates(goals, mu[rows, order])


@dataclass(frozen=True)
class GoalModes:
    """The M most probable candidates of N tracks, most probable first.

    Attributes:
        goal_points: (N, M, 2) [m]; probabilities: (N, M); remainder: (N,) the probability
            of the candidates not returned (probabilities and remainder sum to 1).
        rank: (N, M) each mode's candidate rank (0: the single-future goal).
    """

    goal_points: np.ndarray
    probabilities: np.ndarray
    remainder: np.ndarray
    rank: np.ndarray


def goal_modes(candidates: ModeCandidates, n_modes: int, calibration: ModeCalibration,
               ready: np.ndarray | None = None) -> GoalModes:
    """The ``n_modes`` most probable of each track's candidates.

    Args:
        ready: (N,) False for a track without hypotheses yet (seen once): its single-future
            goal gets probability 1. None: all ready.

    Raises:
        ValueError: ``n_modes`` outside [1, H + 1].
    """
    n_candidates = candidates.goal_points.shape[1]
    if not 1 <= n_modes <= n_candidates:
        raise ValueError(f"modes must be 1 to {n_candidates}, got {n_modes}")
    probability = calibration.probabilities(candidates.ranked_mu)
    if ready is not None:
        probability = np.where(ready[:, None], probability,
                               np.eye(1, n_candidates, 0)[0][None])
    rank = np.argsort(-probability, axis=1, kind="stable")[:, :n_modes]
    rows = np.arange(len(rank))[:, None]
    chosen = probability[rows, rank]
    return GoalModes(candidates.goal_points[rows, rank], chosen,
                     np.clip(1.0 - chosen.sum(axis=1), 0.0, 1.0), rank)
