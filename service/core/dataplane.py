"""The service's data plane, transport-neutral: what REST (service/api/routes/) and gRPC
(service/grpc/server.py) both call.

:class:`PredictionService` owns the engine, the batcher that shares engine calls between
requests, the session store and the goal settings. Its calls take validated request models
(service/schemas.py) and the caller's identity (``owner``), and return response bodies in the
REST shape; a refusal is a :class:`~service.core.errors.ServiceError` of a kind of the error
catalogue, never an HTTP or gRPC response. The arranging of data is
:mod:`service.core.scenes_in`; the prediction is :mod:`sfmgnet.engine`: nothing here computes
physics.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable, Sequence
from typing import Any

from starlette.concurrency import run_in_threadpool

from service.core import scenes_in as inference
from service.core.batch_scores import batch_metrics, score_agent
from service.core.engine_scheduler import EngineBatcher
from service.core.errors import (
    NOT_READY,
    SESSION_BUSY,
    ServiceError,
    invalid,
    over_limit,
    session_not_found,
    store_unavailable,
)
from service.core.scenes_in import SceneRequest, Track, tracks_from
from service.core.session_events import SessionEvents, viewer_frame
from service.core.session_rules import refusal, session_state
from service.core.sessions import (
    Session,
    SessionBusyError,
    SessionStore,
    StoreUnavailableError,
    apply_snapshot,
    new_session,
)
from service.core.stateless_goals import SceneHistoryError, goal_estimates
from service.core.variants import SceneVariants, answer, plan_ids, scene_variants
from service.schemas import (
    BatchRequest,
    ModelInfo,
    PredictRequest,
    SceneFields,
    SessionState,
    SnapshotRequest,
)
from sfmgnet.config import GoalConfig
from sfmgnet.engine import Engine, ScenePrediction

logger = logging.getLogger("service")
#: (engine seconds, scenes, requests) of every engine call, for the metrics.
EngineCallHook = Callable[[float, int, int], None]
History = list[tuple[float, float, float]]  # [t [s], x [m], y [m]] rows
#: A scene's response agents and candidates (:func:`service.core.variants.answer`).
Answer = tuple[list[dict[str, Any]], list[dict[str, Any]] | None]


class PredictionService:
    """The data plane (see the module docstring).

    Args:
        store: the session store; max_agents: agents per scene (more: 422).
        engine: the loaded engine, or None until :meth:`start` loads ``model_path``.
        on_engine_call: told of every engine call (metrics).
    """

    def __init__(self, store: SessionStore, max_agents: int, engine: Engine | None = None,
                 goal_config: GoalConfig | None = None,
                 on_engine_call: EngineCallHook | None = None) -> None:
        self.store, self.max_agents = store, max_agents
        self.goal_config = goal_config or GoalConfig()
        self.loaded: Engine | None = engine
        self.on_engine_call = on_engine_call
        #: The engine worker's CPU set, when pinned (``service.api.app``'s lifespan sets it).
        self.engine_cpus: frozenset[int] | None = None
        self._batcher: EngineBatcher | None = None
        #: Who watches which session (the viewer's server-sent events).
        self.events = SessionEvents()

    # ------------------------------------------------------------------ life cycle
    async def load(self, model_path: Any, ort_threads: int) -> None:
        """Load and warm up the engine off the event loop, unless one was given."""
        if self.loaded is None:
            self.loaded = await run_in_threadpool(Engine, model_path, ort_threads)

    async def close(self) -> None:
        """Stop the batcher's worker thread (the engine stays loaded)."""
        if self._batcher is not None:
            await run_in_threadpool(self._batcher.close)
            self._batcher = None

    @property
    def engine(self) -> Engine:
        """The loaded engine; 503 while it loads."""
        if self.loaded is None:
            raise ServiceError(NOT_READY, "the model is still loading")
        return self.loaded

    @property
    def ready(self) -> bool:
        return self.loaded is not None and self.loaded.ready

    def model_info(self) -> ModelInfo:
        engine = self.engine
        return ModelInfo(name="sfmgnet", version=engine.card.version,
                         sha256=engine.sha256)

    def model_card(self) -> dict[str, Any]:
        """The engine's card and what it loaded, and how this process serves it."""
        cpus = None if self.engine_cpus is None else sorted(self.engine_cpus)
        return {**self.engine.describe(), "serving": {"engine_cpus": cpus}}

    # ------------------------------------------------------------------ sessions
    async def snapshot(self, owner: str, session_id: str, body: SnapshotRequest
                       ) -> dict[str, Any]:
        """Apply one snapshot to the caller's session (created by its first) and predict
        its agents; a refused snapshot changes nothing stored."""
        engine = self.engine
        self.check_agent_count(len(body.agents), "agents")

        def create() -> Session:
            return new_session(owner, session_id, body.frame_id,
                               [tuple(d) for d in body.destinations], self.goal_config)

        obstacles: Any = None

        async def apply(session: Session) -> dict[str, Any]:
            nonlocal obstacles
            answer = await self.observe_and_predict(session, body, engine)
            obstacles = session.obstacles
            return answer

        try:
            answer = await apply_snapshot(self.store, owner, session_id, create, apply)
        except SessionBusyError as error:
            raise ServiceError(SESSION_BUSY, f"{error}; retry") from error
        except StoreUnavailableError as error:
            raise store_unavailable() from error
        if self.events.watched(owner, session_id):  # stored: now the viewer may see it
            self.events.publish(owner, session_id, viewer_frame(body, obstacles, answer))
        return answer

    async def session_state(self, owner: str, session_id: str) -> SessionState:
        session, _ = await self._store_call(self.store.load(owner, session_id))
        if session is None:
            raise session_not_found(session_id)
        return session_state(session)

    async def delete(self, owner: str, session_id: str) -> None:
        if not await self._store_call(self.store.delete(owner, session_id)):
            raise session_not_found(session_id)

    async def session_count(self) -> int:
        return await self._store_call(self.store.count())

    async def observe_and_predict(self, session: Session, body: SnapshotRequest,
                                  engine: Engine) -> dict[str, Any]:
        """Apply ``body`` to ``session`` and predict its agents; a refused snapshot changes
        nothing (its queued prediction, if any, is dropped).

        The scene is built from the histories as they will be after this snapshot, so unless
        the graph reads IMM goals the engine starts before the tracker takes the snapshot and
        both run at once (the tracker's update and estimate are about a millisecond of a
        20-agent snapshot)."""
        ids, positions = refusal(session, body)
        histories = session.histories_with(body.timestamp, ids, positions)
        tracks = inference.planned_tracks(tracks_from(ids, histories), plan_ids(body))
        obstacles = body.obstacles if body.obstacles is not None else session.obstacles
        scene_body = body.model_copy(update={"obstacles": obstacles})
        mask = inference.module_mask(body.modules)
        calibration = self.mode_calibration(engine, body.modes, "modes")
        variants: SceneVariants | None = None

        def queued(estimate: Any) -> asyncio.Future[list[ScenePrediction]]:
            nonlocal variants
            scene = self.scenes_of([self.scene_request(tracks, body.timestamp, scene_body,
                                                       estimate)], engine)[0]
            if scene is None:
                return self.engine_call(engine, [], mask)
            variants = scene_variants(scene, tracks, estimate, body, calibration)
            return self.engine_call(engine, variants.scenes, mask)  # one call for them all

        early = not self.reads_imm_goals(engine) and calibration is None
        pending = queued(None) if early else None
        try:
            try:
                session.observe(body.timestamp, ids, positions, histories)
            except ValueError as error:
                raise invalid("agents", str(error)) from error
            if body.obstacles is not None:
                session.obstacles = body.obstacles
            estimate = session.tracker.estimate(ids)
            if pending is None:
                pending = queued(estimate)
            predictions = await pending
        finally:
            if pending is not None:  # a refusal or an error: drop what nobody will read
                pending.cancel()  # (nothing once it is done)
        agents, candidates = answer(variants, predictions, tracks, estimate, body)
        return inference.prediction_body(body.timestamp, agents, self.model_info(),
                                         session_id=session.session_id,
                                         frame_id=body.frame_id, candidates=candidates)

    # ------------------------------------------------------------------ stateless
    async def predict(self, body: PredictRequest) -> dict[str, Any]:
        """One scene whose agents bring their own histories."""
        engine = self.engine
        [(tracks, now)] = self.tracks_of([body], lambda _: "agents")
        answers = await self.stateless_predictions([body], [(tracks, now)], lambda _: "agents",
                                                   engine)
        agents, candidates = answers[0]
        return inference.prediction_body(now, agents, self.model_info(),
                                         frame_id=body.frame_id, candidates=candidates)

    async def batch(self, body: BatchRequest) -> dict[str, Any]:
        """Many scenes in one batched engine call; with futures, each agent's ADE/FDE and
        their means."""
        engine = self.engine
        parsed = self.tracks_of(body.scenes, lambda s: f"scenes[{s}].agents")
        for s, (scene_body, (tracks, _)) in enumerate(zip(body.scenes, parsed, strict=True)):
            ids = {t.id for t in tracks}
            for agent_id, future in (scene_body.future or {}).items():
                if agent_id not in ids:
                    raise invalid(f"scenes[{s}].future", f"unknown agent id {agent_id!r}")
                if len(future) != scene_body.horizon_steps:
                    raise invalid(f"scenes[{s}].future.{agent_id}",
                                  f"{len(future)} positions, expected horizon_steps = "
                                  f"{scene_body.horizon_steps}")
        answers = await self.stateless_predictions(body.scenes, parsed,
                                                   lambda s: f"scenes[{s}].agents", engine)
        model = self.model_info()
        results, scored, scene_metrics = [], [], []
        for scene_body, (_, now), (agents, candidates) in zip(body.scenes, parsed, answers,
                                                              strict=True):
            scene_scored = [score_agent(agent, (scene_body.future or {}).get(agent["id"]))
                            for agent in agents]
            scene_scored = [a for a in scene_scored if a is not None]
            scored += scene_scored
            scene_metrics.append(batch_metrics(scene_scored))
            results.append(inference.prediction_body(now, agents, model,
                                                     frame_id=scene_body.frame_id,
                                                     candidates=candidates))
        return {"results": results, "metrics": batch_metrics(scored),
                "scene_metrics": scene_metrics}

    def tracks_of(self, bodies: Sequence[PredictRequest], field_of: Callable[[int], str]
                  ) -> list[tuple[list[Track], float]]:
        """Each scene's tracks and its time (``timestamp``, default its latest history
        time), every history converted in one call; ``field_of(i)`` names scene i's agents."""
        for s, body in enumerate(bodies):
            self.check_agent_count(len(body.agents), field_of(s))
        every = tracks_from([a.id for body in bodies for a in body.agents],
                            [a.history for body in bodies for a in body.agents])
        parsed, start = [], 0
        for body in bodies:
            tracks = every[start:start + len(body.agents)]
            start += len(body.agents)
            now = body.timestamp if body.timestamp is not None else max(
                float(t.times_s[-1]) for t in tracks)
            parsed.append((tracks, now))
        return parsed

    def estimates_of(self, bodies: Sequence[PredictRequest], tracks: list[list[Track]],
                     field_of: Callable[[int], str]) -> list[Any]:
        """The goal estimates of the scenes' histories (one tracker for all, see
        :func:`service.core.stateless_goals.goal_estimates`); ``field_of(i)`` names scene i's
        agents."""
        try:
            return goal_estimates(
                [(t, b.destinations) for t, b in zip(tracks, bodies, strict=True)],
                self.goal_config)
        except SceneHistoryError as error:
            raise invalid(field_of(error.index), str(error)) from error

    async def stateless_predictions(self, bodies: Sequence[PredictRequest],
                                    parsed: list[tuple[list[Track], float]],
                                    field_of: Callable[[int], str], engine: Engine
                                    ) -> list[Answer]:
        """Each stateless scene's answer (agents and candidates,
        :func:`service.core.variants.answer`), goals estimated from the histories: one
        engine call per module mask for every scene's variants, running while the tracker
        goes through the histories unless the graph reads IMM goals or a scene asks for modes
        (whose goals are the IMM's)."""
        parsed = [(inference.planned_tracks(tracks, plan_ids(body)), now)
                  for body, (tracks, now) in zip(bodies, parsed, strict=True)]
        histories = [tracks for tracks, _ in parsed]
        calibrations = [self.mode_calibration(engine, body.modes, sibling(field_of(i), "modes"))
                        for i, body in enumerate(bodies)]
        estimates_first = self.reads_imm_goals(engine) or any(calibrations)
        estimates = (self.estimates_of(bodies, histories, field_of) if estimates_first
                     else [None] * len(bodies))
        built = self.scenes_of([self.scene_request(tracks, now, body, estimate) for
                                body, (tracks, now), estimate in
                                zip(bodies, parsed, estimates, strict=True)], engine)
        variants = [None if scene is None else
                    scene_variants(scene, histories[i], estimates[i], bodies[i],
                                   calibrations[i]) for i, scene in enumerate(built)]
        masks = [inference.module_mask(body.modules) for body in bodies]
        pending: list[tuple[list[int], asyncio.Future[list[ScenePrediction]]]] = []
        predictions: dict[int, list[ScenePrediction]] = {}
        try:
            for mask in set(masks):
                picked = [i for i, v in enumerate(variants) if v is not None and masks[i] == mask]
                scenes = [scene for i in picked for scene in variants[i].scenes]  # type: ignore
                pending.append((picked, self.engine_call(engine, scenes, mask)))
            if not estimates_first:
                estimates = self.estimates_of(bodies, histories, field_of)
            for picked, future in pending:
                answered = iter(await future)
                for i in picked:
                    predictions[i] = [next(answered) for _ in variants[i].scenes]  # type: ignore
        finally:
            for _, future in pending:  # a refusal or an error: drop what nobody will read
                future.cancel()
        return [answer(variants[i], predictions.get(i, []), tracks, estimates[i], body)
                for i, (body, (tracks, _)) in enumerate(zip(bodies, parsed, strict=True))]

    def mode_calibration(self, engine: Engine, n_modes: int, field: str) -> Any:
        """The card's mode calibration for a request of ``n_modes`` futures (None for 1); a
        graph whose card has none refuses modes with a 422 naming ``field``."""
        if n_modes <= 1:
            return None
        if engine.mode_calibration is None:
            raise invalid(field, f"{engine.model_path.name} has no mode calibration in its "
                                 "card (run `sfmgnet calibrate-modes`, then export it)")
        return engine.mode_calibration

    # ------------------------------------------------------------------ engine plumbing
    def check_agent_count(self, count: int, field: str) -> None:
        if count > self.max_agents:
            raise over_limit(field, count, "agents", self.max_agents, "max_agents")

    def engine_call(self, engine: Engine, scenes: list[Any], mask: tuple[float, ...]
                    ) -> asyncio.Future[list[ScenePrediction]]:
        """The future of the engine's predictions of ``scenes``, queued now on the batcher:
        off the event loop, sharing one call with whatever other requests are waiting
        (service/core/engine_scheduler.py), while the caller goes on with other work."""
        if self._batcher is None or self._batcher.engine is not engine:
            self._batcher = EngineBatcher(engine, on_call=self.on_engine_call,
                                          cpus=self.engine_cpus)
        return self._batcher.submit(scenes, mask)

    @staticmethod
    def goal_source(engine: Engine) -> str:
        return engine.card.goal_source

    def reads_imm_goals(self, engine: Engine) -> bool:
        """Whether the graph's goal points come from the IMM tracker. If not (the shipped
        graphs take the observed heading), its scenes need only the histories and the engine
        runs while the tracker works."""
        return self.goal_source(engine) == "imm"

    @staticmethod
    def scene_request(tracks: list[Track], now: float, body: SceneFields, estimate: Any
                      ) -> SceneRequest | None:
        """The ready tracks of ``tracks`` as a scene to build, or None if none is ready."""
        rows = [i for i, t in enumerate(tracks) if t.ready]
        if not rows:
            return None
        sub = None if estimate is None else estimate.take(rows)
        return SceneRequest([tracks[i] for i in rows], now, body.groups, body.obstacles, sub,
                            inference.plan_arrays(body.plans))

    def scenes_of(self, requests: list[SceneRequest | None], engine: Engine) -> list[Any]:
        """The engine scenes of ``requests`` (None stays None), built in one call."""
        built = iter(inference.build_scenes([r for r in requests if r is not None],
                                            self.goal_source(engine), engine.window_steps))
        return [None if r is None else next(built) for r in requests]

    async def _store_call(self, awaitable: Any) -> Any:
        try:
            return await awaitable
        except StoreUnavailableError as error:
            raise store_unavailable() from error


def sibling(field: str, name: str) -> str:
    """The field ``name`` beside ``field``: ("scenes[2].agents", "modes") → "scenes[2].modes"."""
    parent, dot, _ = field.rpartition(".")
    return f"{parent}{dot}{name}"

