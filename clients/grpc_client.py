"""Typed gRPC client of ``sfmgnet.v1.Predictor``. It takes the same request bodies as the REST
client (dicts in the REST shape, converted with the server's own converters) and returns the
protobuf messages; refusals raise ``grpc.RpcError`` with the REST message as details."""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import Any

import grpc

from service.grpc_gen.sfmgnet.v1 import predictor_pb2 as pb
from service.grpc_gen.sfmgnet.v1 import predictor_pb2_grpc as pb_grpc


def _point(xy: Any) -> pb.Point:
    return pb.Point(x=float(xy[0]), y=float(xy[1]))


def scene_options(body: dict[str, Any]) -> pb.SceneOptions:
    """The optional scene fields of a REST body as SceneOptions."""
    options = pb.SceneOptions(groups=[pb.Group(ids=g) for g in body.get("groups", [])],
                              destinations=[_point(d) for d in body.get("destinations", [])],
                              horizon_steps=body.get("horizon_steps", 0),
                              modules=body.get("modules", []))
    if body.get("obstacles") is not None:
        obstacles = body["obstacles"]
        options.obstacles.CopyFrom(pb.Obstacles(
            segments=[pb.Segment(a=_point(a), b=_point(b)) for a, b in
                      obstacles.get("segments", [])],
            circles=[pb.Circle(center=_point(c["center"]), radius=c["radius"])
                     for c in obstacles.get("circles", [])]))
    if body.get("frame_id") is not None:
        options.frame_id = body["frame_id"]
    return options


def snapshot_message(session_id: str, body: dict[str, Any]) -> pb.Snapshot:
    return pb.Snapshot(session_id=session_id, timestamp=body["timestamp"],
                       agents=[pb.SnapshotAgent(id=a["id"], position=_point(a["position"]))
                               for a in body["agents"]], options=scene_options(body))


def predict_message(body: dict[str, Any]) -> pb.PredictRequest:
    request = pb.PredictRequest(
        agents=[pb.HistoryAgent(id=a["id"], history=[pb.Observation(t=t, x=x, y=y)
                                                     for t, x, y in a["history"]])
                for a in body["agents"]], options=scene_options(body))
    if body.get("timestamp") is not None:
        request.timestamp = body["timestamp"]
    return request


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
        request = pb.BatchRequest(scenes=[pb.BatchScene(
            scene=predict_message(s), future=[pb.Future(id=k, positions=[_point(p) for p in v])
                                              for k, v in (s.get("future") or {}).items()])
            for s in scenes])
        return self.stub.Batch(request, timeout=self.timeout_s, metadata=self.metadata)

    def session(self, session_id: str) -> pb.SessionState:
        return self.stub.GetSession(pb.SessionRequest(session_id=session_id),
                                    timeout=self.timeout_s, metadata=self.metadata)

    def delete_session(self, session_id: str) -> None:
        self.stub.DeleteSession(pb.SessionRequest(session_id=session_id),
                                timeout=self.timeout_s, metadata=self.metadata)

    def stream_session(self, session_id: str, snapshots: Iterable[dict[str, Any]]
                       ) -> Iterator[pb.Prediction]:
        """Send snapshots as they come; yields one prediction per snapshot, in order."""
        return self.stub.StreamSession((snapshot_message(session_id, s) for s in snapshots),
                                       metadata=self.metadata)
