"""From the engine's predictions back to typed answers (service/core/answers.py): each agent's
trajectory, forces, goal and modes, each candidate's futures and clearance, a batch scene's
scores. Arranging only: a plan's clearance is :mod:`sfmgnet.plans`, the errors are
:mod:`sfmgnet.evaluate.metrics`; the way in is :mod:`service.core.scenes_in`."""

from __future__ import annotations

from collections.abc import Collection, Iterator, Sequence
from dataclasses import dataclass, replace
from itertools import repeat

import numpy as np

from service.core.answers import (
    AgentAnswer,
    BatchAnswer,
    BatchMetricsAnswer,
    CandidateAnswer,
    GoalAnswer,
    ModeAnswer,
    ModelIdentity,
    NoiseAnswer,
    PredictionAnswer,
)
from service.core.scenes_in import SceneVariants, Track
from service.schemas import BatchRequest, PredictRequest, SceneFields
from sfmgnet.contract import ANNOTATION_STEP_S, PREDICTED_FORCES
from sfmgnet.engine import ScenePrediction
from sfmgnet.evaluate.metrics import mode_displacement_errors
from sfmgnet.goals.modes import GoalModes
from sfmgnet.goals.tracker import GoalEstimate
from sfmgnet.plans import plan_clearance
from sfmgnet.tracks import MIN_OBSERVATIONS

#: A stateless scene's answer pieces: (agents, candidates, timestamp [s]).
SceneAnswer = tuple[tuple[AgentAnswer, ...], tuple[CandidateAnswer, ...] | None, float,
                    NoiseAnswer | None]


@dataclass(frozen=True)
class SceneModes:
    """A scene's M futures per agent: ``predictions[m]`` is the rollout of every agent toward
    its own m-th mode (``modes.goal_points[:, m]``)."""

    modes: GoalModes
    predictions: Sequence[ScenePrediction]


def forces_of(forces: np.ndarray) -> dict[str, np.ndarray]:
    """One agent's (h, 5, 2) forces [m/s²] by name, each a contiguous (h, 2) array."""
    return {name: np.ascontiguousarray(forces[:, k]) for k, name in enumerate(PREDICTED_FORCES)}


def modes_out(found: SceneModes, row: int, horizon: int
              ) -> tuple[tuple[ModeAnswer, ...], float]:
    """The ``modes`` and ``mode_remainder`` of a scene's ready agent ``row``."""
    modes = tuple(ModeAnswer(float(found.modes.probabilities[row, m]),
                             prediction.positions[row, :horizon],
                             None if prediction.covariance is None
                             else np.ascontiguousarray(prediction.covariance[row, :horizon]),
                             forces_of(prediction.forces[row, :horizon]))
                  for m, prediction in enumerate(found.predictions))
    return modes, float(found.modes.remainder[row])


def covariance_rows(prediction: ScenePrediction, horizon: int) -> np.ndarray:
    """(A, h, 3) C-contiguous covariances of the first ``horizon`` steps (orjson writes
    contiguous rows)."""
    return np.ascontiguousarray(prediction.covariance[:, :horizon])  # type: ignore[index]


def goals_out(estimate: GoalEstimate | None, n_tracks: int) -> list[GoalAnswer | None]:
    """The reported goal of each of ``n_tracks`` rows of ``estimate``: None where the tracker
    is not ready, or lost the track numerically (a value that is not finite)."""
    if estimate is None:
        return [None] * n_tracks
    position, direction = estimate.goal_most_likely, estimate.direction
    probability = estimate.probability
    usable = (estimate.ready & np.isfinite(position).all(-1) & np.isfinite(direction).all(-1)
              & np.isfinite(probability))
    return [GoalAnswer(tuple(p), tuple(d), q) if ok else None  # type: ignore[arg-type]
            for ok, p, d, q in zip(usable.tolist(), position.tolist(), direction.tolist(),
                                   probability.tolist(), strict=True)]


def warming_up(agent_id: str, observations: int) -> AgentAnswer:
    missing = MIN_OBSERVATIONS - observations
    return AgentAnswer(agent_id, "warming_up", needs=(
        f"{missing} more observation{'s' if missing > 1 else ''} (at least "
        f"{MIN_OBSERVATIONS} positions at distinct times)"))


def agents_out(tracks: Sequence[Track], prediction: ScenePrediction | None, horizon: int,
               estimate: GoalEstimate | None, found_modes: SceneModes | None = None,
               planned: Collection[str] = (), with_forces: bool = True
               ) -> tuple[AgentAnswer, ...]:
    """The answer's agents, in ``tracks`` order: the ready ones are the rows of
    ``prediction`` in order, the others warming up; ``with_forces`` False: trajectories only
    (a candidate's agents). Trajectories and forces stay numpy views of the engine's arrays.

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
    spreads: Iterator[np.ndarray | None] = iter(())
    if prediction is not None:
        spreads = (iter(covariance_rows(prediction, horizon))
                   if prediction.covariance is not None else repeat(None))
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
        trajectory, agent_forces = next(rows)
        covariance = next(spreads)
        if track.id in planned:  # its plan, as the rollout followed it
            out.append(AgentAnswer(track.id, "planned", trajectory=trajectory, goal=goal))
        else:
            modes, remainder = (modes_out(found_modes, row, horizon) if found_modes is not None
                                else (None, None))
            out.append(AgentAnswer(
                track.id, "predicted", trajectory=trajectory, covariance=covariance,
                forces=None if agent_forces is None else dict(zip(PREDICTED_FORCES,
                                                                  agent_forces, strict=True)),
                goal=goal,
                modes=modes, mode_remainder=remainder))
        row += 1
    return tuple(out)


def candidate_out(tracks: Sequence[Track], prediction: ScenePrediction, horizon: int,
                  planned: Collection[str], clearance_m: float) -> CandidateAnswer:
    """Everyone's futures under one candidate plan (their trajectories: a planner weighing
    eight plans needs no eight sets of forces, 0.5 MB of JSON for 21 agents) and its
    clearance (sfmgnet.plans) over the ``horizon`` steps returned."""
    ready = [t for t in tracks if t.ready]
    is_planned = np.array([t.id in planned for t in ready], bool)
    found = plan_clearance(prediction.positions[:, :horizon], is_planned, clearance_m)
    nobody = found.closest_person < 0
    # Trajectories only: forces and goals are the request's own answer.
    agents = agents_out(tracks, prediction, horizon, None, planned=planned, with_forces=False)
    return CandidateAnswer(agents, None if nobody else found.min_distance_m,
                           None if nobody else ready[found.closest_person].id,
                           None if nobody else found.closest_step, found.first_step_within)


def empty_candidate(tracks: Sequence[Track], body: SceneFields) -> CandidateAnswer:
    """A candidate's answer when no track is ready (nobody to predict)."""
    return CandidateAnswer(agents_out(tracks, None, body.horizon_steps, None), None, None,
                           None, None)


def velocity_noise(predictions: Sequence[ScenePrediction], history_snapshots: int = 0
                   ) -> NoiseAnswer | None:
    """The plain scene's noise statistic (its variants share its windows); None where nothing
    was predicted or the graph states none."""
    if not predictions or predictions[0].noise_ratio is None:
        return None
    return NoiseAnswer(predictions[0].noise_ratio, history_snapshots)


def answer(variants: SceneVariants | None, predictions: Sequence[ScenePrediction],
           tracks: Sequence[Track], estimate: GoalEstimate | None, body: SceneFields
           ) -> tuple[tuple[AgentAnswer, ...], tuple[CandidateAnswer, ...] | None]:
    """A scene's agents and candidates from its variants' predictions (in call order);
    ``variants`` None: no ready track, nothing was predicted."""
    planned = {p.id for p in body.plans}
    if variants is None:
        return agents_out(tracks, None, body.horizon_steps, estimate), (
            tuple(empty_candidate(tracks, body) for _ in body.candidates) or None)
    n_modes = 0 if variants.modes is None else variants.modes.probabilities.shape[1]
    found_modes = (None if variants.modes is None
                   else SceneModes(variants.modes, predictions[1:1 + n_modes]))
    agents = agents_out(tracks, predictions[0], body.horizon_steps, estimate, found_modes,
                        planned)
    candidates = tuple(candidate_out(tracks, prediction, body.horizon_steps, ids,
                                     body.clearance_m)
                       for ids, prediction in zip(variants.candidate_plans,
                                                  predictions[1 + n_modes:], strict=True))
    return agents, candidates or None


def scored_agent(agent: AgentAnswer, future: Sequence[Sequence[float]] | None
                 ) -> AgentAnswer | None:
    """``agent`` with its ADE/FDE against its true ``future`` (and min ADE/FDE over its
    modes); None when there is nothing to score."""
    if future is None or agent.trajectory is None:
        return None
    truth = np.asarray(future, dtype=np.float64)[None]  # (1, h, 2)
    ade, fde = mode_displacement_errors(agent.trajectory[None, None], truth)
    if not agent.modes:
        return replace(agent, ade_m=float(ade[0, 0]), fde_m=float(fde[0, 0]))
    futures = np.stack([m.trajectory for m in agent.modes])[None]  # (1, M, h, 2)
    mode_ade, mode_fde = mode_displacement_errors(futures, truth)
    return replace(agent, ade_m=float(ade[0, 0]), fde_m=float(fde[0, 0]),
                   min_ade_m=float(mode_ade.min()), min_fde_m=float(mode_fde.min()))


def batch_metrics(scored_agents: Sequence[AgentAnswer]) -> BatchMetricsAnswer:
    """Means over the scored agents (min_*: over those with modes)."""
    def mean(values: list[float | None]) -> float | None:
        present = [v for v in values if v is not None]
        return float(np.mean(present)) if present else None

    return BatchMetricsAnswer(mean([a.ade_m for a in scored_agents]),
                              mean([a.fde_m for a in scored_agents]), len(scored_agents),
                              mean([a.min_ade_m for a in scored_agents]),
                              mean([a.min_fde_m for a in scored_agents]))


def stateless_pieces(bodies: Sequence[PredictRequest], tracks: list[list[Track]],
                     nows: list[float], estimates: list[GoalEstimate | None],
                     variants: list[SceneVariants | None],
                     predictions: dict[int, list[ScenePrediction]]) -> list[SceneAnswer]:
    """(On a worker thread.) Each scene's agents, candidates and time."""
    out = []
    for i, body in enumerate(bodies):
        found = predictions.get(i, [])
        agents, candidates = answer(variants[i], found, tracks[i], estimates[i], body)
        out.append((agents, candidates, nows[i], velocity_noise(found)))
    return out


def batch_answer(body: BatchRequest, answers: list[SceneAnswer], model: ModelIdentity
                 ) -> BatchAnswer:
    """(On a worker thread.) The batch's results, each agent with a future scored."""
    results, every, per_scene = [], [], []
    for scene, (agents, candidates, now, noise) in zip(body.scenes, answers, strict=True):
        futures = scene.future or {}
        by_id = {a.id: s for a in agents
                 if (s := scored_agent(a, futures.get(a.id))) is not None}
        agents = tuple(by_id.get(a.id, a) for a in agents)
        every += by_id.values()
        per_scene.append(batch_metrics(list(by_id.values())))
        results.append(PredictionAnswer(None, now, ANNOTATION_STEP_S, scene.frame_id, model,
                                        agents, candidates, noise))
    return BatchAnswer(tuple(results), batch_metrics(every), tuple(per_scene))
