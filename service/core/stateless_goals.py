"""Goal estimates of stateless requests (``/v1/predict``, ``/v1/batch``): every scene's
tracks fed from their histories alone through as few trackers as the scenes allow."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from service.core.scenes_in import Track
from sfmgnet.config import GoalConfig
from sfmgnet.goals.tracker import GoalEstimate, GoalTracker


class SceneHistoryError(ValueError):
    """The histories of scene ``index`` cannot be fed to a goal tracker."""

    def __init__(self, index: int, message: str) -> None:
        super().__init__(message)
        self.index = index


#: Histories are aligned on their scene's last observation and rounded to this [s], so that
#: scenes observed on the same schedule share one tracker update per step.
_ALIGNED_TIME_DECIMALS = 6


def goal_estimates(scenes: Sequence[tuple[Sequence[Track], Sequence[Sequence[float]]]],
                   config: GoalConfig) -> list[GoalEstimate | None]:
    """The IMM goal estimate of every track of every scene from its history alone (stateless
    prediction and batch scoring); None for a scene where a track was forgotten on the way.

    Each scene is what a fresh tracker fed its observations in time order gives, but all scenes
    with the same destinations share one tracker, their times shifted so that each scene ends
    at 0: one update then advances the tracks of every scene observed at that step, instead of
    one update per scene and step (a batch of 50 scenes × 20 walkers × 4 observations: 4
    updates of 1000 tracks instead of 200 of 20). Tracks advance by their own time since last
    seen, so the shift does not change them beyond rounding the times to 1 µs, and a scene's
    stale tracks are dropped only at that scene's own observation times, as its own tracker
    would.

    Args:
        scenes: per scene, its tracks (each with at least one observation) and destinations.

    Raises:
        SceneHistoryError: naming the first scene whose observations a tracker refuses.
    """
    estimates: list[GoalEstimate | None] = [None] * len(scenes)
    by_destinations: dict[tuple[tuple[float, ...], ...], list[int]] = {}
    for index, (_, destinations) in enumerate(scenes):
        by_destinations.setdefault(tuple(map(tuple, destinations)), []).append(index)
    for destinations, members in by_destinations.items():
        try:
            found = _group_estimates(scenes, members, destinations, config)
        except ValueError as error:
            # Which scene was refused: each alone (a batch with a bad scene is rare).
            if len(members) == 1:
                raise SceneHistoryError(members[0], str(error)) from error
            for s in members:
                try:
                    _group_estimates(scenes, [s], destinations, config)
                except ValueError as alone:
                    raise SceneHistoryError(s, str(alone)) from alone
            raise
        for s, estimate in zip(members, found, strict=True):
            estimates[s] = estimate
    return estimates


def _group_estimates(scenes: Sequence[tuple[Sequence[Track], Sequence[Sequence[float]]]],
                     members: Sequence[int], destinations: Sequence[Sequence[float]],
                     config: GoalConfig) -> list[GoalEstimate | None]:
    """:func:`goal_estimates` of ``members``, scenes with the same ``destinations``, through
    one tracker.

    Raises:
        ValueError: the tracker refused an observation.
    """
    keys = {s: [f"{s}:{t.id}" for t in scenes[s][0]] for s in members}
    # Every observation of the group as flat arrays, ordered by aligned time: the loop below
    # then runs once per distinct time, not once per observation.
    tracks = [t for s in members for t in scenes[s][0]]
    ends = [max(float(t.times_s[-1]) for t in scenes[s][0]) for s in members]
    counts = np.array([len(t.times_s) for t in tracks])
    scene_of_track = np.repeat(members, [len(scenes[s][0]) for s in members])
    end_of_track = np.repeat(ends, [len(scenes[s][0]) for s in members])
    times = np.round(np.concatenate([t.times_s for t in tracks])
                     - np.repeat(end_of_track, counts), _ALIGNED_TIME_DECIMALS)
    positions = np.concatenate([t.positions for t in tracks]).reshape(-1, 2)
    key_of = np.repeat(np.array([k for s in members for k in keys[s]], dtype=object), counts)
    scene_of = np.repeat(scene_of_track, counts)
    order = np.argsort(times, kind="stable")
    distinct, starts = np.unique(times[order], return_index=True)
    tracker = GoalTracker(dataclasses.replace(config, forget_after_s=math.inf),
                          list(destinations) or None)
    for t, lo, hi in zip(distinct.tolist(), starts, [*starts[1:], len(order)], strict=True):
        seen = order[lo:hi]
        tracker.update(key_of[seen].tolist(), positions[seen], t, forget=False)
        # Forget as each scene's own tracker would: at its own observation times.
        observed = np.unique(scene_of[seen]).tolist()
        tracker.forget(t, among=[k for s in observed for k in keys[s]],
                       after_s=config.forget_after_s)
    # One estimate of every scene whose tracks all survived, then each scene's rows of it.
    complete = (members if len(tracker) == len(tracks)
                else [s for s in members if all(k in tracker for k in keys[s])])
    everything = tracker.estimate([k for s in complete for k in keys[s]])
    rows, start = {}, 0
    for s in complete:
        rows[s] = slice(start, start + len(keys[s]))
        start += len(keys[s])
    return [everything.take(rows[s]) if s in rows else None for s in members]
