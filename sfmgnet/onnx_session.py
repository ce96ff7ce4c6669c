"""ONNX Runtime sessions whose graph optimisation is done once per machine, not per start.

Optimising the shipped rollout graph (ORT_ENABLE_ALL) takes ~4.5 s of a 2-core machine's
~6 s session start, in every process that loads it: the service, each `sfmgnet evaluate`, each
Ray actor. ONNX Runtime can write the graph it optimised; loading that file with optimisation
off gives the same kernels in ~1.2 s (docs/benchmarks.md). The file may hold hardware-specific
nodes (NCHWc layouts), so it is keyed by the graph's sha256, ONNX Runtime's version and this
CPU's model and flags, and kept under ``SFMGNET_CACHE_DIR`` (default ``~/.cache/sfmgnet``).
Where the cache cannot be written, the session is optimised in memory as before.
"""

from __future__ import annotations

import hashlib
import logging
import os
import tempfile
from pathlib import Path

import onnxruntime as ort

logger = logging.getLogger(__name__)

#: Environment variable naming the cache folder of optimised graphs.
CACHE_DIR_ENV = "SFMGNET_CACHE_DIR"


def cache_dir() -> Path:
    """Where optimised graphs are kept: ``$SFMGNET_CACHE_DIR``, else ``~/.cache/sfmgnet``."""
    named = os.environ.get(CACHE_DIR_ENV)
    return Path(named) if named else Path.home() / ".cache" / "sfmgnet"


def cpu_fingerprint(cpuinfo: Path = Path("/proc/cpuinfo")) -> str:
    """A short digest of this CPU's model name and feature flags ("unknown" where unreadable)."""
    try:
        lines = cpuinfo.read_text(errors="replace").splitlines()
    except OSError:
        return "unknown"
    wanted = sorted({line.split(":", 1)[1].strip() for line in lines
                     if line.startswith(("model name", "flags", "Features", "CPU part"))})
    return hashlib.sha256("\n".join(wanted).encode()).hexdigest()[:16] if wanted else "unknown"


def optimized_graph_path(model_sha256: str) -> Path:
    """The cache file of the optimised graph of the model with sha256 ``model_sha256``."""
    return cache_dir() / (f"{model_sha256[:16]}-ort{ort.__version__}-cpu{cpu_fingerprint()}"
                          ".optimized.onnx")


def optimized_session(model_path: Path, model_sha256: str, options: ort.SessionOptions
                      ) -> ort.InferenceSession:
    """A CPU session of ``model_path`` at ORT_ENABLE_ALL, from the cached optimised graph when
    there is one (written on the first start, atomically: concurrent starts race harmlessly).

    ``options`` carries the threads and the like; its optimisation level and output path are
    set here.
    """
    providers = ["CPUExecutionProvider"]
    cached = optimized_graph_path(model_sha256)
    if cached.is_file():
        options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL
        try:
            return ort.InferenceSession(str(cached), options, providers=providers)
        except Exception as error:  # ORT raises its own pybind11 types: a damaged file is rebuilt
            logger.warning("optimised graph %s unusable (%s): optimising %s again", cached,
                           error, model_path)
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    try:
        cached.parent.mkdir(parents=True, exist_ok=True)
        handle, partial = tempfile.mkstemp(dir=cached.parent, suffix=".partial")
        os.close(handle)
    except OSError as error:
        logger.info("no cache for the optimised graph (%s): optimising in memory", error)
        return ort.InferenceSession(str(model_path), options, providers=providers)
    options.optimized_model_filepath = partial
    # ORT warns that a graph optimised past "extended" may hold this CPU's own layouts: the
    # cache key has the CPU in it, so the warning says nothing new (errors still show).
    severity, options.log_severity_level = options.log_severity_level, 3
    try:
        session = ort.InferenceSession(str(model_path), options, providers=providers)
        os.replace(partial, cached)
    finally:
        options.log_severity_level = severity
        Path(partial).unlink(missing_ok=True)
    return session
