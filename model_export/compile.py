"""The exported graph compiled ahead of time (IREE, ``llvm-cpu``) into fixed-shape buckets: the
latency path of one scene, past ONNX Runtime's cost per node.

The ONNX file stays the one source of every formula: each bucket is that very graph with its
input shapes fixed (S = 1, A agents, M segments, C circles), imported and compiled by IREE, so
there is no second copy of any formula. Settings (issue 17's feasibility run, reproduced here):

- double precision kept (``--iree-input-demote-f64-to-f32=false``: the default demotion
  crashed at the first call, and the parity is the graph's);
- the system linker (``--iree-llvmcpu-link-embedded=false``: the embedded one lacks ``cos``,
  ``sin`` and ``tanh``);
- no compile-time evaluation of constant subgraphs (``--iree-opt-const-eval=false``): IREE
  runs them in a JIT of its own that links the embedded way, without ``tanh``, and the model
  of issue 24 has ``tanh`` of learned constants (the first export of it failed there); they
  are evaluated at run time instead, a handful of scalars per call;
- a portable target, generic x86-64 (``--iree-llvmcpu-target-cpu=generic``): the artifacts
  load on any x86-64 CPU; elsewhere (an ARM robot) the engine falls back to ONNX Runtime.

Needs the ``export`` extra (``iree-base-compiler``); serving needs only ``iree-base-runtime``.
"""

from __future__ import annotations

import importlib.metadata
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import onnx
from onnx.tools import update_model_dims

from sfmgnet.engine_contract import INPUTS, OUTPUTS, fixed_shape
from sfmgnet.hashing import file_sha256

#: Agent counts of the buckets (a scene runs in the smallest that holds it; chosen by
#: measurement, docs/benchmarks.md).
BUCKET_AGENTS: tuple[int, ...] = (8, 16, 24, 32)
#: Obstacles every bucket is padded to; a scene with more runs in ONNX Runtime.
BUCKET_SEGMENTS = 16
BUCKET_CIRCLES = 8
#: What the artifacts are compiled for, as the card records it.
TARGET = {"backend": "llvm-cpu", "arch": "x86_64", "cpu": "generic"}
COMPILE_FLAGS = ("--iree-hal-target-backends=llvm-cpu", "--iree-llvmcpu-target-cpu=generic",
                 "--iree-input-demote-f64-to-f32=false", "--iree-llvmcpu-link-embedded=false",
                 "--iree-opt-const-eval=false")


def _tool(name: str) -> str:
    """An IREE command-line tool of this interpreter's environment."""
    beside = Path(sys.executable).parent / name
    found = str(beside) if beside.exists() else shutil.which(name)
    if found is None:
        raise FileNotFoundError(f"{name}: not installed (the 'export' extra has "
                                "iree-base-compiler)")
    return found


def fixed_shape_graph(onnx_path: Path, out: Path, agents: int, segments: int, circles: int,
                      window_steps: int) -> Path:
    """The graph at ``onnx_path`` with every input and output shape fixed (S = 1)."""
    model = onnx.load(str(onnx_path))
    sizes = {"S": 1, "A": agents, "n": window_steps, "M": segments, "C": circles}
    inputs = {name: fixed_shape(spec[0], sizes) for name, spec in INPUTS.items()}
    outputs = {name: fixed_shape(spec[0], sizes) for name, spec in OUTPUTS.items()}
    model = update_model_dims.update_inputs_outputs_dims(model, inputs, outputs)
    onnx.save(onnx.shape_inference.infer_shapes(model), str(out))
    return out


def compile_bucket(onnx_path: Path, out: Path, agents: int, window_steps: int,
                   segments: int = BUCKET_SEGMENTS, circles: int = BUCKET_CIRCLES
                   ) -> dict[str, Any]:
    """Compile one bucket of the graph at ``onnx_path`` to ``out`` (a ``.vmfb``); returns its
    card entry.

    Raises:
        RuntimeError: IREE refused the graph (its message attached).
    """
    with tempfile.TemporaryDirectory() as work:
        fixed = fixed_shape_graph(onnx_path, Path(work) / "fixed.onnx", agents, segments,
                                  circles, window_steps)
        mlir = Path(work) / "fixed.mlir"
        for command in ([_tool("iree-import-onnx"), str(fixed), "-o", str(mlir)],
                        [_tool("iree-compile"), str(mlir), *COMPILE_FLAGS, "-o", str(out)]):
            done = subprocess.run(command, capture_output=True, text=True)
            if done.returncode != 0:
                raise RuntimeError(f"{Path(command[0]).name} failed on {onnx_path.name} "
                                   f"(A = {agents}): {done.stderr[-2000:]}")
    return {"agents": agents, "segments": segments, "circles": circles, "file": out.name,
            "sha256": file_sha256(out)}


def compile_buckets(onnx_path: Path, window_steps: int,
                    agents: Sequence[int] = BUCKET_AGENTS) -> dict[str, Any]:
    """Every bucket of the graph, beside it (``<name>.a<A>.vmfb``); returns the card's
    ``compiled`` entry."""
    buckets = [compile_bucket(onnx_path, onnx_path.with_suffix(f".a{a}.vmfb"), a, window_steps)
               for a in sorted(agents)]
    return {"target": TARGET, "driver": "local-sync",
            "compiler": f"iree-base-compiler {importlib.metadata.version('iree-base-compiler')}",
            "buckets": buckets}
