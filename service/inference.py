"""From validated requests to engine scenes and back to response bodies.

No physics here: resampling is :mod:`sfmgnet.tracks`, goals are :mod:`sfmgnet.goals`, the
rollout is the exported graph run by :mod:`sfmgnet.engine`. This module only arranges data.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from service.schemas import ALL_MODULES, AgentPrediction, GoalOut, ObstaclesIn
from sfmgnet.config import GoalConfig
from sfmgnet.contract import ANNOTATION_STEP_S, GOAL_DISTANCE_M, PREDICTED_FORCES
from sfmgnet.engine import SceneInput, ScenePrediction
from sfmgnet.goals.tracker import GoalEstimate, GoalTracker
from sfmgnet.tracks import MIN_OBSERVATIONS, heading_directions, resample_windows

#: How far back each goal source looks for the heading it falls back on (or uses) [s].
HEADING_SPAN_S = {"imm": ANNOTATION_STEP_S, "heading": ANNOTATION_STEP_S,
                  "heading3": 3 * ANNOTATION_STEP_S}


@dataclass(frozen=True)
class Track:
    """One agent's observations: times (T,) [s] and positions (T, 2) [m]."""

    id: str
    times_s: np.ndarray
    positions: np.ndarray

    @property
    def ready(self) -> bool:
        return len(self.times_s) >= MIN_OBSERVATIONS


def module_mask(modules: Sequence[str]) -> tuple[float, ...]:
    return tuple(1.0 if name in modules else 0.0 for name in ALL_MODULES)


def obstacle_arrays(obstacles: ObstaclesIn | None) -> tuple[np.ndarray, np.ndarray]:
    if obstacles is None:
        return np.zeros((0, 2, 2)), np.zeros((0, 3))
    segments = np.array(obstacles.segments, dtype=np.float64).reshape(-1, 2, 2)
    circles = np.array([[*c.center, c.radius] for c in obstacles.circles],
                       dtype=np.float64).reshape(-1, 3)
    return segments, circles


def build_scene(tracks: Sequence[Track], now_s: float, groups: Sequence[Sequence[str]],
                obstacles: ObstaclesIn | None, goal_source: str,
                estimate: GoalEstimate | None) -> SceneInput:
    """The engine's scene of ``tracks`` (all ready) at ``now_s``.

    The goal point lies ``GOAL_DISTANCE_M`` along the goal direction: the IMM's e_α where
    ``goal_source`` is "imm" and the tracker has it, else the observed heading.
    """
    longest = max(len(t.times_s) for t in tracks)
    times = np.zeros((len(tracks), longest))
    positions = np.zeros((len(tracks), longest, 2))
    known = np.zeros((len(tracks), longest), bool)
    for i, track in enumerate(tracks):
        n = len(track.times_s)
        times[i, -n:], positions[i, -n:], known[i, -n:] = track.times_s, track.positions, True
    window = resample_windows(times, positions, known, now_s)
    direction = heading_directions(times, positions, known, now_s, HEADING_SPAN_S[goal_source])
    if goal_source == "imm" and estimate is not None:
        ready = estimate.ready & (np.linalg.norm(estimate.direction, axis=-1) > 0)
        direction = np.where(ready[:, None], estimate.direction, direction)
    group_of = {member: g for g, members in enumerate(groups) for member in members}
    group_id = np.array([group_of.get(t.id, -1) for t in tracks], dtype=np.int64)
    segments, circles = obstacle_arrays(obstacles)
    return SceneInput(window, window[:, -1] + GOAL_DISTANCE_M * direction, group_id, segments,
                      circles)


def goal_out(estimate: GoalEstimate | None, row: int) -> GoalOut | None:
    if estimate is None or not estimate.ready[row]:
        return None
    values = (estimate.goal_most_likely[row], estimate.direction[row], estimate.probability[row])
    if not all(np.isfinite(v).all() for v in values):
        return None  # the IMM lost the track numerically: no goal to report
    return GoalOut(position=tuple(estimate.goal_most_likely[row].tolist()),
                   direction=tuple(estimate.direction[row].tolist()),
                   probability=float(estimate.probability[row]))


def predicted_agent(agent_id: str, prediction: ScenePrediction, row: int, horizon: int,
                    goal: GoalOut | None) -> AgentPrediction:
    forces = prediction.forces[row, :horizon]
    return AgentPrediction(
        id=agent_id, status="predicted",
        trajectory=[tuple(p) for p in prediction.positions[row, :horizon].tolist()],
        forces={name: [tuple(f) for f in forces[:, k].tolist()]
                for k, name in enumerate(PREDICTED_FORCES)},
        goal=goal)


def warming_up(agent_id: str, observations: int) -> AgentPrediction:
    missing = MIN_OBSERVATIONS - observations
    return AgentPrediction(id=agent_id, status="warming_up",
                           needs=f"{missing} more observation{'s' if missing > 1 else ''} "
                                 f"(at least {MIN_OBSERVATIONS} positions at distinct times)")


def tracker_from_histories(tracks: Sequence[Track], config: GoalConfig,
                           destinations: Sequence[Sequence[float]]) -> GoalTracker:
    """A fresh tracker fed every observation of ``tracks`` in time order (stateless use)."""
    tracker = GoalTracker(config, destinations or None)
    by_time: dict[float, list[tuple[str, np.ndarray]]] = {}
    for track in tracks:
        for t, p in zip(track.times_s.tolist(), track.positions, strict=True):
            by_time.setdefault(t, []).append((track.id, p))
    for t in sorted(by_time):
        ids = [i for i, _ in by_time[t]]
        tracker.update(ids, np.array([p for _, p in by_time[t]]), t)
    return tracker
