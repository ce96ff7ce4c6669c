"""Typed gRPC client of ``sfmgnet.v1.Predictor``. It takes the same request bodies as the REST
client (dicts in the REST shape, converted with the server's own converters) and returns the
protobuf messages; refusals raise ``grpc.RpcError`` with the REST message as details."""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import Any

import grpc

from service.grpc.convert import batch_message, predict_message, snapshot_message
from service.grpc.gen.sfmgnet.v1 import predictor_pb2 as pb
from service.grpc.gen.sfmgnet.v1 import predictor_pb2_grpc as pb_grpc


class GrpcPredictorClient:
    """Blocking client over one channel; ``timeout_s`` per call; ``api_key`` as bearer
    metadata."""

    def __init__(self, target: str, api_key: str | None = None, timeout_s: float = 30.0
                 ) -> None:
        self.channel = grpc.insecure_channel(target)
        self.stub = pb_grpc.PredictorStub(self.channel)
        self.timeout_s = timeout_s
        self.metadata = [("authorization", f"Bearer {api_key}")] if api_key else []

    def close(self) -> None:
        self.channel.close()

    def __enter__(self) -> GrpcPredictorClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def predict(self, body: dict[str, Any]) -> pb.Prediction:
        return self.stub.Predict(predict_message(body), timeout=self.timeout_s,
                                 metadata=self.metadata)

    def batch(self, scenes: list[dict[str, Any]]) -> pb.BatchResponse:
        return self.stub.Batch(batch_message(scenes), timeout=self.timeout_s,
                               metadata=self.metadata)

    def session(self, session_id: str) -> pb.SessionState:
        return self.stub.GetSession(pb.SessionRequest(session_id=session_id),
                                    timeout=self.timeout_s, metadata=self.metadata)

    def delete_session(self, session_id: str) -> None:
        self.stub.DeleteSession(pb.SessionRequest(session_id=session_id),
                                timeout=self.timeout_s, metadata=self.metadata)

    def stream_session(self, session_id: str, snapshots: Iterable[dict[str, Any]]
                       ) -> Iterator[pb.StreamReply]:
        """Send snapshots as they come; yields one reply per snapshot, in order: its
        ``prediction``, or the ``error`` that refused it (the stream goes on)."""
        return self.stub.StreamSession((snapshot_message(session_id, s) for s in snapshots),
                                       metadata=self.metadata)
