"""Known futures: an agent that moves along a plan (the robot's own, or any agent the caller
controls) instead of being predicted, and what a planner reads off a candidate plan. numpy
only; the rollout itself follows the plan in the graph (sfmgnet.physics.rollout.rollout).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sfmgnet.contract import ANNOTATION_STEP_S, HORIZON_STEPS


def full_horizon_plan(trajectory: np.ndarray, horizon_steps: int = HORIZON_STEPS
                      ) -> np.ndarray:
    """A plan of h ≤ 12 positions every 0.4 s [m], (h, 2), as the graph's 12: beyond its end
    the agent keeps its last planned velocity (from its last two points; at rest for a plan of
    one point). A caller that asks for h steps reads only those, which the extension cannot
    change (the rollout is causal)."""
    trajectory = np.asarray(trajectory, dtype=np.float64).reshape(-1, 2)
    missing = horizon_steps - len(trajectory)
    if missing <= 0:
        return trajectory[:horizon_steps].copy()
    step = trajectory[-1] - trajectory[-2] if len(trajectory) > 1 else np.zeros(2)
    extension = trajectory[-1] + np.arange(1, missing + 1)[:, None] * step
    return np.concatenate([trajectory, extension])


def plan_speeds_mps(start: np.ndarray, trajectory: np.ndarray,
                    step_s: float = ANNOTATION_STEP_S) -> np.ndarray:
    """The speed of each step of a plan [m/s]: from ``start`` (2,) to its first point, then
    between its points (``trajectory`` (h, 2), every ``step_s``)."""
    points = np.vstack([np.asarray(start, dtype=np.float64).reshape(1, 2),
                        np.asarray(trajectory, dtype=np.float64).reshape(-1, 2)])
    return np.linalg.norm(np.diff(points, axis=0), axis=1) / step_s


@dataclass(frozen=True)
class PlanClearance:
    """How close a candidate plan comes to the people predicted around it.

    Attributes:
        min_distance_m: smallest distance between any planned agent and any predicted person
            over the horizon [m] (inf with nobody to come close to).
        closest_planned, closest_person: their rows in the scene (-1 with nobody).
        closest_step: the horizon step (0-based) of that distance (-1 with nobody).
        first_step_within: the first step at which some predicted person is closer than the
            clearance, or None.
    """

    min_distance_m: float
    closest_planned: int
    closest_person: int
    closest_step: int
    first_step_within: int | None


def plan_clearance(positions: np.ndarray, planned: np.ndarray, clearance_m: float
                   ) -> PlanClearance:
    """The clearance of the planned agents of one predicted scene.

    Args:
        positions: (A, T, 2) every agent's positions over the horizon [m] (the planned ones on
            their plan); planned: (A,) bool.
    """
    people, robots = np.flatnonzero(~planned), np.flatnonzero(planned)
    if not len(people) or not len(robots):
        return PlanClearance(float("inf"), -1, -1, -1, None)
    gap = np.linalg.norm(positions[robots][:, None] - positions[people][None], axis=-1)
    r, p, step = np.unravel_index(int(gap.argmin()), gap.shape)  # (robots, people, T)
    within = np.flatnonzero((gap < clearance_m).any(axis=(0, 1)))
    return PlanClearance(float(gap[r, p, step]), int(robots[r]), int(people[p]), int(step),
                         int(within[0]) if len(within) else None)
