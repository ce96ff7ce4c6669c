"""The catalogue of the service's errors: each kind's title, HTTP status, gRPC code and
documented example, written once here.

The core raises :class:`ServiceError` of one of these kinds; each transport maps it from here
and nowhere else: REST answers an RFC 9457 problem (``type`` is ``PROBLEM_TYPE_BASE`` + the
kind's slug, service/api/problems.py), gRPC aborts with the kind's status code and the same
detail (service/grpc/server.py). A kind's slug is what a client branches on: stable across
versions. The gRPC codes are named as strings (``grpc.StatusCode`` member names), so the core
imports no transport.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

PROBLEM_TYPE_BASE = "https://sfmgnet.invalid/problems/"


@dataclass(frozen=True)
class ErrorKind:
    """One kind of error.

    Attributes:
        slug: the last segment of the problem type; title: short, fixed per kind.
        http_status: its REST status; grpc_code: its gRPC status (a ``grpc.StatusCode`` name).
        example: a typical ``detail``, as the schema documents it; meaning: when it happens,
            one sentence for the schema.
        retry_after_s: set on answers of this kind (REST ``Retry-After``, gRPC trailing
            metadata ``retry-after``): the error is transient.
    """

    slug: str
    title: str
    http_status: int
    grpc_code: str
    example: str
    meaning: str
    retry_after_s: int | None = None


INVALID_REQUEST = ErrorKind(
    "invalid-request", "Invalid request", 422, "INVALID_ARGUMENT",
    "agents[0].position: 16.2 m/s since agent 'a' was last seen, more than 15.0 m/s",
    "Invalid input: each field named with the reason (malformed JSON: the field 'body')")
LIMIT_EXCEEDED = ErrorKind(
    "limit-exceeded", "Over a limit", 422, "RESOURCE_EXHAUSTED",
    "agents[0].history: 5000 points, the limit is 1000 (max_history_points)",
    "More of something than the service takes (agents, history points, destinations, "
    "obstacles): the field, the count and the limit (GET /v1/model lists the limits)")
OVER_WORK_BUDGET = ErrorKind(
    "over-work-budget", "Over the work budget", 413, "RESOURCE_EXHAUSTED",
    "scenes: 20480 agent-futures (agents × (1 + modes + candidates) over the scenes), the "
    "limit is 8192 (max_request_work)",
    "More engine work than one request may ask for: agents × (1 + modes + candidates), "
    "summed over the scenes")
REQUEST_TOO_LARGE = ErrorKind(
    "request-too-large", "Request too large", 413, "RESOURCE_EXHAUSTED",
    "body over the limit of 4194304 bytes", "Body over the size limit")
UNSUPPORTED_MEDIA_TYPE = ErrorKind(
    "unsupported-media-type", "Unsupported media type", 415, "INVALID_ARGUMENT",
    "content-type must be application/json, got text/plain",
    "POST body not declared application/json")
UNAUTHORIZED = ErrorKind(
    "unauthorized", "Unauthorized", 401, "UNAUTHENTICATED",
    "a valid 'Authorization: Bearer <key>' header is required",
    "No valid API key (only when keys are configured)")
SESSION_NOT_FOUND = ErrorKind(
    "session-not-found", "Session not found", 404, "NOT_FOUND",
    "no session 'lobby' (it may have expired)",
    "No such session for this API key (it may have expired)")
FRAME_MISMATCH = ErrorKind(
    "frame-mismatch", "Frame mismatch", 409, "FAILED_PRECONDITION",
    "frame_id 'map': this session is in frame 'eth_world'",
    "The snapshot's frame_id is not the session's")
STALE_SNAPSHOT = ErrorKind(
    "stale-snapshot", "Stale snapshot", 409, "FAILED_PRECONDITION",
    "timestamp 12.0 is not after the session's last 12.4",
    "The snapshot's timestamp is not after the session's last")
DESTINATIONS_CHANGED = ErrorKind(
    "destinations-changed", "Destinations changed", 409, "FAILED_PRECONDITION",
    "a session's destinations are fixed by its first snapshot; start a new session",
    "The snapshot's destinations are not the session's")
TOO_MANY_STREAMS = ErrorKind(
    "too-many-streams", "Too many event streams", 429, "RESOURCE_EXHAUSTED",
    "this API key already has 16 event streams open (max_event_streams_per_key)",
    "This API key has as many event streams open as it may", retry_after_s=5)
NOT_READY = ErrorKind(
    "not-ready", "Not ready", 503, "UNAVAILABLE", "the model is still loading",
    "The model is still loading, or the session store does not answer", retry_after_s=1)
STORE_UNAVAILABLE = ErrorKind(
    "session-store-unavailable", "Session store unavailable", 503, "UNAVAILABLE",
    "the shared session store did not answer; nothing was changed, retry later",
    "The shared session store did not answer; nothing changed", retry_after_s=1)
SESSION_BUSY = ErrorKind(
    "session-busy", "Session busy", 503, "ABORTED",
    "session 'lobby' changed under 8 attempts in a row; retry",
    "Other writers kept changing the session", retry_after_s=1)
STREAMS_FULL = ErrorKind(
    "event-streams-full", "Event streams full", 503, "UNAVAILABLE",
    "the server already serves 256 event streams (max_event_streams)",
    "The server serves as many event streams as it may", retry_after_s=5)
NOT_FOUND = ErrorKind("not-found", "Not found", 404, "NOT_FOUND", "Not Found",
                      "No such route")
METHOD_NOT_ALLOWED = ErrorKind("method-not-allowed", "Method not allowed", 405,
                               "UNIMPLEMENTED", "Method Not Allowed",
                               "The route does not take this method")
CLIENT_CLOSED = ErrorKind("client-closed-request", "Client closed request", 499, "CANCELLED",
                          "the client went away before the answer; its work was dropped",
                          "Never seen by a client: the request's work stopped when it left "
                          "(counted in the metrics under this status)")
INTERNAL = ErrorKind("internal-error", "Internal error", 500, "INTERNAL",
                     "the server failed to answer; the error is logged",
                     "A bug: logged and answered without a traceback")

#: What a route that predicts a scene may answer (besides 200).
REFUSALS_OF_SCENES = (UNAUTHORIZED, REQUEST_TOO_LARGE, OVER_WORK_BUDGET, UNSUPPORTED_MEDIA_TYPE,
                      INVALID_REQUEST, LIMIT_EXCEEDED, NOT_READY)
#: What a route of one session may answer.
REFUSALS_OF_SESSIONS = (UNAUTHORIZED, SESSION_NOT_FOUND, INVALID_REQUEST, STORE_UNAVAILABLE)
#: What a snapshot may answer.
REFUSALS_OF_SNAPSHOTS = (*REFUSALS_OF_SCENES, FRAME_MISMATCH, STALE_SNAPSHOT,
                         DESTINATIONS_CHANGED, STORE_UNAVAILABLE, SESSION_BUSY)

#: Every kind, by slug.
KINDS: Mapping[str, ErrorKind] = {kind.slug: kind for kind in (
    INVALID_REQUEST, LIMIT_EXCEEDED, OVER_WORK_BUDGET, REQUEST_TOO_LARGE, UNSUPPORTED_MEDIA_TYPE,
    UNAUTHORIZED, SESSION_NOT_FOUND, FRAME_MISMATCH, STALE_SNAPSHOT, DESTINATIONS_CHANGED,
    TOO_MANY_STREAMS, NOT_READY, STORE_UNAVAILABLE, SESSION_BUSY, STREAMS_FULL, NOT_FOUND,
    METHOD_NOT_ALLOWED, CLIENT_CLOSED, INTERNAL)}


@dataclass(frozen=True)
class FieldError:
    """One offending field (``agents[0].position``; "body" for the whole body) and why."""

    field: str
    reason: str


class ServiceError(Exception):
    """An error of one kind of the catalogue, for either transport to answer.

    Args:
        kind: what it is; detail: this occurrence (naming the field and the reason).
        errors: each offending field (invalid input, refused snapshots).
    """

    def __init__(self, kind: ErrorKind, detail: str, errors: Sequence[FieldError] = ()
                 ) -> None:
        super().__init__(detail)
        self.kind, self.detail, self.errors = kind, detail, tuple(errors)


def invalid(field: str, reason: str) -> ServiceError:
    """One invalid field (422, INVALID_ARGUMENT)."""
    return ServiceError(INVALID_REQUEST, f"{field}: {reason}", [FieldError(field, reason)])


def over_limit(field: str, count: int, what: str, limit: int, setting: str) -> ServiceError:
    """More of something in ``field`` than the ``setting`` allows (422, RESOURCE_EXHAUSTED)."""
    reason = f"{count} {what}, the limit is {limit} ({setting})"
    return ServiceError(LIMIT_EXCEEDED, f"{field}: {reason}", [FieldError(field, reason)])


def refused(kind: ErrorKind, field: str, reason: str, detail: str) -> ServiceError:
    """A snapshot that does not follow its session (``kind`` one of the 409s)."""
    return ServiceError(kind, detail, [FieldError(field, reason)])


def session_not_found(session_id: str) -> ServiceError:
    return ServiceError(SESSION_NOT_FOUND, f"no session {session_id!r} (it may have expired)")


def store_unavailable() -> ServiceError:
    return ServiceError(STORE_UNAVAILABLE, STORE_UNAVAILABLE.example)


def field_path(location: Sequence[Any]) -> str:
    """A pydantic location as the API names fields: ("scenes", 1, "agents", 0, "history")
    → ``scenes[1].agents[0].history``; the whole body → "body"."""
    text = ""
    for part in location:
        if part == "body" and not text:
            continue
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text or "body"


def validation_error(errors: Sequence[Mapping[str, Any]]) -> ServiceError:
    """The 422 of pydantic's errors (``loc``, ``msg``, ``ctx``), each naming its field.

    A path parameter is named by itself; a cross-field rule of a model names the field it is
    about through its error's ``ctx["field"]`` (service/schemas.py ``field_error``), relative
    to the model's own place (``scenes[1]`` + ``plans[0].trajectory``); a body that is not
    JSON is the field "body"."""
    fields = []
    for error in errors:
        location = tuple(error.get("loc", ()))
        reason = str(error.get("msg", "invalid")).removeprefix("Value error, ")
        context = error.get("ctx") or {}
        if location[:1] == ("path",):
            field = str(location[-1])
        elif error.get("type") == "json_invalid":  # the body itself, at a character offset
            field, reason = "body", f"not valid JSON ({reason.lower()})"
        else:
            field = field_path(location)
            if isinstance(context.get("field"), str):
                inner = context["field"]
                field = inner if field == "body" else (
                    f"{field}{inner}" if inner.startswith("[") else f"{field}.{inner}")
        fields.append(FieldError(field, reason))
    detail = "; ".join(f"{e.field}: {e.reason}" for e in fields[:5])
    return ServiceError(INVALID_REQUEST, detail, fields)
