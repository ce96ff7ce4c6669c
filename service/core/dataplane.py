"""The service's data plane, transport-neutral: what REST (service/api/) and gRPC
(service/grpc/) both call.

:class:`DataPlane` owns the engine, the scheduler of its calls, the session store, the limits
and the goal settings. Its calls take validated request models (service/schemas.py) and the
caller's identity (``owner``) and return typed answers (service/core/answers.py); a refusal is
a :class:`~service.core.errors.ServiceError` of a kind of the error catalogue, never an HTTP
or gRPC response.

Nothing heavy runs on the event loop: the limits are checked first (service/core/limits.py),
then each request's CPU work (tracks, goal estimates, scenes, answers) runs on worker threads,
a large request's on a pool of its own (service/core/workers.py), and its engine calls on the
scheduler's (service/core/engine_scheduler.py).
Cancelling a call (the client went away) drops its engine work not yet run and stores
nothing. The arranging of data is :mod:`service.core.scenes_in` and
:mod:`service.core.scenes_out`; the prediction is :mod:`sfmgnet.engine`: nothing here computes
physics.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

from service.core import scenes_in, scenes_out
from service.core.answers import (
    BatchAnswer,
    ModelIdentity,
    PredictionAnswer,
    answer_json,
    answer_size,
)
from service.core.engine_scheduler import LATENCY_LANE_AGENTS, EngineCallHook, EngineScheduler
from service.core.errors import (
    NOT_READY,
    SESSION_BUSY,
    ServiceError,
    invalid,
    session_not_found,
    store_unavailable,
)
from service.core.limits import Limits
from service.core.readiness import Readiness
from service.core.scenes_in import HISTORY_LIMIT, SceneVariants, Track
from service.core.scenes_out import SceneAnswer
from service.core.session_events import SessionEvents
from service.core.session_rules import check_session_id, session_state
from service.core.sessions import (
    Session,
    SessionBusyError,
    SessionStore,
    StoreUnavailableError,
    apply_snapshot,
    new_session,
)
from service.core.snapshots import (
    SnapshotAnswer,
    answered,
    checked,
    observed,
    with_noise,
    with_scene,
)
from service.core.stateless_goals import SceneHistoryError, goal_estimates
from service.core.workers import Workers
from service.schemas import BatchRequest, PredictRequest, SessionState, SnapshotRequest
from sfmgnet.config import GoalConfig
from sfmgnet.contract import ANNOTATION_STEP_S
from sfmgnet.engine import Engine, ScenePrediction
from sfmgnet.goals.modes import ModeCalibration
from sfmgnet.goals.tracker import GoalEstimate

logger = logging.getLogger(__name__)
Result = TypeVar("Result")


class DataPlane:
    """The data plane (see the module docstring).

    Args:
        store: the session store; limits: what one request may ask for.
        events: the viewer's streams.
        engine: the loaded engine, or None until :meth:`load` loads one.
        on_engine_call: told of every engine call (metrics).
    """

    def __init__(self, store: SessionStore, limits: Limits, events: SessionEvents,
                 engine: Engine | None = None, goal_config: GoalConfig | None = None,
                 on_engine_call: EngineCallHook | None = None) -> None:
        self.store, self.limits, self.events = store, limits, events
        self.goal_config = goal_config or GoalConfig()
        self.loaded: Engine | None = engine
        self.on_engine_call = on_engine_call
        #: The latency lane's CPU set, when pinned (``service.api.app``'s lifespan sets it).
        self.engine_cpus: frozenset[int] | None = None
        #: The CPUs of the engine's bulk lane (None: the event loop's, which starts it).
        self.bulk_cpus: frozenset[int] | None = None
        self._scheduler: EngineScheduler | None = None
        #: Where requests' CPU work runs: small and large ones apart (service/core/workers.py).
        self.workers = Workers()
        #: What /readyz and gRPC health tell: the model ready, the store answering.
        self.readiness = Readiness(store, lambda: self.model_ready)

    # ------------------------------------------------------------------ life cycle
    async def load(self, model_path: Any, ort_threads: int) -> None:
        """Load and warm up the engine off the event loop, unless one was given."""
        if self.loaded is None:
            self.loaded = await self.in_thread(Engine, model_path, ort_threads)

    async def close(self) -> None:
        """Stop the scheduler's threads and the store's connections (the engine stays)."""
        if self._scheduler is not None:
            await asyncio.to_thread(self._scheduler.close)
            self._scheduler = None
        await self.store.close()
        self.workers.close()

    @property
    def engine(self) -> Engine:
        """The loaded engine; NOT_READY while it loads."""
        if self.loaded is None:
            raise ServiceError(NOT_READY, NOT_READY.example)
        return self.loaded

    @property
    def model_ready(self) -> bool:
        return self.loaded is not None and self.loaded.ready

    def model_info(self) -> ModelIdentity:
        engine = self.engine
        return ModelIdentity("sfmgnet", engine.card.version, engine.sha256)

    def model_card(self) -> dict[str, Any]:
        """The engine's card and what it loaded, and how this process serves it."""
        cpus = None if self.engine_cpus is None else sorted(self.engine_cpus)
        bulk = None if self.bulk_cpus is None else sorted(self.bulk_cpus)
        return {**self.engine.describe(),
                "serving": {"engine_cpus": cpus, "bulk_cpus": bulk,
                            "limits": self.limits.as_json(),
                            "history_points_used": HISTORY_LIMIT}}

    async def in_thread(self, call: Callable[..., Result], *args: Any, bulk: bool = False
                        ) -> Result:
        """``call(*args)`` on a worker thread, off the event loop (``bulk``: a large
        request's, on their own pool: service/core/workers.py)."""
        return await self.workers.run(call, *args, bulk=bulk)

    async def small_step(self, call: Callable[..., Result], *args: Any, bulk: bool = False
                         ) -> Result:
        """A step of a snapshot or an answer: on the event loop's thread when the request is
        small (its steps take about a millisecond), on the large requests' pool when
        ``bulk`` (service/core/workers.py)."""
        return await self.workers.run(call, *args, bulk=bulk, on_loop=True)

    async def as_json(self, answer: PredictionAnswer | BatchAnswer) -> bytes:
        """An answer as JSON, written on a worker thread (a large one on the large pool)."""
        return await self.small_step(answer_json, answer,
                                     bulk=answer_size(answer) > LATENCY_LANE_AGENTS)

    # ------------------------------------------------------------------ sessions
    async def snapshot(self, owner: str, session_id: str, body: SnapshotRequest
                       ) -> SnapshotAnswer:
        """Apply one snapshot to the caller's session (created by its first) and predict its
        agents; a refused (or cancelled) snapshot changes nothing stored."""
        check_session_id(session_id)
        bulk = self.limits.check_snapshot(body) > LATENCY_LANE_AGENTS
        engine = self.engine
        calibration = self.mode_calibration(engine, body.modes, "modes")

        def create() -> Session:
            return new_session(owner, session_id, body.frame_id,
                               [tuple(d) for d in body.destinations], self.goal_config)

        async def apply(session: Session) -> tuple[SnapshotAnswer, Session]:
            return await self.observe_and_predict(session, body, engine, calibration, bulk)

        try:
            answer, saved = await apply_snapshot(self.store, owner, session_id, create, apply)
        except SessionBusyError as error:
            raise ServiceError(SESSION_BUSY, f"{error}; retry") from error
        except StoreUnavailableError as error:
            self.readiness.store_down()
            raise store_unavailable() from error
        self.events.publish(owner, session_id, saved.incarnation, answer.frame)
        return answer

    async def observe_and_predict(self, session: Session, body: SnapshotRequest,
                                  engine: Engine, calibration: ModeCalibration | None,
                                  bulk: bool = False) -> tuple[SnapshotAnswer, Session]:
        """``body``'s answer and the session's next state (service/core/snapshots.py). Unless
        the graph reads IMM goals or the request asks for modes, the engine starts on the
        scene before the tracker takes the snapshot, and both run at once (the tracker's
        update and estimate are about a millisecond of a 20-agent snapshot)."""
        source, window = engine.card.goal_source, engine.window_steps
        early = not reads_imm_goals(engine) and calibration is None
        step = await self.small_step(checked, session, body, calibration, source, window,
                                     early, bulk=bulk)
        pending = self.scene_call(engine, step.variants, body) if early else None
        try:
            after, estimate = await self.small_step(observed, step, bulk=bulk)
            if pending is None:
                step = await self.small_step(with_scene, step, estimate, source, window,
                                             bulk=bulk)
                pending = self.scene_call(engine, step.variants, body)
            predictions = await pending
        finally:
            if pending is not None:  # a refusal, an error or a cancel: drop what is left
                pending.cancel()
        after = with_noise(after, step, predictions)
        answer = await self.small_step(answered, step, after, estimate, predictions,
                                       self.model_info(), bulk=bulk)
        return answer, after

    def scene_call(self, engine: Engine, variants: SceneVariants | None,
                   body: SnapshotRequest) -> asyncio.Future[list[ScenePrediction]]:
        """The engine call of one scene's variants (nothing to call: nobody is ready)."""
        scenes = [] if variants is None else variants.scenes
        return self.engine_call(engine, scenes, scenes_in.module_mask(body.modules))

    async def session_state(self, owner: str, session_id: str) -> SessionState:
        check_session_id(session_id)
        session, _ = await self._store_call(self.store.load(owner, session_id))
        if session is None:
            raise session_not_found(session_id)
        return await self.in_thread(session_state, session,
                                    bulk=len(session.histories) > LATENCY_LANE_AGENTS)

    async def delete(self, owner: str, session_id: str) -> None:
        check_session_id(session_id)
        if not await self._store_call(self.store.delete(owner, session_id)):
            raise session_not_found(session_id)
        self.events.closed(owner, session_id, "deleted")

    async def session_events(self, owner: str, session_id: str) -> Any:
        """The caller's session's event stream (service/core/session_events.py).

        Raises:
            ServiceError: SESSION_NOT_FOUND (none, or another key's), TOO_MANY_STREAMS,
                STREAMS_FULL, STORE_UNAVAILABLE.
        """
        check_session_id(session_id)
        incarnation = await self._store_call(self.store.incarnation(owner, session_id))
        if incarnation is None:
            raise session_not_found(session_id)
        watcher = self.events.open(owner, session_id, incarnation)

        async def incarnation_now() -> str | None:
            try:
                return await self.store.incarnation(owner, session_id)
            except StoreUnavailableError:  # cannot tell: the stream stays
                return incarnation

        return self.events.stream(watcher, incarnation_now)

    async def session_count(self) -> int:
        return await self._store_call(self.store.count())

    async def _store_call(self, awaitable: Any) -> Any:
        try:
            return await awaitable
        except StoreUnavailableError as error:
            self.readiness.store_down()
            raise store_unavailable() from error

    # ------------------------------------------------------------------ stateless
    async def predict(self, body: PredictRequest) -> PredictionAnswer:
        """One scene whose agents bring their own histories."""
        bulk = self.limits.check_stateless([body], lambda _: "", "body") > LATENCY_LANE_AGENTS
        [(agents, candidates, now, noise)] = await self.stateless_answers(
            self.engine, [body], lambda _: "", bulk=bulk)
        return PredictionAnswer(None, now, ANNOTATION_STEP_S, body.frame_id,
                                self.model_info(), agents, candidates, noise)

    async def batch(self, body: BatchRequest) -> BatchAnswer:
        """Many scenes in as few engine calls as the scheduler makes; with futures, each
        agent's ADE/FDE and their means."""
        work = self.limits.check_stateless(body.scenes, lambda s: f"scenes[{s}].", "scenes")
        bulk = work > LATENCY_LANE_AGENTS
        answers = await self.stateless_answers(self.engine, body.scenes,
                                               lambda s: f"scenes[{s}].",
                                               check=scenes_in.check_futures, bulk=bulk)
        return await self.in_thread(scenes_out.batch_answer, body, answers, self.model_info(),
                                    bulk=bulk)

    async def stateless_answers(self, engine: Engine, bodies: Sequence[PredictRequest],
                                prefix_of: Callable[[int], str],
                                check: Callable[[Sequence[PredictRequest], list[list[Track]]],
                                                None] | None = None,
                                bulk: bool = False) -> list[SceneAnswer]:
        """Each stateless scene's answer pieces, goals estimated from the histories: one
        engine call per module mask for every scene's variants, running while the tracker
        goes through the histories unless the graph reads IMM goals or a scene asks for modes
        (whose goals are the IMM's). ``check`` refuses the scenes' tracks (batch futures)."""
        calibrations = [self.mode_calibration(engine, body.modes, f"{prefix_of(i)}modes")
                        for i, body in enumerate(bodies)]
        estimates_first = reads_imm_goals(engine) or any(calibrations)
        prepared = await self.in_thread(self._stateless_scenes, engine, bodies, calibrations,
                                        estimates_first, prefix_of, check, bulk=bulk)
        tracks, nows, estimates, variants = prepared
        pending: list[tuple[list[int], asyncio.Future[list[ScenePrediction]]]] = []
        predictions: dict[int, list[ScenePrediction]] = {}
        try:
            masks = [scenes_in.module_mask(body.modules) for body in bodies]
            for mask in dict.fromkeys(masks):
                picked = [i for i, v in enumerate(variants) if v is not None and masks[i] == mask]
                scenes = [scene for i in picked for scene in variants[i].scenes]  # type: ignore
                pending.append((picked, self.engine_call(engine, scenes, mask)))
            if not estimates_first:
                estimates = await self.in_thread(self.estimates_of, bodies, tracks, prefix_of,
                                                 bulk=bulk)
            for picked, future in pending:
                answered = iter(await future)
                for i in picked:
                    predictions[i] = [next(answered) for _ in variants[i].scenes]  # type: ignore
        finally:
            for _, future in pending:  # a refusal, an error or a cancel: drop what is left
                future.cancel()
        return await self.in_thread(scenes_out.stateless_pieces, bodies, tracks, nows, estimates,
                                    variants, predictions, bulk=bulk)

    def _stateless_scenes(self, engine: Engine, bodies: Sequence[PredictRequest],
                          calibrations: list[ModeCalibration | None], estimates_first: bool,
                          prefix_of: Callable[[int], str], check: Any
                          ) -> tuple[list[list[Track]], list[float],
                                     list[GoalEstimate | None], list[SceneVariants | None]]:
        """(On a worker thread.) The scenes' tracks (every history converted in one call),
        times (``timestamp``, default the latest history time), goal estimates if they come
        first, and variants."""
        every = scenes_in.tracks_from([a.id for body in bodies for a in body.agents],
                                      [a.history for body in bodies for a in body.agents])
        tracks, nows, start = [], [], 0
        for body in bodies:
            scene = every[start:start + len(body.agents)]
            start += len(body.agents)
            tracks.append(scenes_in.planned_tracks(scene, scenes_in.plan_ids(body)))
            nows.append(body.timestamp if body.timestamp is not None
                        else max(float(t.times_s[-1]) for t in scene))
        if check is not None:
            check(bodies, tracks)
        estimates = (self.estimates_of(bodies, tracks, prefix_of) if estimates_first
                     else [None] * len(bodies))
        built = scenes_in.build_scenes(
            [scenes_in.scene_request(t, now, body, estimate) for t, now, body, estimate
             in zip(tracks, nows, bodies, estimates, strict=True)],
            engine.card.goal_source, engine.window_steps)
        variants = [None if scene is None else
                    scenes_in.scene_variants(scene, tracks[i], estimates[i], bodies[i],
                                             calibrations[i]) for i, scene in enumerate(built)]
        return tracks, nows, estimates, variants

    def estimates_of(self, bodies: Sequence[PredictRequest], tracks: list[list[Track]],
                     prefix_of: Callable[[int], str]) -> list[GoalEstimate | None]:
        """The goal estimates of the scenes' histories (one tracker for all, see
        :func:`service.core.stateless_goals.goal_estimates`)."""
        try:
            return goal_estimates(
                [(t, b.destinations) for t, b in zip(tracks, bodies, strict=True)],
                self.goal_config)
        except SceneHistoryError as error:
            raise invalid(f"{prefix_of(error.index)}agents", str(error)) from error

    # ------------------------------------------------------------------ engine plumbing
    def mode_calibration(self, engine: Engine, n_modes: int, field: str
                         ) -> ModeCalibration | None:
        """The card's mode calibration for a request of ``n_modes`` futures (None for 1); a
        graph whose card has none refuses modes, naming ``field``."""
        if n_modes <= 1:
            return None
        if engine.mode_calibration is None:
            raise invalid(field, f"{engine.model_path.name} has no mode calibration in its "
                                 "card (run `sfmgnet calibrate-modes`, then export it)")
        return engine.mode_calibration

    def engine_call(self, engine: Engine, scenes: list[Any], mask: tuple[float, ...]
                    ) -> asyncio.Future[list[ScenePrediction]]:
        """The future of the engine's predictions of ``scenes``, queued now on the scheduler
        while the caller goes on with other work."""
        if self._scheduler is None or self._scheduler.engine is not engine:
            self._scheduler = EngineScheduler(engine, on_call=self.on_engine_call,
                                              cpus=self.engine_cpus,
                                              bulk_cpus=self.bulk_cpus)
        return self._scheduler.submit(scenes, mask)

    @property
    def dropped_scenes(self) -> int:
        """Engine scenes of cancelled requests never run."""
        return 0 if self._scheduler is None else self._scheduler.dropped_scenes


def reads_imm_goals(engine: Engine) -> bool:
    """Whether the graph's goal points come from the IMM tracker. If not (the shipped graphs
    take the observed heading), its scenes need only the histories and the engine runs while
    the tracker works."""
    return engine.card.goal_source == "imm"
