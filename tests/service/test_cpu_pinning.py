"""CPU pinning of the serving process: the engine's worker thread on one CPU, the event loop on
the others, the engine's own pool threads on every CPU whoever first hands them work."""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from service.api.app import pin_event_loop
from service.core.engine_scheduler import EngineBatcher
from sfmgnet.cli import CommandError, main
from sfmgnet.cli.serve import engine_cpu_of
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
    def predict(self, scenes, module_mask):
        return [os.sched_getaffinity(0)] * len(scenes)


def test_the_batcher_worker_runs_on_its_cpus():
    import asyncio

    cpu = min(ALLOWED)
    batcher = EngineBatcher(Echo(), cpus=frozenset({cpu}))
    try:
        assert asyncio.run(batcher.predict(["scene"], (1.0,) * 4)) == [{cpu}]
    finally:
        batcher.close()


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
    assert engine_cpu_of("none") is None
    assert engine_cpu_of("auto") == max(ALLOWED)
    assert engine_cpu_of(str(min(ALLOWED))) == min(ALLOWED)
    with pytest.raises(CommandError, match="'auto', 'none' or a CPU number"):
        engine_cpu_of("fast")
    with pytest.raises(CommandError, match="--engine-cpu: 4096; this process runs on CPUs"):
        engine_cpu_of("4096")
    assert main(["serve", "--workers", "2", "--session-store", "redis://127.0.0.1:1/0",
                 "--engine-cpu", "1"]) == 1
    assert "several workers would share the one CPU" in capsys.readouterr().err


def test_the_flag_wins_over_the_environment_and_workers_never_pin(monkeypatch):
    import uvicorn

    from service.core.settings import Settings

    started: list[tuple[Any, dict]] = []
    monkeypatch.setattr(uvicorn, "run", lambda app, **options: started.append((app, options)))
    # `serve --workers` writes these for its workers: set to their defaults, so that the
    # test's end restores them.
    for name, default in (("SFMGNET_MODEL", "models/sfmgnet.onnx"),
                          ("SFMGNET_SESSION_STORE", "memory"), ("SFMGNET_API_KEYS", "")):
        monkeypatch.setenv(name, os.environ.get(name, default))
    monkeypatch.setenv("SFMGNET_ENGINE_CPU", str(min(ALLOWED)))
    assert Settings().engine_cpu == min(ALLOWED)
    assert main(["serve", "--engine-cpu", "none"]) == 0
    assert started[-1][0].state.settings.engine_cpu is None
    assert main(["serve"]) == 0  # auto
    assert started[-1][0].state.settings.engine_cpu == max(ALLOWED)
    assert main(["serve", "--workers", "2", "--session-store", "redis://127.0.0.1:1/0"]) == 0
    assert started[-1][0] == "service.api.app:app_from_env"
    assert os.environ["SFMGNET_ENGINE_CPU"] == "none"  # what every worker reads
    monkeypatch.setenv("SFMGNET_ENGINE_CPU", "fast")
    with pytest.raises(ValueError, match="engine_cpu: 'fast'; 'auto', 'none' or a CPU"):
        Settings()
