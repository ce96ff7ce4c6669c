"""Sessions in Redis, shared by several server processes (the :class:`~service.core.sessions.
SessionStore` interface).

A session is one Redis hash at ``sfmgnet:session:<owner>:<session id>`` (the owner is a digest
of the API key that created it, never the key; "-" with auth off): ``version``,
``incarnation`` and ``state``, the whole session as JSON (track histories, obstacles, the IMM
tracker's arrays as lists, the noise history's bins; never pickle). Writes are
compare-and-set on the version in one Lua script, so two replicas applying snapshots to one
session never lose one: the loser reloads and applies its snapshot again. Idle sessions
expire by Redis TTL. A large session's JSON (512 tracks with their tracker arrays are
megabytes) is written and read on a worker thread, off the event loop.
"""

from __future__ import annotations

import asyncio
from contextlib import AbstractAsyncContextManager
from typing import Any

import orjson
import redis.asyncio as redis
from redis.exceptions import RedisError

from service.core import json_parse
from service.core.sessions import Session, StoreUnavailableError, new_incarnation, no_lock
from service.schemas import ObstaclesIn
from sfmgnet.goals.tracker import GoalTracker
from sfmgnet.noise_history import NoiseHistory

_PREFIX = "sfmgnet:session:"
# KEYS[1] session key; ARGV: expected version, new version, state, ttl seconds, incarnation.
_COMPARE_AND_SET = """
local current = redis.call('HGET', KEYS[1], 'version')
if (current == false and ARGV[1] == '0') or current == ARGV[1] then
  redis.call('HSET', KEYS[1], 'version', ARGV[2], 'state', ARGV[3], 'incarnation', ARGV[5])
  redis.call('EXPIRE', KEYS[1], ARGV[4])
  return 1
end
return 0
"""


def session_key(owner: str, session_id: str) -> str:
    return f"{_PREFIX}{owner or '-'}:{session_id}"


def session_to_json(session: Session) -> bytes:
    """The whole session as JSON (orjson, the tracker's arrays written from their buffers;
    float64 round-trips exactly)."""
    return orjson.dumps({
        "session_id": session.session_id,
        "owner": session.owner,
        "frame_id": session.frame_id,
        "destinations": [list(d) for d in session.destinations],
        "histories": {k: [list(h) for h in v] for k, v in session.histories.items()},
        "obstacles": None if session.obstacles is None else session.obstacles.model_dump(),
        "last_timestamp": session.last_timestamp,
        "snapshots": session.snapshots,
        "incarnation": session.incarnation,
        "tracker": session.tracker.to_state(),
        "noise_history": session.noise_history.to_state(),
    }, option=orjson.OPT_SERIALIZE_NUMPY)


def session_from_json(text: bytes) -> Session:
    """A session of :func:`session_to_json`, parsed in parts (service/core/json_parse.py)."""
    data: dict[str, Any] = json_parse.loads(text)
    obstacles = data["obstacles"]
    return Session(
        session_id=data["session_id"],
        owner=data["owner"],
        frame_id=data["frame_id"],
        destinations=tuple(tuple(d) for d in data["destinations"]),
        tracker=GoalTracker.from_state(data["tracker"]),
        histories={k: [tuple(h) for h in v] for k, v in data["histories"].items()},
        obstacles=None if obstacles is None else ObstaclesIn.model_validate(obstacles),
        last_timestamp=data["last_timestamp"],
        snapshots=data["snapshots"],
        incarnation=data.get("incarnation") or new_incarnation(),
        # A session saved before the noise history existed has none yet.
        noise_history=NoiseHistory.from_state(data.get("noise_history")),
    )


class RedisSessionStore:
    """Versioned sessions in Redis (see the module docstring)."""

    def __init__(self, url: str, ttl_s: float) -> None:
        self.url = url
        self.ttl_s = max(1, round(ttl_s))
        self.client = redis.Redis.from_url(url, socket_timeout=2.0, socket_connect_timeout=2.0)
        self._cas = self.client.register_script(_COMPARE_AND_SET)
        self.evicted = {"ttl": 0, "lru": 0}  # Redis expires sessions itself

    def locked(self, owner: str, session_id: str) -> AbstractAsyncContextManager[object]:
        return no_lock()  # the compare-and-set keeps replicas apart

    async def load(self, owner: str, session_id: str) -> tuple[Session | None, int]:
        """The session and its version (0: none)."""
        try:
            version, state = await self.client.hmget(session_key(owner, session_id),
                                                     "version", "state")
        except (RedisError, OSError) as error:
            raise StoreUnavailableError(str(error)) from error
        if version is None or state is None:
            return None, 0
        return await asyncio.to_thread(session_from_json, state), int(version)

    async def save(self, session: Session, expected_version: int) -> bool:
        """Write if nobody else wrote since ``expected_version``; False when someone did."""
        state = await asyncio.to_thread(session_to_json, session)
        try:
            written = await self._cas(keys=[session_key(session.owner, session.session_id)],
                                      args=[expected_version, expected_version + 1, state,
                                            self.ttl_s, session.incarnation])
        except (RedisError, OSError) as error:
            raise StoreUnavailableError(str(error)) from error
        return bool(written)

    async def delete(self, owner: str, session_id: str) -> bool:
        try:
            return bool(await self.client.delete(session_key(owner, session_id)))
        except (RedisError, OSError) as error:
            raise StoreUnavailableError(str(error)) from error

    async def count(self) -> int:
        """Live sessions of every owner (a SCAN: for /metrics, not for a request path)."""
        try:
            return sum([1 async for _ in self.client.scan_iter(match=_PREFIX + "*", count=500)])
        except (RedisError, OSError) as error:
            raise StoreUnavailableError(str(error)) from error

    async def incarnation(self, owner: str, session_id: str) -> str | None:
        """The session's incarnation (an HGET: it leaves the session's TTL as it is)."""
        try:
            found = await self.client.hget(session_key(owner, session_id), "incarnation")
        except (RedisError, OSError) as error:
            raise StoreUnavailableError(str(error)) from error
        return None if found is None else found.decode()

    async def ping(self) -> bool:
        """Whether Redis answers now."""
        try:
            return bool(await self.client.ping())
        except (RedisError, OSError):
            return False

    async def close(self) -> None:
        await self.client.aclose()
