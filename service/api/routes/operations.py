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


@router.get("/v1/model", dependencies=AUTHORIZED, tags=["model"], operation_id="get_model",
            summary="The model card, what this process loaded and its limits",
            responses=problem_responses(UNAUTHORIZED, NOT_READY))
async def get_model(service: Service) -> dict[str, Any]:
    return service.model_card()


@router.get("/healthz", tags=["operations"], operation_id="healthz",
            summary="The process is up (liveness)")
async def healthz() -> dict[str, str]:
    return {"status": "ok"}


@router.get("/readyz", tags=["operations"], operation_id="readyz",
            summary="The model is loaded and warmed up and the session store answers",
            responses=problem_responses(NOT_READY))
async def readyz(service: Service) -> Response:
    ready, why = service.readiness.state()
    if not ready:
        return problem_response(ServiceError(NOT_READY, why), "/readyz")
    return Response(json.dumps({"status": "ready", "model_sha256": service.engine.sha256}),
                    media_type="application/json")


@router.get("/metrics", tags=["operations"], operation_id="metrics",
            summary="Prometheus metrics",
            response_class=PlainTextResponse)
async def metrics(request: Request, service: Service) -> Response:
    registry: ServiceMetrics = request.app.state.metrics
    try:
        live = await service.session_count()
    except ServiceError:
        live = -1  # the shared store did not answer: the metrics still do
    return Response(registry.exposition(live), media_type=CONTENT_TYPE_LATEST)
