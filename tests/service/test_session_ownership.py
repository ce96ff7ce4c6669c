"""A session belongs to the API key that created it: another key finds no such session on
any route of either transport, in memory and on Redis, and Redis never holds the key."""

from __future__ import annotations

from collections.abc import Iterator

import grpc
import httpx
import pytest

from clients.grpc_client import GrpcPredictorClient
from service.core.auth import owner_of
from tests.service.conftest import free_port, moved, start_server
from tests.service.test_redis_store import require_redis, start_redis

KEYS = ("owner-key-1", "other-key-2")


@pytest.fixture(params=["memory", "redis"])
def served(request) -> Iterator[tuple[str, str, str | None]]:
    """(REST url, gRPC target, Redis url or None) of a server with two API keys."""
    redis_process, store = None, "memory"
    if request.param == "redis":
        require_redis()
        port = free_port()
        redis_process = start_redis(port)
        store = f"redis://127.0.0.1:{port}/0"
    grpc_port = free_port()
    running = start_server("--grpc-port", str(grpc_port), "--session-store", store,
                           env={"SFMGNET_API_KEYS": ",".join(KEYS)})
    yield running.url, f"127.0.0.1:{grpc_port}", None if store == "memory" else store
    running.process.terminate()
    running.process.wait(timeout=30)
    if redis_process is not None:
        redis_process.kill()
        redis_process.wait()


def bearer(key: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {key}"}


def test_another_key_never_sees_the_session(served, snapshot_body):
    url, target, redis_url = served
    owner, other = (httpx.Client(base_url=url, headers=bearer(k), timeout=30) for k in KEYS)
    assert owner.post("/v1/sessions/lobby/snapshots", json=snapshot_body).status_code == 200
    mine = owner.get("/v1/sessions/lobby").json()
    assert mine["snapshots"] == 1 and mine["tracks"]

    # REST: every session route is 404 for the other key, and nothing of the owner's changes.
    for response in (other.get("/v1/sessions/lobby"), other.delete("/v1/sessions/lobby")):
        assert response.status_code == 404, response.text
        assert response.headers["content-type"] == "application/problem+json"
    # A snapshot under the other key starts the other key's own session of that name.
    later = moved(snapshot_body)
    assert other.post("/v1/sessions/lobby/snapshots", json=later).status_code == 200
    assert other.get("/v1/sessions/lobby").json()["snapshots"] == 1

    # gRPC, the same: NOT_FOUND for the other key, the owner's session untouched.
    with GrpcPredictorClient(target, api_key=KEYS[1]) as stranger:
        for call in (stranger.session, stranger.delete_session):
            with pytest.raises(grpc.RpcError) as refused:
                call("lobby-grpc")
            assert refused.value.code() == grpc.StatusCode.NOT_FOUND
    with GrpcPredictorClient(target, api_key=KEYS[0]) as grpc_owner:
        assert list(grpc_owner.stream_session("lobby-grpc", [snapshot_body]))
        assert grpc_owner.session("lobby-grpc").snapshots == 1
    with GrpcPredictorClient(target, api_key=KEYS[1]) as stranger:
        for call in (stranger.session, stranger.delete_session):
            with pytest.raises(grpc.RpcError) as refused:
                call("lobby-grpc")
            assert refused.value.code() == grpc.StatusCode.NOT_FOUND
        # Its stream writes only its own session.
        assert list(stranger.stream_session("lobby", [moved(later)]))
        assert stranger.session("lobby").snapshots == 2
    assert owner.get("/v1/sessions/lobby").json() == mine

    # The owner can still read and delete its own.
    assert owner.delete("/v1/sessions/lobby").status_code == 204
    assert owner.get("/v1/sessions/lobby").status_code == 404
    assert other.get("/v1/sessions/lobby").status_code == 200

    if redis_url is not None:
        import redis

        stored = sorted(k.decode() for k in redis.Redis.from_url(redis_url).keys("*"))
        assert stored == sorted([f"sfmgnet:session:{owner_of(KEYS[0])}:lobby-grpc",
                                 f"sfmgnet:session:{owner_of(KEYS[1])}:lobby"])
        assert not any(key in name for name in stored for key in KEYS)
