"""Schemathesis against the running server, as a user would run it: ``st run`` with every
check and every phase (examples, coverage, fuzzing, stateful), bounded examples per
operation; it must find nothing (no 5xx, every status, content type and header as the schema
documents them, 405 for undeclared methods). The one setting, and why, is in
tests/service/schemathesis.toml."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES_PER_OPERATION = os.environ.get("SFMGNET_FUZZ_EXAMPLES", "25")
SEED = os.environ.get("SFMGNET_FUZZ_SEED", "0")
CONFIG = Path(__file__).with_name("schemathesis.toml")


@pytest.mark.slow
def test_schemathesis_finds_nothing_with_every_check_and_phase(server):
    st = Path(sys.executable).parent / "st"
    run = subprocess.run(
        [str(st), "--config-file", str(CONFIG), "run", f"{server}/openapi.json",
         "--checks", "all", "--phases", "examples,coverage,fuzzing,stateful",
         "--max-examples", EXAMPLES_PER_OPERATION, "--seed", SEED, "--no-color",
         # The session's event stream never ends (server-sent events): schemathesis would
         # wait on it forever. tests/service/test_viewer.py tests it, auth and owners included.
         "--exclude-path-regex", "/events$"],
        capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout[-6000:] + run.stderr[-2000:]
    assert "Selected: 9/10" in run.stdout and "Tested: 9" in run.stdout, run.stdout[-3000:]
