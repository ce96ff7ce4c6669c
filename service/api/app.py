"""The FastAPI application, assembled: settings, the data plane, routers, middleware, error
handlers and the lifespan that loads the model (and starts gRPC). What each part does lives in
its own module: service/core/ (the work), service/api/routes/ (REST), service/grpc/ (gRPC)."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

from fastapi import FastAPI
from fastapi.exceptions import RequestValidationError
from fastapi_offline import FastAPIOffline
from starlette.exceptions import HTTPException as StarletteHTTPException

import sfmgnet
from service.api.middleware import BodyLimit, RequestMetrics
from service.api.problems import (
    add_problem_schemas,
    handle_http,
    handle_service_error,
    handle_unexpected,
    handle_validation,
)
from service.api.routes import operations, prediction, sessions, viewer
from service.core.allocator import raise_malloc_thresholds
from service.core.auth import ApiKeys
from service.core.dataplane import DataPlane
from service.core.errors import ServiceError
from service.core.interpreter import tune_for_serving
from service.core.limits import Limits
from service.core.metrics import ServiceMetrics
from service.core.redis_store import RedisSessionStore
from service.core.session_events import SessionEvents
from service.core.sessions import MemorySessionStore, SessionStore
from service.core.settings import Settings, resolve_settings
from sfmgnet.cpus import allowed_cpus, set_thread_cpus
from sfmgnet.engine import Engine

logger = logging.getLogger("service")
DESCRIPTION = ("Pedestrian trajectory prediction with a physics-informed network (social force "
               "model with groups). Positions in metres in the client's ground-plane frame, "
               "time in seconds; horizons of up to 12 steps of 0.4 s with the per-force "
               "breakdown. Errors are RFC 9457 problem+json.")


def pin_event_loop(engine_cpu: int, allowed: frozenset[int] | None) -> frozenset[int] | None:
    """Move the calling thread (the event loop's) off ``engine_cpu``, and return the CPU set
    for the engine's latency lane; None where the OS cannot pin threads.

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
    logger.info("engine latency lane on CPU %d, event loop on %s", engine_cpu,
                sorted(allowed - {engine_cpu}))
    return frozenset({engine_cpu})


def session_store(settings: Settings) -> SessionStore:
    """The store ``settings.session_store`` names: "memory" or a Redis URL."""
    if settings.session_store == "memory":
        return MemorySessionStore(settings.session_ttl_s, settings.max_sessions)
    return RedisSessionStore(settings.session_store, settings.session_ttl_s)


def create_app(settings: Settings | None = None, engine: Engine | None = None) -> FastAPI:
    """The service. ``engine`` may be given (tests share one); else it loads at startup."""
    settings = settings or Settings()
    store = session_store(settings)
    service = DataPlane(store, Limits.of(settings),
                        SessionEvents(settings.max_event_streams,
                                      settings.max_event_streams_per_key,
                                      settings.session_ttl_s), engine)
    metrics = ServiceMetrics(store, service)
    service.on_engine_call = metrics.engine_call_done
    api_keys = ApiKeys(settings.api_keys)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        if settings.malloc_mmap_threshold_mib and (
                why := raise_malloc_thresholds(settings.malloc_mmap_threshold_mib)):
            logger.info("malloc thresholds left as they are: %s", why)
        await service.load(settings.model, settings.ort_threads)
        tune_for_serving()  # the start-up heap, engine included, is frozen as it is now
        loop_cpus = allowed_cpus()  # the event loop's, restored at shutdown
        if settings.bulk_on_engine_cpu:  # the bulk lane made later, on the loop: every CPU
            service.bulk_cpus = loop_cpus
        if settings.engine_cpu is not None:
            service.engine_cpus = pin_event_loop(settings.engine_cpu, loop_cpus)
        grpc_server = None
        watch = asyncio.create_task(service.readiness.watch())
        try:
            if settings.grpc_port is not None:
                from service.grpc.server import start_grpc

                grpc_server = await start_grpc(service, api_keys, settings.grpc_address,
                                               settings.max_body_bytes)
                logger.info("gRPC on %s", settings.grpc_address)
            yield
        finally:
            watch.cancel()
            if grpc_server is not None:
                await grpc_server.stop(grace=5)
            await service.close()
            if service.engine_cpus is not None:
                set_thread_cpus(loop_cpus)
                service.engine_cpus = None

    app = FastAPIOffline(title="SFMGNet", version=sfmgnet.__version__, lifespan=lifespan,
                         description=DESCRIPTION)
    app.state.service, app.state.api_keys, app.state.metrics = service, api_keys, metrics
    app.state.settings = settings
    for router in (sessions.router, prediction.router, operations.router, viewer.router):
        app.include_router(router)
    app.add_exception_handler(ServiceError, handle_service_error)
    app.add_exception_handler(RequestValidationError, handle_validation)
    app.add_exception_handler(StarletteHTTPException, handle_http)
    app.add_exception_handler(Exception, handle_unexpected)
    app.add_middleware(RequestMetrics, requests=metrics.requests, latency=metrics.latency)
    app.add_middleware(BodyLimit, limit=settings.max_body_bytes)
    plain_openapi = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            app.openapi_schema = add_problem_schemas(plain_openapi())
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
    return app


def app_from_env() -> FastAPI:
    """The app with settings from the environment (``uvicorn --factory``, several workers).

    Raises:
        SettingsError: naming each invalid variable and the reason.
    """
    return create_app(resolve_settings())
