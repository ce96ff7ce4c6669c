"""Engine speed: ONNX Runtime against torch eager on the same inputs, in one run.

- latency of one scene with A = 1, 10, 20, 50, 100 agents (median and p99 over many calls);
- throughput of 1000 scenes × 20 agents in padded batches, in agent-horizons per second;
- the graph's node count, per internal step, and a compute floor from a FLOP count.

Run: .venv/bin/python benchmarks/bench_engine.py [--model models/sfmgnet.onnx] [--json PATH]
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import platform
import statistics
import time
from pathlib import Path

import onnx
import torch

from model_export.onnx_export import RolloutGraph, example_inputs
from sfmgnet.engine import Engine
from sfmgnet.engine_contract import INPUT_NAMES
from sfmgnet.evaluate.network_predictor import load_network

INTERNAL_STEPS = 48


def timed(call, repeats: int) -> list[float]:
    call()  # warm
    samples = []
    for _ in range(repeats):
        started = time.perf_counter()
        call()
        samples.append(time.perf_counter() - started)
    return samples


def summary_ms(samples: list[float]) -> dict[str, float]:
    ordered = sorted(samples)
    p99 = ordered[min(len(ordered) - 1, round(0.99 * (len(ordered) - 1)))]
    return {"median_ms": 1e3 * statistics.median(ordered), "p99_ms": 1e3 * p99,
            "calls": len(ordered)}


def flops_per_agent_step(n_agents: int, n_obstacles: int) -> int:
    """Multiply-adds × 2 of one agent's features, modules and integration (sizes of
    ``sfmgnet.nn.modules``), geometry linear in the agents and obstacles of the scene."""
    net1 = 9 * 32 + 32 + 20 * 32 + 32 * 2 + 4 * 2
    net2 = 16 + 2 * 16 * 32 + 32 * 2
    net3 = 9 * (2 * 8 * 16 + 16 + 4)
    net4 = 16 + 16 + 16 + 16
    recombination = 2 * 32 + 32 * 2
    geometry = 8 * n_agents + 12 * n_obstacles + 60
    return 2 * (net1 + net2 + net3 + net4 + recombination + geometry)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", type=Path, default=Path("models/sfmgnet.onnx"))
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--threads", type=int, default=1, help="ORT and torch threads")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    engine = Engine(args.model, threads=args.threads)
    card = engine.card
    graph = RolloutGraph(load_network(Path(card["weights"])))
    model = onnx.load(str(args.model))
    ops = collections.Counter(node.op_type for node in model.graph.node)
    results: dict = {
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        "threads": args.threads,
        "nodes": len(model.graph.node),
        "nodes_per_internal_step": round(len(model.graph.node) / INTERNAL_STEPS, 1),
        "top_ops": ops.most_common(8),
        "latency": {},
    }
    for n_agents in (1, 10, 20, 50, 100):
        batch = example_inputs(1, n_agents, 4, 2, seed=n_agents)
        tensors = tuple(torch.from_numpy(batch[name]) for name in INPUT_NAMES)
        ort_samples = timed(lambda b=batch: engine.run_padded(b), 200 if n_agents <= 20 else 50)

        def eager(t=tensors) -> None:
            with torch.no_grad():
                graph(*t)

        torch_samples = timed(eager, 20 if n_agents <= 20 else 5)
        row = {"ort": summary_ms(ort_samples), "torch_eager": summary_ms(torch_samples)}
        row["speedup"] = row["torch_eager"]["median_ms"] / row["ort"]["median_ms"]
        flops = flops_per_agent_step(n_agents, 6) * n_agents * INTERNAL_STEPS
        row["mflop"] = flops / 1e6
        results["latency"][n_agents] = row
        print(f"A={n_agents:3d}: ORT {row['ort']['median_ms']:.2f} ms (p99 "
              f"{row['ort']['p99_ms']:.2f}), torch eager {row['torch_eager']['median_ms']:.1f} "
              f"ms, {row['speedup']:.1f}x, {row['mflop']:.1f} MFLOP")
    throughput = {}
    for per_batch in (50, 200):
        batches = [example_inputs(per_batch, 20, 4, 2, seed=i) for i in range(1000 // per_batch)]
        started = time.perf_counter()
        for batch in batches:
            engine.run_padded(batch)
        seconds = time.perf_counter() - started
        throughput[per_batch] = {"seconds": seconds, "agent_horizons_per_s": 20_000 / seconds}
        print(f"1000 scenes x 20 agents in batches of {per_batch}: {seconds:.2f} s, "
              f"{20_000 / seconds:.0f} agent-horizons/s")
    results["throughput_1000x20"] = throughput
    print(f"graph: {results['nodes']} nodes, {results['nodes_per_internal_step']} per internal "
          f"step; top ops {results['top_ops']}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
