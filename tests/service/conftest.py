from __future__ import annotations

import copy
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO

import pytest
from fastapi.testclient import TestClient

from clients.http_client import SFMGNetClient
from service.api.app import create_app
from service.core.settings import Settings
from sfmgnet.engine import Engine

EXAMPLES = Path("service/examples")
SHIPPED = Path("models/sfmgnet.onnx")


@pytest.fixture(scope="session")
def engine() -> Engine:
    return Engine(SHIPPED)


@pytest.fixture
def make_client(engine: Engine) -> Iterator:
    clients = []

    def make(**settings: object) -> TestClient:
        settings.setdefault("engine_cpu", "none")  # tests share the process: none pins it
        app = create_app(Settings(model=SHIPPED, **settings), engine=engine)
        client = TestClient(app, raise_server_exceptions=False)
        client.__enter__()
        clients.append(client)
        return client

    yield make
    for client in clients:
        client.__exit__(None, None, None)


@pytest.fixture
def client(make_client) -> TestClient:
    return make_client()


@pytest.fixture
def predict_body() -> dict:
    return json.loads((EXAMPLES / "eth_predict.json").read_text())


@pytest.fixture
def snapshot_body() -> dict:
    return json.loads((EXAMPLES / "eth_snapshot.json").read_text())


def moved(snapshot: dict, dt: float = 0.4, dx: float = 0.5) -> dict:
    """The same agents ``dt`` later, ``dx`` further along x."""
    later = copy.deepcopy(snapshot)
    later["timestamp"] = snapshot["timestamp"] + dt
    for agent in later["agents"]:
        agent["position"] = [agent["position"][0] + dx, agent["position"][1]]
    return later


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class RunningServer:
    """An ``sfmgnet serve`` process on a free loopback port, its log in a file (a pipe nobody
    reads fills up and blocks the server's logging)."""

    process: subprocess.Popen
    url: str
    log: IO[bytes]

    def output(self) -> str:
        self.log.seek(0)
        return self.log.read().decode()


def start_server(*serve_args: str, env: dict[str, str] | None = None) -> RunningServer:
    """Start ``sfmgnet serve`` with ``serve_args`` and wait until it is ready (90 s at most)."""
    port = free_port()
    log = tempfile.TemporaryFile()  # noqa: SIM115 - lives as long as the server
    process = subprocess.Popen(
        [sys.executable, "-m", "sfmgnet.cli", "serve", "--host", "127.0.0.1", "--port",
         str(port), *serve_args], env={**os.environ, **(env or {})}, stdout=log,
        stderr=subprocess.STDOUT)
    running = RunningServer(process, f"http://127.0.0.1:{port}", log)
    probe = SFMGNetClient(running.url, retries=0, timeout_s=2.0)
    deadline = time.monotonic() + 90
    while not probe.ready():
        if process.poll() is not None or time.monotonic() > deadline:
            process.kill()
            raise RuntimeError(f"server did not start: {running.output()}")
        time.sleep(0.3)
    probe.close()
    return running


@pytest.fixture(scope="session")
def server() -> Iterator[str]:
    running = start_server()
    yield running.url
    running.process.terminate()
    # SIGTERM: uvicorn finishes in-flight requests, runs the shutdown, then re-raises the
    # signal so the exit status says how it ended.
    assert running.process.wait(timeout=30) in (0, -15)
    output = running.output()
    assert "Application shutdown complete" in output
    # No request may have reached the last-resort 500 handler during the whole session.
    assert "unhandled error" not in output, output[output.find("unhandled error"):][:3000]


#: CI (.ci/run) installs Debian's chromium and chromium-driver and sets
#: SFMGNET_REQUIRE_BROWSER=1, so there a missing browser fails a browser test instead of
#: skipping it.
REQUIRED = os.environ.get("SFMGNET_REQUIRE_BROWSER") == "1"
CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")


@pytest.fixture
def browser():
    missing = [name for name, path in (("chromium", CHROMIUM), ("chromedriver", DRIVER))
               if path is None]
    if missing:
        what = " and ".join(missing)
        if REQUIRED:
            pytest.fail(f"{what} not installed (.ci/run installs Debian's chromium and "
                        "chromium-driver)")
        pytest.skip(f"no {what} here; CI runs this test (SFMGNET_REQUIRE_BROWSER=1)")
    from selenium import webdriver

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for argument in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                     # No name resolves and every other request goes to a dead proxy: the
                     # page can only use what the local server serves.
                     "--host-resolver-rules=MAP * ~NOTFOUND , EXCLUDE 127.0.0.1",
                     "--proxy-server=http://127.0.0.1:9", "--proxy-bypass-list=127.0.0.1"):
        options.add_argument(argument)
    driver = webdriver.Chrome(options=options, service=webdriver.ChromeService(DRIVER))
    yield driver
    driver.quit()
