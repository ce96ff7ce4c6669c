"""The compiled latency path of the engine: the exported graph's fixed-shape buckets
(model_export/compile.py) run by IREE's runtime, for one scene at a time.

A scene that fits a bucket (S = 1, at most its agents, segments and circles) is padded with
the masks the contract already has and runs compiled; anything else runs in ONNX Runtime, and
so does everything on a machine where the artifacts cannot load (no ``iree-base-runtime``,
another CPU than x86-64, a changed file). numpy only besides ``iree.runtime``; never torch.
"""

from __future__ import annotations

import logging
import platform
import queue
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sfmgnet.engine_contract import INPUT_NAMES, INPUTS, OUTPUTS
from sfmgnet.hashing import file_sha256

logger = logging.getLogger(__name__)
#: Machines the shipped artifacts (generic x86-64) run on.
X86_64 = ("x86_64", "amd64")
#: Fill of each input where a scene is padded up to its bucket (the padding is masked out).
_PAD = {"window": 0.0, "agent_mask": False, "goal": 0.0, "group_id": -1, "segments": 0.0,
        "segment_mask": False, "circles": 0.0, "circle_mask": False, "plan": 0.0,
        "plan_mask": False}
#: The axis letter each padded input is padded along (its second, in the contract).
_PADDED_AXIS = {name: INPUTS[name][0].split(", ")[1] for name in _PAD}
#: Per output, whether it has an agent axis to cut the padding off (else one value a scene).
_AGENT_AXIS = tuple(shape.startswith("S, A") for shape, _, _ in OUTPUTS.values())


@dataclass(frozen=True)
class Bucket:
    """One compiled shape: up to ``agents`` agents, ``segments`` and ``circles``, loaded into
    as many IREE contexts as the engine runs calls at once."""

    agents: int
    segments: int
    circles: int
    #: The module's entry point in each context, called with the graph's inputs in order.
    functions: tuple[Any, ...]
    #: The contexts free now: a call takes one and gives it back. IREE does not promise
    #: concurrent calls into one context, and with one context per parallel call the
    #: engine's calls never wait for each other (one lock per bucket serialised them).
    free: queue.SimpleQueue = field(default_factory=queue.SimpleQueue, compare=False)

    def __post_init__(self) -> None:
        for function in self.functions:
            self.free.put(function)

    def fits(self, agents: int, segments: int, circles: int) -> bool:
        return agents <= self.agents and segments <= self.segments and circles <= self.circles


def _padded(value: np.ndarray, axis: int, size: int, fill: float | int | bool) -> np.ndarray:
    """``value`` grown to ``size`` along ``axis`` with ``fill``: a filled array and one slice
    assignment (``np.pad`` took 35 µs an input, a tenth of a compiled 20-agent call's
    overhead)."""
    if value.shape[axis] == size:
        return value
    shape = list(value.shape)
    shape[axis] = size
    grown = np.full(shape, fill, dtype=value.dtype)
    grown[(slice(None),) * axis + (slice(0, value.shape[axis]),)] = value
    return grown


class CompiledRollout:
    """The buckets a model card lists, loaded; ``reason`` says why there are none."""

    def __init__(self, buckets: list[Bucket], reason: str = "") -> None:
        self.buckets = sorted(buckets, key=lambda b: b.agents)
        self.reason = reason

    @property
    def available(self) -> bool:
        return bool(self.buckets)

    @classmethod
    def load(cls, compiled: Mapping[str, Any] | None, folder: Path, copies: int = 1
             ) -> CompiledRollout:
        """The compiled buckets a card lists (its ``compiled``, files in ``folder``), each in
        ``copies`` contexts (the engine's parallel calls), or none with the reason."""
        if not compiled or not compiled.get("buckets"):
            return cls([], "the model card lists no compiled buckets")
        machine = platform.machine().lower()
        if machine not in X86_64:
            return cls([], f"the compiled buckets are x86-64; this machine is {machine}")
        try:
            import iree.runtime as iree_runtime
        except ImportError:
            return cls([], "iree-base-runtime is not installed")
        buckets = []
        for entry in compiled["buckets"]:
            path = folder / entry["file"]
            try:
                if file_sha256(path) != entry["sha256"]:
                    return cls([], f"{path.name}: sha256 differs from the card's")
                code = path.read_bytes()
                functions = []
                for _ in range(max(1, copies)):
                    context = iree_runtime.SystemContext(
                        config=iree_runtime.Config(compiled.get("driver", "local-sync")))
                    context.add_vm_module(iree_runtime.VmModule.copy_buffer(
                        context.instance, code))
                    functions.append(context.modules.module["main_graph"])
            except (OSError, RuntimeError, KeyError, ValueError) as error:
                return cls([], f"{path.name} does not load here: {error}")
            buckets.append(Bucket(int(entry["agents"]), int(entry["segments"]),
                                  int(entry["circles"]), tuple(functions)))
        return cls(buckets)

    def holds(self, agents: int, segments: int, circles: int) -> bool:
        """Whether a scene of this size runs compiled (some bucket fits it)."""
        return any(b.fits(agents, segments, circles) for b in self.buckets)

    def bucket_for(self, batch: Mapping[str, np.ndarray]) -> Bucket | None:
        """The smallest bucket that holds ``batch`` (one scene), or None."""
        if batch["window"].shape[0] != 1:
            return None
        shape = (batch["window"].shape[1], batch["segments"].shape[1],
                 batch["circles"].shape[1])
        return next((b for b in self.buckets if b.fits(*shape)), None)

    def run(self, bucket: Bucket, batch: Mapping[str, np.ndarray]) -> tuple[np.ndarray, ...]:
        """The graph's outputs (``OUTPUT_NAMES`` order) for the one scene of ``batch``, run in
        ``bucket``."""
        n_agents = batch["window"].shape[1]
        sizes = {"A": bucket.agents, "M": bucket.segments, "C": bucket.circles}
        # Each input is padded along its second axis, the contract's A, M or C.
        arguments = [batch[name] if name not in _PAD else
                     _padded(batch[name], 1, sizes[_PADDED_AXIS[name]], _PAD[name])
                     for name in INPUT_NAMES]
        function = bucket.free.get()
        try:
            outputs = function(*arguments)
        finally:
            bucket.free.put(function)
        return tuple(np.asarray(output)[:, :n_agents] if per_agent else np.asarray(output)
                     for output, per_agent in zip(outputs, _AGENT_AXIS, strict=True))
