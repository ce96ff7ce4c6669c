"""gRPC beside REST in one process: the same snapshots give identical predictions over both,
refusals map to the right status codes with REST's messages and REST's rules (session ids,
modes, horizons), a refused snapshot is an error reply on a stream that goes on, health and
reflection answer, and the committed generated code is what the proto generates."""

from __future__ import annotations

import filecmp
from collections.abc import Iterator

import grpc
import httpx
import pytest
from grpc_health.v1 import health_pb2, health_pb2_grpc
from grpc_reflection.v1alpha import reflection_pb2, reflection_pb2_grpc

from clients.grpc_client import GrpcPredictorClient
from service.grpc.codegen import OUT, generate
from service.grpc.convert import predict_message
from service.grpc.gen.sfmgnet.v1 import predictor_pb2 as pb
from service.grpc.gen.sfmgnet.v1 import predictor_pb2_grpc as pb_grpc
from tests.service.conftest import free_port, moved, start_server


@pytest.fixture(scope="module")
def both() -> Iterator[tuple[str, str]]:
    grpc_port = free_port()
    running = start_server("--grpc-port", str(grpc_port), env={"SFMGNET_MAX_AGENTS": "12"})
    process, url = running.process, running.url
    yield url, f"127.0.0.1:{grpc_port}"
    process.terminate()
    process.wait(timeout=30)


def rest_trajectories(body: dict) -> list:
    return [(a["id"], a["status"], a["trajectory"] or [], a["covariance"] or [])
            for a in body["agents"]]


def grpc_trajectories(message) -> list:
    return [(a.id, a.status, [[p.x, p.y] for p in a.trajectory],
             [[c.sxx, c.sxy, c.syy] for c in a.covariance]) for a in message.agents]


def test_rest_and_grpc_give_identical_predictions(both, snapshot_body, predict_body):
    url, target = both
    snapshots = [moved(snapshot_body, dt=0.4 * k, dx=0.5 * k) for k in range(4)]
    rest = [rest_trajectories(httpx.post(f"{url}/v1/sessions/rest-1/snapshots", json=s,
                                         timeout=30).json()) for s in snapshots]
    with GrpcPredictorClient(target) as client:
        streamed = [grpc_trajectories(r.prediction)
                    for r in client.stream_session("grpc-1", snapshots)]
        assert streamed == rest
        assert client.session("grpc-1").snapshots == 4
        client.delete_session("grpc-1")
        with pytest.raises(grpc.RpcError) as missing:
            client.session("grpc-1")
        assert missing.value.code() == grpc.StatusCode.NOT_FOUND
        single = httpx.post(f"{url}/v1/predict", json=predict_body, timeout=30).json()
        assert grpc_trajectories(client.predict(predict_body)) == rest_trajectories(single)
        scene = dict(predict_body, future={single["agents"][0]["id"]: [
            [x + 1.0, y] for x, y in single["agents"][0]["trajectory"]]})
        batch = client.batch([scene])
        assert batch.metrics.agents == 1 and abs(batch.metrics.ade - 1.0) < 1e-9


def rest_modes(body: dict) -> list:
    return [[(round(m["probability"], 12), m["trajectory"], m["covariance"])
             for m in a["modes"] or []] for a in body["agents"]]


def grpc_modes(message) -> list:
    return [[(round(m.probability, 12), [[p.x, p.y] for p in m.trajectory],
              [[c.sxx, c.sxy, c.syy] for c in m.covariance]) for m in a.modes]
            for a in message.agents]


def test_modes_are_the_same_over_rest_and_grpc_on_a_real_server(both, snapshot_body,
                                                                predict_body):
    url, target = both
    snapshots = [dict(moved(snapshot_body, dt=0.4 * k, dx=0.5 * k), modes=3) for k in range(3)]
    rest = [httpx.post(f"{url}/v1/sessions/rest-modes/snapshots", json=s, timeout=30).json()
            for s in snapshots]
    assert any(a["modes"] for a in rest[-1]["agents"])
    # Every mode of every predicted agent states its spread, one covariance per position.
    assert all(len(m["covariance"]) == len(m["trajectory"])
               for a in rest[-1]["agents"] for m in a["modes"] or [])
    with GrpcPredictorClient(target) as client:
        streamed = [r.prediction for r in client.stream_session("grpc-modes", snapshots)]
        assert [grpc_modes(p) for p in streamed] == [rest_modes(b) for b in rest]
        last = streamed[-1].agents
        assert all(abs(sum(m.probability for m in a.modes) + a.mode_remainder - 1) < 1e-9
                   for a in last if a.modes)
        single = httpx.post(f"{url}/v1/predict", json=dict(predict_body, modes=2),
                            timeout=30).json()
        assert grpc_modes(client.predict(dict(predict_body, modes=2))) == rest_modes(single)
        agent = next(a for a in single["agents"] if a["modes"])
        future = {agent["id"]: agent["modes"][1]["trajectory"]}
        batch = client.batch([dict(predict_body, modes=2, future=future)])
        assert batch.scene_metrics[0].min_ade == pytest.approx(0.0, abs=1e-9)
        with pytest.raises(grpc.RpcError) as refused:
            client.predict(dict(predict_body, modes=12))
        assert refused.value.code() == grpc.StatusCode.INVALID_ARGUMENT
        assert "modes" in refused.value.details()


def test_plans_and_candidates_are_the_same_over_rest_and_grpc(both, predict_body):
    url, target = both
    robot = predict_body["agents"][0]
    x, y = robot["history"][-1][1:]
    plan = [[x, y + 0.4 * k] for k in range(1, 13)]
    other = [[x + 0.4 * k, y] for k in range(1, 13)]
    body = dict(predict_body, plans=[{"id": robot["id"], "trajectory": plan}],
                candidates=[{"plans": [{"id": robot["id"], "trajectory": other}]}],
                clearance_m=2.0)
    rest = httpx.post(f"{url}/v1/predict", json=body, timeout=30).json()
    with GrpcPredictorClient(target) as client:
        answer = client.predict(body)
    assert grpc_trajectories(answer) == rest_trajectories(rest)
    assert answer.agents[0].status == "planned"
    [candidate] = answer.candidates
    assert grpc_trajectories(candidate) == rest_trajectories(rest["candidates"][0])
    assert candidate.min_distance_m == rest["candidates"][0]["min_distance_m"]
    assert candidate.closest_agent == rest["candidates"][0]["closest_agent"]
    with GrpcPredictorClient(target) as client, pytest.raises(grpc.RpcError) as refused:
        client.predict(dict(body, plans=[{"id": robot["id"], "trajectory": plan[:3]}]))
    assert refused.value.code() == grpc.StatusCode.INVALID_ARGUMENT
    assert "plans[0].trajectory" in refused.value.details()


def test_refusals_keep_the_rest_message_and_map_to_status_codes(both, snapshot_body,
                                                                 predict_body):
    url, target = both
    with GrpcPredictorClient(target) as client:
        bad = dict(predict_body, agents=[])
        rest = httpx.post(f"{url}/v1/predict", json=bad, timeout=30).json()
        with pytest.raises(grpc.RpcError) as empty:
            client.predict(bad)
        assert empty.value.code() == grpc.StatusCode.INVALID_ARGUMENT
        assert empty.value.details() == rest["detail"]
        first, stale, later = client.stream_session(
            "grpc-2", [moved(snapshot_body, dt=0.4), snapshot_body, moved(snapshot_body, 0.8)])
        assert first.WhichOneof("reply") == "prediction"
        # A stale frame is answered with its problem, REST's, and the stream goes on.
        rest_stale = httpx.post(f"{url}/v1/sessions/rest-2/snapshots",
                                json=moved(snapshot_body, dt=0.4), timeout=30)
        rest_stale = httpx.post(f"{url}/v1/sessions/rest-2/snapshots", json=snapshot_body,
                                timeout=30).json()
        assert stale.WhichOneof("reply") == "error"
        assert stale.error.code == "FAILED_PRECONDITION" and stale.error.status == 409
        assert (stale.error.type, stale.error.title, stale.error.detail) == (
            rest_stale["type"], rest_stale["title"], rest_stale["detail"])
        assert [(e.field, e.reason) for e in stale.error.errors] == [
            (e["field"], e["reason"]) for e in rest_stale["errors"]]
        assert later.WhichOneof("reply") == "prediction"
        assert later.prediction.timestamp == snapshot_body["timestamp"] + 0.8
        assert client.session("grpc-2").snapshots == 2
        crowd = dict(predict_body, groups=[], agents=[dict(predict_body["agents"][0], id=str(i))
                                           for i in range(13)])
        with pytest.raises(grpc.RpcError) as too_many:
            client.predict(crowd)
        assert too_many.value.code() == grpc.StatusCode.RESOURCE_EXHAUSTED
        assert "the limit is 12 (max_agents)" in too_many.value.details()


@pytest.mark.parametrize("session_id", ["", "a/b c", "x" * 5000, "café"])
def test_grpc_refuses_the_session_ids_rest_refuses(both, snapshot_body, session_id):
    url, target = both
    with GrpcPredictorClient(target) as client:
        [reply] = client.stream_session(session_id, [snapshot_body])
        assert reply.WhichOneof("reply") == "error"
        assert reply.error.code == "INVALID_ARGUMENT"
        assert reply.error.errors[0].field == "session_id"
        for call in (client.session, client.delete_session):
            with pytest.raises(grpc.RpcError) as refused:
                call(session_id)
            assert refused.value.code() == grpc.StatusCode.INVALID_ARGUMENT
            assert refused.value.details().startswith("session_id: ")
    if session_id:  # REST refuses it in the path the same way
        response = httpx.get(f"{url}/v1/sessions/{session_id}", timeout=10)
        assert response.status_code in (404, 422), response.text


@pytest.mark.parametrize(("field", "value"), [("modes", 0), ("horizon_steps", 0),
                                              ("horizon_steps", 13), ("modes", 10)])
def test_a_set_modes_or_horizon_is_checked_as_rest_checks_it(both, predict_body, field, value):
    url, target = both
    rest = httpx.post(f"{url}/v1/predict", json=dict(predict_body, **{field: value}),
                      timeout=30).json()
    assert rest["status"] == 422 and rest["errors"][0]["field"] == field
    message = pb.PredictRequest()
    message.CopyFrom(predict_message(predict_body))
    setattr(message.options, field, value)  # set, even to 0: proto3 `optional` keeps it
    with grpc.insecure_channel(target) as channel, pytest.raises(grpc.RpcError) as refused:
        pb_grpc.PredictorStub(channel).Predict(message, timeout=30)
    assert refused.value.code() == grpc.StatusCode.INVALID_ARGUMENT
    assert refused.value.details() == rest["detail"]


def test_health_and_reflection(both):
    _, target = both
    with grpc.insecure_channel(target) as channel:
        health = health_pb2_grpc.HealthStub(channel)
        answer = health.Check(health_pb2.HealthCheckRequest(service="sfmgnet.v1.Predictor"))
        assert answer.status == health_pb2.HealthCheckResponse.SERVING
        stub = reflection_pb2_grpc.ServerReflectionStub(channel)
        responses = stub.ServerReflectionInfo(iter([reflection_pb2.ServerReflectionRequest(
            list_services="")]))
        names = {s.name for r in responses for s in r.list_services_response.service}
        assert {"sfmgnet.v1.Predictor", "grpc.health.v1.Health"} <= names


def test_generated_code_is_fresh(tmp_path):
    fresh = generate(tmp_path)
    for path in fresh:
        committed = OUT / path.relative_to(tmp_path)
        assert filecmp.cmp(path, committed, shallow=False), (
            f"{committed} is stale: run `python -m service.grpc.codegen`")
