"""Several server processes sharing sessions through one real Redis: they predict exactly what
one process predicts, a restart loses nothing, concurrent writers lose no snapshot, and a Redis
outage is a clean 503 that heals by itself, readiness (REST and gRPC health) saying so.

.ci/run installs Debian's redis-server and sets SFMGNET_REQUIRE_REDIS=1, so there a missing
server fails these tests instead of skipping them."""

from __future__ import annotations

import asyncio
import os
import shutil
import subprocess
import time
from collections.abc import Iterator

import grpc
import httpx
import pytest
from grpc_health.v1 import health_pb2, health_pb2_grpc

from clients.grpc_client import GrpcPredictorClient
from tests.service.conftest import free_port, moved, start_server

REDIS = shutil.which("redis-server")


def start_redis(port: int) -> subprocess.Popen:
    process = subprocess.Popen([REDIS, "--port", str(port), "--bind", "127.0.0.1", "--save", "",
                                "--appendonly", "no"], stdout=subprocess.DEVNULL)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        try:
            import redis

            if redis.Redis(port=port, socket_timeout=0.5).ping():
                return process
        except Exception:
            time.sleep(0.1)
    process.kill()
    raise RuntimeError("redis-server did not start")


def start_service(store_url: str) -> tuple[subprocess.Popen, str]:
    running = start_server("--session-store", store_url)
    return running.process, running.url


def require_redis() -> None:
    if REDIS is None:
        if os.environ.get("SFMGNET_REQUIRE_REDIS") == "1":
            pytest.fail("redis-server is not installed (.ci/run installs it)")
        pytest.skip("no redis-server here; CI runs these tests (SFMGNET_REQUIRE_REDIS=1)")


@pytest.fixture
def redis_url() -> Iterator[str]:
    require_redis()
    port = free_port()
    process = start_redis(port)
    yield f"redis://127.0.0.1:{port}/0"
    process.kill()
    process.wait()


def sequence(snapshot: dict, n: int) -> list[dict]:
    return [moved(snapshot, dt=0.4 * k, dx=0.5 * k) for k in range(n)]


def trajectories(body: dict) -> list:
    return [(a["id"], a["status"], a["trajectory"]) for a in body["agents"]]


@pytest.mark.slow
def test_two_servers_and_a_restart_predict_exactly_what_one_process_does(
        redis_url, client, snapshot_body):
    snapshots = sequence(snapshot_body, 6)
    reference = [trajectories(client.post("/v1/sessions/shared/snapshots", json=s).json())
                 for s in snapshots]
    first, url_a = start_service(redis_url)
    second, url_b = start_service(redis_url)
    try:
        got = []
        for k, snapshot in enumerate(snapshots[:3]):
            url = url_a if k % 2 == 0 else url_b
            got.append(trajectories(httpx.post(f"{url}/v1/sessions/shared/snapshots",
                                               json=snapshot, timeout=30).json()))
        first.terminate()  # a replica dies mid-session ...
        first.wait(timeout=30)
        first, url_a = start_service(redis_url)  # ... and comes back on the same Redis
        for k, snapshot in enumerate(snapshots[3:], start=3):
            url = url_a if k % 2 == 0 else url_b
            got.append(trajectories(httpx.post(f"{url}/v1/sessions/shared/snapshots",
                                               json=snapshot, timeout=30).json()))
        assert got == reference  # exactly: the state round-trips through JSON losslessly
        state = httpx.get(f"{url_b}/v1/sessions/shared").json()
        assert state["snapshots"] == 6
    finally:
        for process in (first, second):
            process.kill()


@pytest.mark.slow
def test_concurrent_writers_lose_no_snapshot(redis_url, snapshot_body):
    first, url_a = start_service(redis_url)
    second, url_b = start_service(redis_url)
    try:
        async def send() -> list[int]:
            async with httpx.AsyncClient(timeout=60) as http:
                await http.post(f"{url_a}/v1/sessions/race/snapshots", json=snapshot_body)
                tasks = [http.post(f"{(url_a, url_b)[k % 2]}/v1/sessions/race/snapshots",
                                   json=moved(snapshot_body, dt=0.4 * k, dx=0.5 * k))
                         for k in range(1, 13)]
                return [r.status_code for r in await asyncio.gather(*tasks)]

        statuses = asyncio.run(send())
        # Each either applied (200) or, arriving after a later one, was refused as stale
        # (409); none was silently overwritten.
        assert set(statuses) <= {200, 409}, statuses
        state = httpx.get(f"{url_b}/v1/sessions/race").json()
        assert state["snapshots"] == 1 + statuses.count(200)
    finally:
        first.kill()
        second.kill()


def health_of(grpc_port: int) -> list[int]:
    """gRPC health: the overall status and the Predictor service's."""
    with grpc.insecure_channel(f"127.0.0.1:{grpc_port}") as channel:
        stub = health_pb2_grpc.HealthStub(channel)
        return [stub.Check(health_pb2.HealthCheckRequest(service=name), timeout=10).status
                for name in ("", "sfmgnet.v1.Predictor")]


def wait_until(condition, timeout_s: float = 20.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.2)
    return False


@pytest.mark.slow
def test_a_redis_outage_is_a_clean_503_that_heals(snapshot_body):
    require_redis()
    port, grpc_port = free_port(), free_port()
    redis_process = start_redis(port)
    running = start_server("--session-store", f"redis://127.0.0.1:{port}/0", "--grpc-port",
                           str(grpc_port))
    service, url = running.process, running.url
    grpc_client = GrpcPredictorClient(f"127.0.0.1:{grpc_port}")
    try:
        assert httpx.post(f"{url}/v1/sessions/a/snapshots", json=snapshot_body,
                          timeout=30).status_code == 200
        redis_process.kill()
        redis_process.wait()
        response = httpx.post(f"{url}/v1/sessions/a/snapshots", json=moved(snapshot_body),
                              timeout=30)
        assert response.status_code == 503
        assert response.headers["content-type"] == "application/problem+json"
        assert httpx.get(f"{url}/v1/sessions/a", timeout=30).status_code == 503
        # gRPC says the same: UNAVAILABLE with REST's message, on the stream and on a read.
        [streamed] = grpc_client.stream_session("a", [moved(snapshot_body)])
        assert streamed.error.code == "UNAVAILABLE"
        assert streamed.error.detail == response.json()["detail"]
        with pytest.raises(grpc.RpcError) as read:
            grpc_client.session("a")
        assert read.value.code() == grpc.StatusCode.UNAVAILABLE
        assert httpx.get(f"{url}/healthz").status_code == 200  # the process is fine
        # ... but not ready, over both transports, overall and for the service.
        not_ready = httpx.get(f"{url}/readyz", timeout=10)
        assert not_ready.status_code == 503
        assert not_ready.json()["detail"] == "the session store does not answer"
        assert health_of(grpc_port) == [health_pb2.HealthCheckResponse.NOT_SERVING] * 2
        redis_process = start_redis(port)  # Redis is back (empty: it kept nothing)
        assert wait_until(lambda: httpx.get(f"{url}/readyz", timeout=10).status_code == 200)
        assert health_of(grpc_port) == [health_pb2.HealthCheckResponse.SERVING] * 2
        response = httpx.post(f"{url}/v1/sessions/b/snapshots", json=snapshot_body, timeout=30)
        assert response.status_code == 200, response.text
        assert grpc_client.session("b").snapshots == 1
    finally:
        grpc_client.close()
        service.kill()
        redis_process.kill()


@pytest.mark.slow
def test_several_workers_need_the_shared_store(redis_url, capsys, snapshot_body):
    from sfmgnet.cli import main

    assert main(["serve", "--workers", "2"]) == 1
    err = capsys.readouterr().err
    assert "--workers: the in-memory session store lives in one process" in err
    assert "Redis session_store (redis://" in err
    running = start_server("--workers", "2", "--session-store", redis_url)
    process, url = running.process, running.url
    try:
        for k, snapshot in enumerate(sequence(snapshot_body, 4)):
            response = httpx.post(f"{url}/v1/sessions/w/snapshots", json=snapshot, timeout=30)
            assert response.status_code == 200, response.text
            assert response.json()["agents"][0]["status"] == ("warming_up" if k == 0 else
                                                              "predicted")
        assert httpx.get(f"{url}/v1/sessions/w").json()["snapshots"] == 4
    finally:
        process.terminate()
        process.wait(timeout=30)
