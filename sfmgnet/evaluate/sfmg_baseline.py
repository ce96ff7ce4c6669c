"""The analytic SFMG baselines sfmg and sfmg-heading (the physics in torch), and every
baseline by name."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import torch

from sfmgnet.config import GoalConfig, SFMGParams
from sfmgnet.contract import GOAL_DISTANCE_M, SIM_STEP_S
from sfmgnet.evaluate.goals import goal_points
from sfmgnet.evaluate.predictors import (
    Prediction,
    Predictor,
    constant_velocity_baselines,
    observed_displacements,
)
from sfmgnet.evaluate.windows import HORIZON_STEPS, OBSERVED_STEPS, WindowBatch
from sfmgnet.physics.forces import Obstacles, sfmg_forces
from sfmgnet.physics.integrate import State
from sfmgnet.physics.rollout import rollout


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
    """The baselines by name: cv, cv3, sfmg, sfmg-heading."""
    return {
        **constant_velocity_baselines(),
        "sfmg": SFMGBaseline(),
        "sfmg-heading": SFMGBaseline("sfmg-heading", goal_source="heading"),
    }
