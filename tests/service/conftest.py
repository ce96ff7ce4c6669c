from __future__ import annotations

import copy
import json
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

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
