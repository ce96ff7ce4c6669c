"""Building ROS 2 messages of the type store: the few pieces every written message shares
(stamps, headers, points, orientations) and serialisation to the CDR bytes a bag stores."""

from __future__ import annotations

import math
from typing import Any

from clients.ros.people import NS_PER_S
from clients.ros.types import message_class, typestore


def time_msg(stamp_ns: int) -> Any:
    """``builtin_interfaces/Time`` of ``stamp_ns`` [ns]."""
    seconds, nanoseconds = divmod(stamp_ns, NS_PER_S)
    return message_class("builtin_interfaces/msg/Time")(sec=seconds, nanosec=nanoseconds)


def duration_msg(duration_ns: int) -> Any:
    """``builtin_interfaces/Duration`` of ``duration_ns`` [ns]."""
    seconds, nanoseconds = divmod(duration_ns, NS_PER_S)
    return message_class("builtin_interfaces/msg/Duration")(sec=seconds, nanosec=nanoseconds)


def header(stamp_ns: int, frame_id: str) -> Any:
    return message_class("std_msgs/msg/Header")(stamp=time_msg(stamp_ns), frame_id=frame_id)


def point(x: float, y: float, z: float = 0.0) -> Any:
    """``geometry_msgs/Point`` [m]."""
    return message_class("geometry_msgs/msg/Point")(x=x, y=y, z=z)


def yaw_quaternion(yaw_rad: float) -> Any:
    """The rotation by ``yaw_rad`` about z as a ``geometry_msgs/Quaternion``."""
    # q = (0, 0, sin(ψ/2), cos(ψ/2))
    return message_class("geometry_msgs/msg/Quaternion")(
        x=0.0, y=0.0, z=math.sin(yaw_rad / 2), w=math.cos(yaw_rad / 2))


def pose(x: float, y: float, yaw_rad: float = 0.0) -> Any:
    """``geometry_msgs/Pose`` on the ground plane: at (x, y) [m], heading ``yaw_rad``."""
    return message_class("geometry_msgs/msg/Pose")(position=point(x, y),
                                                   orientation=yaw_quaternion(yaw_rad))


def serialize(message: Any) -> bytes:
    """The CDR bytes of ``message`` (little-endian, as ROS 2 writes them)."""
    return bytes(typestore().serialize_cdr(message, message.__msgtype__))
