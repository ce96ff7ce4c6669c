"""The Dockerfile installs exactly the `serve` extra of pyproject.toml, which has no torch, and
its steps, run without Docker, give a server that answers."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import httpx
import pytest

from tests.service.conftest import free_port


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
    assert "/healthz" in dockerfile
    assert dockerfile.count("FROM ") >= 2  # multi-stage
    assert "COPY models/sfmgnet.onnx models/sfmgnet.json" in dockerfile
    assert "COPY models/*.vmfb" in dockerfile


@pytest.mark.slow
def test_the_images_steps_give_a_server_that_answers(tmp_path, predict_body):
    """What the image does, without Docker: build the wheel, install it with the `serve` extra
    alone into a fresh venv (no torch), and serve from a folder holding only ``models/``."""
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
    port = free_port()
    log = tempfile.TemporaryFile()  # noqa: SIM115 - lives as long as the server
    env = {k: v for k, v in os.environ.items() if not k.startswith("SFMGNET_")}
    server = subprocess.Popen([str(venv / "bin" / "sfmgnet"), "serve", "--port", str(port),
                               "--model", "models/sfmgnet.onnx"], cwd=app_dir, env=env,
                              stdout=log, stderr=subprocess.STDOUT)
    try:
        url = f"http://127.0.0.1:{port}"
        deadline = time.monotonic() + 90
        while True:
            try:
                if httpx.get(f"{url}/readyz", timeout=2).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            log.seek(0)
            assert server.poll() is None and time.monotonic() < deadline, log.read().decode()
            time.sleep(0.3)
        assert httpx.post(f"{url}/v1/predict", json=predict_body, timeout=30).status_code == 200
        assert httpx.get(f"{url}/docs", timeout=10).status_code == 200
        # The serve extra's IREE runtime loads the compiled buckets: the latency path is on.
        loaded = httpx.get(f"{url}/v1/model", timeout=10).json()["loaded"]
        assert loaded["compiled"] == [8, 16, 24, 32], loaded["compiled"]
        schema = httpx.get(f"{url}/openapi.json", timeout=10).json()
        assert "examples" in str(schema["paths"]["/v1/predict"])  # the packaged examples
        for page in ("/viewer", "/viewer/viewer.js"):  # the packaged viewer
            assert httpx.get(f"{url}{page}", timeout=10).status_code == 200, page
    finally:
        server.terminate()
        server.wait(timeout=30)
