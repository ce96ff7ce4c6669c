"""ASGI middleware of the app: request metrics and body limits (pure ASGI, see each)."""

from __future__ import annotations

import time

from prometheus_client import Counter, Histogram
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from service.api.problems import problem_response
from service.core.errors import REQUEST_TOO_LARGE, ServiceError

#: Methods whose body is read and counted against the limit.
BODY_METHODS = ("POST", "PUT", "PATCH")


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
    """Refuse bodies over ``limit`` bytes with 413 before any route reads them (pure ASGI, so a
    chunked body is counted as it streams). The media type is the route's to check
    (service/api/encoding.py): only a route knows whether it takes a body."""

    def __init__(self, app: ASGIApp, limit: int) -> None:
        self.app, self.limit = app, limit

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["method"] not in BODY_METHODS:
            await self.app(scope, receive, send)
            return
        headers = {k.decode().lower(): v.decode() for k, v in scope["headers"]}
        path = scope["path"]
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
        await problem_response(ServiceError(REQUEST_TOO_LARGE,
                                            f"body over the limit of {self.limit} bytes"), path)(
            scope, receive, send)
