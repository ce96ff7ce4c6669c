"""A client generated from the committed ``openapi.yaml`` by a standard generator
(openapi-python-client) parses what the running server answers: a prediction (200) and a
problem (409, application/problem+json) into their documented models."""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
from pathlib import Path

import pytest


def generated_client(out: Path):
    generator = Path(sys.executable).parent / "openapi-python-client"
    if not generator.exists():
        pytest.fail("openapi-python-client is not installed (the dev extra has it)")
    # Its ruff post-hook needs ruff on PATH: the venv's.
    env = {**os.environ, "PATH": f"{generator.parent}{os.pathsep}{os.environ['PATH']}"}
    subprocess.run([str(generator), "generate", "--path", "openapi.yaml", "--meta", "none",
                    "--output-path", str(out / "sfmgnet_generated")], check=True, env=env,
                   capture_output=True)
    sys.path.insert(0, str(out))
    try:
        return importlib.import_module("sfmgnet_generated")
    finally:
        sys.path.remove(str(out))


def test_a_generated_client_reads_a_prediction_and_a_problem(tmp_path, server, snapshot_body):
    package = generated_client(tmp_path)
    snapshots = importlib.import_module(
        "sfmgnet_generated.api.sessions.post_snapshot")
    models = importlib.import_module("sfmgnet_generated.models")
    client = package.Client(base_url=server, raise_on_unexpected_status=True)
    body = models.SnapshotRequest.from_dict(snapshot_body)

    first = snapshots.sync_detailed("generated-client", client=client, body=body)
    assert first.status_code == 200
    assert isinstance(first.parsed, models.PredictionResponse)
    assert first.parsed.session_id == "generated-client"
    assert len(first.parsed.agents) == len(snapshot_body["agents"])

    stale = snapshots.sync_detailed("generated-client", client=client, body=body)
    assert stale.status_code == 409
    assert stale.headers["content-type"] == "application/problem+json"
    assert isinstance(stale.parsed, models.ProblemDetails)
    assert stale.parsed.title == "Stale snapshot"
    assert stale.parsed.errors[0].field == "timestamp"
