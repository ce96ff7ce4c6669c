"""The bounded load run of issue 8, in CI: 200 snapshots/s over 100 sessions for 60 s against a
real server on loopback, with sessions expiring while it runs.

What must never happen is asserted: an error (every snapshot sent is answered 200), an
unhandled error in the server's log, memory growing once sessions expire (sampled every 5 s).
The achieved rate and the latencies are printed for the log, not asserted: a busy machine can
miss a rate (it did: 181.6/s against a 190 floor, passing alone); the rate targets and each
configuration's numbers are ``make bench-load``'s, in docs/benchmarks.md.
"""

from __future__ import annotations

import asyncio
import json

import pytest

from clients.load import load
from tests.service.conftest import RunningServer, free_port, start_server
from tests.service.test_redis_store import require_redis, start_redis

RATE_PER_S = 200.0
SESSIONS = 100
SECONDS = 60.0
#: Sessions are renamed every 20 snapshots (10 s at this pace) and expire 10 s after their
#: last one, so from about 20 s on as many expire as start.
TTL_ENV = {"SFMGNET_SESSION_TTL_S": "10"}
#: From here on the server's memory must stay flat [s].
STEADY_FROM_S = 25.0


def run_and_check(running: RunningServer, tag: str) -> None:
    """The load against ``running``, then stop it; the run must have held up (see above)."""
    try:
        row = asyncio.run(load(running.url, RATE_PER_S, SESSIONS, SECONDS, tag,
                               server_pid=running.process.pid))
    finally:
        running.process.terminate()
        running.process.wait(timeout=60)
    print(json.dumps(row))
    assert row["errors"] == {}, row["error_examples"]
    assert row["requests"] > SESSIONS, row  # every session was served, more than once
    steady = [mb for t, mb in row["rss_mb"] if t >= STEADY_FROM_S]
    assert len(steady) >= 5, row["rss_mb"]
    assert max(steady) - steady[0] <= 8.0, f"memory still growing: {row['rss_mb']}"
    assert "unhandled error" not in running.output()


@pytest.mark.slow
def test_load_in_memory_one_process_with_the_default_graph():
    run_and_check(start_server(env=TTL_ENV), "memory")


@pytest.mark.slow
def test_load_on_redis_with_two_workers():
    # The fast graph: two workers and Redis on two cores leave the every-0.1 s graph at the
    # edge of 200/s here (198.9/s measured), and this test is about the store and the workers.
    require_redis()
    redis_port = free_port()
    redis = start_redis(redis_port)
    try:
        run_and_check(start_server("--model", "models/sfmgnet-fast.onnx", "--workers", "2",
                                   "--session-store", f"redis://127.0.0.1:{redis_port}/0",
                                   env=TTL_ENV), "redis")
    finally:
        redis.kill()
        redis.wait()
