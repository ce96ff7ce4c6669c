"""Shared fixtures: the real data root (``SFMGNET_DATA``, else ../shared/datasets/opentraj)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
DEFAULT_DATA_ROOT = REPO.parent / "shared" / "datasets" / "opentraj"


@pytest.fixture(scope="session")
def data_root() -> Path:
    root = Path(os.environ.get("SFMGNET_DATA", DEFAULT_DATA_ROOT))
    if not (root / "ETH" / "seq_eth" / "obsmat.txt").is_file():
        pytest.fail(f"real data not found under {root}: set SFMGNET_DATA to the OpenTraj root")
    return root
