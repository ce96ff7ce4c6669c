"""How the routes read and write JSON: orjson both ways."""

from __future__ import annotations

import json
from collections.abc import Callable, Coroutine
from typing import Any

import orjson
from fastapi import Request, Response
from fastapi.routing import APIRoute

from service.core import scenes_in as inference
from service.core.errors import UNSUPPORTED_MEDIA_TYPE, ServiceError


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
                try:
                    self._json = json.loads(body)
                except UnicodeDecodeError as error:  # FastAPI would answer a bare 400
                    raise json.JSONDecodeError(f"not UTF-8 ({error.reason})", "",
                                               error.start) from None
        return self._json


class OrjsonRoute(APIRoute):
    """Routes whose bodies are parsed by :class:`_OrjsonRequest`. A route that takes a body
    refuses one not declared ``application/json`` with 415; this is checked here, after
    routing, so a method a route does not take is routing's 405 whatever its body."""

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        handler = super().get_route_handler()
        takes_body = self.body_field is not None

        async def route(request: Request) -> Response:
            if takes_body:
                media = request.headers.get("content-type", "").split(";")[0].strip().lower()
                if media != "application/json":
                    raise ServiceError(UNSUPPORTED_MEDIA_TYPE, "content-type must be "
                                       f"application/json, got {media or 'none'}")
            return await handler(_OrjsonRequest(request.scope, request.receive))

        return route


def json_body(body: dict[str, Any]) -> Response:
    """A response body built as a dict (see :func:`service.core.scenes_in.agents_out`) as JSON.

    Returning pydantic models let FastAPI dump them to Python objects, validate them again and
    encode them with the stdlib json: 7 ms of a 20-agent snapshot and most of a batch. The
    bodies are built in the models' shape instead (a test validates them against the models,
    which the routes' ``response_model`` still documents) and written by orjson.
    """
    return Response(inference.json_bytes(body), media_type="application/json")
