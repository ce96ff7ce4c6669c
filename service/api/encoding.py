"""How the routes read and write JSON without holding the event loop: a body is parsed
(orjson, in parts) and validated against its model, a large one on a worker thread, a small
one (at most 64 KB: about a millisecond) on the loop's thread; an answer is written (orjson,
from the engine's arrays, in parts) by the data plane, sent in parts when it is over 1 MiB, and
a large body's or answer's objects are freed on a worker thread, so a 4 MiB body or a 50 MB
answer never holds the loop; a request whose client goes away is cancelled, its engine work
dropped (service/core/dataplane.py)."""

from __future__ import annotations

import asyncio
import contextlib
import json
from collections.abc import AsyncIterator, Callable, Coroutine
from typing import Any

from fastapi import Request, Response
from fastapi.exceptions import RequestValidationError
from fastapi.responses import StreamingResponse
from fastapi.routing import APIRoute
from pydantic import BaseModel, ValidationError

from service.core import json_parse
from service.core.errors import CLIENT_CLOSED, UNSUPPORTED_MEDIA_TYPE, ServiceError
from service.core.workers import BULK_BODY_BYTES


def validated_body(model: type[BaseModel], body: bytes) -> BaseModel:
    """``body`` parsed (in parts, service/api/json_parse.py) and validated as ``model`` (on a
    worker thread for a large body).

    Raises:
        RequestValidationError: with pydantic's errors located in the body, or the JSON one.
    """
    try:
        return model.model_validate(json_parse.loads(body))
    except json.JSONDecodeError as error:
        raise RequestValidationError([{"type": "json_invalid", "loc": ("body", error.pos),
                                       "msg": "JSON decode error",
                                       "ctx": {"error": error.msg}}]) from None
    except ValidationError as error:
        raise RequestValidationError(
            [{**e, "loc": ("body", *e["loc"])} for e in error.errors(include_url=False)]
        ) from None


class _ValidatedRequest(Request):
    """A request whose body was validated before the route's handler reads it: FastAPI's own
    validation then finds the model instance and takes it as it is."""

    validated: BaseModel | None = None

    async def json(self) -> Any:
        return self.validated


class OrjsonRoute(APIRoute):
    """Routes whose bodies are validated off the route (:func:`validated_body`; a large one on
    a worker thread) and
    whose requests are cancelled when their client disconnects. A route that takes a body
    refuses one not declared ``application/json`` with 415; this is checked here, after
    routing, so a method a route does not take is routing's 405 whatever its body."""

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        handler = super().get_route_handler()
        model = self.body_field.field_info.annotation if self.body_field is not None else None

        async def route(request: Request) -> Response:
            validated_request = _ValidatedRequest(request.scope, request.receive)
            if model is None:
                return await handler(validated_request)
            media = request.headers.get("content-type", "").split(";")[0].strip().lower()
            if media != "application/json":
                raise ServiceError(UNSUPPORTED_MEDIA_TYPE, "content-type must be "
                                   f"application/json, got {media or 'none'}")
            body = await validated_request.body()
            workers = request.app.state.service.workers  # a large body: the bulk pool
            large = len(body) > BULK_BODY_BYTES
            validated_request.validated = await workers.run(validated_body, model, body,
                                                            bulk=large, on_loop=True)
            try:
                return await until_disconnected(handler(validated_request),
                                                validated_request.receive)
            finally:
                if large:  # its objects are freed on a worker thread, not on the loop's
                    holder = [validated_request.validated]
                    validated_request.validated = None
                    workers.release(holder)

        return route


async def until_disconnected(work: Coroutine[Any, Any, Response], receive: Any) -> Response:
    """``work``'s response, or, when the client disconnects first, ``work`` cancelled (its
    engine work dropped) and CLIENT_CLOSED raised (an answer nobody reads, for the metrics).
    The request's body is read already: the next message ``receive`` gives is the disconnect.
    """
    task = asyncio.ensure_future(work)
    watch = asyncio.ensure_future(_disconnect(receive))
    try:
        await asyncio.wait({task, watch}, return_when=asyncio.FIRST_COMPLETED)
        if task.done():
            return task.result()
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task
        raise ServiceError(CLIENT_CLOSED, CLIENT_CLOSED.example)
    finally:
        watch.cancel()
        task.cancel()  # when this one is cancelled itself (nothing if done)


async def _disconnect(receive: Any) -> None:
    while (await receive())["type"] != "http.disconnect":
        pass


async def json_response(service: Any, answer: Any) -> Response:
    """A typed answer (service/core/answers.py) as JSON, written by the data plane
    ``service`` (a large one on a worker thread) and sent in parts when over 1 MiB.

    Returning pydantic models let FastAPI dump them to Python objects, validate them again and
    encode them with the stdlib json: 7 ms of a 20-agent snapshot and most of a batch. The
    answers are typed in the models' shape instead (a test holds them equal, and validates
    answers against the models, which the routes' ``response_model`` still documents)."""
    content = await service.as_json(answer)
    if len(content) > BULK_BODY_BYTES:  # a large answer's objects: freed on a worker thread
        holder = [answer]
        del answer
        service.workers.release(holder)
    if len(content) <= STREAMED_ABOVE_BYTES:
        return Response(content, media_type="application/json")
    return StreamingResponse(_parts_of(content), media_type="application/json",
                             headers={"content-length": str(len(content))})


#: An answer longer than this is sent in parts of ``STREAMED_PART_BYTES``, each written when
#: the connection has taken the last: handed to uvicorn whole, a 45 MB batch answer was one
#: copy into the transport's buffer in one step of the event loop (106 ms measured under load,
#: docs/benchmarks.md) [bytes].
STREAMED_ABOVE_BYTES = 1 << 20
STREAMED_PART_BYTES = 1 << 20


async def _parts_of(content: bytes) -> AsyncIterator[memoryview]:
    view = memoryview(content)
    for start in range(0, len(view), STREAMED_PART_BYTES):
        yield view[start:start + STREAMED_PART_BYTES]
