"""From validated requests to the engine's scenes: tracks from histories, the scene of each
request, and its variants (one copy per mode and per candidate plan, all in one engine call).

No physics here: resampling is :mod:`sfmgnet.tracks`, goals are :mod:`sfmgnet.goals`, a
plan's horizon is :mod:`sfmgnet.plans`, the rollout is the exported graph run by
:mod:`sfmgnet.engine`. This module only arranges data; the way back is
:mod:`service.core.scenes_out`.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from service.core.errors import invalid
from service.schemas import ObstaclesIn, PlanIn, PredictRequest, SceneFields
from sfmgnet.contract import (
    ANNOTATION_STEP_S,
    GOAL_DISTANCE_M,
    HEADING_SPAN_S,
    HORIZON_STEPS,
    MODULE_NAMES,
)
from sfmgnet.engine import SceneInput
from sfmgnet.goals.modes import GoalModes, ModeCalibration, goal_modes, mode_candidates
from sfmgnet.goals.tracker import GoalEstimate
from sfmgnet.plans import full_horizon_plan
from sfmgnet.tracks import MIN_OBSERVATIONS, heading_directions, resample_windows

#: Observations of a track a scene is built from, its most recent: enough for the default
#: model's 2.8 s window (29 positions at 0.1 s) at any rate down to 0.05 s between
#: observations (a 20 Hz tracker: 57 of them span 2.8 s), with a margin for jitter. With
#: fewer, a 20 Hz track's window would reach back only 1.75 s and be extrapolated before
#: that (its prediction moved by up to 1.8 m, tests/service/test_input_rate.py). A session
#: keeps as many per track; a stateless request's longer histories are trimmed to them, so
#: the goal estimate's work per track is bounded too.
HISTORY_LIMIT = 72


@dataclass(frozen=True)
class Track:
    """One agent's observations: times (T,) [s] and positions (T, 2) [m]."""

    id: str
    times_s: np.ndarray
    positions: np.ndarray

    @property
    def ready(self) -> bool:
        return len(self.times_s) >= MIN_OBSERVATIONS


def tracks_from(ids: Sequence[str], histories: Sequence[Sequence[Sequence[float]]]
                ) -> list[Track]:
    """Tracks of ``histories`` ([t, x, y] rows), each its last ``HISTORY_LIMIT``
    observations, all converted in one array: each track's times and positions are views."""
    kept = [history[-HISTORY_LIMIT:] for history in histories]
    lengths = [len(history) for history in kept]
    rows = np.array(list(itertools.chain.from_iterable(kept)), dtype=np.float64).reshape(-1, 3)
    times, points = rows[:, 0].copy(), rows[:, 1:].copy()
    ends = itertools.accumulate(lengths)
    return [Track(agent_id, times[end - n:end], points[end - n:end])
            for agent_id, n, end in zip(ids, lengths, ends, strict=True)]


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


def scene_request(tracks: Sequence[Track], now_s: float, body: SceneFields,
                  estimate: GoalEstimate | None) -> SceneRequest | None:
    """The ready tracks of ``tracks`` (``estimate`` has a row for each of ``tracks``) as a
    scene to build, or None if none is ready."""
    rows = [i for i, t in enumerate(tracks) if t.ready]
    if not rows:
        return None
    sub = None if estimate is None else estimate.take(rows)
    return SceneRequest([tracks[i] for i in rows], now_s, body.groups, body.obstacles, sub,
                        plan_arrays(body.plans))


def plan_arrays(plans: Sequence[PlanIn], replaced: Sequence[PlanIn] = ()
                ) -> dict[str, np.ndarray]:
    """Validated plans as the graph's full-horizon arrays by agent id; ``replaced`` (a
    candidate's plans) win over ``plans`` for the same id."""
    merged = {plan.id: plan for plan in plans} | {plan.id: plan for plan in replaced}
    return {i: full_horizon_plan(np.asarray(plan.trajectory)) for i, plan in merged.items()}


def plan_ids(body: SceneFields) -> set[str]:
    """Every agent with a plan in the request or one of its candidates."""
    return {p.id for p in body.plans} | {p.id for c in body.candidates for p in c.plans}


def planned_tracks(tracks: Sequence[Track], planned: Sequence[str] | set[str]) -> list[Track]:
    """``tracks`` with each planned agent ready however little it was seen: one observed once
    gets a second, at rest 0.4 s before (its plan, not its past, moves it)."""
    out = []
    for track in tracks:
        if track.id in planned and len(track.times_s) < MIN_OBSERVATIONS:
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


def build_scenes(requests: Sequence[SceneRequest | None], goal_source: str,
                 window_steps: int) -> list[SceneInput | None]:
    """The engine's scene of each request (None stays None), every track of every scene
    resampled in one call onto the graph's window of ``window_steps`` positions at 0.1 s.

    The goal point lies ``GOAL_DISTANCE_M`` along the goal direction: the IMM's e_α where
    ``goal_source`` is "imm" and the tracker has it, else the observed heading.
    """
    present = [r for r in requests if r is not None]
    tracks = [t for r in present for t in r.tracks]
    if not tracks:
        return [None] * len(requests)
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
    now = np.repeat([r.now_s for r in present], [len(r.tracks) for r in present])
    windows = resample_windows(times, positions, known, now, window_steps)
    directions = heading_directions(times, positions, known, now, HEADING_SPAN_S[goal_source])
    scenes: list[SceneInput | None] = []
    start = 0
    for request in requests:
        if request is None:
            scenes.append(None)
            continue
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


def mode_scenes(scene: SceneInput, estimate: GoalEstimate, n_modes: int,
                calibration: ModeCalibration) -> tuple[list[SceneInput], GoalModes]:
    """The M copies of ``scene`` whose agents head for their m-th mode (sfmgnet.goals.modes
    ranks the candidates: the scene's own goal, then the IMM's hypotheses); ``estimate`` has
    the scene's rows."""
    candidates = mode_candidates(scene.window[:, -1], scene.goal, estimate.position,
                                 estimate.hypotheses, estimate.mode_probabilities,
                                 GOAL_DISTANCE_M)
    modes = goal_modes(candidates, n_modes, calibration, estimate.ready)
    return [dataclasses.replace(scene, goal=modes.goal_points[:, m], mode_copy=True)
            for m in range(n_modes)], \
        modes


@dataclass(frozen=True)
class SceneVariants:
    """``scenes`` in call order: the scene, its mode copies, its candidate copies.

    Attributes:
        modes: the mode goals of the scene's agents, or None (one future).
        candidate_plans: the planned ids of each candidate, in the request's order.
    """

    scenes: list[SceneInput]
    modes: GoalModes | None
    candidate_plans: list[frozenset[str]]


def scene_variants(scene: SceneInput, tracks: Sequence[Track], estimate: GoalEstimate | None,
                   body: SceneFields, calibration: ModeCalibration | None) -> SceneVariants:
    """The variants of ``scene``, built from ``tracks`` (all of the request's, ready or not)
    with their goal estimate (needed for modes)."""
    ready = [i for i, track in enumerate(tracks) if track.ready]
    scenes, modes = [scene], None
    if calibration is not None and estimate is not None:
        copies, modes = mode_scenes(scene, estimate.take(ready), body.modes, calibration)
        scenes += copies
    ready_tracks = [tracks[i] for i in ready]
    candidate_plans = []
    for candidate in body.candidates:
        plans = plan_arrays(body.plans, candidate.plans)
        scenes.append(with_plans(scene, ready_tracks, plans))
        candidate_plans.append(frozenset(plans))
    return SceneVariants(scenes, modes, candidate_plans)


def check_futures(bodies: Sequence[PredictRequest], tracks: list[list[Track]]) -> None:
    """A batch scene's ``future``: one per known agent, ``horizon_steps`` positions long."""
    for s, (body, scene) in enumerate(zip(bodies, tracks, strict=True)):
        ids = {t.id for t in scene}
        for agent_id, future in (getattr(body, "future", None) or {}).items():
            if agent_id not in ids:
                raise invalid(f"scenes[{s}].future", f"unknown agent id {agent_id!r}")
            if len(future) != body.horizon_steps:
                raise invalid(f"scenes[{s}].future.{agent_id}",
                              f"{len(future)} positions, expected horizon_steps = "
                              f"{body.horizon_steps}")
