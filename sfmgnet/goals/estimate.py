"""GoalEstimate: what the IMM goal tracker (sfmgnet/goals/tracker.py) says of its tracks, as
plain arrays; the type every reader of goal estimates (network inputs, the service's scenes)
takes."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np


@dataclass(frozen=True)
class GoalEstimate:
    """Goal estimates of n tracks (in the order asked for), each with H hypotheses.

    Attributes:
        ready: (n,) bool: seen at least twice, so a velocity and hypotheses exist.
        position: (n, 2) estimated position [m]; velocity: (n, 2) [m/s].
        goal_mixture: (n, 2) Σ_k μ_k g_k [m]; goal_most_likely: (n, 2) the g_k of largest μ_k.
        direction: (n, 2) e_α, unit Σ_k μ_k e_k with e_k the direction to g_k (0 if not ready).
        probability: (n,) μ of the most likely hypothesis.
        mode_probabilities: (n, H) μ_k; hypotheses: (n, H, 2) g_k [m] (CTRV first, then
            destinations).
    """

    ready: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    goal_mixture: np.ndarray
    goal_most_likely: np.ndarray
    direction: np.ndarray
    probability: np.ndarray
    mode_probabilities: np.ndarray
    hypotheses: np.ndarray

    def take(self, rows: Sequence[int] | np.ndarray | slice) -> GoalEstimate:
        """The estimates of ``rows`` (indices or a slice into this one's tracks)."""
        return GoalEstimate(*(getattr(self, f.name)[rows] for f in fields(self)))
