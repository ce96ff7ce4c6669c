"""The predictions bag: an MCAP ROS 2 bag (ROS 2's default storage since Iron) with every
topic of the input bag copied byte for byte, and the answers beside them on
``/sfmgnet/markers`` (visualization_msgs/MarkerArray) and ``/sfmgnet/paths`` (nav_msgs/Path).

A copied topic keeps the input bag's own definition of its type and its QoS profiles, so a
viewer decodes it as it would the original; a topic whose definition the input bag does not
carry (sqlite3 bags before Iron) is written with this package's definition when the type store
knows it, and left out with a warning otherwise.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from types import TracebackType
from typing import Any

from rosbags.interfaces import Connection, ConnectionExtRosbag2
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.errors import WriterError

from clients.ros.bag_in import BagMessage
from clients.ros.markers import MarkerPainter
from clients.ros.messages import serialize
from clients.ros.people import Observation
from clients.ros.types import MARKER_ARRAY, PATH, BagError, typestore

logger = logging.getLogger(__name__)

MARKERS_TOPIC = "/sfmgnet/markers"
PATHS_TOPIC = "/sfmgnet/paths"
#: rosbag2's bag format version (9: Jazzy's).
BAG_VERSION = 9


def open_writer(path: Path, storage: StoragePlugin = StoragePlugin.MCAP,
                parameter: str = "write_bag") -> Writer:
    """A new bag at ``path`` (a folder rosbag2 creates: metadata.yaml and the storage file).

    Raises:
        BagError: ``path`` exists (a bag is never overwritten) or cannot be created; the
            message starts with ``parameter``.
    """
    if path.exists():
        raise BagError(f"{parameter}: {path} exists already; a bag is never overwritten")
    writer = Writer(path, version=BAG_VERSION, storage_plugin=storage)
    try:
        writer.open()
    except (WriterError, OSError) as error:
        raise BagError(f"{parameter}: cannot create {path}: {error}") from None
    return writer


class OutputBag:
    """The predictions bag being written (use as a context manager).

    Attributes:
        busy_s: time spent in this object's calls so far [s] (serialising and writing).
        counts: messages written, by topic.
    """

    def __init__(self, path: Path, inputs: list[Connection], lifetime_s: float) -> None:
        started = time.perf_counter()
        self.path = path
        self.painter = MarkerPainter(lifetime_s)
        self.writer = open_writer(path)
        self.counts: dict[str, int] = {}
        self.copies: dict[int, Connection] = {}
        for connection in inputs:
            if connection.topic in (MARKERS_TOPIC, PATHS_TOPIC):
                logger.warning("%s: not copied (this replay writes its own)", connection.topic)
                continue
            copy = self._copy_connection(connection)
            if copy is not None:
                self.copies[connection.id] = copy
        store = typestore()
        self.markers = self.writer.add_connection(MARKERS_TOPIC, MARKER_ARRAY, typestore=store)
        self.paths = self.writer.add_connection(PATHS_TOPIC, PATH, typestore=store)
        self.busy_s = time.perf_counter() - started

    def _copy_connection(self, connection: Connection) -> Connection | None:
        ext = connection.ext
        qos = ext.offered_qos_profiles if isinstance(ext, ConnectionExtRosbag2) else []
        definition = connection.msgdef.data
        if definition and connection.digest:
            return self.writer.add_connection(
                connection.topic, connection.msgtype, msgdef=definition,
                rihs01=connection.digest, offered_qos_profiles=qos)
        if connection.msgtype in typestore().fielddefs:
            return self.writer.add_connection(connection.topic, connection.msgtype,
                                              typestore=typestore(), offered_qos_profiles=qos)
        logger.warning("%s (%s): not copied; the input bag has no definition of its type",
                       connection.topic, connection.msgtype)
        return None

    def copy(self, message: BagMessage) -> None:
        """Write an input message unchanged (its topic, receive time and bytes)."""
        started = time.perf_counter()
        copy = self.copies.get(message.connection.id)
        if copy is not None:
            self._write(copy, message.log_time_ns, message.raw)
        self.busy_s += time.perf_counter() - started

    def answer(self, seen: Observation, log_time_ns: int, response: Any) -> None:
        """Write the MarkerArray and Paths of ``response`` (a PredictionResponse) answering
        the snapshot of ``seen``, at its stamp and the input message's receive time."""
        started = time.perf_counter()
        now = dict(zip(seen.ids, map(tuple, seen.positions.tolist()), strict=True))
        markers, paths = self.painter.paint(seen.stamp_ns, seen.frame_id, now, response)
        self._write(self.markers, log_time_ns, serialize(markers))
        for path in paths:
            self._write(self.paths, log_time_ns, serialize(path))
        self.busy_s += time.perf_counter() - started

    def cleared(self, seen: Observation, log_time_ns: int) -> None:
        """Write a MarkerArray deleting every marker shown (a message with nobody in it)."""
        started = time.perf_counter()
        self._write(self.markers, log_time_ns,
                    serialize(self.painter.clear(seen.stamp_ns, seen.frame_id)))
        self.busy_s += time.perf_counter() - started

    def _write(self, connection: Connection, log_time_ns: int, raw: bytes) -> None:
        self.writer.write(connection, log_time_ns, raw)
        self.counts[connection.topic] = self.counts.get(connection.topic, 0) + 1

    def close(self) -> None:
        started = time.perf_counter()
        self.writer.close()
        self.busy_s += time.perf_counter() - started

    def __enter__(self) -> OutputBag:
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        self.close()
