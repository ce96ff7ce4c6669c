"""RFC 9457 problem details: every error the service returns is one of these."""

from __future__ import annotations

from typing import Any

from fastapi import Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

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
    errors = []
    for error in exc.errors():
        location = tuple(error.get("loc", ()))
        reason = str(error.get("msg", "invalid"))
        field = str(location[-1]) if location[:1] == ("path",) else _field_path(location)
        errors.append({"field": field, "reason": reason.removeprefix("Value error, ")})
    detail = "; ".join(f"{e['field']}: {e['reason']}" for e in errors[:5])
    return problem_response(Problem(422, "Invalid request", detail, errors,
                                    kind="invalid-request"), request.url.path)


async def handle_http(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, StarletteHTTPException)
    titles = {404: "Not found", 405: "Method not allowed", 401: "Unauthorized"}
    title = titles.get(exc.status_code, "HTTP error")
    return problem_response(Problem(exc.status_code, title, str(exc.detail),
                                    headers=getattr(exc, "headers", None)), request.url.path)


async def handle_unexpected(request: Request, exc: Exception) -> JSONResponse:
    """Last resort: a bug answers 500 problem+json without leaking a traceback."""
    import logging

    logging.getLogger("service").exception("unhandled error on %s", request.url.path)
    return problem_response(Problem(500, "Internal error", "the server failed to answer; "
                                    "the error is logged"), request.url.path)
