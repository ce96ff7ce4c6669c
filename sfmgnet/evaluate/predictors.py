"""The predictor interface every model plugs into, and the baselines cv, cv3 and sfmg.

A predictor takes a whole :class:`~sfmgnet.evaluate.windows.WindowBatch` (every scene of a
recording at once) and returns future positions of every agent, plus the per-force breakdown
where it has one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np
import torch

from sfmgnet.config import GoalConfig, SFMGParams
from sfmgnet.contract import GOAL_DISTANCE_M, SIM_STEP_S
from sfmgnet.evaluate.goals import goal_points
from sfmgnet.evaluate.windows import HORIZON_STEPS, OBSERVED_STEPS, WindowBatch
from sfmgnet.physics.forces import Obstacles, sfmg_forces
from sfmgnet.physics.integrate import State
from sfmgnet.physics.rollout import rollout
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
    """

    positions: np.ndarray
    forces: np.ndarray | None = None
    covariance: np.ndarray | None = None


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


@dataclass(frozen=True)
class SFMGBaseline:
    """The analytic SFMG forces rolled out at 0.1 s from the observed state.

    Initial velocity: the last observed displacement over one step; desired speed: the observed
    speed over the last three steps; goal: the point ``goal_distance_m`` ahead along the goal
    direction, which is the IMM's e_α over each agent's observed history (with the scene's
    destinations as extra hypotheses and the observed social forces as known inputs) for
    ``goal_source="imm"``, or the last observed heading
    for ``"heading"``. Obstacles and groups of the scene are used.
    """

    name: str = "sfmg"
    params: SFMGParams = field(default_factory=SFMGParams)
    goal_distance_m: float = GOAL_DISTANCE_M
    dt_s: float = SIM_STEP_S
    goal_source: Literal["imm", "heading"] = "imm"
    goal_config: GoalConfig = field(default_factory=GoalConfig)

    def predict(self, windows: WindowBatch) -> Prediction:
        dtype = torch.float64
        last, _ = observed_displacements(windows, 1)
        mean3, _ = observed_displacements(windows, 3)
        velocity = last / windows.step_s
        speed = np.linalg.norm(mean3, axis=-1) / windows.step_s
        now = windows.history[:, :, OBSERVED_STEPS - 1]
        goal = goal_points(windows, self.goal_config, self.goal_source, self.goal_distance_m)
        return self._roll(windows, now, velocity, goal, speed, dtype)

    def _roll(self, windows: WindowBatch, now: np.ndarray, velocity: np.ndarray,
              goal: np.ndarray, speed: np.ndarray, dtype: torch.dtype) -> Prediction:
        mask = torch.as_tensor(windows.agent_mask)
        goal_t = torch.as_tensor(goal, dtype=dtype)
        speed_t = torch.as_tensor(speed, dtype=dtype)
        group_id = torch.as_tensor(windows.group_id)
        obstacles = Obstacles(
            torch.as_tensor(windows.segments, dtype=dtype),
            torch.as_tensor(windows.segment_mask),
            torch.as_tensor(windows.circles, dtype=dtype),
            torch.as_tensor(windows.circle_mask),
        )
        params = self.params

        def acceleration(state: State) -> torch.Tensor:
            f = sfmg_forces(state.pos, state.vel, goal_t, speed_t, mask, group_id, obstacles,
                            params)
            return torch.stack([f.goal, f.obstacle, f.pedestrian, f.group, f.total], dim=2)

        per_output = round(windows.step_s / self.dt_s)
        result = rollout(
            State(torch.as_tensor(now, dtype=dtype), torch.as_tensor(velocity, dtype=dtype)),
            acceleration,
            max_speed=params.max_speed_factor * speed_t,
            agent_mask=mask,
            n_outputs=HORIZON_STEPS,
            output_every=per_output,
            dt_s=self.dt_s,
        )
        return Prediction(result.positions.numpy(), result.forces.numpy())


def baseline_predictors() -> dict[str, Predictor]:
    """The baselines by name."""
    return {
        "cv": ConstantVelocity("cv", 1),
        "cv3": ConstantVelocity("cv3", 3),
        "sfmg": SFMGBaseline(),
        "sfmg-heading": SFMGBaseline("sfmg-heading", goal_source="heading"),
    }
