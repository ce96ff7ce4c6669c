"""The stateless goal estimates: all scenes of a batch share one tracker, yet each scene gets
what a fresh tracker fed only its own observations gives."""

from __future__ import annotations

import numpy as np
import pytest

from service.core.scenes_in import Track
from service.core.stateless_goals import SceneHistoryError, goal_estimates
from sfmgnet.config import GoalConfig
from sfmgnet.goals.tracker import GoalTracker


def walker(agent_id: str, times_s: np.ndarray, start: tuple[float, float],
           velocity: tuple[float, float], rng: np.random.Generator) -> Track:
    positions = (np.asarray(start) + np.outer(times_s - times_s[0], velocity)
                 + rng.normal(0, 0.03, (len(times_s), 2)))
    return Track(agent_id, times_s.astype(np.float64), positions)


def alone(tracks: list[Track], destinations: list, config: GoalConfig):
    """The reference: one fresh tracker fed this scene's observations in time order."""
    tracker = GoalTracker(config, destinations or None)
    times = sorted({t for track in tracks for t in track.times_s.tolist()})
    for t in times:
        seen = [(track.id, track.positions[track.times_s.tolist().index(t)]) for track in tracks
                if t in track.times_s.tolist()]
        tracker.update([i for i, _ in seen], np.array([p for _, p in seen]), t)
    if not all(track.id in tracker for track in tracks):
        return None
    return tracker.estimate([track.id for track in tracks])


def test_one_tracker_for_many_scenes_gives_each_scene_its_own_estimate():
    rng = np.random.default_rng(4)
    config = GoalConfig()
    step = 0.4
    scenes = [
        # Ten walkers on the same schedule at different absolute times (merged updates).
        ([walker(str(i), 100.0 + np.arange(8) * step, (i, 0), (1.2, 0.1 * i), rng)
          for i in range(10)], []),
        ([walker(str(i), 3.2 + np.arange(8) * step, (0, i), (0.2, -1.0), rng)
          for i in range(10)], []),
        # Staggered starts, and a track unseen for 2.4 s in the middle of its history, which
        # this scene's own tracker forgets and starts again.
        ([walker("a", 10.0 + np.arange(12) * step, (0, 0), (1.0, 0.0), rng),
          walker("b", 10.0 + np.arange(6, 12) * step, (5, 5), (0.0, -1.0), rng),
          Track("c", np.r_[10.0, 10.4, 10.8, 13.2, 13.6, 14.0, 14.4],
                np.array([[0, 3], [0.5, 3], [1, 3], [4, 3], [4.5, 3], [5, 3], [5.5, 3.0]]))],
         []),
        # Another destination set: a tracker of its own, with more modes.
        ([walker(str(i), 7.0 + np.arange(8) * step, (i, 1), (1.0, 1.0), rng) for i in range(3)],
         [[20.0, 20.0], [-5.0, 30.0]]),
        # A lone walker unseen for 2.8 s: its own tracker had no update in the gap, so it goes
        # on with the same track, although other scenes were observed meanwhile.
        ([Track("lone", np.r_[0.0, 0.4, 0.8, 3.6, 4.0, 4.4],
                np.array([[0, 0], [0.5, 0], [1, 0], [4.5, 0], [5, 0], [5.5, 0.0]]))], []),
        # A track last seen 2.8 s before the scene's last observation: forgotten, no estimate.
        ([walker("x", 50.0 + np.arange(3) * step, (0, 0), (1, 0), rng),
          walker("y", 50.0 + np.arange(10) * step, (3, 0), (1, 0), rng)], []),
    ]
    merged = goal_estimates(scenes, config)
    assert merged[5] is None and alone(*scenes[5], config) is None
    for index, (tracks, destinations) in enumerate(scenes[:5]):
        reference = alone(tracks, destinations, config)
        got = merged[index]
        assert got is not None and reference is not None
        np.testing.assert_array_equal(got.ready, reference.ready)
        for field in ("position", "velocity", "direction", "goal_most_likely", "probability",
                      "mode_probabilities", "hypotheses"):
            np.testing.assert_allclose(getattr(got, field), getattr(reference, field),
                                       atol=1e-6, err_msg=f"scene {index}: {field}")


def test_a_refused_history_names_its_scene():
    rng = np.random.default_rng(0)
    good = ([walker("a", np.arange(4) * 0.4, (0, 0), (1, 0), rng)], [])
    bad = ([Track("b", np.array([0.0, 0.4]), np.array([[0.0, 0.0], [np.nan, 1.0]]))], [])
    with pytest.raises(SceneHistoryError) as raised:
        goal_estimates([good, good, bad], GoalConfig())
    assert raised.value.index == 2 and "finite" in str(raised.value)


def test_the_schema_names_the_modules_the_contract_names():
    from typing import get_args

    from service.schemas import ModuleName
    from sfmgnet.contract import MODULE_NAMES

    assert get_args(ModuleName) == MODULE_NAMES


def test_observation_by_observation_gives_what_time_by_time_gives():
    """Walkers each seen at their own jittered times (the largest predict's shape): fed one
    observation of every track per update, each track gets the numbers the time-by-time feed
    gives it, to rounding (1e-9: the batched products round differently)."""
    from service.core.stateless_goals import (
        _aligned_times,
        _estimates_by_observation,
        _estimates_by_time,
        _nothing_forgotten,
    )

    rng = np.random.default_rng(7)
    config = GoalConfig()
    scenes = []
    for s in range(3):
        tracks = []
        for i in range(40):
            n = int(rng.integers(1, 37))
            # Each ends up to 1.5 s before its scene does: none is forgotten.
            times = 50.0 * s - rng.uniform(0, 1.5) - np.cumsum(rng.uniform(0.05, 0.45, n))[::-1]
            heading = rng.uniform(-np.pi, np.pi)
            tracks.append(walker(f"w{i}", times, (rng.uniform(-5, 5), rng.uniform(-5, 5)),
                                 (np.cos(heading), np.sin(heading)), rng))
        scenes.append((tracks, []))
    members = list(range(len(scenes)))
    keys = {s: [f"{s}:{t.id}" for t in scenes[s][0]] for s in members}
    aligned = dict(zip(members, _aligned_times([scenes[s][0] for s in members]), strict=True))
    assert all(_nothing_forgotten(scenes[s][0], aligned[s], config.forget_after_s)
               for s in members)
    kept = members
    by_observation = _estimates_by_observation(scenes, kept, keys, aligned, [], config)
    by_time = _estimates_by_time(scenes, kept, keys, aligned, [], config)
    for fast, exact in zip(by_observation, by_time, strict=True):
        assert exact is not None
        np.testing.assert_array_equal(fast.ready, exact.ready)
        for field in ("position", "velocity", "direction", "goal_mixture", "goal_most_likely",
                      "probability", "mode_probabilities", "hypotheses"):
            np.testing.assert_allclose(getattr(fast, field), getattr(exact, field), rtol=0,
                                       atol=1e-9, err_msg=field)


def test_a_scene_that_forgets_a_track_is_recognised():
    from service.core.stateless_goals import _aligned_times, _nothing_forgotten

    rng = np.random.default_rng(1)
    steady = [walker("a", np.arange(10) * 0.4, (0, 0), (1, 0), rng),
              walker("b", np.arange(3, 10) * 0.4, (0, 2), (1, 0), rng)]
    assert _nothing_forgotten(steady, _aligned_times([steady])[0], 2.0)
    # b unseen from 0.4 s to 3.6 s while a was seen: forgotten in the gap.
    gap = [walker("a", np.arange(10) * 0.4, (0, 0), (1, 0), rng),
           walker("b", np.r_[0.0, 0.4, 3.6], (0, 2), (1, 0), rng)]
    assert not _nothing_forgotten(gap, _aligned_times([gap])[0], 2.0)
    # The same gap with nobody seen in it: the scene's own tracker never looked.
    alone_gap = [walker("b", np.r_[0.0, 0.4, 3.6], (0, 2), (1, 0), rng)]
    assert _nothing_forgotten(alone_gap, _aligned_times([alone_gap])[0], 2.0)
    # Last seen 2.4 s before the scene's end: forgotten at the end.
    stale = [walker("a", np.arange(10) * 0.4, (0, 0), (1, 0), rng),
             walker("b", np.arange(3) * 0.4, (0, 2), (1, 0), rng)]
    assert not _nothing_forgotten(stale, _aligned_times([stale])[0], 2.0)
    bad = [Track("b", np.array([0.0, 0.4]), np.array([[0.0, 0.0], [np.nan, 1.0]]))]
    assert not _nothing_forgotten(bad, _aligned_times([bad])[0], 2.0)


def test_every_scene_is_aligned_on_its_own_last_observation():
    from service.core.stateless_goals import _aligned_times

    rng = np.random.default_rng(2)
    early = [walker("a", np.arange(4) * 0.4, (0, 0), (1, 0), rng),
             walker("b", np.arange(2) * 0.4 + 0.1, (0, 2), (1, 0), rng)]
    late = [walker("a", 100.0 + np.arange(3) * 0.4, (0, 0), (1, 0), rng)]
    first, nobody, second = _aligned_times([early, [], late])
    np.testing.assert_array_equal(first, [-1.2, -0.8, -0.4, 0.0, -1.1, -0.7])
    assert nobody.shape == (0,)
    np.testing.assert_array_equal(second, [-0.8, -0.4, 0.0])
