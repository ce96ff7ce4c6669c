"""Conditioning on known futures over REST (the app in process, the shipped graph): a planned
agent follows its plan and needs no history, bad plans are refused by name without touching
the session, and candidates come back in one call with their clearance."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from tests.service.conftest import moved


def plan_from(position: list[float], velocity: tuple[float, float], steps: int = 12) -> list:
    return [[position[0] + velocity[0] * 0.4 * k, position[1] + velocity[1] * 0.4 * k]
            for k in range(1, steps + 1)]


def test_a_planned_agent_follows_its_plan_and_the_others_are_predicted(client, predict_body):
    robot = predict_body["agents"][0]
    now = robot["history"][-1][1:]
    plan = plan_from(now, (0.0, 1.0))
    body = dict(predict_body, plans=[{"id": robot["id"], "trajectory": plan}])
    response = client.post("/v1/predict", json=body)
    assert response.status_code == 200, response.text
    agents = {a["id"]: a for a in response.json()["agents"]}
    assert agents[robot["id"]]["status"] == "planned"
    np.testing.assert_allclose(agents[robot["id"]]["trajectory"], plan, atol=1e-9)
    assert agents[robot["id"]]["forces"] is None
    assert all(a["status"] == "predicted" for i, a in agents.items() if i != robot["id"])


def test_a_robot_seen_once_needs_no_history(client, snapshot_body):
    for k in range(2):
        client.post("/v1/sessions/robot/snapshots",
                    json=moved(snapshot_body, dt=0.4 * k, dx=0.5 * k))
    later = moved(snapshot_body, dt=0.8, dx=1.0)
    robot_position = [later["agents"][0]["position"][0], later["agents"][0]["position"][1] + 3]
    later["agents"].append({"id": "robot", "position": robot_position})
    later["plans"] = [{"id": "robot", "trajectory": plan_from(robot_position, (0.5, 0.0))}]
    response = client.post("/v1/sessions/robot/snapshots", json=later)
    assert response.status_code == 200, response.text
    robot = next(a for a in response.json()["agents"] if a["id"] == "robot")
    assert robot["status"] == "planned" and len(robot["trajectory"]) == 12


#: A bad plan, the field its refusal names and the start of the reason.
BAD_PLANS = {
    "wrong length": (lambda plan: plan[:5], "plans[0].trajectory", "5 positions, expected"),
    "a jump": (lambda plan: plan[:6] + [[p[0] + 50.0, p[1]] for p in plan[6:]],
               "plans[0].trajectory", "126 m/s into position 6"),
    "not a number": (lambda plan: [[float("nan"), 0.0], *plan[1:]],
                     "plans[0].trajectory[0][0]", "Input should be a finite number"),
}


@pytest.mark.parametrize("case", list(BAD_PLANS))
def test_bad_plans_are_refused_by_name_and_leave_the_session_as_it_was(client, snapshot_body,
                                                                        case):
    change, field, reason = BAD_PLANS[case]
    for k in range(2):
        client.post("/v1/sessions/kept/snapshots",
                    json=moved(snapshot_body, dt=0.4 * k, dx=0.5 * k))
    before = client.get("/v1/sessions/kept").json()
    later = moved(snapshot_body, dt=0.8, dx=1.0)
    agent = later["agents"][0]
    later["plans"] = [{"id": agent["id"],
                       "trajectory": change(plan_from(agent["position"], (1.0, 0.0)))}]
    response = client.post("/v1/sessions/kept/snapshots", content=json.dumps(later),
                           headers={"content-type": "application/json"})
    assert response.status_code == 422, response.text
    [error] = response.json()["errors"]
    assert error["field"] == field and error["reason"].startswith(reason), error
    assert client.get("/v1/sessions/kept").json() == before


def test_plans_for_unknown_or_twice_planned_agents_are_refused(client, predict_body):
    agent = predict_body["agents"][0]
    plan = plan_from(agent["history"][-1][1:], (1.0, 0.0))
    unknown = dict(predict_body, plans=[{"id": "nobody", "trajectory": plan}])
    errors = client.post("/v1/predict", json=unknown).json()["errors"]
    assert errors == [{"field": "plans[0].id", "reason": "unknown agent id 'nobody'"}]
    twice = dict(predict_body, candidates=[{"plans": [{"id": agent["id"], "trajectory": plan},
                                                      {"id": agent["id"], "trajectory": plan}]}])
    response = client.post("/v1/predict", json=twice)
    assert response.status_code == 422
    assert response.json()["errors"][0]["field"] == "candidates[0].plans[1].id"
    batch = client.post("/v1/batch", json={"scenes": [predict_body, unknown]})
    assert batch.json()["errors"][0]["field"] == "scenes[1].plans[0].id"


def test_candidates_come_back_in_order_with_their_clearance(client, predict_body):
    robot = predict_body["agents"][0]
    now = robot["history"][-1][1:]
    others = [a for a in predict_body["agents"] if a["id"] != robot["id"]]
    # Candidate 0 heads for another agent's position; candidate 1 walks away from everyone.
    target = np.asarray(others[0]["history"][-1][1:])
    toward = (target - np.asarray(now)) / np.linalg.norm(target - np.asarray(now)) * 1.2
    candidates = [{"plans": [{"id": robot["id"], "trajectory": plan_from(now, tuple(toward))}]},
                  {"plans": [{"id": robot["id"],
                              "trajectory": plan_from(now, tuple(-toward))}]}]
    body = dict(predict_body, candidates=candidates, clearance_m=1.0)
    response = client.post("/v1/predict", json=body)
    assert response.status_code == 200, response.text
    answer = response.json()
    assert answer["agents"][0]["status"] == "predicted"  # no top-level plan: predicted
    assert len(answer["candidates"]) == 2
    for candidate, asked in zip(answer["candidates"], candidates, strict=True):
        agents = {a["id"]: a for a in candidate["agents"]}
        planned = agents[robot["id"]]
        assert planned["status"] == "planned"
        np.testing.assert_allclose(planned["trajectory"], asked["plans"][0]["trajectory"],
                                   atol=1e-9)
        # The summary is what the returned trajectories say.
        gaps = {i: np.linalg.norm(np.asarray(a["trajectory"]) - planned["trajectory"], axis=1)
                for i, a in agents.items() if a["status"] == "predicted"}
        closest = min(gaps, key=lambda i: gaps[i].min())
        assert candidate["min_distance_m"] == pytest.approx(gaps[closest].min())
        assert candidate["closest_agent"] == closest
        assert candidate["closest_step"] == int(gaps[closest].argmin())
        within = [k for k in range(12) if any(g[k] < 1.0 for g in gaps.values())]
        assert candidate["first_step_within_clearance"] == (within[0] if within else None)
    toward_gap, away_gap = (c["min_distance_m"] for c in answer["candidates"])
    assert toward_gap < away_gap
    # A candidate is the same rollout as asking for its plan directly.
    direct = client.post("/v1/predict", json=dict(predict_body,
                                                  plans=candidates[0]["plans"])).json()
    for mine, theirs in zip(answer["candidates"][0]["agents"], direct["agents"], strict=True):
        np.testing.assert_allclose(mine["trajectory"], theirs["trajectory"], atol=1e-6)


def test_batch_scenes_carry_candidates(client, predict_body):
    robot = predict_body["agents"][0]
    plan = plan_from(robot["history"][-1][1:], (0.0, 1.0))
    scene = dict(copy.deepcopy(predict_body), candidates=[{"plans": [{"id": robot["id"],
                                                                      "trajectory": plan}]}])
    response = client.post("/v1/batch", json={"scenes": [predict_body, scene]})
    assert response.status_code == 200, response.text
    first, second = response.json()["results"]
    assert first["candidates"] is None and len(second["candidates"]) == 1
