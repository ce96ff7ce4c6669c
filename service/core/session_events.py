"""Live session events for the viewer: each applied snapshot's frame, pushed to whoever
watches that session (``GET /v1/sessions/{id}/events``, server-sent events) in this process.

Server-sent events, not a WebSocket: the stream is one-way (the service tells, the page
draws), it is plain HTTP through the same routes, auth and middleware. A stream is opened only
on a session that exists and is the caller's (else 404, like every session route), within
caps per API key and in all (429 / 503). On connect it first sends the session's recent frames
(up to ``RECENT_FRAMES``, the track the page draws), so a viewer opened on a running or
finished session shows it at once; then each new one. It ends with a ``closed`` event when the
session is deleted, expires or is started again under its id (another incarnation: its frames
never reach this stream). A slow watcher loses its oldest frames and never slows a snapshot:
each has a small bounded queue and publishing never waits. The recent frames of a session are
kept as long as the session would be (its idle TTL), and within ``RECENT_BYTES`` in all, the
least recently updated sessions' dropped first.
With several workers or replicas a watcher sees the snapshots its own process applies (the
events are in-process).
"""

from __future__ import annotations

import asyncio
import collections
import time
import weakref
from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass, field
from typing import Any

import orjson

from service.core.errors import STREAMS_FULL, TOO_MANY_STREAMS, ServiceError
from service.schemas import SnapshotRequest

#: Frames a watcher may fall behind by before its oldest are dropped.
QUEUE_FRAMES = 16
#: Frames of each session kept for a watcher that connects later (the page draws 60).
RECENT_FRAMES = 60
#: Bytes of recent frames kept for all sessions together.
RECENT_BYTES = 64 * 1024 * 1024
#: A comment line this often on an idle stream [s] (keeps proxies from closing it).
KEEP_ALIVE_S = 15.0
#: How often an idle stream checks that its session still exists [s] (expiry, another
#: process's delete).
CHECK_S = 5.0

#: What a watcher's queue carries: a frame, or why the stream ends.
_Closed = str


@dataclass
class _Recent:
    incarnation: str
    updated: float = 0.0  # [monotonic s]
    frames: collections.deque[bytes] = field(
        default_factory=lambda: collections.deque(maxlen=RECENT_FRAMES))
    size: int = 0


@dataclass(eq=False)
class Watcher:
    """One open stream: its session's key and incarnation, and its queue."""

    owner: str
    session_id: str
    incarnation: str
    queue: asyncio.Queue[bytes | _Closed] = field(
        default_factory=lambda: asyncio.Queue(QUEUE_FRAMES))


class SessionEvents:
    """The open streams and the recent frames of this process's sessions.

    Args:
        max_streams: open streams in all; max_streams_per_key: of one owner (with auth off
            every caller is the one owner "").
        ttl_s: how long a session's recent frames outlive its last snapshot [s] (its store's
            idle TTL: by then the session is gone too).
    """

    def __init__(self, max_streams: int, max_streams_per_key: int, ttl_s: float) -> None:
        self.max_streams, self.max_streams_per_key = max_streams, max_streams_per_key
        self.ttl_s = ttl_s
        self._watchers: dict[tuple[str, str], set[Watcher]] = collections.defaultdict(set)
        self._per_owner: collections.Counter[str] = collections.Counter()
        self._recent: collections.OrderedDict[tuple[str, str], _Recent] = (
            collections.OrderedDict())
        self._recent_bytes = 0

    @property
    def open_streams(self) -> int:
        return sum(self._per_owner.values())

    def publish(self, owner: str, session_id: str, incarnation: str, frame: bytes) -> None:
        """Keep ``frame`` (one encoded event of the session's ``incarnation``) among the
        recent ones and hand it to every watcher of that incarnation; never waits."""
        key = (owner, session_id)
        recent = self._recent.pop(key, None)
        if recent is None or recent.incarnation != incarnation:
            self._forget_recent(recent)
            recent = _Recent(incarnation)
        if len(recent.frames) == RECENT_FRAMES:
            dropped = recent.frames.popleft()
            recent.size -= len(dropped)
            self._recent_bytes -= len(dropped)
        recent.frames.append(frame)
        recent.size += len(frame)
        recent.updated = now = time.monotonic()
        self._recent_bytes += len(frame)
        self._recent[key] = recent  # the most recently updated last
        while self._recent and (self._recent_bytes > RECENT_BYTES or now - next(
                iter(self._recent.values())).updated > self.ttl_s):
            self._forget_recent(self._recent.popitem(last=False)[1])
        for watcher in list(self._watchers.get(key, ())):
            if watcher.incarnation != incarnation:
                _put(watcher, "restarted")
            else:
                _put(watcher, frame)

    def closed(self, owner: str, session_id: str, reason: str) -> None:
        """The session ended (deleted): end its streams, forget its frames."""
        self._forget_recent(self._recent.pop((owner, session_id), None))
        for watcher in list(self._watchers.get((owner, session_id), ())):
            _put(watcher, reason)

    def open(self, owner: str, session_id: str, incarnation: str) -> Watcher:
        """A watcher of the session's ``incarnation``, registered now (see :meth:`stream`).

        Raises:
            ServiceError: TOO_MANY_STREAMS when the owner has as many as it may,
                STREAMS_FULL when the process has.
        """
        if self._per_owner[owner] >= self.max_streams_per_key:
            raise ServiceError(TOO_MANY_STREAMS, f"this API key already has "
                               f"{self.max_streams_per_key} event streams open "
                               "(max_event_streams_per_key)")
        if self.open_streams >= self.max_streams:
            raise ServiceError(STREAMS_FULL, f"the server already serves {self.max_streams} "
                               "event streams (max_event_streams)")
        watcher = Watcher(owner, session_id, incarnation)
        self._watchers[(owner, session_id)].add(watcher)
        self._per_owner[owner] += 1
        return watcher

    def stream(self, watcher: Watcher,
               incarnation_now: Callable[[], Awaitable[str | None]]) -> AsyncIterator[bytes]:
        """The watcher's events as server-sent-event bytes: the recent frames, then each new
        one, a comment every ``KEEP_ALIVE_S``, and a ``closed`` event when the session ends
        (``incarnation_now()`` is asked every ``CHECK_S`` of quiet: None or another
        incarnation ends it). The watcher is let go when the stream ends, or when it is
        dropped unstarted (its client went away first)."""
        recent = self._recent.get((watcher.owner, watcher.session_id))
        backlog = (list(recent.frames) if recent is not None
                   and recent.incarnation == watcher.incarnation else [])

        async def events() -> AsyncIterator[bytes]:
            try:
                yield b": watching\n\n"
                for frame in backlog:
                    yield frame
                quiet_s = 0.0
                while True:
                    try:
                        item = await asyncio.wait_for(watcher.queue.get(), CHECK_S)
                    except TimeoutError:
                        now = await incarnation_now()
                        if now != watcher.incarnation:
                            yield closed_event("expired" if now is None else "restarted")
                            return
                        quiet_s += CHECK_S
                        if quiet_s >= KEEP_ALIVE_S:
                            quiet_s = 0.0
                            yield b": keep-alive\n\n"
                        continue
                    if isinstance(item, str):
                        yield closed_event(item)
                        return
                    quiet_s = 0.0
                    yield item
            finally:
                self._let_go(watcher)

        iterator = events()
        weakref.finalize(iterator, self._let_go, watcher)
        return iterator

    def _let_go(self, watcher: Watcher) -> None:
        watchers = self._watchers.get((watcher.owner, watcher.session_id))
        if watchers is None or watcher not in watchers:
            return  # already let go
        watchers.discard(watcher)
        if not watchers:
            del self._watchers[(watcher.owner, watcher.session_id)]
        self._per_owner[watcher.owner] -= 1
        if self._per_owner[watcher.owner] <= 0:
            del self._per_owner[watcher.owner]

    def _forget_recent(self, recent: _Recent | None) -> None:
        if recent is not None:
            self._recent_bytes -= recent.size


def _put(watcher: Watcher, item: bytes | _Closed) -> None:
    if watcher.queue.full():
        watcher.queue.get_nowait()  # the slow watcher loses its oldest frame
    watcher.queue.put_nowait(item)


def closed_event(reason: str) -> bytes:
    """The event that ends a stream: why ("deleted", "expired", "restarted")."""
    return b"event: closed\ndata: " + orjson.dumps({"reason": reason}) + b"\n\n"


def viewer_frame(body: SnapshotRequest, obstacles: Any, answer_json: bytes) -> bytes:
    """One applied snapshot as a server-sent event for the viewer: what it observed (the
    positions, groups and the session's obstacles), the plans, and what the service answered
    (``answer_json``, the answer's JSON as sent)."""
    observed = orjson.dumps([{"id": a.id, "position": a.position} for a in body.agents])
    return b"".join([
        b"event: snapshot\ndata: {\"observed\":", observed,
        b",\"groups\":", orjson.dumps(body.groups),
        b",\"obstacles\":", orjson.dumps(None if obstacles is None
                                         else obstacles.model_dump(mode="json")),
        b",\"plans\":", orjson.dumps([p.model_dump(mode="json") for p in body.plans]),
        b",\"prediction\":", answer_json, b"}\n\n"])
