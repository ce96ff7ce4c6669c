"""Goal estimates of stateless requests (``/v1/predict``, ``/v1/batch``): every scene's
tracks fed from their histories alone through as few trackers as the scenes allow."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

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

    Scenes whose tracks no tracker of theirs would forget on the way (the common case) go
    further: their tracks advance observation by observation instead of time by time (the
    k-th observation of every track in one update, each at its own time), so a scene whose
    walkers were each seen at their own jittered times costs one update per history point,
    not one per distinct time (512 such tracks of 72 points: 72 updates instead of 36,000).
    Tracks do not interact in the filter, so each gets what it would get time by time.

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
    aligned = dict(zip(members, _aligned_times([scenes[s][0] for s in members]), strict=True))
    by_observation = [s for s in members
                      if _nothing_forgotten(scenes[s][0], aligned[s], config.forget_after_s)]
    found = dict(zip(by_observation,
                     _estimates_by_observation(scenes, by_observation, keys, aligned,
                                               destinations, config), strict=True))
    rest = [s for s in members if s not in found]
    if rest:
        found.update(zip(rest, _estimates_by_time(scenes, rest, keys, aligned, destinations,
                                                  config), strict=True))
    return [found[s] for s in members]


def _aligned_times(scene_tracks: Sequence[Sequence[Track]]) -> list[np.ndarray]:
    """Per scene, its tracks' times one track after another, shifted so that the scene ends at
    0 and rounded as the shared tracker sees them [s]. All scenes in a few array operations: a
    batch of 1,000 tracks took 11 ms track by track."""
    tracks = [t for scene in scene_tracks for t in scene]
    if not tracks:
        return [np.empty(0) for _ in scene_tracks]
    counts = np.fromiter((len(t.times_s) for t in tracks), dtype=np.int64, count=len(tracks))
    times = np.concatenate([t.times_s for t in tracks])
    scene_sizes = np.array([len(scene) for scene in scene_tracks])
    observed = scene_sizes > 0  # reduceat needs each scene's first track, so only these
    first_track = (np.cumsum(scene_sizes) - scene_sizes)[observed]
    # Each scene's end: the latest last time of its tracks.
    ends = np.zeros(len(scene_tracks))
    ends[observed] = np.maximum.reduceat(times[np.cumsum(counts) - 1], first_track)
    scene_observations = np.zeros(len(scene_tracks), dtype=np.int64)
    scene_observations[observed] = np.add.reduceat(counts, first_track)
    aligned = np.round(times - np.repeat(ends, scene_observations), _ALIGNED_TIME_DECIMALS)
    return np.split(aligned, np.cumsum(scene_observations)[:-1])


def _nothing_forgotten(tracks: Sequence[Track], times: np.ndarray,
                       forget_after_s: float) -> bool:
    """Whether a tracker of this scene alone, fed time by time and forgetting at the scene's
    own observation times, keeps every track to the end; also False where a track's positions
    are not finite or two of its times round to one (the time-by-time path then refuses them
    with its own error). A track is forgotten when, at the last observation time of the scene
    before the track's next sighting (or the scene's last time), it has been unseen for more
    than ``forget_after_s`` (the tracker's own comparison, on the same numbers).

    Args:
        times: the scene's aligned times, its tracks' one after another
            (:func:`_aligned_times`).
    """
    if not tracks:
        return True
    if not (np.isfinite(times).all()
            and np.isfinite(np.concatenate([t.positions for t in tracks])).all()):
        return False
    last_of_track = np.cumsum([len(t.times_s) for t in tracks]) - 1
    # Each observation's track's next sighting (∞ after its last one).
    following = np.empty_like(times)
    following[:-1] = times[1:]
    following[last_of_track] = np.inf
    if not (following > times).all():
        return False
    scene_times = np.unique(times)
    latest_before = scene_times[np.searchsorted(scene_times, following, side="left") - 1]
    return not (latest_before - times > forget_after_s).any()


def _estimates_by_observation(scenes: Sequence[tuple[Sequence[Track], Sequence[Sequence[float]]]],
                              members: Sequence[int], keys: Mapping[int, list[str]],
                              aligned: Mapping[int, np.ndarray],
                              destinations: Sequence[Sequence[float]], config: GoalConfig
                              ) -> list[GoalEstimate]:
    """The estimates of ``members`` (no track of theirs forgotten) through one tracker fed
    observation by observation: update k holds the k-th observation of every track that has
    one, each at its own aligned time."""
    if not members:
        return []
    tracks = [t for s in members for t in scenes[s][0]]
    track_keys = [k for s in members for k in keys[s]]
    counts = np.array([len(t.times_s) for t in tracks])
    first = np.cumsum(counts) - counts  # each track's first row in the flat arrays
    times = np.concatenate([aligned[s] for s in members])
    positions = np.concatenate([t.positions for t in tracks]).reshape(-1, 2)
    tracker = GoalTracker(dataclasses.replace(config, forget_after_s=math.inf),
                          list(destinations) or None)
    for k in range(int(counts.max())):
        alive = np.flatnonzero(counts > k)
        rows = first[alive] + k
        tracker.update_each_at([track_keys[i] for i in alive.tolist()], positions[rows],
                               times[rows])
    return _per_scene(tracker.estimate(track_keys), members, keys)


def _per_scene(everything: GoalEstimate, members: Sequence[int],
               keys: Mapping[int, list[str]]) -> list[GoalEstimate]:
    """Each of ``members``' rows of one estimate of all their tracks, in their order."""
    ends = np.cumsum([len(keys[s]) for s in members])
    return [everything.take(slice(end - len(keys[s]), end))
            for s, end in zip(members, ends.tolist(), strict=True)]


def _estimates_by_time(scenes: Sequence[tuple[Sequence[Track], Sequence[Sequence[float]]]],
                       members: Sequence[int], keys: Mapping[int, list[str]],
                       aligned: Mapping[int, np.ndarray],
                       destinations: Sequence[Sequence[float]], config: GoalConfig
                       ) -> list[GoalEstimate | None]:
    """The estimates of ``members`` through one tracker fed time by time, forgetting as each
    scene's own tracker would (None for a scene that lost a track)."""
    # Every observation of the group as flat arrays, ordered by aligned time: the loop below
    # then runs once per distinct time, not once per observation.
    tracks = [t for s in members for t in scenes[s][0]]
    counts = np.array([len(t.times_s) for t in tracks])
    scene_of_track = np.repeat(members, [len(scenes[s][0]) for s in members])
    times = np.concatenate([aligned[s] for s in members])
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
    found = dict(zip(complete, _per_scene(
        tracker.estimate([k for s in complete for k in keys[s]]), complete, keys), strict=True))
    return [found.get(s) for s in members]
