"""The Dockerfile installs exactly the `serve` extra of pyproject.toml, which has no torch, and
its steps, run without Docker, give a server that answers and runs what its variables say."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import grpc
import httpx
import pytest
import redis
from grpc_health.v1 import health_pb2, health_pb2_grpc

from sfmgnet.cpus import allowed_cpus
from tests.service.conftest import free_port
from tests.service.test_redis_store import require_redis, start_redis

ALLOWED = allowed_cpus()


def test_the_image_installs_the_serving_extra_and_nothing_else():
    dockerfile = Path("Dockerfile").read_text()
    project = tomllib.loads(Path("pyproject.toml").read_text())["project"]
    installs = [line for line in dockerfile.splitlines() if "pip install" in line]
    assert len(installs) == 1, installs
    extras = re.findall(r"\.whl\)\[([a-z,]+)\]", installs[0])
    assert extras == ["serve"], installs[0]
    serve = project["optional-dependencies"]["serve"]
    names = {re.split(r"[<>=\[ ]", requirement)[0].lower() for requirement in serve}
    assert "torch" not in names and "onnxruntime" in names and "fastapi" in names
    assert not any("torch" in r for r in project["dependencies"])
    assert "USER sfmgnet" in dockerfile and "HEALTHCHECK" in dockerfile
    assert "/healthz" in dockerfile and "SFMGNET_PORT" in dockerfile.split("HEALTHCHECK")[1]
    command, _ = image_command(dockerfile)
    assert command == ["sfmgnet", "serve"], "a flag in CMD would override its variable"
    assert dockerfile.count("FROM ") >= 2  # multi-stage
    assert "COPY models/sfmgnet.onnx models/sfmgnet.json" in dockerfile
    assert "COPY models/*.vmfb" in dockerfile


def image_command(dockerfile: str) -> tuple[list[str], dict[str, str]]:
    """The image's ``CMD`` (exec form) and the variables its ``ENV`` lines set."""
    [cmd] = [line for line in dockerfile.splitlines() if line.startswith("CMD [")]
    variables: dict[str, str] = {}
    for line in dockerfile.splitlines():
        if line.startswith("ENV "):
            variables.update(pair.split("=", 1) for pair in line[4:].split())
    return json.loads(cmd[4:]), variables


def wait_ready(url: str, server: subprocess.Popen, log) -> None:
    deadline = time.monotonic() + 90
    while True:
        try:
            if httpx.get(f"{url}/readyz", timeout=2).status_code == 200:
                return
        except httpx.TransportError:
            pass
        log.seek(0)
        assert server.poll() is None and time.monotonic() < deadline, log.read().decode()
        time.sleep(0.3)


def installed_app(tmp_path: Path) -> tuple[Path, Path]:
    """What the image does, without Docker: the wheel installed with the `serve` extra alone
    into a fresh venv (no torch), and a folder holding only what the image copies to
    ``models/``. Returns (the venv's bin, the folder)."""
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps",
                    "--no-build-isolation", "--wheel-dir", str(wheels), "."], check=True)
    [wheel] = wheels.glob("sfmgnet-*.whl")
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    python = venv / "bin" / "python"
    subprocess.run([str(python), "-m", "pip", "install", "--quiet", f"{wheel}[serve]"],
                   check=True)
    missing = subprocess.run([str(python), "-c", "import torch"], capture_output=True)
    assert missing.returncode != 0, "the serve extra pulled in torch"
    app_dir = tmp_path / "app"
    (app_dir / "models").mkdir(parents=True)
    shipped = [Path("models") / name for name in ("sfmgnet.onnx", "sfmgnet.json",
                                                  "sfmgnet-fast.onnx", "sfmgnet-fast.json")]
    for path in [*shipped, *Path("models").glob("*.vmfb")]:  # what the image copies
        shutil.copy(path, app_dir / "models" / path.name)
    return venv / "bin", app_dir


@pytest.mark.slow
def test_the_images_command_serves_what_its_variables_say(tmp_path, predict_body,
                                                          snapshot_body):
    """The image's own command, from the wheel installed as the image installs it, configured
    by variables alone: the store, the gRPC port, the keys file, the model and the engine CPU
    each take effect."""
    require_redis()
    bin_dir, app_dir = installed_app(tmp_path)
    command, variables = image_command(Path("Dockerfile").read_text())
    assert command[0] == "sfmgnet" and variables["SFMGNET_PORT"] == "8000"
    redis_port, port, grpc_port = free_port(), free_port(), free_port()
    redis_process = start_redis(redis_port)
    keys = tmp_path / "keys.txt"
    keys.write_text("image-key\n")
    engine_cpu = min(ALLOWED) if ALLOWED is not None and len(ALLOWED) > 1 else None
    env = {k: v for k, v in os.environ.items() if not k.startswith("SFMGNET_")}
    env.update(variables, SFMGNET_HOST="127.0.0.1", SFMGNET_PORT=str(port),
               SFMGNET_SESSION_STORE=f"redis://127.0.0.1:{redis_port}/0",
               SFMGNET_GRPC_PORT=str(grpc_port), SFMGNET_API_KEYS_FILE=str(keys),
               SFMGNET_MODEL="models/sfmgnet-fast.onnx",
               SFMGNET_ENGINE_CPU="none" if engine_cpu is None else str(engine_cpu),
               PATH=f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    log = tempfile.TemporaryFile()  # noqa: SIM115 - lives as long as the server
    server = subprocess.Popen(command, cwd=app_dir, env=env, stdout=log,
                              stderr=subprocess.STDOUT)
    url, key = f"http://127.0.0.1:{port}", {"Authorization": "Bearer image-key"}
    try:
        wait_ready(url, server, log)
        assert httpx.post(f"{url}/v1/predict", json=predict_body, timeout=30).status_code == 401
        assert httpx.post(f"{url}/v1/predict", json=predict_body, headers=key,
                          timeout=30).status_code == 200
        card = httpx.get(f"{url}/v1/model", headers=key, timeout=10).json()
        assert card["loaded"]["path"] == "models/sfmgnet-fast.onnx"
        assert card["evaluate_every"] == 4  # the fast graph's card
        assert card["serving"]["engine_cpus"] == (None if engine_cpu is None else [engine_cpu])
        assert card["loaded"]["compiled"] == [8, 16, 24, 32]  # the serve extra's IREE runtime
        assert httpx.post(f"{url}/v1/sessions/image/snapshots", json=snapshot_body,
                          headers=key, timeout=30).status_code == 200
        stored = redis.Redis(port=redis_port).keys("sfmgnet:session:*")
        assert len(stored) == 1, stored
        with grpc.insecure_channel(f"127.0.0.1:{grpc_port}") as channel:
            health = health_pb2_grpc.HealthStub(channel).Check(
                health_pb2.HealthCheckRequest(service=""), timeout=10)
        assert health.status == health_pb2.HealthCheckResponse.SERVING
        assert httpx.get(f"{url}/docs", timeout=10).status_code == 200
        schema = httpx.get(f"{url}/openapi.json", timeout=10).json()
        assert "examples" in str(schema["paths"]["/v1/predict"])  # the packaged examples
        for page in ("/viewer", "/viewer/viewer.js"):  # the packaged viewer
            assert httpx.get(f"{url}{page}", timeout=10).status_code == 200, page
    finally:
        server.terminate()
        server.wait(timeout=30)
        redis_process.kill()
        redis_process.wait()
