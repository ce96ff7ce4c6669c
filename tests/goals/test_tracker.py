"""GoalTracker: lifecycle, estimates on hand-made tracks, regeneration, state round trip."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from sfmgnet.config import GoalConfig
from sfmgnet.goals.hypotheses import ctrv_endpoints, turn_angles
from sfmgnet.goals.tracker import GoalTracker, state_to_json


def walk(tracker: GoalTracker, ids, paths, times) -> None:
    for k, t in enumerate(times):
        tracker.update(ids, [path[k] for path in paths], t)


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    cos = np.clip(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)), -1, 1)
    return math.degrees(math.acos(cos))


def test_ctrv_endpoints_by_hand():
    turns = turn_angles(3, math.pi / 2)
    np.testing.assert_allclose(turns, [-math.pi / 2, 0, math.pi / 2])
    ends = ctrv_endpoints(np.array([[1.0, 1.0]]), np.array([0.0]), turns, arc_length_m=math.pi)
    # A quarter circle of length π has radius 2: it ends 2 ahead and 2 to the side.
    np.testing.assert_allclose(ends[0], [[3.0, -1.0], [1.0 + math.pi, 1.0], [3.0, 3.0]],
                               atol=1e-12)


def test_straight_walker_points_ahead_and_is_not_ready_after_one_sighting():
    tracker = GoalTracker()
    tracker.update(["a"], [[0.0, 0.0]], 0.0)
    first = tracker.estimate(["a"])
    assert not first.ready[0] and np.all(first.direction == 0)
    times = np.arange(1, 10) * 0.4
    walk(tracker, ["a"], [[(1.3 * t, 0.5 * 1.3 * t) for t in times]], times)
    estimate = tracker.estimate(["a"])
    assert estimate.ready[0]
    assert angle_deg(estimate.direction[0], np.array([1.0, 0.5])) < 2.0
    np.testing.assert_allclose(estimate.velocity[0], [1.3, 0.65], atol=0.05)
    assert estimate.hypotheses.shape == (1, 9, 2)
    assert estimate.mode_probabilities[0].sum() == pytest.approx(1.0)


def test_noisy_walker_direction_beats_the_last_heading():
    """Annotation noise of 5 cm on straight walks: the filtered e_α is closer to the true
    direction than the last observed displacement (over 200 seeded walks)."""
    rng = np.random.default_rng(7)
    n = 200
    heading = rng.uniform(-np.pi, np.pi, n)
    truth = np.stack([np.cos(heading), np.sin(heading)], 1)
    times = np.arange(8) * 0.4
    paths = 1.3 * times[None, :, None] * truth[:, None, :] + rng.normal(0, 0.05, (n, 8, 2))
    tracker = GoalTracker()
    for k, t in enumerate(times):
        tracker.update(list(range(n)), paths[:, k], t)
    estimate = tracker.estimate(list(range(n)))
    imm_error = np.mean([angle_deg(d, u) for d, u in zip(estimate.direction, truth, strict=True)])
    last = paths[:, -1] - paths[:, -2]
    heading_error = np.mean([angle_deg(d, u) for d, u in zip(last, truth, strict=True)])
    assert imm_error < 0.7 * heading_error


def test_destinations_are_hypotheses_and_win_when_walked_at():
    exit_point = np.array([[20.0, 8.0]])
    tracker = GoalTracker(destinations=exit_point)
    direction = exit_point[0] / np.linalg.norm(exit_point[0])
    times = np.arange(0, 10) * 0.4
    walk(tracker, ["a"], [[tuple(1.3 * t * direction) for t in times]], times)
    estimate = tracker.estimate(["a"])
    assert estimate.hypotheses.shape == (1, 10, 2)
    np.testing.assert_array_equal(estimate.hypotheses[0, -1], exit_point[0])
    assert angle_deg(estimate.direction[0], direction) < 2.0


def test_missed_frames_and_irregular_steps():
    tracker = GoalTracker()
    times = [0.0, 0.4, 0.8, 2.0, 2.3, 2.9]  # a 1.2 s gap, then irregular steps
    walk(tracker, ["a"], [[(1.0 * t, 0.0) for t in times]], times)
    estimate = tracker.estimate(["a"])
    np.testing.assert_allclose(estimate.velocity[0], [1.0, 0.0], atol=0.05)
    # "b" is seen only at some of the timestamps: it advances by its own elapsed time.
    tracker.update(["a", "b"], [[3.3, 0.0], [0.0, 5.0]], 3.3)
    tracker.update(["a"], [[3.7, 0.0]], 3.7)
    tracker.update(["a", "b"], [[4.1, 0.0], [0.0, 5.8]], 4.1)
    np.testing.assert_allclose(tracker.estimate(["b"]).velocity[0], [0.0, 1.0], atol=1e-9)


def test_tracks_unseen_too_long_are_forgotten():
    tracker = GoalTracker(GoalConfig(forget_after_s=1.0))
    tracker.update(["a", "b"], [[0, 0], [5, 5]], 0.0)
    tracker.update(["a"], [[0.4, 0]], 0.6)
    assert "b" in tracker
    tracker.update(["a"], [[0.8, 0]], 1.2)
    assert "b" not in tracker and "a" in tracker and len(tracker) == 1
    tracker.remove(["a", "nobody"])
    assert len(tracker) == 0


def test_hypotheses_are_regenerated_when_the_walker_turns_away():
    tracker = GoalTracker()
    times = np.arange(0, 8) * 0.4
    walk(tracker, ["a"], [[(1.3 * t, 0.0) for t in times]], times)
    before = tracker.estimate(["a"]).hypotheses[0].copy()
    # Now it walks straight back: every old hypothesis lies behind it.
    position = 1.3 * times[-1]
    for k in range(1, 12):
        tracker.update(["a"], [[position - 1.3 * 0.4 * k, 0.0]], times[-1] + 0.4 * k)
    after = tracker.estimate(["a"])
    assert not np.allclose(after.hypotheses[0], before)
    assert after.hypotheses[0, :, 0].mean() < after.position[0, 0]  # now ahead = −x
    assert angle_deg(after.direction[0], np.array([-1.0, 0.0])) < 10


def test_state_round_trips_through_json_exactly():
    rng = np.random.default_rng(3)
    tracker = GoalTracker(destinations=[[10.0, 0.0], [0.0, -10.0]])
    ids = [f"p{i}" for i in range(5)]
    start, velocity = rng.normal(0, 3, (5, 2)), rng.normal(0, 1, (5, 2))
    for k in range(6):
        tracker.update(ids, start + velocity * 0.4 * k, 0.4 * k)
    restored = GoalTracker.from_state(json.loads(json.dumps(state_to_json(tracker.to_state()))))
    for t in (tracker, restored):
        t.update(ids[:3], start[:3] + velocity[:3] * 2.8, 2.8)
    a, b = tracker.estimate(ids), restored.estimate(ids)
    for field in ("position", "velocity", "direction", "mode_probabilities", "hypotheses"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    empty = GoalTracker.from_state(json.loads(json.dumps(state_to_json(GoalTracker().to_state()))))
    assert len(empty) == 0


def test_bad_input_is_refused_and_changes_nothing():
    tracker = GoalTracker()
    tracker.update(["a"], [[0.0, 0.0]], 1.0)
    before = state_to_json(tracker.to_state())
    with pytest.raises(ValueError, match="not after"):
        tracker.update(["a"], [[1.0, 0.0]], 1.0)
    with pytest.raises(ValueError, match="unique"):
        tracker.update(["a", "a"], [[1.0, 0.0], [1.0, 0.0]], 2.0)
    with pytest.raises(ValueError, match="finite"):
        tracker.update(["a"], [[math.nan, 0.0]], 2.0)
    with pytest.raises(ValueError, match="shape"):
        tracker.update(["a", "b"], [[1.0, 0.0]], 2.0)
    with pytest.raises(KeyError, match="zed"):
        tracker.estimate(["zed"])
    with pytest.raises(ValueError, match="version"):
        GoalTracker.from_state({**before, "version": 99})
    with pytest.raises(ValueError, match="x has shape"):
        GoalTracker.from_state({**before, "x": [[0.0]]})
    assert state_to_json(tracker.to_state()) == before


def test_known_social_acceleration_is_not_mistaken_for_the_goal():
    """A walker heading for +x while a steady sideways push of 1 m/s² deflects it: given the
    push, e_α points much nearer the goal than without it (which follows the deflected path,
    about 17° off; measured 10.5° with it). Fixed goal points seen from a drifting walker keep
    it from being exact."""
    dt, tau, speed = 0.4, 0.5, 1.3
    push = np.array([0.0, 1.0])
    position, velocity = np.zeros(2), np.array([speed, 0.0])
    path = [position.copy()]
    for _ in range(9):
        # v' = v + (dt/τ)(v⁰ e − v) + dt f;  x' = x + v' dt
        velocity = velocity + (dt / tau) * (speed * np.array([1.0, 0.0]) - velocity) + dt * push
        position = position + velocity * dt
        path.append(position.copy())
    informed, uninformed = GoalTracker(), GoalTracker()
    for k, point in enumerate(path):
        informed.update(["a"], [point], k * dt, accelerations=[push])
        uninformed.update(["a"], [point], k * dt)
    goal_direction = np.array([1.0, 0.0])
    informed_error = angle_deg(informed.estimate(["a"]).direction[0], goal_direction)
    uninformed_error = angle_deg(uninformed.estimate(["a"]).direction[0], goal_direction)
    assert uninformed_error > 15.0
    assert informed_error < uninformed_error - 5.0
    with pytest.raises(ValueError, match="accelerations"):
        informed.update(["a"], [[9.0, 9.0]], 99.0, accelerations=[[math.inf, 0.0]])


def test_empty_updates_and_estimates():
    tracker = GoalTracker()
    tracker.update([], np.zeros((0, 2)), 0.0)
    estimate = tracker.estimate([])
    assert estimate.direction.shape == (0, 2) and estimate.mode_probabilities.shape == (0, 9)
