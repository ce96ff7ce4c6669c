"""Real bags for the tests, written by rosbags: messages of the three input types, a writer
that takes either messages or raw bytes (a damaged message), and the independent reader (mcap
with its ROS 2 decoder, which decodes from the schemas the file carries, as Foxglove does)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import StoragePlugin, Writer

from clients.ros.messages import header, point, pose, serialize
from clients.ros.people import GROUP_TAG, NS_PER_S
from clients.ros.types import PEOPLE, POSE_ARRAY, TRACKED_PERSONS, message_class, typestore


def ns(seconds: float) -> int:
    return round(seconds * NS_PER_S)


def people(stamp_s: float, persons: Sequence[tuple[str, float, float]],
           frame_id: str = "map", groups: dict[str, str] | None = None) -> Any:
    """A People of (name, x, y); ``groups``: name -> group tag."""
    person = message_class("people_msgs/msg/Person")
    groups = groups or {}
    return message_class(PEOPLE)(header=header(ns(stamp_s), frame_id), people=[
        person(name=name, position=point(x, y), velocity=point(0.0, 0.0), reliability=1.0,
               tagnames=[GROUP_TAG] if name in groups else [],
               tags=[groups[name]] if name in groups else [])
        for name, x, y in persons])


def tracked_persons(stamp_s: float, tracks: Sequence[tuple[int, float, float, bool]],
                    frame_id: str = "odom") -> Any:
    """A TrackedPersons of (track_id, x, y, is_occluded)."""
    track, covariance = message_class("spencer_tracking_msgs/msg/TrackedPerson"), np.zeros(36)
    with_covariance = message_class("geometry_msgs/msg/PoseWithCovariance")
    twist = message_class("geometry_msgs/msg/TwistWithCovariance")(
        twist=message_class("geometry_msgs/msg/Twist")(
            linear=message_class("geometry_msgs/msg/Vector3")(x=0.0, y=0.0, z=0.0),
            angular=message_class("geometry_msgs/msg/Vector3")(x=0.0, y=0.0, z=0.0)),
        covariance=covariance)
    age = message_class("builtin_interfaces/msg/Duration")(sec=1, nanosec=0)
    return message_class(TRACKED_PERSONS)(header=header(ns(stamp_s), frame_id), tracks=[
        track(track_id=track_id, is_occluded=occluded, is_matched=not occluded,
              detection_id=0, age=age,
              pose=with_covariance(pose=pose(x, y), covariance=covariance), twist=twist)
        for track_id, x, y, occluded in tracks])


def pose_array(stamp_s: float, points: Sequence[tuple[float, float]],
               frame_id: str = "base_link") -> Any:
    return message_class(POSE_ARRAY)(header=header(ns(stamp_s), frame_id),
                                     poses=[pose(x, y) for x, y in points])


def write_bag(path: Path, topics: dict[str, tuple[str, Iterable[tuple[float, Any]]]],
              storage: StoragePlugin = StoragePlugin.MCAP) -> Path:
    """A bag at ``path``: for each topic, (type, [(receive time [s], message or bytes)])."""
    with Writer(path, version=9, storage_plugin=storage) as writer:
        for topic, (typename, messages) in topics.items():
            connection = writer.add_connection(topic, typename, typestore=typestore())
            for log_s, message in messages:
                raw = message if isinstance(message, bytes) else serialize(message)
                writer.write(connection, ns(log_s), raw)
    return path


def walkers(count: int, steps: int, dt_s: float = 0.4, speed_mps: float = 1.2
            ) -> list[list[tuple[str, float, float]]]:
    """``count`` people walking along x in parallel lanes 1 m apart, one list per step."""
    return [[(f"p{i}", speed_mps * dt_s * k, float(i)) for i in range(count)]
            for k in range(steps)]


def decoded(bag_folder: Path) -> list[tuple[str, str, int, Any]]:
    """(schema name, topic, receive time [ns], decoded message) of every message of the bag's
    MCAP file, read by the mcap reader."""
    [path] = bag_folder.glob("*.mcap")
    with path.open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        return [(schema.name, channel.topic, message.log_time, message_decoded)
                for schema, channel, message, message_decoded in reader.iter_decoded_messages()]
