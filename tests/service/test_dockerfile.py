"""The Dockerfile installs exactly the `serve` extra of pyproject.toml, which has no torch."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path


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
