"""The FastAPI application: routes, limits, auth, metrics. Routes only arrange data; the
prediction is :mod:`sfmgnet.engine`, the arranging :mod:`service.inference`."""

from __future__ import annotations

import hmac
import itertools
import json
import logging
import time
from collections.abc import Callable, Coroutine
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import orjson
from fastapi import Body, Depends, FastAPI, Request, Response
from fastapi import Path as PathParam
from fastapi.exceptions import RequestValidationError
from fastapi.routing import APIRoute
from fastapi_offline import FastAPIOffline
from prometheus_client import (
    CONTENT_TYPE_LATEST,
    CollectorRegistry,
    Counter,
    Gauge,
    Histogram,
    generate_latest,
)
from prometheus_client.core import CounterMetricFamily
from starlette.concurrency import run_in_threadpool
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

import sfmgnet
from service import inference
from service.allocator import raise_malloc_thresholds
from service.batcher import EngineBatcher
from service.inference import Track
from service.problems import (
    PROBLEM_MEDIA_TYPE,
    Problem,
    handle_http,
    handle_problem,
    handle_unexpected,
    handle_validation,
    invalid,
    problem_response,
)
from service.redis_store import RedisSessionStore, StoreUnavailableError
from service.schemas import (
    MAX_SPEED_MPS,
    BatchRequest,
    BatchResponse,
    ModelInfo,
    PredictionResponse,
    PredictRequest,
    SessionState,
    SnapshotRequest,
    TrackState,
)
from service.sessions import SessionStore
from service.settings import Settings
from sfmgnet.config import GoalConfig
from sfmgnet.contract import DEFAULT_GOAL_SOURCE
from sfmgnet.engine import Engine, allowed_cpus, set_thread_cpus

logger = logging.getLogger("service")
EXAMPLES = Path(__file__).parent / "examples"
SESSION_ID_PATTERN = r"^[A-Za-z0-9._~-]{1,64}$"
#: Compare-and-set attempts of a snapshot against the shared store before answering 503.
SHARED_STORE_ATTEMPTS = 8
SessionId = Annotated[str, PathParam(pattern=SESSION_ID_PATTERN,
                                     description="1-64 of A-Z a-z 0-9 . _ ~ -")]


def _example(name: str) -> dict[str, Any]:
    return json.loads((EXAMPLES / name).read_text())


def route_template(scope: Scope) -> str:
    """The route label of a handled request: the API route's template, which FastAPI records
    in the scope; for a plain Starlette route (the schema, ``/openapi.json``) or a mount (the
    docs assets), which record only their endpoint, the first path segment, with ``/{path}``
    for what lies below it; "unmatched" where nothing matched."""
    route = scope.get("route")
    if route is not None:
        return str(route.path)
    if "endpoint" not in scope:
        return "unmatched"
    _, first, *rest = str(scope["path"]).split("/", 2)
    return f"/{first}" + ("/{path}" if rest else "")


class RequestMetrics:
    """Count and time every HTTP request by route template and status (pure ASGI: Starlette's
    ``BaseHTTPMiddleware`` ran each request through an extra task and memory stream, about
    1 ms of a 20-agent snapshot here)."""

    def __init__(self, app: ASGIApp, requests: Counter, latency: Histogram) -> None:
        self.app, self.requests, self.latency = app, requests, latency

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = time.perf_counter()
        status = 500  # an exception escaping the app is answered 500 further out

        async def send_noting_status(message: Message) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = message["status"]
            await send(message)

        try:
            await self.app(scope, receive, send_noting_status)
        finally:
            template = route_template(scope)
            self.requests.labels(template, scope["method"], str(status)).inc()
            self.latency.labels(template).observe(time.perf_counter() - started)


class BodyLimit:
    """Refuse bodies over ``limit`` bytes with 413 and non-JSON POST bodies with 415, before
    any route reads them (pure ASGI, so a chunked body is counted as it streams)."""

    def __init__(self, app: ASGIApp, limit: int) -> None:
        self.app, self.limit = app, limit

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["method"] not in ("POST", "PUT", "PATCH"):
            await self.app(scope, receive, send)
            return
        headers = {k.decode().lower(): v.decode() for k, v in scope["headers"]}
        path = scope["path"]
        media = headers.get("content-type", "").split(";")[0].strip().lower()
        if media != "application/json":
            await problem_response(Problem(
                415, "Unsupported media type",
                f"content-type must be application/json, got {media or 'none'}"), path)(
                scope, receive, send)
            return
        declared = headers.get("content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.limit:
            await self._too_large(scope, receive, send, path)
            return
        chunks, size = [], 0
        while True:
            message = await receive()
            if message["type"] == "http.disconnect":
                return
            chunks.append(message.get("body", b""))
            size += len(chunks[-1])
            if size > self.limit:
                await self._too_large(scope, receive, send, path)
                return
            if not message.get("more_body", False):
                break
        body = b"".join(chunks)
        sent = False

        async def replay() -> Message:
            nonlocal sent
            if sent:
                return await receive()
            sent = True
            return {"type": "http.request", "body": body, "more_body": False}

        await self.app(scope, replay, send)

    async def _too_large(self, scope: Scope, receive: Receive, send: Send, path: str) -> None:
        await problem_response(Problem(413, "Request too large",
                                       f"body over the limit of {self.limit} bytes"), path)(
            scope, receive, send)


class _EvictionCollector:
    def __init__(self, store: SessionStore) -> None:
        self.store = store

    def collect(self):
        family = CounterMetricFamily("sfmgnet_sessions_evicted", "sessions dropped",
                                     labels=["reason"])
        for reason, count in self.store.evicted.items():
            family.add_metric([reason], count)
        yield family


class _OrjsonRequest(Request):
    """A request whose JSON body orjson parses (a 1000-agent batch: 4.8 ms instead of the
    stdlib's 7.8). Bodies orjson refuses go to the stdlib parser, so NaN and Infinity literals
    still reach validation, which names the field, and broken JSON gets FastAPI's usual 422."""

    async def json(self) -> Any:
        if not hasattr(self, "_json"):
            body = await self.body()
            try:
                self._json = orjson.loads(body)
            except orjson.JSONDecodeError:
                self._json = json.loads(body)
        return self._json


class OrjsonRoute(APIRoute):
    """Routes whose bodies are parsed by :class:`_OrjsonRequest`."""

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        handler = super().get_route_handler()

        async def route(request: Request) -> Response:
            return await handler(_OrjsonRequest(request.scope, request.receive))

        return route


def json_body(body: dict[str, Any]) -> Response:
    """A response body built as a dict (see :func:`service.inference.agents_out`) as JSON.

    Returning pydantic models let FastAPI dump them to Python objects, validate them again and
    encode them with the stdlib json: 7 ms of a 20-agent snapshot and most of a batch. The
    bodies are built in the models' shape instead (a test validates them against the models,
    which the routes' ``response_model`` still documents) and written by orjson.
    """
    return Response(inference.json_bytes(body), media_type="application/json")


def pin_event_loop(engine_cpu: int, allowed: frozenset[int] | None) -> frozenset[int] | None:
    """Move the calling thread (the event loop's) off ``engine_cpu``, and return the CPU set
    for the engine's worker thread; None where the OS cannot pin threads.

    Raises:
        ValueError: ``engine_cpu`` is not one of ``allowed`` or leaves no other CPU.
    """
    if allowed is None:
        logger.warning("engine_cpu=%d: this OS cannot pin threads; not pinned", engine_cpu)
        return None
    if engine_cpu not in allowed or len(allowed) < 2:
        raise ValueError(f"engine_cpu {engine_cpu}: this process runs on CPUs "
                         f"{sorted(allowed)}; it must be one of them and leave another for "
                         "the event loop")
    set_thread_cpus(allowed - {engine_cpu})
    logger.info("engine worker on CPU %d, event loop on %s", engine_cpu,
                sorted(allowed - {engine_cpu}))
    return frozenset({engine_cpu})


def create_app(settings: Settings | None = None, engine: Engine | None = None) -> FastAPI:
    """The service. ``engine`` may be given (tests share one); else it loads at startup."""
    settings = settings or Settings.from_env()
    registry = CollectorRegistry()
    requests = Counter("sfmgnet_requests", "HTTP requests", ["route", "method", "status"],
                       registry=registry)
    latency = Histogram("sfmgnet_request_seconds", "request latency", ["route"],
                        registry=registry,
                        buckets=(0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5))
    inference_time = Histogram("sfmgnet_inference_seconds", "engine time per call",
                               registry=registry,
                               buckets=(0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.25, 1, 5))
    batched_requests = Histogram("sfmgnet_engine_call_requests",
                                 "requests whose scenes shared one engine call",
                                 registry=registry, buckets=(1, 2, 4, 8, 16, 32, 64, 128))

    def engine_call_done(seconds: float, _scenes: int, n_requests: int) -> None:
        inference_time.observe(seconds)
        batched_requests.observe(n_requests)
    shared = settings.session_store != "memory"
    if shared:
        store: Any = RedisSessionStore(settings.session_store, settings.session_ttl_s,
                                       GoalConfig())
    else:
        store = SessionStore(settings.session_ttl_s, settings.max_sessions, GoalConfig())
        Gauge("sfmgnet_sessions", "live sessions", registry=registry).set_function(
            lambda: len(store))
    registry.register(_EvictionCollector(store))

    async def store_call(awaitable):
        try:
            return await awaitable
        except StoreUnavailableError as error:
            raise Problem(503, "Session store unavailable", "the shared session store did "
                          "not answer; nothing was changed, retry later",
                          headers={"Retry-After": "1"}) from error

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        if settings.malloc_mmap_threshold_mib and (
                why := raise_malloc_thresholds(settings.malloc_mmap_threshold_mib)):
            logger.info("malloc thresholds left as they are: %s", why)
        if app.state.engine is None:
            app.state.engine = await run_in_threadpool(
                Engine, settings.model_path, settings.ort_threads)
        loop_cpus = allowed_cpus()  # the event loop's, restored at shutdown
        if settings.engine_cpu is not None:
            app.state.engine_cpus = pin_event_loop(settings.engine_cpu, loop_cpus)
        grpc_server = None
        try:
            if settings.grpc_port is not None:
                from service.grpc_server import start_grpc

                grpc_server = await start_grpc(app, settings.grpc_host, settings.grpc_port)
                logger.info("gRPC on %s:%d", settings.grpc_host, settings.grpc_port)
            yield
        finally:
            if grpc_server is not None:
                await grpc_server.stop(grace=5)
            if app.state.batcher is not None:
                await run_in_threadpool(app.state.batcher.close)
                app.state.batcher = None
            if app.state.engine_cpus is not None:
                set_thread_cpus(loop_cpus)
                app.state.engine_cpus = None

    app = FastAPIOffline(
        title="SFMGNet", version=sfmgnet.__version__, lifespan=lifespan,
        description="Pedestrian trajectory prediction with a physics-informed network (social "
                    "force model with groups). Positions in metres in the client's ground-plane "
                    "frame, time in seconds; horizons of up to 12 steps of 0.4 s with the "
                    "per-force breakdown. Errors are RFC 9457 problem+json.")
    app.router.route_class = OrjsonRoute
    app.state.engine, app.state.store, app.state.settings = engine, store, settings
    app.state.batcher = None
    app.state.engine_cpus = None  # the engine worker's CPU set, when pinned
    app.add_exception_handler(Problem, handle_problem)
    app.add_exception_handler(RequestValidationError, handle_validation)
    app.add_exception_handler(StarletteHTTPException, handle_http)
    app.add_exception_handler(Exception, handle_unexpected)

    app.add_middleware(RequestMetrics, requests=requests, latency=latency)
    app.add_middleware(BodyLimit, limit=settings.max_body_bytes)

    def engine_of() -> Engine:
        current = app.state.engine
        if current is None:
            raise Problem(503, "Not ready", "the model is still loading")
        return current

    async def authorized(request: Request) -> None:
        keys = settings.api_keys
        if not keys:
            return
        header = request.headers.get("authorization", "")
        scheme, _, token = header.partition(" ")
        token_bytes = token.strip().encode()
        matches = [hmac.compare_digest(token_bytes, k.encode()) for k in keys]
        if scheme.lower() != "bearer" or not any(matches):
            raise Problem(401, "Unauthorized", "a valid 'Authorization: Bearer <key>' header "
                          "is required", headers={"WWW-Authenticate": "Bearer"})

    def model_info(engine: Engine) -> ModelInfo:
        return ModelInfo(name="sfmgnet", version=str(engine.card.get("version", "")),
                         sha256=engine.sha256)

    def check_agent_count(count: int, field: str = "agents") -> None:
        if count > settings.max_agents:
            raise invalid(field, f"{count} agents, the limit is {settings.max_agents}")

    def engine_call(engine: Engine, scenes: list, mask: tuple[float, ...]) -> Any:
        """The future of the engine's predictions of ``scenes``, queued now on the batcher:
        off the event loop, sharing one call with whatever other requests are waiting
        (service/batcher.py), while the caller goes on with other work."""
        batcher = app.state.batcher
        if batcher is None or batcher.engine is not engine:
            batcher = app.state.batcher = EngineBatcher(engine, on_call=engine_call_done,
                                                        cpus=app.state.engine_cpus)
        return batcher.submit(scenes, mask)

    def goal_source(engine: Engine) -> str:
        return str(engine.card.get("goal_source", DEFAULT_GOAL_SOURCE))

    def reads_imm_goals(engine: Engine) -> bool:
        """Whether the graph's goal points come from the IMM tracker. If not (the shipped
        graphs take the observed heading), its scenes need only the histories and the engine
        runs while the tracker works."""
        return goal_source(engine) == "imm"

    def scene_request(tracks: list[Track], now: float, body, estimate):
        """The ready tracks of ``tracks`` as a scene to build, or None if none is ready."""
        rows = [i for i, t in enumerate(tracks) if t.ready]
        if not rows:
            return None
        sub = None if estimate is None else estimate.take(rows)
        return inference.SceneRequest([tracks[i] for i in rows], now, body.groups,
                                      body.obstacles, sub)

    def scenes_of(requests: list, engine: Engine) -> list:
        """The engine scenes of ``requests`` (None stays None), built in one call."""
        built = iter(inference.build_scenes([r for r in requests if r is not None],
                                            goal_source(engine), engine.window_steps))
        return [None if r is None else next(built) for r in requests]

    v1 = [Depends(authorized)]

    def refusal(session, body: SnapshotRequest) -> tuple[list[str], np.ndarray]:
        """Check ``body`` against the session's state, changing nothing: its agent ids and
        positions, or a Problem."""
        if body.frame_id != session.frame_id:
            raise Problem(409, "Frame mismatch", f"frame_id {body.frame_id!r}: this session "
                          f"is in frame {session.frame_id!r}",
                          [{"field": "frame_id", "reason": "differs from the session's"}])
        if session.last_timestamp is not None and not body.timestamp > session.last_timestamp:
            raise Problem(409, "Stale snapshot", f"timestamp {body.timestamp} is not after the "
                          f"session's last {session.last_timestamp}",
                          [{"field": "timestamp", "reason": "not after the last"}])
        if body.destinations and tuple(map(tuple, body.destinations)) != session.destinations:
            raise Problem(409, "Destinations changed", "a session's destinations are fixed by "
                          "its first snapshot; start a new session",
                          [{"field": "destinations", "reason": "differ from the session's"}])
        ids = [a.id for a in body.agents]
        positions = np.array([a.position for a in body.agents], dtype=np.float64)
        for i, agent_id in enumerate(ids):
            if agent_id in session.histories:
                t0, x0, y0 = session.histories[agent_id][-1]
                speed = float(np.hypot(positions[i, 0] - x0, positions[i, 1] - y0)) / (
                    body.timestamp - t0)
                if speed > MAX_SPEED_MPS:
                    raise invalid(f"agents[{i}].position", f"{speed:.3g} m/s since agent "
                                  f"{agent_id!r} was last seen, more than {MAX_SPEED_MPS} m/s")
        return ids, positions

    def observe(session, body: SnapshotRequest, ids: list[str], positions: np.ndarray,
                histories: list[list[tuple[float, float, float]]]) -> None:
        """Apply a checked snapshot; if the tracker refuses it (a Problem), nothing changed."""
        try:
            session.observe(body.timestamp, ids, positions, histories)
        except ValueError as error:
            raise invalid("agents", str(error)) from error
        if body.obstacles is not None:
            session.obstacles = body.obstacles

    def tracks_from(ids: list[str], histories: list[list[tuple[float, float, float]]]
                    ) -> list[Track]:
        """Tracks of ``histories`` ([t, x, y] rows), all converted in one array: each track's
        times and positions are contiguous views of it."""
        lengths = [len(history) for history in histories]
        rows = np.array(list(itertools.chain.from_iterable(histories)),
                        dtype=np.float64).reshape(-1, 3)  # t [s], x, y [m]
        times, points = rows[:, 0].copy(), rows[:, 1:].copy()
        ends = itertools.accumulate(lengths)
        return [Track(agent_id, times[end - n:end], points[end - n:end])
                for agent_id, n, end in zip(ids, lengths, ends, strict=True)]

    async def observe_and_predict(session, body: SnapshotRequest, engine: Engine
                                  ) -> dict[str, Any]:
        """Apply ``body`` to ``session`` and predict its agents; a refused snapshot changes
        nothing (its queued prediction, if any, is dropped).

        The scene is built from the histories as they will be after this snapshot, so unless
        the graph reads IMM goals the engine starts before the tracker takes the snapshot and
        both run at once (the tracker's update and estimate are about a millisecond of a
        20-agent snapshot)."""
        ids, positions = refusal(session, body)
        histories = session.histories_with(body.timestamp, ids, positions)
        tracks = tracks_from(ids, histories)
        obstacles = body.obstacles if body.obstacles is not None else session.obstacles
        scene_body = body.model_copy(update={"obstacles": obstacles})
        mask = inference.module_mask(body.modules)

        def queued(estimate: Any) -> Any:
            scene = scenes_of([scene_request(tracks, body.timestamp, scene_body, estimate)],
                              engine)[0]
            return engine_call(engine, [] if scene is None else [scene], mask)

        pending = None if reads_imm_goals(engine) else queued(None)
        try:
            observe(session, body, ids, positions, histories)
            estimate = session.tracker.estimate(ids)
            if pending is None:
                pending = queued(estimate)
            predictions = await pending
        finally:
            if pending is not None:  # a refusal or an error: drop what nobody will read
                pending.cancel()  # (nothing once it is done)
        return inference.prediction_body(
            body.timestamp,
            inference.agents_out(tracks, predictions[0] if predictions else None,
                                 body.horizon_steps, estimate),
            model_info(engine), session_id=session.session_id, frame_id=body.frame_id)

    async def snapshot_shared(session_id: str, body: SnapshotRequest,
                              engine: Engine) -> dict[str, Any]:
        """Optimistic concurrency: load, apply, compare-and-set; a replica that lost the race
        reloads and applies its snapshot to the newer state."""
        for _ in range(SHARED_STORE_ATTEMPTS):
            session, version = await store_call(store.load(session_id))
            if session is None:
                session = store.new_session(session_id, body.frame_id,
                                            [tuple(d) for d in body.destinations])
            response = await observe_and_predict(session, body, engine)
            if await store_call(store.save(session, version)):
                return response
        raise Problem(503, "Session busy", f"session {session_id!r} changed under "
                      f"{SHARED_STORE_ATTEMPTS} attempts in a row; retry",
                      headers={"Retry-After": "1"})

    @app.post("/v1/sessions/{session_id}/snapshots", response_model=PredictionResponse,
              dependencies=v1, tags=["sessions"],
              summary="Send one scene snapshot; get every agent's predicted horizon")
    async def post_snapshot(session_id: SessionId, body: Annotated[SnapshotRequest, Body(
            openapi_examples={"eth": {"summary": "a real ETH scene (frame 4769)",
                                      "value": _example("eth_snapshot.json")}})]
                            ) -> Response:
        engine = engine_of()
        check_agent_count(len(body.agents))
        if shared:
            return json_body(await snapshot_shared(session_id, body, engine))
        session, created = store.get_or_create(session_id, body.frame_id,
                                               [tuple(d) for d in body.destinations])
        async with session.lock:
            try:
                return json_body(await observe_and_predict(session, body, engine))
            except Problem:
                if created:
                    store.discard(session_id)
                raise

    async def find_session(session_id: str):
        if shared:
            return (await store_call(store.load(session_id)))[0]
        return store.get(session_id)

    @app.get("/v1/sessions/{session_id}", response_model=SessionState, dependencies=v1,
             tags=["sessions"], summary="Tracks, last timestamp and goal hypotheses")
    async def get_session(session_id: SessionId) -> SessionState:
        session = await find_session(session_id)
        if session is None:
            raise Problem(404, "Session not found", f"no session {session_id!r} (it may "
                          "have expired)")
        ids = list(session.histories)
        estimate = session.tracker.estimate(ids) if ids else None
        tracks = []
        for row, agent_id in enumerate(ids):
            history = session.histories[agent_id]
            tracks.append(TrackState(
                id=agent_id, observations=len(history), last_seen=history[-1][0],
                goal=inference.goal_out(estimate, row),
                hypotheses=[tuple(h) for h in estimate.hypotheses[row].tolist()],
                probabilities=estimate.mode_probabilities[row].tolist()))
        return SessionState(session_id=session_id, frame_id=session.frame_id,
                            last_timestamp=session.last_timestamp, snapshots=session.snapshots,
                            tracks=tracks)

    @app.delete("/v1/sessions/{session_id}", status_code=204, dependencies=v1,
                tags=["sessions"], summary="Forget a session")
    async def delete_session(session_id: SessionId) -> Response:
        deleted = await store_call(store.delete(session_id)) if shared else store.delete(
            session_id)
        if not deleted:
            raise Problem(404, "Session not found", f"no session {session_id!r}")
        return Response(status_code=204)

    def tracks_of(bodies: list[PredictRequest], field_of: Callable[[int], str]
                  ) -> list[tuple[list[Track], float]]:
        """Each scene's tracks and its time (``timestamp``, default its latest history
        time), every history converted in one call; ``field_of(i)`` names scene i's agents."""
        for s, body in enumerate(bodies):
            check_agent_count(len(body.agents), field_of(s))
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

    def estimates_of(bodies: list[PredictRequest], tracks: list[list[Track]],
                     field_of: Any) -> list[Any]:
        """The goal estimates of the scenes' histories (one tracker for all, see
        :func:`service.inference.goal_estimates`); ``field_of(i)`` names scene i's agents."""
        try:
            return inference.goal_estimates(
                [(t, b.destinations) for t, b in zip(tracks, bodies, strict=True)],
                GoalConfig())
        except inference.SceneHistoryError as error:
            raise invalid(field_of(error.index), str(error)) from error

    async def stateless_predictions(bodies: list[PredictRequest],
                                    parsed: list[tuple[list[Track], float]], field_of: Any,
                                    engine: Engine) -> tuple[list[Any], dict[int, Any]]:
        """The goal estimates of stateless scenes, and the engine's prediction of each scene
        with a ready track (by scene index): one engine call per module mask, running while
        the tracker goes through the histories unless the graph reads IMM goals."""
        histories = [tracks for tracks, _ in parsed]
        reads_imm = reads_imm_goals(engine)
        estimates = (estimates_of(bodies, histories, field_of) if reads_imm
                     else [None] * len(bodies))
        built = scenes_of([scene_request(tracks, now, body, estimate) for
                           body, (tracks, now), estimate in
                           zip(bodies, parsed, estimates, strict=True)], engine)
        masks = [inference.module_mask(body.modules) for body in bodies]
        pending: list[tuple[list[int], Any]] = []
        predictions: dict[int, Any] = {}
        try:
            for mask in set(masks):
                picked = [i for i, scene in enumerate(built)
                          if scene is not None and masks[i] == mask]
                pending.append((picked, engine_call(engine, [built[i] for i in picked], mask)))
            if not reads_imm:
                estimates = estimates_of(bodies, histories, field_of)
            for picked, future in pending:
                predictions.update(zip(picked, await future, strict=True))
        finally:
            for _, future in pending:  # a refusal or an error: drop what nobody will read
                future.cancel()
        return estimates, predictions

    @app.post("/v1/predict", response_model=PredictionResponse, dependencies=v1,
              tags=["prediction"], summary="Stateless: each agent brings its own history")
    async def predict(body: Annotated[PredictRequest, Body(openapi_examples={
            "eth": {"summary": "a real ETH scene (frame 4769, 9 pedestrians, 2 groups)",
                    "value": _example("eth_predict.json")}})]) -> Response:
        engine = engine_of()
        [(tracks, now)] = tracks_of([body], lambda _: "agents")
        estimates, predictions = await stateless_predictions(
            [body], [(tracks, now)], lambda _: "agents", engine)
        return json_body(inference.prediction_body(
            now, inference.agents_out(tracks, predictions.get(0), body.horizon_steps,
                                      estimates[0]),
            model_info(engine), frame_id=body.frame_id))

    @app.post("/v1/batch", response_model=BatchResponse, dependencies=v1,
              tags=["prediction"], summary="Score many scenes in one batched engine call")
    async def batch(body: BatchRequest) -> Response:
        engine = engine_of()
        parsed = tracks_of(body.scenes, lambda s: f"scenes[{s}].agents")
        for s, (scene_body, (tracks, _)) in enumerate(zip(body.scenes, parsed, strict=True)):
            ids = {t.id for t in tracks}
            for agent_id, future in (scene_body.future or {}).items():
                if agent_id not in ids:
                    raise invalid(f"scenes[{s}].future", f"unknown agent id {agent_id!r}")
                if len(future) != scene_body.horizon_steps:
                    raise invalid(f"scenes[{s}].future.{agent_id}",
                                  f"{len(future)} positions, expected horizon_steps = "
                                  f"{scene_body.horizon_steps}")
        estimates, predictions = await stateless_predictions(
            body.scenes, parsed, lambda s: f"scenes[{s}].agents", engine)
        model = model_info(engine)
        results, errors_ade, errors_fde = [], [], []
        for i, (scene_body, (tracks, now), estimate) in enumerate(
                zip(body.scenes, parsed, estimates, strict=True)):
            agents = inference.agents_out(tracks, predictions.get(i),
                                          scene_body.horizon_steps, estimate)
            for agent in agents:
                future = (scene_body.future or {}).get(agent["id"])
                if future is None or agent["trajectory"] is None:
                    continue
                distance = np.linalg.norm(agent["trajectory"] - np.array(future), axis=1)
                agent["ade_m"], agent["fde_m"] = float(distance.mean()), float(distance[-1])
                errors_ade.append(agent["ade_m"])
                errors_fde.append(agent["fde_m"])
            results.append(inference.prediction_body(now, agents, model,
                                                     frame_id=scene_body.frame_id))
        metrics = {"ade": float(np.mean(errors_ade)) if errors_ade else None,
                   "fde": float(np.mean(errors_fde)) if errors_fde else None,
                   "agents": len(errors_ade)}
        return json_body({"results": results, "metrics": metrics})

    @app.get("/v1/model", dependencies=v1, tags=["model"], summary="The model card")
    async def get_model() -> dict[str, Any]:
        return engine_of().describe()

    @app.get("/healthz", tags=["operations"], summary="The process is up")
    async def healthz() -> dict[str, str]:
        return {"status": "ok"}

    @app.get("/readyz", tags=["operations"], summary="The model is loaded and warmed up")
    async def readyz() -> Response:
        current = app.state.engine
        if current is None or not current.ready:
            return problem_response(Problem(503, "Not ready", "the model is not loaded and "
                                            "warmed up yet"), "/readyz")
        return Response(json.dumps({"status": "ready", "model_sha256": current.sha256}),
                        media_type="application/json")

    @app.get("/metrics", tags=["operations"], summary="Prometheus metrics")
    async def metrics() -> Response:
        return Response(generate_latest(registry), media_type=CONTENT_TYPE_LATEST)

    _ = PROBLEM_MEDIA_TYPE
    return app


def app_from_env() -> FastAPI:
    """The app with settings from the environment (``uvicorn --factory``, several workers)."""
    return create_app(Settings.from_env())
