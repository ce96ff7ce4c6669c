"""Answers as markers and paths, on hand-made answers: what each marker holds, ids stable per
person, deletes for what has gone, lifetimes, path stamps and headings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clients.ros.markers import (
    ARROW,
    DELETE,
    FORCE_ARROW_S2,
    LINE_STRIP,
    NS_FORCE,
    NS_GOAL,
    NS_LABEL,
    NS_MODES,
    NS_PATH,
    MarkerPainter,
    yaws,
)
from service.schemas import PredictionResponse
from sfmgnet.contract import MAX_MODES


def agent(agent_id: str, x: float, y: float, modes: int = 0, goal: bool = True) -> dict:
    trajectory = [[x + 0.5 * (k + 1), y] for k in range(12)]
    forces = {name: [[0.0, 0.0]] * 12 for name in ("obstacle", "group")}
    forces |= {"goal": [[0.4, 0.2]] * 12, "pedestrian": [[0.0, -0.6]] * 12,
               "total": [[0.4, -0.4]] * 12}
    body = {"id": agent_id, "status": "predicted", "trajectory": trajectory, "forces": forces,
            "modes": [{"probability": p, "trajectory": [[x, y + 0.3 * (k + 1)] for k in
                                                        range(12)], "forces": forces}
                      for p in (0.5, 0.25, 0.125)[:modes]] or None}
    if goal:
        body["goal"] = {"position": [x + 10, y], "direction": [1.0, 0.0], "probability": 0.6}
    return body


def response(*agents: dict) -> PredictionResponse:
    return PredictionResponse.model_validate({
        "timestamp": 12.0, "step_s": 0.4, "frame_id": "map",
        "model": {"name": "sfmgnet", "version": "1", "sha256": "0"}, "agents": list(agents)})


def markers_of(painter, *args):
    return painter.paint(*args)[0]


def by_key(array) -> dict:
    return {(m.ns, m.id): m for m in array.markers}


def test_one_person_with_modes_goal_forces_and_a_label():
    painter = MarkerPainter(lifetime_s=1.2)
    answer = response(agent("7", 1.0, 2.0, modes=2),
                      {"id": "8", "status": "warming_up", "needs": "1 more observation"})
    markers = by_key(markers_of(painter, 12_000_000_000, "map", {"7": (1.0, 2.0),
                                                                 "8": (0.0, 0.0)}, answer))
    assert set(markers) == {(NS_PATH, 0), (NS_MODES, 0), (NS_MODES, 1), (NS_GOAL, 0),
                            (NS_FORCE + "goal", 0), (NS_FORCE + "pedestrian", 0),
                            (NS_FORCE + "total", 0), (NS_LABEL, 0)}  # zero forces: no arrow
    path = markers[(NS_PATH, 0)]
    assert path.type == LINE_STRIP and path.header.frame_id == "map"
    assert (path.header.stamp.sec, path.header.stamp.nanosec) == (12, 0)
    assert [(p.x, p.y) for p in path.points] == [(1.0, 2.0)] + [(1.0 + 0.5 * (k + 1), 2.0)
                                                               for k in range(12)]
    assert (path.lifetime.sec, path.lifetime.nanosec) == (1, 200_000_000)
    assert [markers[(NS_MODES, m)].color.a for m in (0, 1)] == [0.5, 0.25]
    assert markers[(NS_MODES, 1)].points[-1].y == pytest.approx(2.0 + 0.3 * 12)
    goal = markers[(NS_GOAL, 0)]
    assert (goal.pose.position.x, goal.pose.position.y) == (11.0, 2.0)
    arrow = markers[(NS_FORCE + "pedestrian", 0)]
    assert arrow.type == ARROW
    assert [(p.x, p.y) for p in arrow.points] == [(1.0, 2.0), (1.0, 2.0 - FORCE_ARROW_S2 * 0.6)]
    assert markers[(NS_LABEL, 0)].text == "7"


def test_ids_stay_with_their_person_and_what_has_gone_is_deleted():
    painter = MarkerPainter(lifetime_s=1.0)
    now = {"a": (0.0, 0.0), "b": (0.0, 1.0)}
    first = by_key(markers_of(painter, 1, "map", now, response(agent("a", 0, 0, modes=3),
                                                                 agent("b", 0, 1))))
    assert (NS_PATH, 0) in first and (NS_PATH, 1) in first
    assert (NS_MODES, 2) in first and (NS_MODES, MAX_MODES) not in first  # b: no modes
    # b leaves, a drops to one mode: the rest deleted, a keeps number 0.
    second = markers_of(painter, 2, "map", {"a": (0.1, 0.0)}, response(
        agent("a", 0.1, 0, modes=1)))
    deleted = {(m.ns, m.id) for m in second.markers if m.action == DELETE}
    assert deleted == {(NS_MODES, 1), (NS_MODES, 2)} | {(ns, 1) for ns in (
        NS_PATH, NS_GOAL, NS_LABEL, NS_FORCE + "goal", NS_FORCE + "pedestrian",
        NS_FORCE + "total")}
    assert second.markers[-1].ns == NS_LABEL and second.markers[-1].id == 0
    # b returns: the same number as before.
    third = by_key(markers_of(painter, 3, "map", now, response(agent("a", 0, 0),
                                                                 agent("b", 0, 1))))
    assert third[(NS_LABEL, 1)].text == "b"
    assert third[(NS_MODES, 0)].action == DELETE  # a has no modes now
    # Nobody: every marker shown is deleted.
    cleared = painter.clear(4, "map")
    assert {(m.ns, m.id) for m in cleared.markers} == {
        key for key, m in third.items() if m.action != DELETE}
    assert all(m.action == DELETE for m in cleared.markers)
    assert painter.clear(5, "map").markers == []


def test_a_path_per_predicted_person_stamped_per_step_heading_along_it():
    painter = MarkerPainter(lifetime_s=1.0)
    turning = agent("t", 0.0, 0.0)
    turning["trajectory"] = [[0.5, 0.0], [0.5, 0.5]] + [[0.5, 0.5]] * 10  # then stands
    _, paths = painter.paint(3_700_000_000, "odom", {"t": (0.0, 0.0), "w": (5.0, 5.0)},
                             response(turning, {"id": "w", "status": "warming_up"}))
    assert len(paths) == 1
    [path] = paths
    assert path.header.frame_id == "odom" and len(path.poses) == 12
    stamps = [p.header.stamp.sec * 10**9 + p.header.stamp.nanosec for p in path.poses]
    assert stamps == [3_700_000_000 + 400_000_000 * (k + 1) for k in range(12)]
    headings = [2 * math.atan2(p.pose.orientation.z, p.pose.orientation.w) for p in path.poses]
    assert headings[0] == pytest.approx(0.0)
    assert headings[1:] == pytest.approx([math.pi / 2] * 11)  # standing keeps the last


def test_yaws_of_a_path_that_never_moves_are_zero():
    np.testing.assert_array_equal(yaws(np.zeros((1, 2)), np.zeros((3, 2))), [0.0, 0.0, 0.0])
