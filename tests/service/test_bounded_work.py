"""One request cannot stall the service, on a real server: while the largest requests its
limits accept run, /healthz and a planner's snapshot are answered; repeated, they do not grow
the server's memory; and the engine work of a client that went away (or whose gRPC deadline
passed) is dropped. What must never happen is asserted; the latencies are
benchmarks/bench_fairness.py's (docs/benchmarks.md)."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import grpc
import httpx
import numpy as np
import pytest

from clients.grpc_client import GrpcPredictorClient
from clients.load import rss_mb
from tests.service.conftest import RunningServer, free_port, moved, start_server

#: The server's limits: smaller than the defaults, so that a largest request takes seconds,
#: not a minute, on two busy cores.
AGENTS, WORK = 128, 128 * 16
#: The image's HEALTHCHECK timeout [s]: a slower answer would get the replica killed.
HEALTHCHECK_TIMEOUT_S = 3.0


def largest_predict(seed: int) -> dict:
    """As much work as the server takes: 128 agents × (1 + 9 modes + 6 candidates), each
    agent seen at its own times (the goal estimate's worst case)."""
    rng = np.random.default_rng(seed)
    agents = []
    for a in range(AGENTS):
        times = np.arange(36) * 0.1 + rng.uniform(0, 0.05, 36)
        start, velocity = rng.uniform(-30, 30, 2), rng.normal(0, 0.8, 2)
        agents.append({"id": f"a{a}", "history": [[float(t), *(start + velocity * t).tolist()]
                                                  for t in times]})
    _, x, y = agents[0]["history"][-1]
    candidates = [{"plans": [{"id": "a0", "trajectory": [[x + 0.3 * k * c, y]
                                                         for k in range(1, 13)]}]}
                  for c in range(1, 7)]
    return {"agents": agents, "modes": 9, "candidates": candidates,
            "destinations": [[10.0, 10.0], [-10.0, 5.0]]}


def largest_batch(seed: int) -> dict:
    """As much work as the server takes: 16 scenes × 128 agents, 8 observations each."""
    agents = [dict(a, history=a["history"][-8:]) for a in largest_predict(seed)["agents"]]
    return {"scenes": [{"agents": agents}] * 16}


@pytest.fixture(scope="module")
def busy() -> Iterator[RunningServer]:
    grpc_port = free_port()
    running = start_server("--grpc-port", str(grpc_port),
                           env={"SFMGNET_MAX_AGENTS": str(AGENTS),
                                "SFMGNET_MAX_REQUEST_WORK": str(WORK)})
    running.grpc_target = f"127.0.0.1:{grpc_port}"  # type: ignore[attr-defined]
    yield running
    running.process.terminate()
    running.process.wait(timeout=60)
    assert "unhandled error" not in running.output()


def in_background(url: str, requests: list[tuple[str, dict]]) -> tuple[threading.Thread, list]:
    statuses: list[int] = []

    def send() -> None:
        with httpx.Client(base_url=url, timeout=600) as http:
            for path, body in requests:
                statuses.append(http.post(path, json=body).status_code)

    thread = threading.Thread(target=send, daemon=True)
    thread.start()
    return thread, statuses


@pytest.mark.slow
def test_health_and_a_small_snapshot_answer_while_the_largest_requests_run(busy,
                                                                        snapshot_body):
    heavy = [in_background(busy.url, [("/v1/predict", largest_predict(0))]),
             in_background(busy.url, [("/v1/batch", largest_batch(1))])]
    answered_while_busy, snapshots = 0, 0
    with httpx.Client(base_url=busy.url, timeout=HEALTHCHECK_TIMEOUT_S) as probe:
        while any(thread.is_alive() for thread, _ in heavy):
            assert probe.get("/healthz").json() == {"status": "ok"}
            answered_while_busy += any(thread.is_alive() for thread, _ in heavy)
            if snapshots < 5:
                response = probe.post("/v1/sessions/small/snapshots",
                                      json=moved(snapshot_body, dt=0.4 * snapshots))
                assert response.status_code == 200, response.text
                snapshots += 1
            time.sleep(0.05)
    assert [statuses for _, statuses in heavy] == [[200], [200]]
    assert answered_while_busy >= 5 and snapshots == 5


@pytest.mark.slow
def test_repeated_largest_requests_do_not_grow_the_servers_memory(busy):
    after: list[float] = []
    for k in range(6):
        thread, statuses = in_background(busy.url, [("/v1/predict", largest_predict(k)),
                                                     ("/v1/batch", largest_batch(k))])
        thread.join()
        assert statuses == [200, 200]
        after.append(rss_mb(busy.process.pid))
    print(f"server RSS after each round [MB]: {after}")
    # The first rounds fill the allocator's pools; after that a leak would keep climbing.
    assert max(after[2:]) - after[1] <= 40.0, after


def engine_heavy(seed: int) -> dict:
    """As much engine work as the server takes (128 agents × 16 futures) for little else: 8
    observations each, all at the same times (a quick goal estimate)."""
    body = largest_predict(seed)
    for agent in body["agents"]:
        agent["history"] = [[0.1 * k, *point[1:]] for k, point in enumerate(agent["history"][-8:])]
    return body


@pytest.mark.slow
def test_the_engine_work_of_a_client_that_went_away_is_dropped(busy):
    def metric(name: str) -> float:
        metrics = httpx.get(f"{busy.url}/metrics", timeout=10).text
        return sum(float(line.split()[-1]) for line in metrics.splitlines()
                   if line.startswith(name))

    def gone_away(call) -> float:
        """Scenes dropped when ``call`` gives up on a request queued behind two others."""
        before = metric("sfmgnet_engine_dropped_scenes_total")
        # Eight clients with two engine-heavy requests each (seconds of bulk-lane work), given
        # a second and a half to be prepared: the request given up on then shares the bulk
        # lane's turns with eight others the whole time and still has calls queued when its
        # client leaves, however busy or fast the machine (with two ahead and half a second, a
        # loaded CI machine still had it in preparation, with no engine work to drop; with
        # four single requests ahead, issue 28's faster graph answered it within the 1.5 s).
        others = [in_background(busy.url, [("/v1/predict", engine_heavy(k))] * 2)
                  for k in (2, 3, 6, 7, 8, 9, 10, 11)]
        time.sleep(1.5)
        call()
        deadline = time.monotonic() + 60
        while (metric("sfmgnet_engine_dropped_scenes_total") == before
               and time.monotonic() < deadline):
            time.sleep(0.2)
        for thread, statuses in others:
            thread.join()
            assert statuses == [200, 200]  # the others are answered in full
        return metric("sfmgnet_engine_dropped_scenes_total") - before

    def rest() -> None:
        with pytest.raises(httpx.ReadTimeout):
            httpx.post(f"{busy.url}/v1/predict", json=engine_heavy(4), timeout=1.5)

    def grpc_deadline() -> None:
        target = busy.grpc_target  # type: ignore[attr-defined]
        with GrpcPredictorClient(target, timeout_s=1.5) as client, \
                pytest.raises(grpc.RpcError) as late:
            client.predict(engine_heavy(5))
        assert late.value.code() == grpc.StatusCode.DEADLINE_EXCEEDED

    assert gone_away(rest) > 0, "the disconnected client's engine work still ran"
    assert metric('sfmgnet_requests_total{method="POST",route="/v1/predict",status="499"}') >= 1
    assert gone_away(grpc_deadline) > 0, "the expired RPC's engine work still ran"
    assert httpx.get(f"{busy.url}/readyz", timeout=10).status_code == 200
