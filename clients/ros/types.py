"""The ROS 2 message types the bag tools read and write.

One type store: rosbags' ROS 2 Jazzy store (every core package: geometry_msgs, std_msgs,
nav_msgs, visualization_msgs, ...) with the people trackers' own packages registered from their
``.msg`` text, kept beside this module (``clients/ros/msg/``, whose README names each file's
repository and commit). A bag that carries its own definition of a type (MCAP bags always do)
is checked against ours before a byte of it is decoded: CDR has no field tags, so bytes of a
different definition would decode into numbers that mean nothing.
"""

from __future__ import annotations

import functools
from importlib import resources
from typing import Any

from rosbags.interfaces import Connection, MessageDefinitionFormat
from rosbags.typesys import (
    Stores,
    TypesysError,
    get_types_from_idl,
    get_types_from_msg,
    get_typestore,
)
from rosbags.typesys.store import Typestore

#: The distribution whose core definitions the store holds: Jazzy, the LTS release of 2024.
#: The types used here (Header, Point, Pose, PoseArray, Path, Marker) are the same in Humble.
ROS_DISTRO = Stores.ROS2_JAZZY
#: Input types: a people tracker's output (people_msgs, SPENCER) or bare poses.
PEOPLE = "people_msgs/msg/People"
TRACKED_PERSONS = "spencer_tracking_msgs/msg/TrackedPersons"
POSE_ARRAY = "geometry_msgs/msg/PoseArray"
INPUT_TYPES = (PEOPLE, TRACKED_PERSONS, POSE_ARRAY)
#: Output types: what RViz and Foxglove draw.
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
PATH = "nav_msgs/msg/Path"
#: Where the packaged ``.msg`` files are: ``<package>/msg/<Type>.msg`` below it.
MSG_FOLDER = "msg"


class BagError(ValueError):
    """A bag, topic or message the tools cannot use; the message names which and why."""


def packaged_definitions() -> dict[str, str]:
    """The ``.msg`` text of every packaged type, by type name (``people_msgs/msg/Person``)."""
    found = {}
    for package in resources.files(__package__).joinpath(MSG_FOLDER).iterdir():
        folder = package.joinpath("msg")
        if not folder.is_dir():
            continue
        for path in folder.iterdir():
            if path.name.endswith(".msg"):
                found[f"{package.name}/msg/{path.name.removesuffix('.msg')}"] = (
                    path.read_text())
    return found


@functools.cache
def typestore() -> Typestore:
    """The Jazzy store with the packaged types registered (built once per process)."""
    store = get_typestore(ROS_DISTRO)
    types: dict[str, Any] = {}
    for name, text in packaged_definitions().items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


def message_class(typename: str) -> Any:
    """The message class of ``typename`` in :func:`typestore` (its fields as arguments)."""
    return typestore().types[typename]


def parsed_definition(connection: Connection) -> dict[str, Any]:
    """The types a bag's own definition of ``connection``'s type describes ({} if it carries
    none: sqlite3 bags of releases before Iron).

    Raises:
        BagError: the definition is not valid ``.msg`` or IDL text.
    """
    definition = connection.msgdef
    if definition.format == MessageDefinitionFormat.NONE or not definition.data:
        return {}
    try:
        if definition.format == MessageDefinitionFormat.IDL:
            return dict(get_types_from_idl(definition.data))
        return dict(get_types_from_msg(definition.data, connection.msgtype))
    except (TypesysError, ValueError, KeyError) as error:
        raise BagError(f"topic {connection.topic}: the bag's definition of "
                       f"{connection.msgtype} is malformed ({error})") from None


def check_definition(connection: Connection) -> None:
    """That the bag's own definition of ``connection``'s type (and of every type it uses) is
    the one this package decodes with.

    Raises:
        BagError: the definition is malformed, or defines a known type otherwise.
    """
    store = typestore()
    for name, (_, fields) in parsed_definition(connection).items():
        ours = store.fielddefs.get(name)
        if ours is None:
            continue
        if _field_names_and_types(fields) != _field_names_and_types(ours[1]):
            raise BagError(
                f"topic {connection.topic}: the bag defines {name} with fields "
                f"{_names(fields)}, this package with {_names(ours[1])} (clients/ros/msg/"
                "README.md names its source); its messages would not decode")


def _field_names_and_types(fields: Any) -> list[tuple[str, Any]]:
    # As the store compares a type registered twice: names are case-insensitive.
    return [(name.lower(), description) for name, description in fields]


def _names(fields: Any) -> list[str]:
    return [name for name, _ in fields]
