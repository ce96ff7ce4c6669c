"""Reading a ROS 2 bag (a bag folder with its metadata.yaml, or a bare ``.mcap`` or ``.db3``
file) for a replay: the topic of tracked people checked before anything is sent, then every
message of every topic in the bag's time order, the replayed topic's decoded on demand.

Every way a bag can be unusable is a :class:`~clients.ros.types.BagError` whose message starts
with the parameter at fault (``bag:``, ``topic:``) and says why.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

from rosbags.interfaces import Connection
from rosbags.rosbag2 import Reader
from rosbags.rosbag2.errors import ReaderError
from rosbags.serde import SerdeError

from clients.ros.people import Observation, observation
from clients.ros.types import INPUT_TYPES, BagError, check_definition, typestore

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class BagMessage:
    """One message as stored: its connection (topic and type), receive time [ns], CDR bytes."""

    connection: Connection
    log_time_ns: int
    raw: bytes


def open_reader(path: Path) -> Reader:
    """An open rosbags reader of ``path``.

    Raises:
        BagError: nothing there, or not a bag rosbags can read.
    """
    if not path.exists():
        raise BagError(f"bag: no such file or folder: {path}")
    try:
        reader = Reader(path)
        reader.open()
    except FileNotFoundError as error:  # a folder without metadata.yaml
        raise BagError(f"bag: {path} is not a ROS 2 bag ({error})") from None
    except (ReaderError, OSError) as error:
        raise BagError(f"bag: {path} cannot be read as a ROS 2 bag: {error}") from None
    return reader


class InputBag:
    """An open bag and the topic of people it replays (use as a context manager)."""

    def __init__(self, path: Path, topic: str) -> None:
        self.path = path
        self.reader = open_reader(path)
        try:
            self.connection = self._replayed(topic)
            check_definition(self.connection)
        except BaseException:
            self.reader.close()
            raise
        self.topic, self.typename = topic, self.connection.msgtype

    def _replayed(self, topic: str) -> Connection:
        connections = [c for c in self.reader.connections if c.topic == topic]
        if not connections:
            have = ", ".join(f"{c.topic} ({c.msgtype})" for c in self.reader.connections)
            raise BagError(f"topic: no topic {topic} in {self.path}; it has "
                           f"{have or 'no topics'}")
        types = sorted({c.msgtype for c in connections})
        if len(types) > 1:
            raise BagError(f"topic: {topic} carries several types ({', '.join(types)}); "
                           "replay one of one type")
        if types[0] not in INPUT_TYPES:
            raise BagError(f"topic: {topic} is {types[0]}, not one of the types of tracked "
                           f"people replay reads: {', '.join(INPUT_TYPES)}")
        if len(connections) > 1:  # the same topic recorded twice (e.g. two QoS profiles)
            raise BagError(f"topic: {topic} has {len(connections)} connections in the bag; "
                           "replay needs one")
        return connections[0]

    @property
    def message_count(self) -> int:
        """Messages on the replayed topic (the bag's metadata)."""
        return self.connection.msgcount

    @property
    def connections(self) -> list[Connection]:
        return list(self.reader.connections)

    def messages(self) -> Iterator[BagMessage]:
        """Every message of every topic, in the bag's time order.

        Raises:
            BagError: the storage is damaged past the messages already given.
        """
        try:
            for connection, log_time_ns, raw in self.reader.messages():
                yield BagMessage(connection, log_time_ns, bytes(raw))
        except (ReaderError, OSError, ValueError) as error:
            raise BagError(f"bag: {self.path} is damaged: {error}") from None

    def is_replayed(self, message: BagMessage) -> bool:
        return message.connection.id == self.connection.id

    def decode(self, message: BagMessage) -> Observation:
        """A message of the replayed topic as an observation.

        Raises:
            ValueError: its bytes are not a valid message of the topic's type, or it breaks
                the type's rules for ids (see clients/ros/people.py).
        """
        try:
            decoded = typestore().deserialize_cdr(message.raw, self.typename)
        except (SerdeError, ValueError, IndexError, TypeError) as error:
            raise ValueError(f"not a valid {self.typename}: {error}") from None
        return observation(decoded, self.typename, message.log_time_ns)

    def close(self) -> None:
        self.reader.close()

    def __enter__(self) -> InputBag:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        self.close()
