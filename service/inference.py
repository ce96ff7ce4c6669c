"""From validated requests to engine scenes and back to response bodies.

No physics here: resampling is :mod:`sfmgnet.tracks`, goals are :mod:`sfmgnet.goals`, the
rollout is the exported graph run by :mod:`sfmgnet.engine`. This module only arranges data.
"""

from __future__ import annotations

import dataclasses
import math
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


class SceneHistoryError(ValueError):
    """The histories of scene ``index`` cannot be fed to a goal tracker."""

    def __init__(self, index: int, message: str) -> None:
        super().__init__(message)
        self.index = index


#: Histories are aligned on their scene's last observation and rounded to this [s], so that
#: scenes observed on the same schedule share one tracker update per step.
_ALIGNED_TIME_DECIMALS = 6


def goal_estimates(scenes: Sequence[tuple[Sequence[Track], Sequence[Sequence[float]]]],
                   config: GoalConfig) -> list[GoalEstimate | None]:
    """The IMM goal estimate of every track of every scene from its history alone (stateless
    prediction and batch scoring); None for a scene where a track was forgotten on the way.

    Each scene is what a fresh tracker fed its observations in time order gives, but all scenes
    with the same destinations share one tracker, their times shifted so that each scene ends
    at 0: one update then advances the tracks of every scene observed at that step, instead of
    one update per scene and step (a batch of 50 scenes × 20 walkers × 4 observations: 4
    updates of 1000 tracks instead of 200 of 20). Tracks advance by their own time since last
    seen, so the shift does not change them beyond rounding the times to 1 µs, and a scene's
    stale tracks are dropped only at that scene's own observation times, as its own tracker
    would.

    Args:
        scenes: per scene, its tracks (each with at least one observation) and destinations.

    Raises:
        SceneHistoryError: naming the first scene whose observations a tracker refuses.
    """
    estimates: list[GoalEstimate | None] = [None] * len(scenes)
    by_destinations: dict[tuple[tuple[float, ...], ...], list[int]] = {}
    for index, (_, destinations) in enumerate(scenes):
        by_destinations.setdefault(tuple(map(tuple, destinations)), []).append(index)
    unbounded = dataclasses.replace(config, forget_after_s=math.inf)
    for destinations, members in by_destinations.items():
        keys = {s: [f"{s}:{t.id}" for t in scenes[s][0]] for s in members}
        by_time: dict[float, list[tuple[str, np.ndarray, int]]] = {}
        for s in members:
            tracks = scenes[s][0]
            end = max(float(t.times_s[-1]) for t in tracks)
            for key, track in zip(keys[s], tracks, strict=True):
                aligned = np.round(track.times_s - end, _ALIGNED_TIME_DECIMALS)
                for t, p in zip(aligned.tolist(), track.positions, strict=True):
                    by_time.setdefault(t, []).append((key, p, s))
        tracker = GoalTracker(unbounded, list(destinations) or None)
        try:
            for t in sorted(by_time):
                seen = by_time[t]
                tracker.update([k for k, _, _ in seen], np.array([p for _, p, _ in seen]), t,
                               forget=False)
                observed = {s for _, _, s in seen}
                # Forget as each scene's own tracker would: at its own observation times.
                tracker.forget(t, among=[k for s in observed for k in keys[s]],
                               after_s=config.forget_after_s)
        except ValueError:
            _raise_for_first_bad_scene(scenes, members, config)
            raise
        for s in members:
            if all(k in tracker for k in keys[s]):
                estimates[s] = tracker.estimate(keys[s])
    return estimates


def _raise_for_first_bad_scene(scenes: Sequence[tuple[Sequence[Track], Sequence[Sequence[float]]]],
                               members: Sequence[int], config: GoalConfig) -> None:
    """Feed ``members`` one by one to find the scene a tracker refuses, and say which."""
    for s in members:
        tracks, destinations = scenes[s]
        tracker = GoalTracker(config, destinations or None)
        by_time: dict[float, list[tuple[str, np.ndarray]]] = {}
        for track in tracks:
            for t, p in zip(track.times_s.tolist(), track.positions, strict=True):
                by_time.setdefault(t, []).append((track.id, p))
        try:
            for t in sorted(by_time):
                tracker.update([i for i, _ in by_time[t]], np.array([p for _, p in by_time[t]]),
                               t)
        except ValueError as error:
            raise SceneHistoryError(s, str(error)) from error
