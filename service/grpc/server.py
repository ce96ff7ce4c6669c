"""gRPC front of the service: package ``sfmgnet.v1``, with standard health checking and
reflection, served from the same process and event loop as REST.

Every RPC calls the same :class:`~service.core.dataplane.PredictionService` as its REST
route, on the same request models (converted by service/grpc/convert.py), so both transports
share one engine, one session store and one set of rules. A refusal keeps its REST message;
its status code is its kind's in the error catalogue (service/core/errors.py).
"""

from __future__ import annotations

from collections.abc import AsyncIterator, Awaitable, Callable
from typing import Any, TypeVar

import grpc
from grpc_health.v1 import health, health_pb2, health_pb2_grpc
from grpc_reflection.v1alpha import reflection
from pydantic import BaseModel, ValidationError

from service.core.auth import ApiKeys
from service.core.dataplane import PredictionService
from service.core.errors import ServiceError, validation_error
from service.grpc.convert import (
    batch_json,
    batch_proto,
    predict_json,
    prediction_proto,
    session_proto,
    snapshot_json,
)
from service.grpc.gen.sfmgnet.v1 import predictor_pb2 as pb
from service.grpc.gen.sfmgnet.v1 import predictor_pb2_grpc as pb_grpc
from service.schemas import BatchRequest, PredictRequest, SnapshotRequest

Context = grpc.aio.ServicerContext
Model = TypeVar("Model", bound=BaseModel)
SERVICE_NAME = pb.DESCRIPTOR.services_by_name["Predictor"].full_name


def grpc_code(error: ServiceError) -> grpc.StatusCode:
    """The status of ``error``: its kind's in the catalogue."""
    return grpc.StatusCode[error.kind.grpc_code]


def validated(model: type[Model], body: dict[str, Any]) -> Model:
    """``body`` as ``model``, or the INVALID_REQUEST error REST would answer."""
    try:
        return model.model_validate(body)
    except ValidationError as error:
        raise validation_error(error.errors()) from None


Result = TypeVar("Result")


class PredictorServicer(pb_grpc.PredictorServicer):
    """The RPCs, each the service call of the REST route of the same name."""

    def __init__(self, service: PredictionService, api_keys: ApiKeys) -> None:
        self.service, self.api_keys = service, api_keys

    async def _answer(self, context: Context, call: Callable[[str], Awaitable[Result]]
                      ) -> Result:
        """``call(owner)``, with a ServiceError (authorization included) as the RPC's status."""
        try:
            owner = self.api_keys.owner(dict(context.invocation_metadata()).get(
                "authorization"))
            return await call(owner)
        except ServiceError as error:
            await context.abort(grpc_code(error), error.detail)
            raise  # abort raises; never reached

    async def Predict(self, request: pb.PredictRequest, context: Context) -> pb.Prediction:
        async def call(_owner: str) -> pb.Prediction:
            body = validated(PredictRequest, predict_json(request))
            return prediction_proto(await self.service.predict(body))
        return await self._answer(context, call)

    async def Batch(self, request: pb.BatchRequest, context: Context) -> pb.BatchResponse:
        async def call(_owner: str) -> pb.BatchResponse:
            body = validated(BatchRequest, batch_json(request))
            return batch_proto(await self.service.batch(body))
        return await self._answer(context, call)

    async def GetSession(self, request: pb.SessionRequest, context: Context
                         ) -> pb.SessionState:
        async def call(owner: str) -> pb.SessionState:
            state = await self.service.session_state(owner, request.session_id)
            return session_proto(state.model_dump())
        return await self._answer(context, call)

    async def DeleteSession(self, request: pb.SessionRequest, context: Context
                            ) -> pb.DeleteSessionResponse:
        async def call(owner: str) -> pb.DeleteSessionResponse:
            await self.service.delete(owner, request.session_id)
            return pb.DeleteSessionResponse()
        return await self._answer(context, call)

    async def StreamSession(self, request_iterator: AsyncIterator[pb.Snapshot],
                            context: Context) -> AsyncIterator[pb.Prediction]:
        async for snapshot in request_iterator:
            async def call(owner: str, snapshot: pb.Snapshot = snapshot) -> pb.Prediction:
                body = validated(SnapshotRequest, snapshot_json(snapshot))
                return prediction_proto(await self.service.snapshot(
                    owner, snapshot.session_id, body))
            yield await self._answer(context, call)


async def start_grpc(service: PredictionService, api_keys: ApiKeys, address: str
                     ) -> grpc.aio.Server:
    """Serve the RPCs, health checking and reflection on ``address`` (host:port)."""
    server = grpc.aio.server()
    pb_grpc.add_PredictorServicer_to_server(PredictorServicer(service, api_keys), server)
    health_servicer = health.aio.HealthServicer()
    health_pb2_grpc.add_HealthServicer_to_server(health_servicer, server)
    for name in ("", SERVICE_NAME):
        await health_servicer.set(name, health_pb2.HealthCheckResponse.SERVING)
    reflection.enable_server_reflection(
        (SERVICE_NAME, health.SERVICE_NAME, reflection.SERVICE_NAME), server)
    server.add_insecure_port(address)
    await server.start()
    return server
