"""Every endpoint through the real app (the shipped ONNX model), and every bad input."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from service.schemas import BatchResponse, PredictionResponse
from sfmgnet.contract import PREDICTED_FORCES
from tests.service.conftest import moved


def test_predict_the_swagger_example_as_is(client, predict_body):
    response = client.post("/v1/predict", json=predict_body)
    assert response.status_code == 200, response.text
    body = response.json()
    # The body is built as a dict for speed: it must still be what the schema documents, key
    # for key and in the model's order.
    documented = PredictionResponse.model_validate(body).model_dump(mode="json")
    assert list(documented) == list(body) and documented == body
    assert body["step_s"] == 0.4 and body["frame_id"] == "eth_world"
    assert body["model"]["name"] == "sfmgnet" and len(body["model"]["sha256"]) == 64
    assert len(body["agents"]) == len(predict_body["agents"])
    for agent, sent in zip(body["agents"], predict_body["agents"], strict=True):
        assert agent["id"] == sent["id"] and agent["status"] == "predicted"
        assert len(agent["trajectory"]) == 12
        assert set(agent["forces"]) == set(PREDICTED_FORCES)
        assert all(len(v) == 12 for v in agent["forces"].values())
        # It keeps walking roughly the way it came: the first step is near the last
        # displacement carried on.
        (_t1, x1, y1), (_t0, x0, y0) = sent["history"][-1], sent["history"][-2]
        guess = [x1 + (x1 - x0), y1 + (y1 - y0)]
        first = agent["trajectory"][0]
        assert abs(first[0] - guess[0]) < 0.5 and abs(first[1] - guess[1]) < 0.5
        assert 0 <= agent["goal"]["probability"] <= 1


def test_impossible_histories_are_refused(client, predict_body):
    jump = copy.deepcopy(predict_body)
    jump["agents"][0]["history"][-1][2] += 50.0  # 50 m in one 0.4 s step
    problem = client.post("/v1/predict", json=jump).json()
    assert problem["status"] == 422 and "m/s between t" in problem["detail"]
    far = copy.deepcopy(predict_body)
    far["agents"][0]["history"][-1][1] = 3e7  # beyond the 1000 km square
    problem = client.post("/v1/predict", json=far).json()
    assert problem["status"] == 422
    assert problem["errors"][0]["field"] == "agents[0].history[7][1]"


def test_horizon_and_modules_are_honoured(client, predict_body):
    predict_body.update(horizon_steps=5, modules=["goal"])
    agents = client.post("/v1/predict", json=predict_body).json()["agents"]
    assert all(len(a["trajectory"]) == 5 for a in agents)
    assert all(f == [0.0, 0.0] for a in agents for f in a["forces"]["pedestrian"])


def test_session_lifecycle(client, snapshot_body):
    first = client.post("/v1/sessions/robot-1/snapshots", json=snapshot_body)
    assert first.status_code == 200
    assert {a["status"] for a in first.json()["agents"]} == {"warming_up"}
    assert "1 more observation" in first.json()["agents"][0]["needs"]
    second = client.post("/v1/sessions/robot-1/snapshots", json=moved(snapshot_body))
    assert second.status_code == 200
    for response in (first, second):
        body = response.json()
        assert PredictionResponse.model_validate(body).model_dump(mode="json") == body
    agents = second.json()["agents"]
    assert {a["status"] for a in agents} == {"predicted"}
    # Everyone moved +0.5 m in x in 0.4 s: the prediction carries on along +x.
    for agent, sent in zip(agents, moved(snapshot_body)["agents"], strict=True):
        assert agent["trajectory"][0][0] > sent["position"][0]
    state = client.get("/v1/sessions/robot-1").json()
    assert state["snapshots"] == 2 and state["last_timestamp"] == snapshot_body["timestamp"] + 0.4
    track = state["tracks"][0]
    assert track["observations"] == 2 and len(track["hypotheses"]) == len(
        track["probabilities"])
    assert abs(sum(track["probabilities"]) - 1) < 1e-9
    assert client.delete("/v1/sessions/robot-1").status_code == 204
    assert client.get("/v1/sessions/robot-1").status_code == 404
    assert client.delete("/v1/sessions/robot-1").status_code == 404


def nan_body(snapshot: dict) -> str:
    text = json.dumps(snapshot)
    x = snapshot["agents"][0]["position"][0]
    return text.replace(json.dumps(x), "NaN", 1)


BAD_SNAPSHOTS = {
    "no agents": (lambda b: b.update(agents=[]), "agents"),
    "duplicate ids": (lambda b: b["agents"].append(dict(b["agents"][0])), "duplicate"),
    "unknown group member": (lambda b: b.update(groups=[["nobody", b["agents"][0]["id"]]]),
                             "unknown agent id"),
    "agent in two groups": (lambda b: b.update(groups=[[b["agents"][0]["id"]],
                                                       [b["agents"][0]["id"]]]),
                            "already in"),
    "degenerate segment": (lambda b: b.update(obstacles={"segments": [[[1, 1], [1, 1]]]}),
                           "degenerate"),
    "negative radius": (lambda b: b.update(obstacles={"circles": [{"center": [0, 0],
                                                                   "radius": -1}]}), "radius"),
    "horizon 0": (lambda b: b.update(horizon_steps=0), "horizon_steps"),
    "horizon 13": (lambda b: b.update(horizon_steps=13), "horizon_steps"),
    "unknown module": (lambda b: b.update(modules=["goal", "telepathy"]), "modules"),
    "infinite position": (lambda b: b["agents"][0].update(position=[1e400, 0]), "position"),
    "unknown field": (lambda b: b.update(colour="red"), "colour"),
}


@pytest.mark.parametrize("case", list(BAD_SNAPSHOTS))
def test_bad_snapshots_are_422_problems_that_name_the_field(client, snapshot_body, case):
    change, expected = BAD_SNAPSHOTS[case]
    body = copy.deepcopy(snapshot_body)
    change(body)
    response = client.post("/v1/sessions/s/snapshots", content=json.dumps(body),
                           headers={"content-type": "application/json"})
    assert response.status_code == 422, response.text
    assert response.headers["content-type"] == "application/problem+json"
    problem = response.json()
    assert problem["status"] == 422 and problem["instance"] == "/v1/sessions/s/snapshots"
    assert expected in json.dumps(problem["errors"]), problem
    assert client.get("/v1/sessions/s").status_code == 404  # nothing created


def test_duplicate_ids_name_the_agents_field(client, snapshot_body):
    body = copy.deepcopy(snapshot_body)
    body["agents"].append(dict(body["agents"][0]))
    response = client.post("/v1/sessions/s/snapshots", content=json.dumps(body),
                           headers={"content-type": "application/json"})
    assert response.status_code == 422
    errors = response.json()["errors"]
    assert errors == [{"field": "agents",
                       "reason": f"duplicate id(s) {body['agents'][0]['id']}"}], errors


def test_nan_coordinates_are_refused(client, snapshot_body):
    response = client.post("/v1/sessions/s/snapshots", content=nan_body(snapshot_body),
                           headers={"content-type": "application/json"})
    assert response.status_code == 422
    assert "agents[0].position" in json.dumps(response.json()["errors"])


def test_a_refused_snapshot_leaves_the_session_exactly_as_it_was(client, snapshot_body):
    client.post("/v1/sessions/s/snapshots", json=snapshot_body)
    client.post("/v1/sessions/s/snapshots", json=moved(snapshot_body))
    before = client.get("/v1/sessions/s").json()
    stale = client.post("/v1/sessions/s/snapshots", json=moved(snapshot_body, dt=0.2))
    assert stale.status_code == 409 and stale.json()["errors"][0]["field"] == "timestamp"
    other_frame = moved(snapshot_body, dt=0.8)
    other_frame["frame_id"] = "map"
    assert client.post("/v1/sessions/s/snapshots", json=other_frame).status_code == 409
    broken = moved(snapshot_body, dt=0.8)
    broken["groups"] = [["ghost"]]
    assert client.post("/v1/sessions/s/snapshots", json=broken).status_code == 422
    teleport = moved(snapshot_body, dt=0.8, dx=100.0)  # 100 m in 0.4 s: not a pedestrian
    refused = client.post("/v1/sessions/s/snapshots", json=teleport)
    assert refused.status_code == 422
    assert refused.json()["errors"][0]["field"] == "agents[0].position"
    assert client.get("/v1/sessions/s").json() == before
    # And it goes on from where it was.
    assert client.post("/v1/sessions/s/snapshots",
                       json=moved(snapshot_body, dt=0.8)).status_code == 200


def test_a_snapshot_the_tracker_refuses_drops_its_queued_prediction(client, snapshot_body,
                                                                    monkeypatch):
    """The shipped graphs read no IMM goal, so a snapshot's scene goes to the engine before the
    tracker takes it; if the tracker then refuses it, nothing of it stays."""
    from sfmgnet.goals.tracker import GoalTracker

    assert client.app.state.service.engine.card.goal_source != "imm"
    client.post("/v1/sessions/t/snapshots", json=snapshot_body)
    client.post("/v1/sessions/t/snapshots", json=moved(snapshot_body))
    before = client.get("/v1/sessions/t").json()
    original = GoalTracker.update

    def refuse(self, *args, **kwargs):
        raise ValueError("refused by the test's tracker")

    monkeypatch.setattr(GoalTracker, "update", refuse)
    refused = client.post("/v1/sessions/t/snapshots", json=moved(snapshot_body, dt=0.8))
    assert refused.status_code == 422
    assert refused.json()["errors"] == [{"field": "agents",
                                         "reason": "refused by the test's tracker"}]
    monkeypatch.setattr(GoalTracker, "update", original)
    assert client.get("/v1/sessions/t").json() == before
    later = client.post("/v1/sessions/t/snapshots", json=moved(snapshot_body, dt=0.8))
    assert later.status_code == 200
    assert {a["status"] for a in later.json()["agents"]} == {"predicted"}


def test_agent_limit_names_the_field_of_each_route(make_client, predict_body):
    client = make_client(max_agents=3)
    reason = "9 agents, the limit is 3 (max_agents)"
    problem = client.post("/v1/predict", json=predict_body).json()
    assert problem["errors"] == [{"field": "agents", "reason": reason}]
    small = dict(predict_body, agents=predict_body["agents"][:3], groups=[])
    for scenes, field in (([predict_body], "scenes[0].agents"),
                          ([small, predict_body], "scenes[1].agents")):
        problem = client.post("/v1/batch", json={"scenes": scenes}).json()
        assert problem["errors"] == [{"field": field, "reason": reason}]


def test_limits(make_client, snapshot_body):
    client = make_client(max_agents=3, max_body_bytes=2000)
    response = client.post("/v1/sessions/s/snapshots", json=snapshot_body)
    assert response.status_code == 422
    assert response.json()["errors"][0] == {"field": "agents",
                                            "reason": "9 agents, the limit is 3 (max_agents)"}
    big = dict(snapshot_body, frame_id="x" * 100, obstacles={"segments": [
        [[i, 0], [i, 1]] for i in range(100)]})
    response = client.post("/v1/sessions/s/snapshots", json=big)
    assert response.status_code == 413 and response.json()["title"] == "Request too large"
    response = client.post("/v1/sessions/s/snapshots", content=b"timestamp=1",
                           headers={"content-type": "application/x-www-form-urlencoded"})
    assert response.status_code == 415
    response = client.post("/v1/sessions/bad%20id!/snapshots", json=snapshot_body)
    assert response.status_code == 422
    assert response.json()["errors"][0]["field"] == "session_id"


def test_sessions_expire_and_the_oldest_is_evicted_beyond_the_cap(make_client, snapshot_body):
    client = make_client(max_sessions=2)
    for name in ("a", "b", "c"):
        assert client.post(f"/v1/sessions/{name}/snapshots", json=snapshot_body).status_code \
            == 200
    assert client.get("/v1/sessions/a").status_code == 404
    assert client.get("/v1/sessions/c").status_code == 200
    metrics = client.get("/metrics").text
    assert 'sfmgnet_sessions_evicted_total{reason="lru"} 1.0' in metrics
    assert "sfmgnet_sessions 2.0" in metrics
    expiring = make_client(session_ttl_s=0.0)
    expiring.post("/v1/sessions/x/snapshots", json=snapshot_body)
    assert expiring.get("/v1/sessions/x").status_code == 404


def test_bearer_auth(make_client, predict_body):
    client = make_client(api_keys=("k-one", "k-two"))
    assert client.post("/v1/predict", json=predict_body).status_code == 401
    wrong = client.post("/v1/predict", json=predict_body,
                        headers={"Authorization": "Bearer nope"})
    assert wrong.status_code == 401
    assert wrong.headers["content-type"] == "application/problem+json"
    assert "nope" not in wrong.text
    ok = client.post("/v1/predict", json=predict_body,
                     headers={"Authorization": "Bearer k-two"})
    assert ok.status_code == 200
    for open_route in ("/healthz", "/metrics", "/docs", "/openapi.json"):
        assert client.get(open_route).status_code == 200


def test_batch_scores_futures_with_the_same_predictions_as_predict(client, predict_body):
    single = client.post("/v1/predict", json=predict_body).json()
    scene = copy.deepcopy(predict_body)
    target = single["agents"][0]
    # Ground truth one metre off the prediction at every step: ADE = FDE = 1.
    scene["future"] = {target["id"]: [[x + 1.0, y] for x, y in target["trajectory"]]}
    response = client.post("/v1/batch", json={"scenes": [scene, predict_body]})
    assert response.status_code == 200, response.text
    body = response.json()
    assert BatchResponse.model_validate(body).model_dump(mode="json") == body
    assert body["metrics"]["agents"] == 1
    assert body["metrics"]["ade"] == pytest.approx(1.0) and body["metrics"]["fde"] == \
        pytest.approx(1.0)
    for result in body["results"]:
        for a, b in zip(result["agents"], single["agents"], strict=True):
            np.testing.assert_allclose(a["trajectory"], b["trajectory"], atol=1e-6)
    bad = copy.deepcopy(scene)
    bad["future"] = {target["id"]: [[0, 0]] * 3}
    response = client.post("/v1/batch", json={"scenes": [predict_body, bad]})
    assert response.status_code == 422
    assert response.json()["errors"][0]["field"] == f"scenes[1].future.{target['id']}"


def test_model_health_ready_and_metrics(client, predict_body):
    card = client.get("/v1/model").json()
    assert card["loaded"]["ready"] and card["onnx_sha256"] == card["loaded"]["sha256"]
    assert client.get("/healthz").json() == {"status": "ok"}
    assert client.get("/readyz").json()["status"] == "ready"
    client.post("/v1/predict", json=predict_body)
    metrics = client.get("/metrics").text
    assert 'sfmgnet_requests_total{method="POST",route="/v1/predict",status="200"}' in metrics
    assert "sfmgnet_inference_seconds_count" in metrics
    assert client.get("/nowhere").json()["status"] == 404
    # The schema and the docs assets get their own labels, not "unmatched".
    client.get("/openapi.json")
    page = client.get("/docs").text
    asset = next(part for part in page.split('"') if part.endswith("swagger-ui.css"))
    client.get(asset)
    metrics = client.get("/metrics").text
    assert 'route="/openapi.json",status="200"' in metrics
    assert 'route="/docs",status="200"' in metrics
    prefix = asset.split("/")[1]
    assert f'route="/{prefix}/{{path}}",status="200"' in metrics, metrics
    assert 'route="unmatched",status="404"' in metrics


def test_docs_are_served_without_a_cdn(client):
    page = client.get("/docs").text
    assert "cdn" not in page.lower()
    for asset in ("swagger-ui-bundle.js", "swagger-ui.css"):
        src = next(part for part in page.split('"') if part.endswith(asset))
        assert client.get(src).status_code == 200
    assert client.get("/redoc").status_code == 200


def test_openapi_yaml_is_the_apps_schema(client):
    with open("openapi.yaml") as handle:
        committed = yaml.safe_load(handle)
    assert committed == client.get("/openapi.json").json(), (
        "openapi.yaml is stale: run `sfmgnet openapi`")


def test_an_undeclared_method_is_405_and_broken_json_names_the_body(client, snapshot_body):
    put = client.put("/v1/sessions/m/snapshots", json=snapshot_body)
    assert put.status_code == 405, put.text
    assert put.headers["content-type"] == "application/problem+json"
    broken = client.post("/v1/predict", content=b'{"agents": [',
                         headers={"content-type": "application/json"})
    assert broken.status_code == 422
    assert broken.json()["errors"][0]["field"] == "body"
    assert "not valid JSON" in broken.json()["errors"][0]["reason"]
    text = client.post("/v1/predict", content=b"agents", headers={"content-type": "text/plain"})
    assert text.status_code == 415


def test_every_error_a_route_gives_is_documented_as_a_problem(client):
    schema = client.get("/openapi.json").json()
    assert "HTTPValidationError" not in schema["components"]["schemas"]
    problem = schema["components"]["schemas"]["ProblemDetails"]
    assert set(problem["required"]) == {"type", "title", "status", "detail", "instance"}
    snapshot = schema["paths"]["/v1/sessions/{session_id}/snapshots"]["post"]["responses"]
    assert {"401", "409", "413", "415", "422", "503"} <= set(snapshot)
    for status, response in snapshot.items():
        if status != "200":
            assert list(response["content"]) == ["application/problem+json"]
    assert "404" in schema["paths"]["/v1/sessions/{session_id}"]["get"]["responses"]


def test_every_route_parses_with_orjson_and_a_405_names_every_method(client):
    from service.api.encoding import OrjsonRoute
    from service.api.routes import operations, prediction, sessions

    routes = [r for m in (operations, prediction, sessions) for r in m.router.routes]
    assert len(routes) >= 9 and all(isinstance(r, OrjsonRoute) for r in routes)
    put = client.put("/v1/sessions/x", json={})
    assert put.status_code == 405 and put.headers["allow"] == "DELETE, GET"
    # Not UTF-8: the orjson request names the body (Starlette's own answers a bare 400).
    broken = client.post("/v1/batch", content=b"\xef\x59\x01",
                         headers={"content-type": "application/json"})
    assert broken.status_code == 422 and broken.json()["errors"][0]["field"] == "body"


def test_route_dependencies_run_on_the_event_loop():
    """A plain ``def`` dependency runs in FastAPI's thread pool: two thread hops per request
    (0.4 ms of a 20-agent snapshot when the routers first moved). Every one is async."""
    import inspect

    from service.api.routes import operations, prediction, sessions

    def calls(dependant):
        for dependency in dependant.dependencies:
            yield dependency.call
            yield from calls(dependency)

    found = [call for m in (operations, prediction, sessions) for route in m.router.routes
             for call in calls(route.dependant)]
    assert found and all(inspect.iscoroutinefunction(call) for call in found), found


def test_metrics_and_the_model_card_say_which_engine_path_served(client, snapshot_body):
    assert client.post("/v1/sessions/p/snapshots", json=snapshot_body).status_code == 200
    metrics = client.get("/metrics").text
    compiled = [line for line in metrics.splitlines()
                if line.startswith('sfmgnet_engine_calls_total{path="compiled"}')]
    assert compiled and float(compiled[0].split()[-1]) >= 1  # one scene: a compiled bucket
    loaded = client.get("/v1/model").json()["loaded"]
    assert loaded["compiled"] == [8, 16, 24, 32] and loaded["calls_by_path"]["compiled"] >= 1


def test_every_operation_has_a_stable_id():
    """Operation ids are names chosen once, not derived from the path and method (a generated
    client's function names; tests/service/test_generated_client.py calls one)."""
    schema = yaml.safe_load(Path("openapi.yaml").read_text())
    ids = {f"{method.upper()} {path}": operation["operationId"]
           for path, operations in schema["paths"].items()
           for method, operation in operations.items()}
    assert ids == {
        "POST /v1/sessions/{session_id}/snapshots": "post_snapshot",
        "GET /v1/sessions/{session_id}": "get_session",
        "DELETE /v1/sessions/{session_id}": "delete_session",
        "GET /v1/sessions/{session_id}/events": "session_events",
        "POST /v1/predict": "predict", "POST /v1/batch": "batch",
        "GET /v1/model": "get_model", "GET /healthz": "healthz", "GET /readyz": "readyz",
        "GET /metrics": "metrics"}
