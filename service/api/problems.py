"""REST's answer to every error: the core's :class:`~service.core.errors.ServiceError` as an
RFC 9457 problem (``application/problem+json``), its status and type from the error catalogue
(service/core/errors.py), and the schema's documentation of them."""

from __future__ import annotations

import logging
from collections import defaultdict
from typing import Any

from fastapi import Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import compile_path

from service.core.errors import (
    INTERNAL,
    METHOD_NOT_ALLOWED,
    NOT_FOUND,
    PROBLEM_TYPE_BASE,
    UNAUTHORIZED,
    ErrorKind,
    ServiceError,
    validation_error,
)

PROBLEM_MEDIA_TYPE = "application/problem+json"
logger = logging.getLogger(__name__)


def problem_body(error: ServiceError, instance: str) -> dict[str, Any]:
    """The problem+json body of ``error`` answered at the path ``instance``."""
    kind = error.kind
    body: dict[str, Any] = {"type": PROBLEM_TYPE_BASE + kind.slug, "title": kind.title,
                            "status": kind.http_status, "detail": error.detail,
                            "instance": instance}
    if error.errors:
        body["errors"] = [{"field": e.field, "reason": e.reason} for e in error.errors]
    return body


def problem_response(error: ServiceError, instance: str,
                     headers: dict[str, str] | None = None) -> JSONResponse:
    """``error`` as its HTTP answer: the kind's status, ``Retry-After`` for a transient kind,
    ``WWW-Authenticate`` for a missing key."""
    headers = dict(headers or {})
    if error.kind.retry_after_s is not None:
        headers["Retry-After"] = str(error.kind.retry_after_s)
    if error.kind is UNAUTHORIZED:
        headers["WWW-Authenticate"] = "Bearer"
    return JSONResponse(problem_body(error, instance), status_code=error.kind.http_status,
                        media_type=PROBLEM_MEDIA_TYPE, headers=headers or None)


async def handle_service_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, ServiceError)  # registered for ServiceError only
    return problem_response(exc, request.url.path)


async def handle_validation(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RequestValidationError)  # registered for it only
    return problem_response(validation_error(exc.errors()), request.url.path)


#: Routing's own answers, by status.
_ROUTING_KINDS = {404: NOT_FOUND, 405: METHOD_NOT_ALLOWED}


async def handle_http(request: Request, exc: Exception) -> JSONResponse:
    """Routing's 404 and 405 (the routes themselves raise ServiceError)."""
    assert isinstance(exc, StarletteHTTPException)  # registered for it only
    kind = _ROUTING_KINDS.get(exc.status_code)
    if kind is None:  # nothing of this app raises another; answer it as the bug it would be
        logger.error("HTTP %d raised on %s: %s", exc.status_code, request.url.path, exc.detail)
        kind = INTERNAL
    headers = {}
    if kind is METHOD_NOT_ALLOWED:  # every method of the path, not only the first route's
        headers["Allow"] = ", ".join(allowed_methods(request))
    return problem_response(ServiceError(kind, str(exc.detail)), request.url.path, headers)


def allowed_methods(request: Request) -> list[str]:
    """The methods the schema documents for the request's path (every route of the path, where
    routing's own 405 names only the first one's)."""
    methods: set[str] = set()
    for template, operations in request.app.openapi()["paths"].items():
        pattern, _, _ = compile_path(template)
        if pattern.match(request.url.path):
            methods |= {method.upper() for method in operations}
    return sorted(methods)


async def handle_unexpected(request: Request, exc: Exception) -> JSONResponse:
    """Last resort: a bug answers 500 problem+json without leaking a traceback."""
    logger.exception("unhandled error on %s", request.url.path)
    return problem_response(ServiceError(INTERNAL, INTERNAL.example), request.url.path)


class FieldError(BaseModel):
    field: str = Field(description="the offending field, e.g. agents[0].position; 'body' for "
                       "the whole body")
    reason: str


class ProblemDetails(BaseModel):
    """An RFC 9457 problem, as every error of the API is answered (``application/problem+
    json``)."""

    type: str = Field(description=f"{PROBLEM_TYPE_BASE}<kind>: the kind of problem, stable "
                      "across versions (what a client branches on)")
    title: str = Field(description="short, fixed per kind")
    status: int
    detail: str = Field(description="this occurrence, naming the field and the reason")
    instance: str = Field(description="the request path")
    errors: list[FieldError] | None = Field(None, description="each invalid field (422, "
                                               "409)")


def problem_responses(*kinds: ErrorKind) -> dict[int | str, dict[str, Any]]:
    """The ``responses`` of a route that answers ``kinds`` (OpenAPI): per status, what each of
    its kinds means and an example of each."""
    by_status: dict[int, list[ErrorKind]] = defaultdict(list)
    for kind in kinds:
        by_status[kind.http_status].append(kind)
    responses: dict[int | str, dict[str, Any]] = {}
    for status, members in sorted(by_status.items()):
        examples = {kind.slug: {"summary": kind.title, "value": problem_body(
            ServiceError(kind, kind.example), "/v1/...")} for kind in members}
        responses[status] = {
            "description": "; ".join(f"{kind.title}: {kind.meaning}" for kind in members),
            "content": {PROBLEM_MEDIA_TYPE: {
                "schema": {"$ref": "#/components/schemas/ProblemDetails"},
                "examples": examples}}}
    return responses


def add_problem_schemas(schema: dict[str, Any]) -> dict[str, Any]:
    """``schema`` (an OpenAPI document) with ProblemDetails and FieldError in its
    components, which :func:`problem_responses` refers to."""
    definitions = ProblemDetails.model_json_schema(ref_template="#/components/schemas/{model}")
    components = schema.setdefault("components", {}).setdefault("schemas", {})
    components.update(definitions.pop("$defs", {}))
    components["ProblemDetails"] = definitions
    return schema
