"""RFC 9457 problem details: every error the service returns is one of these."""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from typing import Any

from fastapi import Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import compile_path

PROBLEM_MEDIA_TYPE = "application/problem+json"
_TYPE_BASE = "https://sfmgnet.invalid/problems/"


class Problem(Exception):  # noqa: N818 - RFC 9457 calls it a "problem"
    """An error answered as problem+json.

    Args:
        status: HTTP status; title: short, fixed per kind; detail: this occurrence.
        errors: ``[{"field": "agents[0].position", "reason": "..."}]`` for invalid input.
    """

    def __init__(self, status: int, title: str, detail: str,
                 errors: list[dict[str, str]] | None = None, kind: str | None = None,
                 headers: dict[str, str] | None = None) -> None:
        super().__init__(detail)
        self.status, self.title, self.detail = status, title, detail
        self.errors = errors or []
        self.kind = kind or title.lower().replace(" ", "-")
        self.headers = headers


def invalid(field: str, reason: str, status: int = 422) -> Problem:
    """A single invalid field."""
    return Problem(status, "Invalid request", f"{field}: {reason}",
                   [{"field": field, "reason": reason}], kind="invalid-request")


def too_many_agents(field: str, count: int, limit: int) -> Problem:
    """More agents in one scene than the service takes (422; gRPC: RESOURCE_EXHAUSTED)."""
    reason = f"{count} agents, the limit is {limit}"
    return Problem(422, "Invalid request", f"{field}: {reason}",
                   [{"field": field, "reason": reason}], kind="too-many-agents")


def validation_problem(errors: Sequence[Mapping[str, Any]]) -> Problem:
    """The 422 of pydantic's errors (``loc``, ``msg``), each naming its field: ``agents[0].
    position``, a path parameter by its name, the whole body as "body"."""
    fields = []
    for error in errors:
        location = tuple(error.get("loc", ()))
        reason = str(error.get("msg", "invalid"))
        field = str(location[-1]) if location[:1] == ("path",) else _field_path(location)
        if error.get("type") == "json_invalid":  # the body itself, at a character offset
            field, reason = "body", f"not valid JSON ({reason.lower()})"
        fields.append({"field": field, "reason": reason.removeprefix("Value error, ")})
    detail = "; ".join(f"{e['field']}: {e['reason']}" for e in fields[:5])
    return Problem(422, "Invalid request", detail, fields, kind="invalid-request")


def problem_response(problem: Problem, instance: str) -> JSONResponse:
    body: dict[str, Any] = {"type": _TYPE_BASE + problem.kind, "title": problem.title,
                            "status": problem.status, "detail": problem.detail,
                            "instance": instance}
    if problem.errors:
        body["errors"] = problem.errors
    return JSONResponse(body, status_code=problem.status, media_type=PROBLEM_MEDIA_TYPE,
                        headers=problem.headers)


def _field_path(location: tuple[Any, ...]) -> str:
    parts = [p for p in location if p not in ("body",)]
    text = ""
    for part in parts:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text or "body"


async def handle_problem(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, Problem)
    return problem_response(exc, request.url.path)


async def handle_validation(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RequestValidationError)
    return problem_response(validation_problem(exc.errors()), request.url.path)


async def handle_http(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, StarletteHTTPException)
    titles = {404: "Not found", 405: "Method not allowed", 401: "Unauthorized"}
    title = titles.get(exc.status_code, "HTTP error")
    headers = dict(getattr(exc, "headers", None) or {})
    if exc.status_code == 405:  # every method of the path, not only the first route's
        headers["Allow"] = ", ".join(allowed_methods(request))
    return problem_response(Problem(exc.status_code, title, str(exc.detail),
                                    headers=headers or None), request.url.path)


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
    logging.getLogger("service").exception("unhandled error on %s", request.url.path)
    return problem_response(Problem(500, "Internal error", "the server failed to answer; "
                                    "the error is logged"), request.url.path)


class FieldError(BaseModel):
    field: str = Field(description="the offending field, e.g. agents[0].position; 'body' for "
                       "the whole body")
    reason: str


class ProblemDetails(BaseModel):
    """An RFC 9457 problem, as every error of the API is answered (``application/problem+
    json``)."""

    type: str = Field(description=f"{_TYPE_BASE}<kind>: the kind of problem, stable across "
                      "versions (what a client branches on)")
    title: str = Field(description="short, fixed per kind")
    status: int
    detail: str = Field(description="this occurrence, naming the field and the reason")
    instance: str = Field(description="the request path")
    errors: list[FieldError] | None = Field(None, description="each invalid field (422, "
                                            "409)")


#: What each documented error status means, in the schema (one example per status).
_DOCUMENTED: dict[int, tuple[str, str, str]] = {
    401: ("Unauthorized", "unauthorized", "a valid 'Authorization: Bearer <key>' header is "
          "required"),
    404: ("Session not found", "session-not-found", "no session 'lobby' (it may have expired)"),
    409: ("Stale snapshot", "stale-snapshot", "timestamp 12.0 is not after the session's last "
          "12.4"),
    413: ("Request too large", "request-too-large", "body over the limit of 4194304 bytes"),
    415: ("Unsupported media type", "unsupported-media-type", "content-type must be "
          "application/json, got text/plain"),
    422: ("Invalid request", "invalid-request", "agents[0].position: 16.2 m/s since agent 'a' "
          "was last seen, more than 15.0 m/s"),
    503: ("Not ready", "not-ready", "the model is still loading"),
}
_DESCRIPTIONS = {401: "No valid API key (only when keys are configured)",
                 404: "No such session for this API key (it may have expired)",
                 409: "The snapshot does not follow the session (frame, time, destinations)",
                 413: "Body over the size limit",
                 415: "POST body not declared application/json",
                 422: "Invalid input: each field named, with the reason (malformed JSON: field "
                      "'body')",
                 503: "Model loading, session store down or session busy: retry (Retry-After)"}


def problem_responses(*statuses: int) -> dict[int | str, dict[str, Any]]:
    """The ``responses`` of a route that answers ``statuses`` as problems (OpenAPI)."""
    responses: dict[int | str, dict[str, Any]] = {}
    for status in statuses:
        title, kind, detail = _DOCUMENTED[status]
        example: dict[str, Any] = {"type": _TYPE_BASE + kind, "title": title,
                                   "status": status, "detail": detail,
                                   "instance": "/v1/..."}
        responses[status] = {"description": _DESCRIPTIONS[status], "content": {
            PROBLEM_MEDIA_TYPE: {"schema": {"$ref": "#/components/schemas/ProblemDetails"},
                                 "example": example}}}
    return responses


def add_problem_schemas(schema: dict[str, Any]) -> dict[str, Any]:
    """``schema`` (an OpenAPI document) with ProblemDetails and FieldError in its
    components, which :func:`problem_responses` refers to."""
    definitions = ProblemDetails.model_json_schema(ref_template="#/components/schemas/{model}")
    components = schema.setdefault("components", {}).setdefault("schemas", {})
    components.update(definitions.pop("$defs", {}))
    components["ProblemDetails"] = definitions
    return schema
