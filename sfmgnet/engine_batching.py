"""How the engine groups many scenes into padded calls (numpy and stdlib only): which scenes
share a call, and graph-format inputs cut into chunks of scenes."""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence

import numpy as np

#: A batch smaller than this many agents per thread is not split (a few ms of work).
MIN_CHUNK_AGENTS = 64


def input_chunks(inputs: dict[str, np.ndarray], scenes_per_chunk: int
                 ) -> Iterator[dict[str, np.ndarray]]:
    """Graph-format inputs of many scenes, ``scenes_per_chunk`` scenes at a time (the module
    mask, which has no scene axis, shared by every chunk)."""
    n_scenes = len(inputs["window"])
    for start in range(0, n_scenes, scenes_per_chunk):
        yield {k: (v if k == "module_mask" else v[start:start + scenes_per_chunk])
               for k, v in inputs.items()}


def chunk_scenes(n_agents: Sequence[int], parallel_calls: int, max_batch_agents: int
                 ) -> list[list[int]]:
    """The scenes (by index, with ``n_agents`` each) grouped into padded engine calls.

    Scenes go in order of size, so that a call pads little, in as many calls as use
    ``parallel_calls`` threads in full rounds (none for less than ``MIN_CHUNK_AGENTS`` agents
    a thread), each call with an equal share of the agents: 25 scenes of 20 agents on two
    threads are 13 + 12, where filling calls up to half the agents gave 12 + 12 + 1 and the
    last scene paid a call's fixed cost alone. No call pads to more than ``max_batch_agents``
    agents, unless a single scene is larger.
    """
    order = sorted(range(len(n_agents)), key=n_agents.__getitem__)
    total = sum(n_agents)
    threads = max(1, min(parallel_calls, math.ceil(total / MIN_CHUNK_AGENTS)))
    n_calls = threads * max(1, math.ceil(total / (threads * max_batch_agents)))
    chunks: list[list[int]] = [[]]
    done = 0
    for i in order:
        # Sorted by size, so the scene joining a call is its largest: it sets the padding.
        if chunks[-1] and (len(chunks[-1]) + 1) * n_agents[i] > max_batch_agents:
            chunks.append([])
        chunks[-1].append(i)
        done += n_agents[i]
        if done * n_calls >= len(chunks) * total:  # this call has its share
            chunks.append([])
    return [chunk for chunk in chunks if chunk]
