"""Protobuf messages of ``sfmgnet.v1``: requests to and from the REST shape (the JSON bodies
of the HTTP API), both directions written once (the gRPC server reads requests with them, the
gRPC client, clients/grpc_client.py, writes them), and the data plane's typed answers
(service/core/answers.py) and errors as messages. The REST shape is the one the request models
(service/schemas.py) validate, so both transports check the same rules."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from service.core.answers import (
    AgentAnswer,
    BatchAnswer,
    BatchMetricsAnswer,
    GoalAnswer,
    PredictionAnswer,
)
from service.core.errors import PROBLEM_TYPE_BASE, ServiceError
from service.grpc.gen.sfmgnet.v1 import predictor_pb2 as pb
from service.schemas import SessionState


# ---------------------------------------------------------------- proto -> REST shape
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
    if options.HasField("horizon_steps"):
        body["horizon_steps"] = options.horizon_steps
    if options.modules:
        body["modules"] = list(options.modules)
    if options.HasField("frame_id"):
        body["frame_id"] = options.frame_id
    if options.HasField("modes"):
        body["modes"] = options.modes
    if options.plans:
        body["plans"] = [_plan_json(plan) for plan in options.plans]
    if options.candidates:
        body["candidates"] = [{"plans": [_plan_json(p) for p in c.plans]}
                              for c in options.candidates]
    if options.HasField("clearance_m"):
        body["clearance_m"] = options.clearance_m
    return body


def _plan_json(plan: pb.Plan) -> dict[str, Any]:
    return {"id": plan.id, "trajectory": [_xy(p) for p in plan.trajectory]}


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


def batch_json(request: pb.BatchRequest) -> dict[str, Any]:
    scenes = []
    for scene in request.scenes:
        body = predict_json(scene.scene)
        if scene.future:
            body["future"] = {f.id: [_xy(p) for p in f.positions] for f in scene.future}
        scenes.append(body)
    return {"scenes": scenes}


# ---------------------------------------------------------------- REST shape -> proto
def _point(xy: Any) -> pb.Point:
    return pb.Point(x=float(xy[0]), y=float(xy[1]))


def scene_options(body: dict[str, Any]) -> pb.SceneOptions:
    """The optional scene fields of a REST body as SceneOptions."""
    options = pb.SceneOptions(groups=[pb.Group(ids=g) for g in body.get("groups", [])],
                              destinations=[_point(d) for d in body.get("destinations", [])],
                              modules=body.get("modules", []),
                              plans=[_plan(p) for p in body.get("plans", [])],
                              candidates=[pb.Candidate(plans=[_plan(p) for p in c["plans"]])
                                          for c in body.get("candidates", [])])
    for name in ("horizon_steps", "modes"):
        if body.get(name) is not None:
            setattr(options, name, body[name])
    if body.get("clearance_m") is not None:
        options.clearance_m = body["clearance_m"]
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


def _plan(body: dict[str, Any]) -> pb.Plan:
    return pb.Plan(id=body["id"], trajectory=[_point(p) for p in body["trajectory"]])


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


def batch_message(scenes: list[dict[str, Any]]) -> pb.BatchRequest:
    return pb.BatchRequest(scenes=[pb.BatchScene(
        scene=predict_message(s), future=[pb.Future(id=k, positions=[_point(p) for p in v])
                                          for k, v in (s.get("future") or {}).items()])
        for s in scenes])


def _points(rows: np.ndarray | None) -> list[pb.Point]:
    """Points of (n, 2) rows [m or m/s²]."""
    return [] if rows is None else [pb.Point(x=x, y=y) for x, y in rows.tolist()]


def _covariances(rows: np.ndarray | None) -> list[pb.Covariance]:
    """Covariances of (n, 3) rows σxx, σxy, σyy [m²]."""
    return [] if rows is None else [pb.Covariance(sxx=a, sxy=b, syy=c)
                                    for a, b, c in rows.tolist()]


def _forces(forces: dict[str, np.ndarray] | None) -> pb.ForceSeries:
    return pb.ForceSeries(**{k: _points(v) for k, v in (forces or {}).items()})


def _goal(goal: GoalAnswer) -> pb.Goal:
    return pb.Goal(position=pb.Point(x=goal.position[0], y=goal.position[1]),
                   direction=pb.Point(x=goal.direction[0], y=goal.direction[1]),
                   probability=goal.probability)


def _optional(message: Any, answer: Any, names: Sequence[str]) -> None:
    """Set the optional fields ``names`` of ``message`` that ``answer`` has."""
    for name in names:
        value = getattr(answer, name)
        if value is not None:
            setattr(message, name, value)


def prediction_proto(answer: PredictionAnswer) -> pb.Prediction:
    candidates = []
    for candidate in answer.candidates or ():
        message = pb.CandidatePrediction(agents=_agents_proto(candidate.agents))
        _optional(message, candidate, ("min_distance_m", "closest_agent", "closest_step",
                                       "first_step_within_clearance"))
        candidates.append(message)
    model = answer.model
    message = pb.Prediction(session_id=answer.session_id or "", timestamp=answer.timestamp,
                            step_s=answer.step_s, frame_id=answer.frame_id or "",
                            model=pb.ModelInfo(name=model.name, version=model.version,
                                               sha256=model.sha256),
                            agents=_agents_proto(answer.agents), candidates=candidates)
    if answer.velocity_noise is not None:
        message.velocity_noise.CopyFrom(pb.VelocityNoise(
            ratio=answer.velocity_noise.ratio,
            history_snapshots=answer.velocity_noise.history_snapshots))
    return message


def _agents_proto(agents: Sequence[AgentAnswer]) -> list[pb.AgentPrediction]:
    out = []
    for agent in agents:
        message = pb.AgentPrediction(id=agent.id, status=agent.status, needs=agent.needs or "",
                                     trajectory=_points(agent.trajectory),
                                     forces=_forces(agent.forces),
                                     covariance=_covariances(agent.covariance))
        if agent.goal is not None:
            message.goal.CopyFrom(_goal(agent.goal))
        for mode in agent.modes or ():
            message.modes.append(pb.Mode(probability=mode.probability,
                                         trajectory=_points(mode.trajectory),
                                         forces=_forces(mode.forces),
                                         covariance=_covariances(mode.covariance)))
        _optional(message, agent, ("ade_m", "fde_m", "mode_remainder", "min_ade_m",
                                   "min_fde_m"))
        out.append(message)
    return out


def session_proto(state: SessionState) -> pb.SessionState:
    message = pb.SessionState(session_id=state.session_id, frame_id=state.frame_id or "",
                              snapshots=state.snapshots)
    if state.last_timestamp is not None:
        message.last_timestamp = state.last_timestamp
    for track in state.tracks:
        entry = pb.TrackState(id=track.id, observations=track.observations,
                              last_seen=track.last_seen,
                              hypotheses=[pb.Point(x=x, y=y) for x, y in track.hypotheses],
                              probabilities=track.probabilities)
        if track.goal is not None:
            entry.goal.CopyFrom(_goal(GoalAnswer(track.goal.position, track.goal.direction,
                                                 track.goal.probability)))
        message.tracks.append(entry)
    for noise in state.noise_history:
        message.noise_history.append(pb.NoiseBin(start_s=noise.start_s, lag0_m2=noise.lag0_m2,
                                                 lag1_m2=noise.lag1_m2))
    return message


def _batch_metrics(metrics: BatchMetricsAnswer) -> pb.BatchMetrics:
    message = pb.BatchMetrics(agents=metrics.agents)
    _optional(message, metrics, ("ade", "fde", "min_ade", "min_fde"))
    return message


def batch_proto(answer: BatchAnswer) -> pb.BatchResponse:
    return pb.BatchResponse(results=[prediction_proto(r) for r in answer.results],
                            metrics=_batch_metrics(answer.metrics),
                            scene_metrics=[_batch_metrics(m) for m in answer.scene_metrics])


def problem_proto(error: ServiceError) -> pb.Problem:
    """A refusal as the stream's error reply (REST's problem: type, title, status, detail,
    errors; and the kind's gRPC code)."""
    kind = error.kind
    return pb.Problem(type=PROBLEM_TYPE_BASE + kind.slug, title=kind.title,
                      status=kind.http_status, code=kind.grpc_code, detail=error.detail,
                      errors=[pb.FieldError(field=e.field, reason=e.reason)
                              for e in error.errors])
