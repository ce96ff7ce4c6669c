"""gRPC front of the service: package ``sfmgnet.v1``, with standard health checking and
reflection, served from the same process and event loop as REST.

Every RPC is the REST route of the same name run in-process (through httpx's ASGI transport
into the same app): one engine, one session store, one set of validation rules, the same
messages. A refusal keeps its REST message and maps to INVALID_ARGUMENT (422),
FAILED_PRECONDITION (409), NOT_FOUND (404), RESOURCE_EXHAUSTED (413, or more agents than the
limit), UNAUTHENTICATED (401) or UNAVAILABLE (503).
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from typing import Any

import grpc
import httpx
from fastapi import FastAPI
from grpc_health.v1 import health, health_pb2, health_pb2_grpc
from grpc_reflection.v1alpha import reflection

from service.grpc_gen.sfmgnet.v1 import predictor_pb2 as pb
from service.grpc_gen.sfmgnet.v1 import predictor_pb2_grpc as pb_grpc

Context = grpc.aio.ServicerContext
SERVICE_NAME = pb.DESCRIPTOR.services_by_name["Predictor"].full_name
_CODES = {400: grpc.StatusCode.INVALID_ARGUMENT, 422: grpc.StatusCode.INVALID_ARGUMENT,
          409: grpc.StatusCode.FAILED_PRECONDITION, 404: grpc.StatusCode.NOT_FOUND,
          413: grpc.StatusCode.RESOURCE_EXHAUSTED, 401: grpc.StatusCode.UNAUTHENTICATED,
          503: grpc.StatusCode.UNAVAILABLE}


# ---------------------------------------------------------------- proto -> REST JSON
def _xy(point: pb.Point) -> list[float]:
    return [point.x, point.y]


def options_json(options: pb.SceneOptions) -> dict[str, Any]:
    body: dict[str, Any] = {"groups": [list(g.ids) for g in options.groups],
                            "destinations": [_xy(d) for d in options.destinations]}
    if options.HasField("obstacles"):
        body["obstacles"] = {
            "segments": [[_xy(s.a), _xy(s.b)] for s in options.obstacles.segments],
            "circles": [{"center": _xy(c.center), "radius": c.radius}
                        for c in options.obstacles.circles]}
    if options.horizon_steps:
        body["horizon_steps"] = options.horizon_steps
    if options.modules:
        body["modules"] = list(options.modules)
    if options.HasField("frame_id"):
        body["frame_id"] = options.frame_id
    return body


def snapshot_json(snapshot: pb.Snapshot) -> dict[str, Any]:
    return {"timestamp": snapshot.timestamp,
            "agents": [{"id": a.id, "position": _xy(a.position)} for a in snapshot.agents],
            **options_json(snapshot.options)}


def predict_json(request: pb.PredictRequest) -> dict[str, Any]:
    body = {"agents": [{"id": a.id, "history": [[o.t, o.x, o.y] for o in a.history]}
                       for a in request.agents], **options_json(request.options)}
    if request.HasField("timestamp"):
        body["timestamp"] = request.timestamp
    return body


# ---------------------------------------------------------------- REST JSON -> proto
def _points(rows: list[list[float]] | None) -> list[pb.Point]:
    return [pb.Point(x=x, y=y) for x, y in rows or []]


def _goal(goal: dict[str, Any] | None) -> pb.Goal | None:
    if goal is None:
        return None
    return pb.Goal(position=pb.Point(x=goal["position"][0], y=goal["position"][1]),
                   direction=pb.Point(x=goal["direction"][0], y=goal["direction"][1]),
                   probability=goal["probability"])


def prediction_proto(body: dict[str, Any]) -> pb.Prediction:
    agents = []
    for agent in body["agents"]:
        forces = agent.get("forces") or {}
        message = pb.AgentPrediction(
            id=agent["id"], status=agent["status"], needs=agent.get("needs") or "",
            trajectory=_points(agent.get("trajectory")),
            forces=pb.ForceSeries(**{k: _points(v) for k, v in forces.items()}))
        if agent.get("goal") is not None:
            message.goal.CopyFrom(_goal(agent["goal"]))
        for key in ("ade_m", "fde_m"):
            if agent.get(key) is not None:
                setattr(message, key, agent[key])
        agents.append(message)
    model = body["model"]
    return pb.Prediction(session_id=body.get("session_id") or "", timestamp=body["timestamp"],
                         step_s=body["step_s"], frame_id=body.get("frame_id") or "",
                         model=pb.ModelInfo(**model), agents=agents)


def session_proto(body: dict[str, Any]) -> pb.SessionState:
    state = pb.SessionState(session_id=body["session_id"], frame_id=body.get("frame_id") or "",
                            snapshots=body["snapshots"])
    if body.get("last_timestamp") is not None:
        state.last_timestamp = body["last_timestamp"]
    for track in body["tracks"]:
        message = pb.TrackState(id=track["id"], observations=track["observations"],
                                last_seen=track["last_seen"],
                                hypotheses=_points(track["hypotheses"]),
                                probabilities=track["probabilities"])
        if track.get("goal") is not None:
            message.goal.CopyFrom(_goal(track["goal"]))
        state.tracks.append(message)
    return state


class PredictorServicer(pb_grpc.PredictorServicer):
    """The RPCs, each the in-process REST call of the same name."""

    def __init__(self, app: FastAPI) -> None:
        self.http = httpx.AsyncClient(transport=httpx.ASGITransport(app=app),
                                      base_url="http://grpc.internal", timeout=None)

    async def _call(self, context: Context, method: str, path: str,
                    body: Any = None) -> dict[str, Any]:
        headers = {k: v for k, v in context.invocation_metadata() if k == "authorization"}
        response = await self.http.request(method, path, json=body, headers=headers)
        if response.status_code >= 400:
            problem = response.json()
            errors = problem.get("errors", [])
            code = _CODES.get(response.status_code, grpc.StatusCode.INTERNAL)
            if any("the limit is" in e.get("reason", "") for e in errors):
                code = grpc.StatusCode.RESOURCE_EXHAUSTED
            await context.abort(code, problem.get("detail", problem.get("title", "")))
        return response.json() if response.content else {}

    async def Predict(self, request: pb.PredictRequest, context: Context) -> pb.Prediction:
        return prediction_proto(await self._call(context, "POST", "/v1/predict",
                                                 predict_json(request)))

    async def Batch(self, request: pb.BatchRequest, context: Context) -> pb.BatchResponse:
        scenes = []
        for scene in request.scenes:
            body = predict_json(scene.scene)
            if scene.future:
                body["future"] = {f.id: [_xy(p) for p in f.positions] for f in scene.future}
            scenes.append(body)
        result = await self._call(context, "POST", "/v1/batch", {"scenes": scenes})
        metrics = pb.BatchMetrics(agents=result["metrics"]["agents"])
        for key in ("ade", "fde"):
            if result["metrics"].get(key) is not None:
                setattr(metrics, key, result["metrics"][key])
        return pb.BatchResponse(results=[prediction_proto(r) for r in result["results"]],
                                metrics=metrics)

    async def GetSession(self, request: pb.SessionRequest, context: Context
                         ) -> pb.SessionState:
        return session_proto(await self._call(context, "GET",
                                              f"/v1/sessions/{request.session_id}"))

    async def DeleteSession(self, request: pb.SessionRequest, context: Context
                            ) -> pb.DeleteSessionResponse:
        await self._call(context, "DELETE", f"/v1/sessions/{request.session_id}")
        return pb.DeleteSessionResponse()

    async def StreamSession(self, request_iterator: AsyncIterator[pb.Snapshot],
                            context: Context) -> AsyncIterator[pb.Prediction]:
        async for snapshot in request_iterator:
            body = await self._call(context, "POST",
                                    f"/v1/sessions/{snapshot.session_id}/snapshots",
                                    snapshot_json(snapshot))
            yield prediction_proto(body)


async def start_grpc(app: FastAPI, host: str, port: int) -> grpc.aio.Server:
    """Serve the RPCs, health checking and reflection on ``host:port``."""
    server = grpc.aio.server()
    pb_grpc.add_PredictorServicer_to_server(PredictorServicer(app), server)
    health_servicer = health.aio.HealthServicer()
    health_pb2_grpc.add_HealthServicer_to_server(health_servicer, server)
    for name in ("", SERVICE_NAME):
        await health_servicer.set(name, health_pb2.HealthCheckResponse.SERVING)
    reflection.enable_server_reflection(
        (SERVICE_NAME, health.SERVICE_NAME, reflection.SERVICE_NAME), server)
    server.add_insecure_port(f"{host}:{port}")
    await server.start()
    return server
