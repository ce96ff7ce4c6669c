"""A recorded scene with one pedestrian replaced by a robot that follows another path: the
others' predictions without and with the robot's plan (``sfmgnet plot-plan``)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from sfmgnet.contract import NO_GROUP
from sfmgnet.evaluate.graph_predictor import network_inputs
from sfmgnet.evaluate.modes import InputsPredictor
from sfmgnet.evaluate.windows import OBSERVED_STEPS, WindowBatch

#: Others within this of the robot's start count as its neighbours [m].
NEIGHBOUR_RADIUS_M = 4.0


@dataclass(frozen=True)
class PlanEffect:
    """One scene's predictions (A, 12, 2) [m] without the plan (the robot predicted like
    anyone) and with it (the robot on ``plan``, (12, 2) [m]), the robot's row, and how far each
    agent's predicted path moved (A,) [m] (its largest step-wise shift)."""

    unconditioned: np.ndarray
    conditioned: np.ndarray
    plan: np.ndarray
    robot: int
    shift_m: np.ndarray


def busiest_target(windows: WindowBatch) -> tuple[int, int]:
    """(scene, agent row) of the target with the most others within ``NEIGHBOUR_RADIUS_M`` at
    its last observed step (the earliest on a tie)."""
    now = windows.history[:, :, OBSERVED_STEPS - 1]
    seen = windows.history_mask[:, :, OBSERVED_STEPS - 1] & windows.agent_mask
    gap = np.linalg.norm(now[:, :, None] - now[:, None], axis=-1)
    near = (gap < NEIGHBOUR_RADIUS_M) & seen[:, :, None] & seen[:, None]
    count = np.where(windows.target_mask, near.sum(axis=2) - 1, -1)
    scene, row = np.unravel_index(int(count.argmax()), count.shape)
    return int(scene), int(row)


def turned_plan(windows: WindowBatch, scene: int, row: int, turn_deg: float) -> np.ndarray:
    """The agent's true future turned by ``turn_deg`` about its last observed position:
    another path at the speeds it really walked."""
    now = windows.history[scene, row, OBSERVED_STEPS - 1]
    angle = np.radians(turn_deg)
    rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    return now + (windows.future[scene, row] - now) @ rotation.T


def plan_effect(predictor: InputsPredictor, windows: WindowBatch, scene: int, row: int,
                plan: np.ndarray) -> PlanEffect:
    """Predict scene ``scene`` of ``windows`` without and with agent ``row`` on ``plan``. The
    robot is nobody's group member (the pedestrian it replaces may have walked with a friend,
    whom the formation force would keep beside the robot)."""
    batch = windows.select(np.array([scene]))
    group_id = batch.group_id.copy()
    group_id[0, row] = NO_GROUP
    batch = replace(batch, group_id=group_id)
    inputs = network_inputs(batch, predictor.goal_config, predictor.goal_source,
                            predictor.ablation, predictor.window_steps)
    unconditioned = predictor.run_inputs(inputs).positions[0]
    inputs["plan"][0, row], inputs["plan_mask"][0, row] = plan, True
    conditioned = predictor.run_inputs(inputs).positions[0]
    shift = np.linalg.norm(conditioned - unconditioned, axis=-1).max(axis=1)
    shift[~batch.agent_mask[0]] = 0.0
    shift[row] = 0.0
    return PlanEffect(unconditioned, conditioned, plan, row, shift)
