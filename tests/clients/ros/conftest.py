"""A real service for the bag replays (``sfmgnet serve`` on free loopback ports, HTTP and
gRPC), and bags written by rosbags."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import pytest

from tests.service.conftest import free_port, start_server


@dataclass(frozen=True)
class BagServer:
    url: str
    grpc_target: str


@pytest.fixture(scope="session")
def bag_server() -> Iterator[BagServer]:
    grpc_port = free_port()
    running = start_server("--grpc-port", str(grpc_port))
    yield BagServer(running.url, f"127.0.0.1:{grpc_port}")
    running.process.terminate()
    running.process.wait(timeout=30)
    output = running.output()
    # No replay may have reached the service's last-resort 500 handler.
    assert "unhandled error" not in output, output[output.find("unhandled error"):][:3000]
