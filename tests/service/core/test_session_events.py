"""The event streams' bookkeeping: recent frames kept within their byte budget and only for
the session's own incarnation, a stream that ends when its session expires or restarts, and a
watcher let go whether or not its stream ever started."""

from __future__ import annotations

import asyncio
import gc

import pytest

from service.core import session_events
from service.core.session_events import SessionEvents


def frame(text: str) -> bytes:
    return f"event: snapshot\ndata: {text}\n\n".encode()


def test_recent_frames_are_the_incarnations_own_and_within_the_budget(monkeypatch):
    monkeypatch.setattr(session_events, "RECENT_BYTES", 3 * len(frame("x")))
    events = SessionEvents(10, 10, 60.0)
    events.publish("o", "a", "one", frame("1"))
    events.publish("o", "a", "two", frame("2"))  # started again: the old frames are gone
    events.publish("o", "b", "b1", frame("3"))
    events.publish("o", "b", "b1", frame("4"))
    events.publish("o", "c", "c1", frame("5"))  # over the budget: the oldest session goes

    async def first(session: str, incarnation: str) -> list[bytes]:
        stream = events.stream(events.open("o", session, incarnation), lambda: None)
        got = [await anext(stream) for _ in range(1 + (session == "b") + 1)]
        await stream.aclose()
        return got

    assert asyncio.run(first("b", "b1"))[1:] == [frame("3"), frame("4")]
    assert asyncio.run(first("c", "c1"))[1:] == [frame("5")]
    assert events._recent_bytes == 3 * len(frame("x"))
    assert ("o", "a") not in events._recent


@pytest.mark.parametrize(("now", "reason"), [(None, "expired"), ("other", "restarted")])
def test_a_quiet_stream_ends_when_its_session_is_gone(monkeypatch, now, reason):
    monkeypatch.setattr(session_events, "CHECK_S", 0.01)
    events = SessionEvents(10, 10, 60.0)

    async def incarnation_now() -> str | None:
        return now

    async def read() -> list[bytes]:
        stream = events.stream(events.open("o", "s", "mine"), incarnation_now)
        return [item async for item in stream]

    assert asyncio.run(read()) == [b": watching\n\n", session_events.closed_event(reason)]
    assert events.open_streams == 0


def test_an_unstarted_stream_lets_its_watcher_go():
    events = SessionEvents(1, 1, 60.0)
    stream = events.stream(events.open("o", "s", "i"), lambda: None)
    assert events.open_streams == 1
    del stream
    gc.collect()
    assert events.open_streams == 0
    events.open("o", "s", "i")  # the cap is free again


def test_recent_frames_outlive_their_session_no_longer_than_its_ttl(monkeypatch):
    clock = [100.0]
    monkeypatch.setattr(session_events.time, "monotonic", lambda: clock[0])
    events = SessionEvents(10, 10, 5.0)
    events.publish("o", "idle", "i", frame("1"))
    clock[0] += 6.0  # longer than the TTL: that session has expired
    events.publish("o", "busy", "j", frame("2"))
    assert list(events._recent) == [("o", "busy")]
    assert events._recent_bytes == len(frame("2"))
