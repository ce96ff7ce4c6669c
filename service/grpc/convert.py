"""Protobuf messages of ``sfmgnet.v1`` to and from the REST shape (the JSON bodies of the HTTP
API), both directions written once: the gRPC server reads requests and writes responses with
them, the gRPC client (clients/grpc_client.py) writes requests and could read responses with
them. The REST shape is the one the request models (service/schemas.py) validate, so both
transports check the same rules."""

from __future__ import annotations

from typing import Any

from service.grpc.gen.sfmgnet.v1 import predictor_pb2 as pb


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
    if options.horizon_steps:
        body["horizon_steps"] = options.horizon_steps
    if options.modules:
        body["modules"] = list(options.modules)
    if options.HasField("frame_id"):
        body["frame_id"] = options.frame_id
    if options.modes:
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
                              horizon_steps=body.get("horizon_steps", 0),
                              modules=body.get("modules", []), modes=body.get("modes", 0),
                              plans=[_plan(p) for p in body.get("plans", [])],
                              candidates=[pb.Candidate(plans=[_plan(p) for p in c["plans"]])
                                          for c in body.get("candidates", [])])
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


def _points(rows: Any) -> list[pb.Point]:
    """Points of (n, 2) rows: lists, tuples or a numpy array (the service's bodies)."""
    return [] if rows is None else [pb.Point(x=float(x), y=float(y)) for x, y in rows]


def _goal(goal: dict[str, Any] | None) -> pb.Goal | None:
    if goal is None:
        return None
    return pb.Goal(position=pb.Point(x=goal["position"][0], y=goal["position"][1]),
                   direction=pb.Point(x=goal["direction"][0], y=goal["direction"][1]),
                   probability=goal["probability"])


def prediction_proto(body: dict[str, Any]) -> pb.Prediction:
    model = body["model"]
    candidates = []
    for candidate in body.get("candidates") or []:
        message = pb.CandidatePrediction(agents=_agents_proto(candidate["agents"]))
        for key in ("min_distance_m", "closest_agent", "closest_step",
                    "first_step_within_clearance"):
            if candidate.get(key) is not None:
                setattr(message, key, candidate[key])
        candidates.append(message)
    return pb.Prediction(session_id=body.get("session_id") or "", timestamp=body["timestamp"],
                         step_s=body["step_s"], frame_id=body.get("frame_id") or "",
                         model=pb.ModelInfo(**model), agents=_agents_proto(body["agents"]),
                         candidates=candidates)


def _agents_proto(bodies: list[dict[str, Any]]) -> list[pb.AgentPrediction]:
    agents = []
    for agent in bodies:
        forces = agent.get("forces") or {}
        message = pb.AgentPrediction(
            id=agent["id"], status=agent["status"], needs=agent.get("needs") or "",
            trajectory=_points(agent.get("trajectory")),
            forces=pb.ForceSeries(**{k: _points(v) for k, v in forces.items()}))
        if agent.get("goal") is not None:
            message.goal.CopyFrom(_goal(agent["goal"]))
        for mode in agent.get("modes") or []:
            message.modes.append(pb.Mode(
                probability=mode["probability"], trajectory=_points(mode["trajectory"]),
                forces=pb.ForceSeries(**{k: _points(v) for k, v in mode["forces"].items()})))
        for key in ("ade_m", "fde_m", "mode_remainder", "min_ade_m", "min_fde_m"):
            if agent.get(key) is not None:
                setattr(message, key, agent[key])
        agents.append(message)
    return agents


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


def _batch_metrics(body: dict[str, Any]) -> pb.BatchMetrics:
    metrics = pb.BatchMetrics(agents=body["agents"])
    for key in ("ade", "fde", "min_ade", "min_fde"):
        if body.get(key) is not None:
            setattr(metrics, key, body[key])
    return metrics


def batch_proto(body: dict[str, Any]) -> pb.BatchResponse:
    return pb.BatchResponse(results=[prediction_proto(r) for r in body["results"]],
                            metrics=_batch_metrics(body["metrics"]),
                            scene_metrics=[_batch_metrics(m)
                                           for m in body.get("scene_metrics", [])])
