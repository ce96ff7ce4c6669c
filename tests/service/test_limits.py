"""Every size that drives a request's cost has a limit: more is refused before any work with
the field, the count and the limit named (422 limit-exceeded, 413 over-work-budget), exactly
the limit is served, the model card lists them all, and a long history is trimmed to the part
a scene uses."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from service.core.scenes_in import HISTORY_LIMIT

LIMITS = {"max_agents": 9, "max_history_points": 8, "max_destinations": 2,
          "max_obstacles": 3, "max_request_work": 30}


@pytest.fixture
def limited(make_client):
    return make_client(**LIMITS)


def problem_of(response) -> tuple[int, str, list]:
    body = response.json()
    return response.status_code, body["type"].rsplit("/", 1)[1], body.get("errors", [])


def test_the_limits_are_in_the_model_card(limited):
    serving = limited.get("/v1/model").json()["serving"]
    assert serving["limits"] == LIMITS and serving["history_points_used"] == HISTORY_LIMIT


def test_each_limit_names_its_field_and_exactly_the_limit_is_served(limited, predict_body):
    predict_body = dict(predict_body, obstacles=None)
    assert len(predict_body["agents"]) == 9 and len(predict_body["agents"][0]["history"]) == 8
    at_limit = dict(predict_body, destinations=[[0.0, 0.0], [5.0, 5.0]], obstacles={
        "segments": [[[0, 0], [1, 0]], [[0, 1], [1, 1]]], "circles": [
            {"center": [3, 3], "radius": 0.5}]}, modes=2)  # 9 × (1 + 2) = 27 ≤ 30
    assert limited.post("/v1/predict", json=at_limit).status_code == 200
    longer = copy.deepcopy(predict_body)
    longer["agents"][3]["history"].insert(0, [-0.4, *longer["agents"][3]["history"][0][1:]])
    cases = [
        (longer, "agents[3].history", "9 points, the limit is 8 (max_history_points)"),
        (dict(predict_body, destinations=[[0, 0]] * 3), "destinations",
         "3 destinations, the limit is 2 (max_destinations)"),
        (dict(at_limit, obstacles={"segments": [[[0, 0], [1, 0]]] * 4}), "obstacles",
         "4 segments and circles, the limit is 3 (max_obstacles)"),
    ]
    for body, field, reason in cases:
        assert problem_of(limited.post("/v1/predict", json=body)) == (
            422, "limit-exceeded", [{"field": field, "reason": reason}])
    over = dict(at_limit, modes=3)  # 9 × (1 + 3) = 36
    status, kind, errors = problem_of(limited.post("/v1/predict", json=over))
    assert (status, kind) == (413, "over-work-budget")
    assert errors[0]["field"] == "body" and errors[0]["reason"].startswith(
        "36 agent-futures (agents × (1 + modes + candidates)")
    assert errors[0]["reason"].endswith("the limit is 30 (max_request_work)")


def test_the_batch_and_snapshot_limits_name_their_fields(limited, predict_body,
                                                         snapshot_body):
    small = dict(predict_body, agents=predict_body["agents"][:3], groups=[], obstacles=None)
    crowded = dict(small, destinations=[[0, 0]] * 3)
    assert problem_of(limited.post("/v1/batch", json={"scenes": [small, crowded]}))[2] == [
        {"field": "scenes[1].destinations",
         "reason": "3 destinations, the limit is 2 (max_destinations)"}]
    status, kind, errors = problem_of(limited.post("/v1/batch", json={"scenes": [small] * 11}))
    assert (status, kind, errors[0]["field"]) == (413, "over-work-budget", "scenes")
    assert limited.post("/v1/batch", json={"scenes": [small] * 10}).status_code == 200
    walled = dict(snapshot_body, obstacles={"circles": [{"center": [0, 0], "radius": 1}] * 4})
    assert problem_of(limited.post("/v1/sessions/s/snapshots", json=walled))[2][0][
        "field"] == "obstacles"
    assert limited.get("/v1/sessions/s").status_code == 404  # nothing stored


def test_a_long_history_is_trimmed_to_the_part_a_scene_uses(client, predict_body):
    long_body = copy.deepcopy(predict_body)
    for agent in long_body["agents"]:  # 60 points walked before the 8 sent
        (t0, x0, y0), (t1, x1, y1) = agent["history"][:2]
        step = np.array([x1 - x0, y1 - y0])
        agent["history"] = [[t0 - (t1 - t0) * k, *(np.array([x0, y0]) - step * k).tolist()]
                            for k in range(60, 0, -1)] + agent["history"]
    trimmed = copy.deepcopy(long_body)
    for agent in trimmed["agents"]:
        agent["history"] = agent["history"][-HISTORY_LIMIT:]
    whole, part = (client.post("/v1/predict", json=b).json() for b in (long_body, trimmed))
    assert whole == part
