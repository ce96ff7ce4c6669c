"""Sessions and where they are kept: one async interface, in memory or in Redis.

A session is one client scene: each track's recent history, the IMM goal tracker and the
velocity filter's noise history (sfmgnet/noise_history.py: the second-difference sums of the
snapshots it answered in the last 30 s, so that one person in a snapshot gets the scene's
noise estimate), created
by the session's first snapshot and owned by the API key that sent it (``owner``, a digest of
the key; "" with auth off). Another key never sees it: the store's key is (owner, session id).
Each session has an ``incarnation``, new when it is created: a session deleted or expired and
started again under the same id is another incarnation (its viewers do not carry over).

A stored session is never changed in place: a snapshot makes the next state
(:meth:`Session.observed`, the tracker copied) and saves that, so a snapshot that fails or is
cancelled half way (its client went away) leaves the stored one exactly as it was, and a
reader holds a state no writer changes under it.

Every store gives the same calls, so nothing above it branches on which store it is:

- ``load`` → (session or None, version), version 0 for none;
- ``save(session, version)`` → False if someone else saved since ``version`` was loaded
  (compare-and-set), True once written;
- ``delete`` → whether there was one; ``count`` → live sessions;
- ``incarnation`` → the session's incarnation or None, without touching its idle time;
- ``ping`` → whether the store answers (readiness); ``close``.

:func:`apply_snapshot` is the one retry loop on a lost compare-and-set. In memory a
per-session lock (``locked``) serialises the snapshots of one session, so the set never loses;
in Redis several processes share sessions and the loser reloads and applies its snapshot to
the newer state (service/core/redis_store.py).
"""

from __future__ import annotations

import asyncio
import dataclasses
import time
import uuid
import weakref
from collections import OrderedDict
from collections.abc import Awaitable, Callable
from contextlib import AbstractAsyncContextManager, nullcontext
from dataclasses import dataclass, field
from typing import Protocol, TypeVar

import numpy as np

from service.core.scenes_in import HISTORY_LIMIT
from sfmgnet.config import GoalConfig
from sfmgnet.goals.tracker import GoalTracker
from sfmgnet.noise_history import NoiseHistory

#: Compare-and-set attempts of one snapshot before it is answered "busy".
SAVE_ATTEMPTS = 8

Result = TypeVar("Result")
#: One observation of a track: (t [s], x [m], y [m]).
Observation = tuple[float, float, float]


def new_incarnation() -> str:
    return uuid.uuid4().hex


@dataclass(frozen=True)
class Session:
    """One client scene (see the module docstring). Frozen: :meth:`observed` makes the next
    state."""

    session_id: str
    frame_id: str | None
    destinations: tuple[tuple[float, float], ...]
    tracker: GoalTracker
    owner: str = ""
    histories: dict[str, list[Observation]] = field(default_factory=dict)
    obstacles: object | None = None
    last_timestamp: float | None = None
    snapshots: int = 0
    incarnation: str = field(default_factory=new_incarnation)
    noise_history: NoiseHistory = field(default_factory=NoiseHistory)

    def histories_with(self, timestamp: float, ids: list[str], positions: np.ndarray
                       ) -> list[list[Observation]]:
        """The history of each of ``ids`` as :meth:`observed` of these positions will leave it
        (the last ``HISTORY_LIMIT`` observations)."""
        return [[*self.histories.get(agent_id, ()), (timestamp, x, y)][-HISTORY_LIMIT:]
                for agent_id, (x, y) in zip(ids, positions.tolist(), strict=True)]

    def observed(self, timestamp: float, ids: list[str], positions: np.ndarray,
                 histories: list[list[Observation]], obstacles: object | None) -> Session:
        """The session after one snapshot's positions (``histories``: what
        :meth:`histories_with` gave for them; ``obstacles``: the snapshot's, None to keep the
        session's); this one is not changed.

        Raises:
            ValueError: the tracker refuses the observations.
        """
        tracker = GoalTracker.from_state(self.tracker.to_state())
        tracker.update(ids, positions, timestamp)
        kept = dict(self.histories)
        kept.update(zip(ids, histories, strict=True))
        # Tracks the tracker forgot (unseen for forget_after_s) lose their history too.
        tracked = set(tracker.ids)
        kept = {k: v for k, v in kept.items() if k in tracked}
        return dataclasses.replace(
            self, tracker=tracker, histories=kept, last_timestamp=timestamp,
            snapshots=self.snapshots + 1,
            obstacles=self.obstacles if obstacles is None else obstacles)


def with_noise_sums(session: Session, timestamp: float, noise_sums: np.ndarray | None
                    ) -> Session:
    """``session`` with a snapshot's own second-difference sums (the graph's ``noise_sums``
    [m²]) in its noise history (None: nothing was predicted; the first snapshot still
    anchors the history's 0.4 s bins). Sums that are not finite are not pooled: the history
    stays as it was."""
    history = session.noise_history.anchored(timestamp)
    if noise_sums is not None and np.isfinite(noise_sums).all():
        history = history.with_scene(timestamp, noise_sums)
    return (session if history is session.noise_history
            else dataclasses.replace(session, noise_history=history))


def new_session(owner: str, session_id: str, frame_id: str | None,
                destinations: list[tuple[float, float]], goal_config: GoalConfig) -> Session:
    """A session before its first snapshot."""
    return Session(session_id, frame_id, tuple(map(tuple, destinations)),
                   GoalTracker(goal_config, destinations or None), owner=owner)


class SessionStore(Protocol):
    """What the service needs of a session store (see the module docstring)."""

    #: Sessions dropped so far, by reason ("ttl", "lru"); zeros where the store expires them
    #: itself (Redis).
    evicted: dict[str, int]

    def locked(self, owner: str, session_id: str) -> AbstractAsyncContextManager[object]:
        """Held from ``load`` to ``save`` of one snapshot."""
        ...

    async def load(self, owner: str, session_id: str) -> tuple[Session | None, int]: ...

    async def save(self, session: Session, expected_version: int) -> bool: ...

    async def delete(self, owner: str, session_id: str) -> bool: ...

    async def count(self) -> int: ...

    async def incarnation(self, owner: str, session_id: str) -> str | None: ...

    async def ping(self) -> bool: ...

    async def close(self) -> None: ...


class StoreUnavailableError(RuntimeError):
    """The store did not answer; nothing was written."""


class SessionBusyError(RuntimeError):
    """Every compare-and-set attempt of a snapshot lost to another writer."""


async def apply_snapshot(store: SessionStore, owner: str, session_id: str,
                         create: Callable[[], Session],
                         apply: Callable[[Session], Awaitable[tuple[Result, Session]]]
                         ) -> tuple[Result, Session]:
    """Load the session (or ``create`` it), ``apply`` the snapshot to it, giving a result and
    the next state, and save that; when another writer saved first, reload and apply again,
    up to ``SAVE_ATTEMPTS`` times. Returns the result and the state saved.

    Raises:
        SessionBusyError: every attempt lost; StoreUnavailableError: the store failed.
    """
    async with store.locked(owner, session_id):
        for _ in range(SAVE_ATTEMPTS):
            session, version = await store.load(owner, session_id)
            if session is None:
                session = create()
            result, after = await apply(session)
            if await store.save(after, version):
                return result, after
    raise SessionBusyError(f"session {session_id!r} changed under {SAVE_ATTEMPTS} attempts "
                           "in a row")


class MemorySessionStore:
    """Sessions of one process: idle TTL, an LRU cap, one lock per session."""

    def __init__(self, ttl_s: float, max_sessions: int) -> None:
        self.ttl_s, self.max_sessions = ttl_s, max_sessions
        #: (owner, session id) → (session, version, last used [monotonic s]), oldest first.
        self._sessions: OrderedDict[tuple[str, str], tuple[Session, int, float]] = OrderedDict()
        self._locks: weakref.WeakValueDictionary[tuple[str, str], asyncio.Lock] = (
            weakref.WeakValueDictionary())
        self.evicted = {"ttl": 0, "lru": 0}

    def __len__(self) -> int:
        return len(self._sessions)

    def expire(self, now: float | None = None) -> None:
        """Drop the sessions idle for longer than the TTL."""
        now = time.monotonic() if now is None else now
        while self._sessions:
            key, (_, _, used) = next(iter(self._sessions.items()))
            if now - used <= self.ttl_s:
                break
            del self._sessions[key]
            self.evicted["ttl"] += 1

    def locked(self, owner: str, session_id: str) -> asyncio.Lock:
        key = (owner, session_id)
        lock = self._locks.get(key)
        if lock is None:
            lock = self._locks[key] = asyncio.Lock()
        return lock

    async def load(self, owner: str, session_id: str) -> tuple[Session | None, int]:
        self.expire()
        key = (owner, session_id)
        entry = self._sessions.get(key)
        if entry is None:
            return None, 0
        self._sessions[key] = (entry[0], entry[1], time.monotonic())
        self._sessions.move_to_end(key)
        return entry[0], entry[1]

    async def save(self, session: Session, expected_version: int) -> bool:
        key = (session.owner, session.session_id)
        entry = self._sessions.get(key)
        if (entry[1] if entry is not None else 0) != expected_version:
            return False
        self._sessions[key] = (session, expected_version + 1, time.monotonic())
        self._sessions.move_to_end(key)
        while len(self._sessions) > self.max_sessions:
            self._sessions.popitem(last=False)
            self.evicted["lru"] += 1
        return True

    async def delete(self, owner: str, session_id: str) -> bool:
        return self._sessions.pop((owner, session_id), None) is not None

    async def count(self) -> int:
        self.expire()
        return len(self._sessions)

    async def incarnation(self, owner: str, session_id: str) -> str | None:
        self.expire()
        entry = self._sessions.get((owner, session_id))
        return None if entry is None else entry[0].incarnation

    async def ping(self) -> bool:
        return True  # this process's own memory

    async def close(self) -> None:
        self._sessions.clear()


def no_lock() -> AbstractAsyncContextManager[object]:
    """For stores whose compare-and-set alone keeps concurrent snapshots apart."""
    return nullcontext()
