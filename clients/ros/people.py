"""A people tracker's message as one snapshot of a session: who is where, in which frame, when.

Each input type gives ids its own way:

- ``people_msgs/msg/People``: each ``Person``'s ``name`` is its id (a person without a name
  makes the message malformed); a tag named ``group`` (``tagnames``/``tags``) puts people
  with the same value in one group, the way ``sfmgnet export-bag`` writes them.
- ``spencer_tracking_msgs/msg/TrackedPersons``: ``track_id``; tracks with ``is_occluded`` set
  are left out (their pose is the tracker's own extrapolation, not a sighting).
- ``geometry_msgs/msg/PoseArray``: no identities, so the i-th pose is person ``"i"``: right
  only for a source that keeps its poses in a fixed order.

Positions are the ground-plane (x, y) of each pose or point [m]; z and orientation are unused.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from clients.ros.types import PEOPLE, POSE_ARRAY, TRACKED_PERSONS

#: The ``people_msgs/Person`` tag that names a person's group.
GROUP_TAG = "group"
NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class Observation:
    """One input message, decoded.

    Attributes:
        stamp_ns: the header's stamp [ns] (the bag's receive time where the header's is zero,
            i.e. unset).
        frame_id: the header's frame ("" if unset).
        ids: (A,) the people's ids, in the message's order.
        positions: (A, 2) float64 [m].
        groups: ids walking together, each group at least two people.
    """

    stamp_ns: int
    frame_id: str
    ids: list[str]
    positions: np.ndarray
    groups: list[list[str]]

    @property
    def timestamp_s(self) -> float:
        """The stamp in seconds: the nearest float to the exact decimal of ``stamp_ns``."""
        return self.stamp_ns / NS_PER_S


def stamp_ns(stamp: Any) -> int:
    """A ``builtin_interfaces/Time`` in nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def _people(message: Any) -> tuple[list[str], list[tuple[float, float]], list[list[str]]]:
    ids, points, labels = [], [], {}
    for i, person in enumerate(message.people):
        if not person.name:
            raise ValueError(f"people[{i}] has no name (its id)")
        ids.append(person.name)
        points.append((person.position.x, person.position.y))
        tags = dict(zip(person.tagnames, person.tags, strict=False))
        if GROUP_TAG in tags:
            labels.setdefault(tags[GROUP_TAG], []).append(person.name)
    return ids, points, [members for members in labels.values() if len(members) > 1]


def _tracked_persons(message: Any
                     ) -> tuple[list[str], list[tuple[float, float]], list[list[str]]]:
    seen = [track for track in message.tracks if not track.is_occluded]
    return ([str(track.track_id) for track in seen],
            [(track.pose.pose.position.x, track.pose.pose.position.y) for track in seen], [])


def _pose_array(message: Any) -> tuple[list[str], list[tuple[float, float]], list[list[str]]]:
    return ([str(i) for i in range(len(message.poses))],
            [(pose.position.x, pose.position.y) for pose in message.poses], [])


#: What each input type contributes: ids, positions [m] and groups.
READERS: dict[str, Callable[[Any], tuple[list[str], list[tuple[float, float]],
                                          list[list[str]]]]] = {
    PEOPLE: _people, TRACKED_PERSONS: _tracked_persons, POSE_ARRAY: _pose_array}


def observation(message: Any, typename: str, log_time_ns: int) -> Observation:
    """``message`` (of ``typename``, one of :data:`READERS`) as an observation.

    Raises:
        ValueError: the message breaks its type's rules for ids (see the module docstring).
    """
    ids, points, groups = READERS[typename](message)
    stamp = stamp_ns(message.header.stamp) or log_time_ns
    positions = np.array(points, dtype=np.float64).reshape(-1, 2)
    return Observation(stamp, message.header.frame_id, ids, positions, groups)


def snapshot_body(seen: Observation, modes: int = 1) -> dict[str, Any]:
    """The session snapshot (REST shape) of ``seen``: its stamp as the time, its frame as the
    session's frame, ``modes`` futures per person."""
    body: dict[str, Any] = {
        "timestamp": seen.timestamp_s,
        "agents": [{"id": agent_id, "position": position}
                   for agent_id, position in zip(seen.ids, seen.positions.tolist(),
                                                 strict=True)],
        "groups": seen.groups, "frame_id": seen.frame_id or None}
    if modes > 1:
        body["modes"] = modes
    return body
