"""From validated requests to engine scenes and back to response bodies.

No physics here: resampling is :mod:`sfmgnet.tracks`, goals are :mod:`sfmgnet.goals`, the
rollout is the exported graph run by :mod:`sfmgnet.engine`. This module only arranges data.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Collection, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import orjson

from service.schemas import GoalOut, ModelInfo, ObstaclesIn, PlanIn
from sfmgnet.contract import (
    ANNOTATION_STEP_S,
    GOAL_DISTANCE_M,
    HEADING_SPAN_S,
    HORIZON_STEPS,
    MODULE_NAMES,
    PREDICTED_FORCES,
)
from sfmgnet.engine import SceneInput, ScenePrediction
from sfmgnet.goals.modes import GoalModes, ModeCalibration, goal_modes, mode_candidates
from sfmgnet.goals.tracker import GoalEstimate
from sfmgnet.plans import full_horizon_plan, plan_clearance
from sfmgnet.tracks import MIN_OBSERVATIONS, heading_directions, resample_windows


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
    return tuple(1.0 if name in modules else 0.0 for name in MODULE_NAMES)


def obstacle_arrays(obstacles: ObstaclesIn | None) -> tuple[np.ndarray, np.ndarray]:
    if obstacles is None:
        return np.zeros((0, 2, 2)), np.zeros((0, 3))
    segments = np.array(obstacles.segments, dtype=np.float64).reshape(-1, 2, 2)
    circles = np.array([[*c.center, c.radius] for c in obstacles.circles],
                       dtype=np.float64).reshape(-1, 3)
    return segments, circles


@dataclass(frozen=True)
class SceneRequest:
    """What :func:`build_scenes` needs of one scene: its ready tracks at ``now_s``, its groups
    and obstacles, the goal estimate of those tracks (or None), and the plans of the agents
    that follow one (id → (12, 2) [m], :func:`plan_arrays`)."""

    tracks: Sequence[Track]
    now_s: float
    groups: Sequence[Sequence[str]]
    obstacles: ObstaclesIn | None
    estimate: GoalEstimate | None
    plans: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)


def plan_arrays(plans: Sequence[PlanIn], replaced: Sequence[PlanIn] = ()
                ) -> dict[str, np.ndarray]:
    """Validated plans as the graph's full-horizon arrays by agent id; ``replaced`` (a
    candidate's plans) win over ``plans`` for the same id."""
    merged = {plan.id: plan for plan in plans} | {plan.id: plan for plan in replaced}
    return {i: full_horizon_plan(np.asarray(plan.trajectory)) for i, plan in merged.items()}


def planned_tracks(tracks: Sequence[Track], planned: Sequence[str]) -> list[Track]:
    """``tracks`` with each planned agent ready however little it was seen: one observed once
    gets a second, at rest 0.4 s before (its plan, not its past, moves it)."""
    ids = set(planned)
    out = []
    for track in tracks:
        if track.id in ids and len(track.times_s) < MIN_OBSERVATIONS:
            track = Track(track.id, np.concatenate([track.times_s - ANNOTATION_STEP_S,
                                                    track.times_s]),
                          np.concatenate([track.positions, track.positions]))
        out.append(track)
    return out


def with_plans(scene: SceneInput, tracks: Sequence[Track], plans: dict[str, np.ndarray]
               ) -> SceneInput:
    """``scene`` (of ``tracks``, in order) with ``plans`` as its plan inputs."""
    plan = np.zeros((scene.n_agents, HORIZON_STEPS, 2))
    plan_mask = np.zeros(scene.n_agents, bool)
    for row, track in enumerate(tracks):
        if track.id in plans:
            plan[row], plan_mask[row] = plans[track.id], True
    return dataclasses.replace(scene, plan=plan, plan_mask=plan_mask)


def build_scenes(requests: Sequence[SceneRequest], goal_source: str,
                 window_steps: int) -> list[SceneInput]:
    """The engine's scenes, every track of every scene resampled in one call onto the
    graph's window of ``window_steps`` positions at 0.1 s.

    The goal point lies ``GOAL_DISTANCE_M`` along the goal direction: the IMM's e_α where
    ``goal_source`` is "imm" and the tracker has it, else the observed heading.
    """
    tracks = [t for r in requests for t in r.tracks]
    if not tracks:
        return []
    # Right-aligned (n_tracks, longest) arrays, filled in one scatter: row i's last
    # len(track i) columns are its observations.
    lengths = np.array([len(t.times_s) for t in tracks])
    longest = int(lengths.max())
    row = np.repeat(np.arange(len(tracks)), lengths)
    column = np.arange(len(row)) - np.repeat(np.cumsum(lengths) - longest, lengths)
    times = np.zeros((len(tracks), longest))
    positions = np.zeros((len(tracks), longest, 2))
    known = np.zeros((len(tracks), longest), bool)
    times[row, column] = np.concatenate([t.times_s for t in tracks])
    positions[row, column] = np.concatenate([t.positions for t in tracks])
    known[row, column] = True
    now = np.repeat([r.now_s for r in requests], [len(r.tracks) for r in requests])
    windows = resample_windows(times, positions, known, now, window_steps)
    directions = heading_directions(times, positions, known, now, HEADING_SPAN_S[goal_source])
    scenes, start = [], 0
    for request in requests:
        stop = start + len(request.tracks)
        window, direction = windows[start:stop], directions[start:stop]
        start = stop
        estimate = request.estimate
        if goal_source == "imm" and estimate is not None:
            ready = estimate.ready & (np.linalg.norm(estimate.direction, axis=-1) > 0)
            direction = np.where(ready[:, None], estimate.direction, direction)
        group_of = {member: g for g, members in enumerate(request.groups) for member in members}
        group_id = np.array([group_of.get(t.id, -1) for t in request.tracks], dtype=np.int64)
        segments, circles = obstacle_arrays(request.obstacles)
        scene = SceneInput(window, window[:, -1] + GOAL_DISTANCE_M * direction, group_id,
                           segments, circles)
        scenes.append(with_plans(scene, request.tracks, request.plans) if request.plans
                      else scene)
    return scenes


@dataclass(frozen=True)
class SceneModes:
    """A scene's M futures per agent: ``predictions[m]`` is the rollout of every agent toward
    its own m-th mode (``modes.goal_points[:, m]``)."""

    modes: GoalModes
    predictions: Sequence[ScenePrediction]


def mode_scenes(scene: SceneInput, estimate: GoalEstimate, n_modes: int,
                calibration: ModeCalibration) -> tuple[list[SceneInput], GoalModes]:
    """The M copies of ``scene`` whose agents head for their m-th mode (sfmgnet.goals.modes
    ranks the candidates: the scene's own goal, then the IMM's hypotheses); ``estimate`` has
    the scene's rows."""
    candidates = mode_candidates(scene.window[:, -1], scene.goal, estimate.position,
                                 estimate.hypotheses, estimate.mode_probabilities,
                                 GOAL_DISTANCE_M)
    modes = goal_modes(candidates, n_modes, calibration, estimate.ready)
    return [dataclasses.replace(scene, goal=modes.goal_points[:, m]) for m in range(n_modes)], \
        modes


def modes_out(found: SceneModes | None, row: int, horizon: int
              ) -> tuple[list[dict[str, Any]] | None, float | None]:
    """The ``modes`` and ``mode_remainder`` of a scene's ready agent ``row``."""
    if found is None:
        return None, None
    out = []
    for m, prediction in enumerate(found.predictions):
        forces = prediction.forces[row, :horizon]
        out.append({"probability": float(found.modes.probabilities[row, m]),
                    "trajectory": prediction.positions[row, :horizon],
                    "forces": {name: np.ascontiguousarray(forces[:, k])
                               for k, name in enumerate(PREDICTED_FORCES)}})
    return out, float(found.modes.remainder[row])


def goals_out(estimate: GoalEstimate | None, n_tracks: int) -> list[dict[str, Any] | None]:
    """The reported goal ({position, direction, probability}, as :class:`GoalOut`) of each of
    ``n_tracks`` rows of ``estimate``: None where the tracker is not ready, or lost the track
    numerically (a value that is not finite)."""
    if estimate is None:
        return [None] * n_tracks
    position, direction = estimate.goal_most_likely, estimate.direction
    probability = estimate.probability
    usable = (estimate.ready & np.isfinite(position).all(-1) & np.isfinite(direction).all(-1)
              & np.isfinite(probability))
    return [{"position": p, "direction": d, "probability": q} if ok else None
            for ok, p, d, q in zip(usable.tolist(), position.tolist(), direction.tolist(),
                                   probability.tolist(), strict=True)]


def goal_out(estimate: GoalEstimate | None, row: int) -> GoalOut | None:
    """:func:`goals_out` of one row, as the model."""
    if estimate is None:
        return None
    goal = goals_out(estimate.take(slice(row, row + 1)), 1)[0]
    return None if goal is None else GoalOut(**goal)


def agents_out(tracks: Sequence[Track], prediction: ScenePrediction | None, horizon: int,
               estimate: GoalEstimate | None, found_modes: SceneModes | None = None,
               planned: Collection[str] = (), with_forces: bool = True
               ) -> list[dict[str, Any]]:
    """The response's agents (:class:`AgentPrediction` bodies), in ``tracks`` order: the ready
    ones are the rows of ``prediction`` in order, the others warming up; ``with_forces``
    False: trajectories only (a candidate's agents).

    Trajectories and forces stay numpy views, for :func:`json_bytes` to write straight from
    the arrays: turning a 1000-agent batch into Python floats alone took 20 ms.

    Raises:
        RuntimeError: the engine returned a value that is not finite, or not one row per
            ready track (a bug, never sent).
    """
    every = [prediction, *(found_modes.predictions if found_modes else ())]
    if any(p is not None and not (np.isfinite(p.positions).all() and np.isfinite(p.forces).all())
           for p in every):
        raise RuntimeError("the engine returned non-finite positions or forces")
    goals = goals_out(estimate, len(tracks))
    ready = sum(track.ready for track in tracks)
    answered = 0 if prediction is None else len(prediction.positions)
    if answered != ready:
        raise RuntimeError(f"the engine answered {answered} agents for {ready} ready tracks")
    rows: Iterator[tuple[np.ndarray, tuple[np.ndarray, ...] | None]] = iter(())
    if prediction is not None:
        # Row views of C-contiguous (A, h, 2) arrays, as orjson writes arrays; iterating an
        # array makes its row views in C (a 1000-agent batch: 1.5 ms less than indexing).
        positions = np.ascontiguousarray(prediction.positions[:, :horizon])
        if with_forces:
            by_force = [np.ascontiguousarray(prediction.forces[:, :horizon, k])
                        for k in range(len(PREDICTED_FORCES))]
            rows = zip(positions, zip(*by_force, strict=True), strict=True)
        else:
            rows = ((trajectory, None) for trajectory in positions)
    out, row = [], 0
    for track, goal in zip(tracks, goals, strict=True):
        if not track.ready:
            out.append(warming_up(track.id, len(track.times_s)))
            continue
        trajectory, forces = next(rows)
        if track.id in planned:  # its plan, as the rollout followed it
            out.append(_agent(track.id, "planned", None, trajectory, None, goal))
            row += 1
            continue
        agent = _agent(track.id, "predicted", None, trajectory,
                       None if forces is None else dict(zip(PREDICTED_FORCES, forces,
                                                            strict=True)), goal)
        if found_modes is not None:
            agent["modes"], agent["mode_remainder"] = modes_out(found_modes, row, horizon)
        row += 1
        out.append(agent)
    return out


def candidate_out(tracks: Sequence[Track], prediction: ScenePrediction, horizon: int,
                  estimate: GoalEstimate | None, planned: Collection[str], clearance_m: float
                  ) -> dict[str, Any]:
    """A :class:`CandidateOut` body: everyone's futures under one candidate plan (their
    trajectories: a planner weighing eight plans needs no eight sets of forces, 0.5 MB of
    JSON for 21 agents) and its clearance (sfmgnet.plans) over the ``horizon`` steps
    returned."""
    ready = [t for t in tracks if t.ready]
    is_planned = np.array([t.id in planned for t in ready], bool)
    found = plan_clearance(prediction.positions[:, :horizon], is_planned, clearance_m)
    nobody = found.closest_person < 0
    # Trajectories only: forces and goals are the request's own answer.
    agents = agents_out(tracks, prediction, horizon, None, planned=planned, with_forces=False)
    return {"agents": agents,
            "min_distance_m": None if nobody else found.min_distance_m,
            "closest_agent": None if nobody else ready[found.closest_person].id,
            "closest_step": None if nobody else found.closest_step,
            "first_step_within_clearance": found.first_step_within}


def _agent(agent_id: str, status: str, needs: str | None, trajectory: np.ndarray | None,
           forces: dict[str, np.ndarray] | None, goal: dict[str, Any] | None
           ) -> dict[str, Any]:
    """One :class:`AgentPrediction` body, its fields in the model's order."""
    return {"id": agent_id, "status": status, "needs": needs, "trajectory": trajectory,
            "forces": forces, "goal": goal, "modes": None, "mode_remainder": None,
            "ade_m": None, "fde_m": None, "min_ade_m": None, "min_fde_m": None}


def prediction_body(timestamp: float, agents: list[dict[str, Any]], model: ModelInfo,
                    session_id: str | None = None, frame_id: str | None = None,
                    candidates: list[dict[str, Any]] | None = None) -> dict[str, Any]:
    """A :class:`PredictionResponse` body."""
    return {"session_id": session_id, "timestamp": timestamp, "step_s": ANNOTATION_STEP_S,
            "frame_id": frame_id, "model": model.model_dump(), "agents": agents,
            "candidates": candidates}


def json_bytes(body: dict[str, Any]) -> bytes:
    """``body`` as JSON, numpy arrays written by orjson straight from their buffers."""
    return orjson.dumps(body, option=orjson.OPT_SERIALIZE_NUMPY)


def warming_up(agent_id: str, observations: int) -> dict[str, Any]:
    missing = MIN_OBSERVATIONS - observations
    return _agent(agent_id, "warming_up",
                  f"{missing} more observation{'s' if missing > 1 else ''} (at least "
                  f"{MIN_OBSERVATIONS} positions at distinct times)", None, None, None)


def tracks_from(ids: Sequence[str], histories: Sequence[Sequence[Sequence[float]]]) -> list[Track]:
    """Tracks of ``histories``, all converted in one array: each track's times and positions
    are contiguous views of it."""
    lengths = [len(history) for history in histories]
    rows = np.array(list(itertools.chain.from_iterable(histories)),
                    dtype=np.float64).reshape(-1, 3)
    times, points = rows[:, 0].copy(), rows[:, 1:].copy()
    ends = itertools.accumulate(lengths)
    return [Track(agent_id, times[end - n:end], points[end - n:end])
            for agent_id, n, end in zip(ids, lengths, ends, strict=True)]
