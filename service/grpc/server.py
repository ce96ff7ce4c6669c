"""gRPC front of the service: package ``sfmgnet.v1``, with standard health checking and
reflection, served from the same process and event loop as REST.

Every RPC calls the same :class:`~service.core.dataplane.DataPlane` as its REST route, on the
same request models (converted by service/grpc/convert.py), so both transports share one
engine, one session store and one set of rules (session ids, modes, horizons, limits). A
refusal keeps its REST message; its status code is its kind's in the error catalogue
(service/core/errors.py). Converting and validating a request, and writing a large answer,
run on the data plane's worker threads. An RPC whose client cancels it or whose deadline
passes is cancelled, and its engine work not yet run is dropped. Health (the overall status
and the service's) follows the data plane's readiness: NOT_SERVING while the model loads or
the session store does not answer.
"""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator, Awaitable, Callable
from typing import Any, TypeVar

import grpc
from grpc_health.v1 import health, health_pb2, health_pb2_grpc
from grpc_reflection.v1alpha import reflection
from pydantic import BaseModel, ValidationError

from service.core.auth import ApiKeys
from service.core.dataplane import DataPlane
from service.core.errors import INTERNAL, ServiceError, validation_error
from service.core.workers import BULK_BODY_BYTES
from service.grpc.convert import (
    batch_json,
    batch_proto,
    predict_json,
    prediction_proto,
    problem_proto,
    session_proto,
    snapshot_json,
)
from service.grpc.gen.sfmgnet.v1 import predictor_pb2 as pb
from service.grpc.gen.sfmgnet.v1 import predictor_pb2_grpc as pb_grpc
from service.schemas import BatchRequest, PredictRequest, SnapshotRequest

Context = grpc.aio.ServicerContext
Model = TypeVar("Model", bound=BaseModel)
Result = TypeVar("Result")
logger = logging.getLogger(__name__)
SERVICE_NAME = pb.DESCRIPTOR.services_by_name["Predictor"].full_name


def grpc_code(error: ServiceError) -> grpc.StatusCode:
    """The status of ``error``: its kind's in the catalogue."""
    return grpc.StatusCode[error.kind.grpc_code]


def large(message: Any) -> bool:
    """Whether a request message is a large request's (its work on the bulk pool)."""
    return message.ByteSize() > BULK_BODY_BYTES


def validated(model: type[Model], convert: Callable[[Any], dict[str, Any]],
              message: Any) -> Model:
    """(On a worker thread.) ``message`` in the REST shape, validated as ``model``.

    Raises:
        ServiceError: INVALID_REQUEST, as REST would answer.
    """
    try:
        return model.model_validate(convert(message))
    except ValidationError as error:
        raise validation_error(error.errors()) from None


class PredictorServicer(pb_grpc.PredictorServicer):
    """The RPCs, each the data plane call of the REST route of the same name."""

    def __init__(self, service: DataPlane, api_keys: ApiKeys) -> None:
        self.service, self.api_keys = service, api_keys

    def owner(self, context: Context) -> str:
        """The caller's owner identity (ServiceError UNAUTHORIZED without a valid key)."""
        return self.api_keys.owner(dict(context.invocation_metadata()).get("authorization"))

    async def _answer(self, context: Context, call: Callable[[str], Awaitable[Result]]
                      ) -> Result:
        """``call(owner)``, with a ServiceError (authorization included) as the RPC's status
        and a bug as INTERNAL (logged, no traceback sent)."""
        try:
            return await call(self.owner(context))
        except ServiceError as error:
            refusal = error
        except Exception:
            logger.exception("unhandled error in an RPC")
            refusal = ServiceError(INTERNAL, INTERNAL.example)
        await context.abort(grpc_code(refusal), refusal.detail)
        raise AssertionError("abort raises")  # never reached

    async def Predict(self, request: pb.PredictRequest, context: Context) -> pb.Prediction:
        async def call(_owner: str) -> pb.Prediction:
            body = await self.service.in_thread(validated, PredictRequest, predict_json,
                                                request, bulk=large(request))
            answer = await self.service.predict(body)
            return await self.service.in_thread(prediction_proto, answer, bulk=large(request))
        return await self._answer(context, call)

    async def Batch(self, request: pb.BatchRequest, context: Context) -> pb.BatchResponse:
        async def call(_owner: str) -> pb.BatchResponse:
            body = await self.service.in_thread(validated, BatchRequest, batch_json, request,
                                                bulk=large(request))
            answer = await self.service.batch(body)
            return await self.service.in_thread(batch_proto, answer, bulk=large(request))
        return await self._answer(context, call)

    async def GetSession(self, request: pb.SessionRequest, context: Context
                         ) -> pb.SessionState:
        async def call(owner: str) -> pb.SessionState:
            return session_proto(await self.service.session_state(owner, request.session_id))
        return await self._answer(context, call)

    async def DeleteSession(self, request: pb.SessionRequest, context: Context
                            ) -> pb.DeleteSessionResponse:
        async def call(owner: str) -> pb.DeleteSessionResponse:
            await self.service.delete(owner, request.session_id)
            return pb.DeleteSessionResponse()
        return await self._answer(context, call)

    async def StreamSession(self, request_iterator: AsyncIterator[pb.Snapshot],
                            context: Context) -> AsyncIterator[pb.StreamReply]:
        """Each snapshot's prediction or, refused, its error, in order; the stream goes on
        (only a missing or wrong key ends it)."""
        try:
            owner = self.owner(context)
        except ServiceError as error:
            await context.abort(grpc_code(error), error.detail)
        async for snapshot in request_iterator:
            try:
                body = await self.service.in_thread(validated, SnapshotRequest,
                                                    snapshot_json, snapshot)
                answer = await self.service.snapshot(owner, snapshot.session_id, body)
                reply = pb.StreamReply(prediction=await self.service.in_thread(
                    prediction_proto, answer.answer))
            except ServiceError as error:
                reply = pb.StreamReply(error=problem_proto(error))
            except Exception:
                logger.exception("unhandled error on a StreamSession snapshot")
                reply = pb.StreamReply(error=problem_proto(ServiceError(INTERNAL,
                                                                        INTERNAL.example)))
            yield reply


async def start_grpc(service: DataPlane, api_keys: ApiKeys, address: str,
                     max_message_bytes: int) -> grpc.aio.Server:
    """Serve the RPCs, health checking and reflection on ``address`` (host:port); a request
    message may be as large as a REST body (``max_message_bytes``)."""
    server = grpc.aio.server(options=[("grpc.max_receive_message_length", max_message_bytes)])
    pb_grpc.add_PredictorServicer_to_server(PredictorServicer(service, api_keys), server)
    health_servicer = health.aio.HealthServicer()
    health_pb2_grpc.add_HealthServicer_to_server(health_servicer, server)

    async def follow(ready: bool) -> None:  # the overall status and the service's, as /readyz
        status = (health_pb2.HealthCheckResponse.SERVING if ready
                  else health_pb2.HealthCheckResponse.NOT_SERVING)
        for name in ("", SERVICE_NAME):
            await health_servicer.set(name, status)

    service.readiness.on_change(follow)
    await service.readiness.tell()
    reflection.enable_server_reflection(
        (SERVICE_NAME, health.SERVICE_NAME, reflection.SERVICE_NAME), server)
    server.add_insecure_port(address)
    await server.start()
    return server
