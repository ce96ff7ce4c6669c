"""`sfmgnet evaluate` with cv and sfmgnet-onnx never imports torch (seconds of a 2-core
machine's start, and what a Ray actor scoring with the ONNX engine must not need)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

PROBE = """
import sys
from pathlib import Path
from sfmgnet.cli import main
main(["evaluate", "--data-root", sys.argv[1], "--scenes", "zara01",
      "--predictors", "cv,cv3,cv-spread,sfmgnet-onnx"])
assert "torch" not in sys.modules, "torch was imported"
print("TORCH-FREE")
"""


def test_evaluate_with_cv_and_the_onnx_graph_never_imports_torch(data_root: Path):
    done = subprocess.run([sys.executable, "-c", PROBE, str(data_root)], capture_output=True,
                          text=True, timeout=300, cwd=Path(__file__).parents[2])
    assert done.returncode == 0, done.stderr[-2000:]
    assert "TORCH-FREE" in done.stdout
    assert "| zara01 |" in done.stdout  # it did evaluate


def test_the_torch_predictors_still_load_torch(data_root: Path):
    probe = PROBE.replace("cv,cv3,cv-spread,sfmgnet-onnx", "cv,sfmg").replace(
        'assert "torch" not in sys.modules, "torch was imported"',
        'assert "torch" in sys.modules')
    done = subprocess.run([sys.executable, "-c", probe, str(data_root)], capture_output=True,
                          text=True, timeout=300, cwd=Path(__file__).parents[2])
    assert done.returncode == 0, done.stderr[-2000:]
