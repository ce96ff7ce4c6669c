from __future__ import annotations

import copy
import json
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from clients.http_client import SFMGNetClient
from service.app import create_app
from service.settings import Settings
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
        app = create_app(Settings(model_path=SHIPPED, **settings), engine=engine)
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


@pytest.fixture(scope="session")
def server() -> Iterator[str]:
    port = free_port()
    # The log goes to a file: a pipe nobody reads fills up and blocks the server's logging.
    log = tempfile.TemporaryFile()  # noqa: SIM115 - lives as long as the server
    process = subprocess.Popen(
        [sys.executable, "-m", "sfmgnet.cli", "serve", "--host", "127.0.0.1", "--port",
         str(port), "--model", "models/sfmgnet.onnx"], stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    probe = SFMGNetClient(url, retries=0, timeout_s=2.0)
    deadline = time.monotonic() + 90
    while not probe.ready():
        if process.poll() is not None or time.monotonic() > deadline:
            process.kill()
            log.seek(0)
            raise RuntimeError(f"server did not start: {log.read().decode()}")
        time.sleep(0.3)
    probe.close()
    yield url
    process.terminate()
    # SIGTERM: uvicorn finishes in-flight requests, runs the shutdown, then re-raises the
    # signal so the exit status says how it ended.
    assert process.wait(timeout=30) in (0, -15)
    log.seek(0)
    output = log.read().decode()
    assert "Application shutdown complete" in output
    # No request may have reached the last-resort 500 handler during the whole session.
    assert "unhandled error" not in output, output[output.find("unhandled error"):][:3000]
