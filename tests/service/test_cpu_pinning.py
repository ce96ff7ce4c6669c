"""CPU pinning of the serving process: the engine's latency lane on one CPU, the event loop on
the others, the engine's own pool threads, its bulk lane and the worker pools on every CPU
whoever first hands them work."""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest

from service.api.app import pin_event_loop
from service.core.engine_scheduler import LATENCY_LANE_AGENTS, EngineScheduler
from service.core.settings import ENV_NAMES, parse_engine_cpu
from sfmgnet.cli import main
from sfmgnet.cpus import allowed_cpus
from sfmgnet.engine import Engine, SceneInput

ALLOWED = allowed_cpus()
pytestmark = pytest.mark.skipif(ALLOWED is None or len(ALLOWED) < 2,
                                reason="needs Linux thread affinity and two CPUs")


def in_thread(call: Callable[[], Any]) -> Any:
    """``call()`` on a fresh thread (pinning is per thread: pytest's own stays as it is)."""
    box: dict[str, Any] = {}

    def run() -> None:
        try:
            box["value"] = call()
        except BaseException as error:  # handed back to the test
            box["error"] = error

    thread = threading.Thread(target=run)
    thread.start()
    thread.join()
    if "error" in box:
        raise box["error"]
    return box["value"]


def test_the_event_loop_leaves_the_engine_cpu_and_a_bad_cpu_is_refused():
    cpu = max(ALLOWED)

    def pin() -> tuple[frozenset[int] | None, set[int]]:
        return pin_event_loop(cpu, ALLOWED), os.sched_getaffinity(0)

    engine_cpus, loop_cpus = in_thread(pin)
    assert engine_cpus == {cpu} and loop_cpus == ALLOWED - {cpu}
    with pytest.raises(ValueError, match="engine_cpu 4096: this process runs on CPUs"):
        in_thread(lambda: pin_event_loop(4096, ALLOWED))
    with pytest.raises(ValueError, match="leave another"):
        in_thread(lambda: pin_event_loop(cpu, frozenset({cpu})))


class Echo:
    """Answers each scene with the CPUs the calling thread may run on."""

    parallel_calls = 1

    def predict(self, scenes, module_mask, parallel=True):
        return [os.sched_getaffinity(0)] * len(scenes)


class Scene:
    n_agents = 1


def test_the_latency_lane_runs_on_its_cpus():
    import asyncio

    cpu = min(ALLOWED)
    scheduler = EngineScheduler(Echo(), cpus=frozenset({cpu}))
    try:
        assert asyncio.run(scheduler.predict([Scene()], (1.0,) * 4)) == [{cpu}]
    finally:
        scheduler.close()


def test_engine_pool_threads_run_on_every_cpu_when_a_pinned_thread_starts_them():
    engine = Engine(parallel_calls=2, warm_up=False)
    rng = np.random.default_rng(0)
    scenes = []
    for _ in range(8):  # 160 agents: split into two calls, so the pool runs them
        window = np.cumsum(rng.normal(0.1, 0.05, (20, engine.window_steps, 2)), axis=1)
        scenes.append(SceneInput(window, window[:, -1] + 4.0))

    def predict_pinned() -> None:
        os.sched_setaffinity(0, {min(ALLOWED)})
        engine.predict(scenes)

    in_thread(predict_pinned)
    pool = [t for t in threading.enumerate() if t.name.startswith("engine_")]
    assert pool, "the engine's pool threads did not start"
    assert all(os.sched_getaffinity(t.native_id) == ALLOWED for t in pool)


def test_engine_cpu_option(capsys):
    assert parse_engine_cpu("none") is None
    assert parse_engine_cpu("auto") == max(ALLOWED)
    assert parse_engine_cpu(str(min(ALLOWED))) == min(ALLOWED)
    with pytest.raises(ValueError, match="'auto', 'none' or a CPU number"):
        parse_engine_cpu("fast")
    with pytest.raises(ValueError, match="4096; this process runs on CPUs"):
        parse_engine_cpu("4096")
    assert main(["serve", "--workers", "2", "--session-store", "redis://127.0.0.1:1/0",
                 "--engine-cpu", "1"]) == 1
    assert "--engine-cpu: several workers would share the one CPU" in capsys.readouterr().err


@pytest.fixture
def started(monkeypatch) -> Iterator[list[tuple[Any, dict]]]:
    """What ``sfmgnet serve`` hands uvicorn (which is not run), the environment restored after
    (``--workers`` writes the settings into it for its workers)."""
    import uvicorn

    calls: list[tuple[Any, dict]] = []
    monkeypatch.setattr(uvicorn, "run", lambda app, **options: calls.append((app, options)))
    saved = dict(os.environ)
    for name in ENV_NAMES:
        os.environ.pop(name, None)
    yield calls
    os.environ.clear()
    os.environ.update(saved)


def test_the_environment_is_read_a_flag_given_wins_and_workers_never_pin(started, capsys):
    os.environ["SFMGNET_ENGINE_CPU"] = str(min(ALLOWED))
    assert main(["serve"]) == 0  # no flag: the variable, not a flag's default
    assert started[-1][0].state.settings.engine_cpu == min(ALLOWED)
    assert main(["serve", "--engine-cpu", "none"]) == 0
    assert started[-1][0].state.settings.engine_cpu is None
    del os.environ["SFMGNET_ENGINE_CPU"]
    assert main(["serve"]) == 0  # neither: the default, auto
    assert started[-1][0].state.settings.engine_cpu == max(ALLOWED)
    assert main(["serve", "--workers", "2", "--session-store", "redis://127.0.0.1:1/0"]) == 0
    assert started[-1][0] == "service.api.app:app_from_env"
    assert os.environ["SFMGNET_ENGINE_CPU"] == "none"  # what every worker reads
    assert os.environ["SFMGNET_SESSION_STORE"] == "redis://127.0.0.1:1/0"
    os.environ["SFMGNET_ENGINE_CPU"] = "fast"
    del os.environ["SFMGNET_WORKERS"]
    assert main(["serve"]) == 1
    assert "SFMGNET_ENGINE_CPU: 'fast'; 'auto', 'none' or a CPU" in capsys.readouterr().err


@pytest.mark.parametrize("shared", [False, True])
def test_the_bulk_lane_runs_beside_the_event_loop_or_everywhere(make_client, predict_body,
                                                                shared):
    """Pinned, the latency lane keeps its CPU: the bulk lane and the worker pools, started by
    the event loop, run on the loop's CPUs; with ``bulk_on_engine_cpu`` the bulk lane runs on
    every CPU of the process (made by the pinned loop, its threads must be moved there, or they
    inherit the loop's CPUs)."""
    cpu = max(ALLOWED)
    client = make_client(engine_cpu=str(cpu), bulk_on_engine_cpu=shared)
    service = client.app.state.service
    serving = client.get("/v1/model").json()["serving"]
    assert serving["engine_cpus"] == [cpu]
    assert serving["bulk_cpus"] == (sorted(ALLOWED) if shared else None)
    scene = {"agents": predict_body["agents"]}
    scenes = [scene] * (LATENCY_LANE_AGENTS // len(scene["agents"]) + 1)  # the bulk lane's
    response = client.post("/v1/batch", json={"scenes": scenes})
    assert response.status_code == 200, response.text
    lanes = {thread.name: os.sched_getaffinity(thread.native_id)
             for thread in service._scheduler._threads}
    assert lanes.pop("engine-latency") == {cpu}
    bulk = ALLOWED if shared else ALLOWED - {cpu}
    assert lanes and all(cpus == bulk for cpus in lanes.values()), lanes
    pool_threads = list(service.workers.pool(bulk=True)._threads)
    assert pool_threads and all(os.sched_getaffinity(t.native_id) == ALLOWED - {cpu}
                                for t in pool_threads)
