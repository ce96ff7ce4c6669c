"""Sessions: each client scene's track histories and its IMM goal tracker, in memory.

A session is created by its first snapshot. Idle sessions expire after the TTL; beyond the cap
the least recently used is evicted. Each session has a lock, so concurrent snapshots of one
session apply one after the other (and a late one is refused as older, 409).
"""

from __future__ import annotations

import asyncio
import time
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from sfmgnet.config import GoalConfig
from sfmgnet.goals.tracker import GoalTracker

#: Observations kept per track: enough for the default model's 2.8 s window (29 positions at
#: 0.1 s) at any rate down to 0.1 s between snapshots, with a margin for jitter.
HISTORY_LIMIT = 36


@dataclass
class Session:
    session_id: str
    frame_id: str | None
    destinations: tuple[tuple[float, float], ...]
    tracker: GoalTracker
    histories: dict[str, list[tuple[float, float, float]]] = field(default_factory=dict)
    obstacles: object | None = None
    last_timestamp: float | None = None
    snapshots: int = 0
    lock: asyncio.Lock = field(default_factory=asyncio.Lock)

    def histories_with(self, timestamp: float, ids: list[str], positions: np.ndarray
                       ) -> list[list[tuple[float, float, float]]]:
        """The history of each of ``ids`` as :meth:`observe` of these positions will leave it
        (the last ``HISTORY_LIMIT`` observations); the session is not changed."""
        return [[*self.histories.get(agent_id, ()), (timestamp, x, y)][-HISTORY_LIMIT:]
                for agent_id, (x, y) in zip(ids, positions.tolist(), strict=True)]

    def observe(self, timestamp: float, ids: list[str], positions: np.ndarray,
                histories: list[list[tuple[float, float, float]]]) -> None:
        """Apply one snapshot's positions, with ``histories`` what :meth:`histories_with` gave
        for them (the caller has already built its scene from them). The tracker checks
        everything first and changes nothing if it refuses (ValueError), so neither does
        this."""
        self.tracker.update(ids, positions, timestamp)
        for agent_id, history in zip(ids, histories, strict=True):
            self.histories[agent_id] = history
        # Tracks the tracker forgot (unseen for forget_after_s) lose their history too.
        tracked = set(self.tracker.ids)
        for agent_id in [k for k in self.histories if k not in tracked]:
            del self.histories[agent_id]
        self.last_timestamp = timestamp
        self.snapshots += 1


class SessionStore:
    """In-memory sessions with idle TTL and an LRU cap (one process only)."""

    def __init__(self, ttl_s: float, max_sessions: int, goal_config: GoalConfig | None = None
                 ) -> None:
        self.ttl_s, self.max_sessions = ttl_s, max_sessions
        self.goal_config = goal_config or GoalConfig()
        self._sessions: OrderedDict[str, tuple[Session, float]] = OrderedDict()
        self.evicted = {"ttl": 0, "lru": 0}

    def __len__(self) -> int:
        return len(self._sessions)

    def expire(self, now: float | None = None) -> None:
        now = time.monotonic() if now is None else now
        while self._sessions:
            key, (_, used) = next(iter(self._sessions.items()))
            if now - used <= self.ttl_s:
                break
            del self._sessions[key]
            self.evicted["ttl"] += 1

    def get(self, session_id: str) -> Session | None:
        self.expire()
        entry = self._sessions.get(session_id)
        if entry is None:
            return None
        self._sessions[session_id] = (entry[0], time.monotonic())
        self._sessions.move_to_end(session_id)
        return entry[0]

    def get_or_create(self, session_id: str, frame_id: str | None,
                      destinations: list[tuple[float, float]]) -> tuple[Session, bool]:
        session = self.get(session_id)
        if session is not None:
            return session, False
        session = Session(session_id, frame_id, tuple(map(tuple, destinations)),
                          GoalTracker(self.goal_config, destinations or None))
        self._sessions[session_id] = (session, time.monotonic())
        while len(self._sessions) > self.max_sessions:
            self._sessions.popitem(last=False)
            self.evicted["lru"] += 1
        return session, True

    def discard(self, session_id: str) -> None:
        """Drop a session created for a snapshot that was then refused."""
        self._sessions.pop(session_id, None)

    def delete(self, session_id: str) -> bool:
        return self._sessions.pop(session_id, None) is not None
