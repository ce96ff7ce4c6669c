"""Operations: the model card, liveness, readiness, metrics."""

from __future__ import annotations

import json
from typing import Any

from fastapi import APIRouter, Request, Response
from fastapi.responses import PlainTextResponse

from service.api.deps import AUTHORIZED, Service
from service.api.encoding import OrjsonRoute
from service.api.problems import problem_response, problem_responses
from service.core.errors import NOT_READY, UNAUTHORIZED, ServiceError
from service.core.metrics import CONTENT_TYPE_LATEST, ServiceMetrics

router = APIRouter(route_class=OrjsonRoute)


@router.get("/v1/model", dependencies=AUTHORIZED, tags=["model"], summary="The model card",
            responses=problem_responses(UNAUTHORIZED, NOT_READY))
async def get_model(service: Service) -> dict[str, Any]:
    return service.model_card()


@router.get("/healthz", tags=["operations"], summary="The process is up")
async def healthz() -> dict[str, str]:
    return {"status": "ok"}


@router.get("/readyz", tags=["operations"], summary="The model is loaded and warmed up",
            responses=problem_responses(NOT_READY))
async def readyz(service: Service) -> Response:
    if not service.ready:
        return problem_response(ServiceError(NOT_READY, "the model is not loaded and "
                                             "warmed up yet"), "/readyz")
    assert service.loaded is not None
    return Response(json.dumps({"status": "ready", "model_sha256": service.loaded.sha256}),
                    media_type="application/json")


@router.get("/metrics", tags=["operations"], summary="Prometheus metrics",
            response_class=PlainTextResponse)
async def metrics(request: Request, service: Service) -> Response:
    registry: ServiceMetrics = request.app.state.metrics
    try:
        live = await service.session_count()
    except ServiceError:
        live = -1  # the shared store did not answer: the metrics still do
    return Response(registry.exposition(live), media_type=CONTENT_TYPE_LATEST)
