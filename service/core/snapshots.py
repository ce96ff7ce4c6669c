"""One snapshot applied to its session, in the steps the data plane runs on its worker
threads (service/core/dataplane.py runs them and the engine call between): check it against
the session and build its scene, make the session's next state, and answer. No step changes
the stored session: the next state is a new one, saved only once the answer is made."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from service.core import scenes_in, scenes_out
from service.core.answers import ModelIdentity, PredictionAnswer, answer_json
from service.core.errors import invalid
from service.core.scenes_in import SceneVariants, Track
from service.core.session_events import viewer_frame
from service.core.session_rules import refusal
from service.core.sessions import Observation, Session, with_noise_sums
from service.schemas import SnapshotRequest
from sfmgnet.contract import ANNOTATION_STEP_S
from sfmgnet.engine import ScenePrediction
from sfmgnet.goals.modes import ModeCalibration
from sfmgnet.goals.tracker import GoalEstimate


@dataclass(frozen=True)
class SnapshotStep:
    """A snapshot checked against its session: its agents, their histories and tracks after
    it, and the scene (None while it waits for the goal estimate, or when nobody is ready)."""

    session: Session
    body: SnapshotRequest
    ids: list[str]
    positions: np.ndarray
    histories: list[list[Observation]]
    tracks: list[Track]
    calibration: ModeCalibration | None
    variants: SceneVariants | None = None


@dataclass(frozen=True)
class SnapshotAnswer:
    """A snapshot's answer, its JSON as REST sends it, and its viewer frame."""

    answer: PredictionAnswer
    json: bytes
    frame: bytes


def checked(session: Session, body: SnapshotRequest, calibration: ModeCalibration | None,
            goal_source: str, window_steps: int, build: bool) -> SnapshotStep:
    """``body`` checked against ``session`` (a ServiceError if it does not follow it) and,
    if ``build``, its scene from the histories as they will be after it (the graph reads no
    IMM goal: the engine can start before the tracker takes the snapshot)."""
    ids, positions = refusal(session, body)
    histories = session.histories_with(body.timestamp, ids, positions)
    tracks = scenes_in.planned_tracks(scenes_in.tracks_from(ids, histories),
                                      scenes_in.plan_ids(body))
    step = SnapshotStep(session, body, ids, positions, histories, tracks, calibration)
    return with_scene(step, None, goal_source, window_steps) if build else step


def with_scene(step: SnapshotStep, estimate: GoalEstimate | None, goal_source: str,
               window_steps: int) -> SnapshotStep:
    """``step`` with its scene's variants, ``estimate`` the tracks' goals (None: the graph
    reads none, and the scene needs no modes)."""
    body = step.body
    obstacles = body.obstacles if body.obstacles is not None else step.session.obstacles
    scene_body = body.model_copy(update={"obstacles": obstacles})
    [scene] = scenes_in.build_scenes(
        [scenes_in.scene_request(step.tracks, body.timestamp, scene_body, estimate)],
        goal_source, window_steps)
    if scene is not None:  # pooled with what the session saw before (its variants too)
        scene = dataclasses.replace(
            scene, noise_history=step.session.noise_history.pooled(body.timestamp))
    variants = (None if scene is None else
                scenes_in.scene_variants(scene, step.tracks, estimate, body, step.calibration))
    return SnapshotStep(step.session, body, step.ids, step.positions, step.histories,
                        step.tracks, step.calibration, variants)


def observed(step: SnapshotStep) -> tuple[Session, GoalEstimate]:
    """The session's next state after the snapshot, and its tracks' goal estimates.

    Raises:
        ServiceError: the tracker refuses the observations (naming ``agents``).
    """
    try:
        after = step.session.observed(step.body.timestamp, step.ids, step.positions,
                                      step.histories, step.body.obstacles)
    except ValueError as error:
        raise invalid("agents", str(error)) from error
    return after, after.tracker.estimate(step.ids)


def with_noise(after: Session, step: SnapshotStep, predictions: list[ScenePrediction]
               ) -> Session:
    """The next state with the snapshot's own noise sums in its history (the plain scene's:
    its variants share its windows); as it was where nothing was predicted."""
    return with_noise_sums(after, step.body.timestamp,
                           predictions[0].noise_sums if predictions else None)


def answered(step: SnapshotStep, after: Session, estimate: GoalEstimate,
             predictions: list[ScenePrediction], model: ModelIdentity) -> SnapshotAnswer:
    """The snapshot's answer, written as JSON once for both its reply and its viewer frame."""
    agents, candidates = scenes_out.answer(step.variants, predictions, step.tracks, estimate,
                                           step.body)
    noise = scenes_out.velocity_noise(
        predictions, step.session.noise_history.pooled_bins(step.body.timestamp))
    answer = PredictionAnswer(after.session_id, step.body.timestamp, ANNOTATION_STEP_S,
                              step.body.frame_id, model, agents, candidates, noise)
    encoded = answer_json(answer)
    return SnapshotAnswer(answer, encoded, viewer_frame(step.body, after.obstacles, encoded))
