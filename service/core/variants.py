"""The engine scenes one request's scene asks for, and its answer from them: the scene itself
(with the request's plans), one copy per mode (``modes`` > 1) and one copy per candidate
plan, all queued as one engine call. Arranging only: the modes are ranked in
sfmgnet.goals.modes, a plan's clearance is sfmgnet.plans, the rollout is the graph's."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from service.core import scenes_in as inference
from service.core.scenes_in import SceneModes, Track
from service.schemas import SceneFields
from sfmgnet.engine import SceneInput, ScenePrediction
from sfmgnet.goals.modes import GoalModes, ModeCalibration
from sfmgnet.goals.tracker import GoalEstimate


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


def plan_ids(body: SceneFields) -> set[str]:
    """Every agent with a plan in the request or one of its candidates."""
    return {p.id for p in body.plans} | {p.id for c in body.candidates for p in c.plans}


def scene_variants(scene: SceneInput, tracks: Sequence[Track], estimate: GoalEstimate | None,
                   body: SceneFields, calibration: ModeCalibration | None) -> SceneVariants:
    """The variants of ``scene``, built from ``tracks`` (all of the request's, ready or not)
    with their goal estimate (needed for modes)."""
    ready = [i for i, track in enumerate(tracks) if track.ready]
    scenes, modes = [scene], None
    if calibration is not None and estimate is not None:
        copies, modes = inference.mode_scenes(scene, estimate.take(ready), body.modes,
                                              calibration)
        scenes += copies
    ready_tracks = [tracks[i] for i in ready]
    candidate_plans = []
    for candidate in body.candidates:
        plans = inference.plan_arrays(body.plans, candidate.plans)
        scenes.append(inference.with_plans(scene, ready_tracks, plans))
        candidate_plans.append(frozenset(plans))
    return SceneVariants(scenes, modes, candidate_plans)


def answer(variants: SceneVariants | None, predictions: Sequence[ScenePrediction],
           tracks: Sequence[Track], estimate: GoalEstimate | None, body: SceneFields
           ) -> tuple[list[dict[str, Any]], list[dict[str, Any]] | None]:
    """The response's agents and candidates from the variants' predictions (in call order);
    ``variants`` None: no ready track, nothing was predicted."""
    planned = {p.id for p in body.plans}
    if variants is None:
        return inference.agents_out(tracks, None, body.horizon_steps, estimate), (
            [empty_candidate(tracks, body) for _ in body.candidates] if body.candidates
            else None)
    n_modes = 0 if variants.modes is None else variants.modes.probabilities.shape[1]
    found_modes = (None if variants.modes is None
                   else SceneModes(variants.modes, predictions[1:1 + n_modes]))
    agents = inference.agents_out(tracks, predictions[0], body.horizon_steps, estimate,
                                  found_modes, planned)
    candidates = [inference.candidate_out(tracks, prediction, body.horizon_steps, estimate,
                                          ids, body.clearance_m)
                  for ids, prediction in zip(variants.candidate_plans,
                                             predictions[1 + n_modes:], strict=True)]
    return agents, candidates or None


def empty_candidate(tracks: Sequence[Track], body: SceneFields) -> dict[str, Any]:
    """A candidate's answer when no track is ready (nobody to predict)."""
    return {"agents": inference.agents_out(tracks, None, body.horizon_steps, None),
            "min_distance_m": None, "closest_agent": None, "closest_step": None,
            "first_step_within_clearance": None}
