"""The request examples shown in the schema and Swagger UI (package data: service/examples)."""

from __future__ import annotations

import json
from functools import cache
from importlib import resources
from typing import Any


@cache
def example(name: str) -> dict[str, Any]:
    """The example body ``service/examples/<name>``."""
    return json.loads(resources.files("service").joinpath("examples", name).read_text())
