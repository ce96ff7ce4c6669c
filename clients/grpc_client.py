"""Typed gRPC client of ``sfmgnet.v1.Predictor``. It takes the same request bodies as the REST
client (dicts in the REST shape, converted with the server's own converters) and returns the
protobuf messages (:func:`prediction_response` reads one as the REST client's model);
refusals raise ``grpc.RpcError`` with the REST message as details (over ``StreamSession``,
:class:`StreamSnapshotRefusedError` with the problem, and the stream goes on)."""

from __future__ import annotations

import queue
from collections.abc import Iterable, Iterator
from typing import Any

import grpc

from service.grpc.convert import batch_message, predict_message, snapshot_message
from service.grpc.gen.sfmgnet.v1 import predictor_pb2 as pb
from service.grpc.gen.sfmgnet.v1 import predictor_pb2_grpc as pb_grpc
from service.schemas import PredictionResponse
from sfmgnet.contract import PREDICTED_FORCES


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

    def session_stream(self, session_id: str) -> SessionStream:
        """One snapshot at a time over ``StreamSession`` (see :class:`SessionStream`)."""
        return SessionStream(self, session_id)


class StreamSnapshotRefusedError(Exception):
    """A snapshot ``StreamSession`` refused (its ``problem``: the REST problem's fields); the
    stream goes on with the next one."""

    def __init__(self, problem: pb.Problem) -> None:
        super().__init__(f"{problem.status} {problem.title}: {problem.detail}")
        self.problem = problem


class SessionStream:
    """A session's snapshots sent over one ``StreamSession`` call, each waiting for its
    answer before the next is sent (what a robot's perception loop does). A refused snapshot
    raises :class:`StreamSnapshotRefusedError` and the call goes on; a call the server ends (a wrong
    key, the server gone) raises ``grpc.RpcError`` and the next snapshot opens a new one."""

    def __init__(self, client: GrpcPredictorClient, session_id: str) -> None:
        self.client, self.session_id = client, session_id
        self._requests: queue.Queue[pb.Snapshot | None] | None = None
        self._responses: Iterator[pb.StreamReply] | None = None

    def _open(self) -> tuple[queue.Queue[pb.Snapshot | None], Iterator[pb.StreamReply]]:
        requests: queue.Queue[pb.Snapshot | None] = queue.Queue()

        def sent() -> Iterator[pb.Snapshot]:
            while (snapshot := requests.get()) is not None:
                yield snapshot

        responses = self.client.stub.StreamSession(sent(), metadata=self.client.metadata)
        self._requests, self._responses = requests, responses
        return requests, responses

    def snapshot(self, body: dict[str, Any]) -> pb.Prediction:
        """Send one snapshot (REST shape) and wait for its prediction."""
        if self._requests is None or self._responses is None:
            requests, responses = self._open()
        else:
            requests, responses = self._requests, self._responses
        requests.put(snapshot_message(self.session_id, body))
        try:
            reply = next(responses)
        except grpc.RpcError:
            self._requests = self._responses = None  # the call is over
            raise
        if reply.WhichOneof("reply") == "error":
            raise StreamSnapshotRefusedError(reply.error)
        return reply.prediction

    def close(self) -> None:
        """End the call (the session stays on the server)."""
        if self._requests is not None and self._responses is not None:
            self._requests.put(None)
            for _ in self._responses:  # the server ends once the requests do
                pass
        self._requests = self._responses = None


def _xy(points: Iterable[pb.Point]) -> list[tuple[float, float]]:
    return [(p.x, p.y) for p in points]


def _forces(series: pb.ForceSeries) -> dict[str, list[tuple[float, float]]] | None:
    forces = {name: _xy(getattr(series, name)) for name in PREDICTED_FORCES}
    return forces if any(forces.values()) else None


def _covariances(messages: Iterable[pb.Covariance]) -> list[tuple[float, float, float]] | None:
    return [(c.sxx, c.sxy, c.syy) for c in messages] or None


def _agents(messages: Iterable[pb.AgentPrediction]) -> list[dict[str, Any]]:
    agents = []
    for agent in messages:
        body: dict[str, Any] = {
            "id": agent.id, "status": agent.status, "needs": agent.needs or None,
            "trajectory": _xy(agent.trajectory) or None,
            "covariance": _covariances(agent.covariance), "forces": _forces(agent.forces),
            "modes": [{"probability": m.probability, "trajectory": _xy(m.trajectory),
                       "covariance": _covariances(m.covariance),
                       "forces": _forces(m.forces) or {}} for m in agent.modes] or None}
        if agent.HasField("goal"):
            body["goal"] = {"position": _xy([agent.goal.position])[0],
                            "direction": _xy([agent.goal.direction])[0],
                            "probability": agent.goal.probability}
        for key in ("ade_m", "fde_m", "mode_remainder", "min_ade_m", "min_fde_m"):
            if agent.HasField(key):
                body[key] = getattr(agent, key)
        agents.append(body)
    return agents


def prediction_response(message: pb.Prediction) -> PredictionResponse:
    """A gRPC prediction as the REST client's model (proto3 cannot tell an empty list from an
    absent one: an agent's empty trajectory, covariance, forces or modes read as absent)."""
    candidates = []
    for candidate in message.candidates:
        body: dict[str, Any] = {"agents": _agents(candidate.agents)}
        for key in ("min_distance_m", "closest_agent", "closest_step",
                    "first_step_within_clearance"):
            body[key] = getattr(candidate, key) if candidate.HasField(key) else None
        candidates.append(body)
    return PredictionResponse.model_validate({
        "session_id": message.session_id or None, "timestamp": message.timestamp,
        "step_s": message.step_s, "frame_id": message.frame_id or None,
        "model": {"name": message.model.name, "version": message.model.version,
                  "sha256": message.model.sha256},
        "agents": _agents(message.agents), "candidates": candidates or None,
        "velocity_noise": ({"ratio": message.velocity_noise.ratio,
                            "history_snapshots": message.velocity_noise.history_snapshots}
                           if message.HasField("velocity_noise") else None)})
