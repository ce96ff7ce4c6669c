"""Live session events for the viewer: each applied snapshot's frame, pushed to whoever
watches that session (``GET /v1/sessions/{id}/events``, server-sent events) in this process.

Server-sent events, not a WebSocket: the stream is one-way (the service tells, the page
draws), it is plain HTTP through the same routes, auth and middleware, and a browser
reconnects by itself. A watcher only ever receives the frames of the one session (and owner)
it asked for. A slow watcher loses its oldest frames, never slows a snapshot: each has a small
bounded queue and publishing never waits. Frames are published only while someone watches,
so an unwatched session costs nothing. With several workers or a shared Redis store a watcher
sees the snapshots its own worker applies (the events are in-process).
"""

from __future__ import annotations

import asyncio
from collections import defaultdict
from collections.abc import AsyncIterator
from typing import Any

from service.core.scenes_in import json_bytes
from service.schemas import SnapshotRequest

#: Frames a watcher may fall behind by before its oldest are dropped.
QUEUE_FRAMES = 16
#: Watchers of one session at most (more: 503 with Retry-After).
MAX_WATCHERS_PER_SESSION = 8
#: A comment line this often on an idle stream [s].
KEEP_ALIVE_S = 15.0


class TooManyWatchersError(RuntimeError):
    """The session already has ``MAX_WATCHERS_PER_SESSION`` watchers."""


class SessionEvents:
    """Per-(owner, session) watchers, each with its own bounded queue of encoded frames."""

    def __init__(self) -> None:
        self._watchers: dict[tuple[str, str], set[asyncio.Queue[bytes]]] = defaultdict(set)

    def watched(self, owner: str, session_id: str) -> bool:
        return bool(self._watchers.get((owner, session_id)))

    def publish(self, owner: str, session_id: str, frame: bytes) -> None:
        """Hand ``frame`` (one encoded event) to every watcher of the session; never waits."""
        for queue in self._watchers.get((owner, session_id), ()):
            if queue.full():
                queue.get_nowait()  # the slow watcher loses its oldest frame
            queue.put_nowait(frame)

    def stream(self, owner: str, session_id: str) -> AsyncIterator[bytes]:
        """The session's events as server-sent-event bytes, from now on, with a comment
        line every ``KEEP_ALIVE_S`` (keeps proxies and the browser from closing an idle
        stream). The watcher is registered now and unregistered when the stream ends (the
        client went away).

        Raises:
            TooManyWatchersError: the session has as many watchers as allowed.
        """
        key = (owner, session_id)
        if len(self._watchers[key]) >= MAX_WATCHERS_PER_SESSION:
            raise TooManyWatchersError(f"session {session_id!r} already has "
                                       f"{MAX_WATCHERS_PER_SESSION} watchers")
        queue: asyncio.Queue[bytes] = asyncio.Queue(QUEUE_FRAMES)
        self._watchers[key].add(queue)

        async def events() -> AsyncIterator[bytes]:
            try:
                yield b": watching\n\n"
                while True:
                    try:
                        yield await asyncio.wait_for(queue.get(), KEEP_ALIVE_S)
                    except TimeoutError:
                        yield b": keep-alive\n\n"
            finally:
                self._watchers[key].discard(queue)
                if not self._watchers[key]:
                    del self._watchers[key]

        return events()


def viewer_frame(body: SnapshotRequest, obstacles: Any, answer: dict[str, Any]) -> bytes:
    """One applied snapshot as a server-sent event for the viewer: what it observed (the
    positions, groups and the session's obstacles) and what the service answered."""
    frame = {"observed": [{"id": a.id, "position": a.position} for a in body.agents],
             "groups": body.groups,
             "obstacles": None if obstacles is None else obstacles.model_dump(mode="json"),
             "plans": [p.model_dump(mode="json") for p in body.plans],
             "prediction": answer}
    return b"event: snapshot\ndata: " + json_bytes(frame) + b"\n\n"
