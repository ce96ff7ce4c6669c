"""Engine speed: ONNX Runtime against torch eager on the same inputs, in one run.

- latency of one scene with A = 1, 10, 20, 50, 100 agents (median and p99 over many calls);
- throughput of 1000 scenes × 20 agents: padded batches run one after another on one thread,
  and ``Engine.predict`` of all 1000 scenes (its chunks ``parallel_calls`` at a time);
- the graph's node count, per network evaluation, and a compute floor from a FLOP count.

Each shipped graph in one run: the network evaluated every 0.1 s (models/sfmgnet.onnx) and
once per 0.4 s output step (models/sfmgnet-fast.onnx).

Run: .venv/bin/python benchmarks/bench_engine.py [--models A.onnx,B.onnx] [--json PATH]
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

from model_export.onnx_export import example_inputs, graph_for_card
from sfmgnet.cpus import usable_cpus
from sfmgnet.engine import Engine, SceneInput
from sfmgnet.engine_contract import INPUT_NAMES

INTERNAL_STEPS = 48
SHIPPED = "models/sfmgnet.onnx,models/sfmgnet-fast.onnx"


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


def scenes_of(batch: dict) -> list[SceneInput]:
    """Graph-format inputs as the engine's scenes (every agent real)."""
    return [SceneInput(batch["window"][i], batch["goal"][i], batch["group_id"][i],
                       batch["segments"][i][batch["segment_mask"][i]],
                       batch["circles"][i][batch["circle_mask"][i]])
            for i in range(batch["window"].shape[0])]


def bench_model(path: Path, threads: int, parallel_calls: int) -> dict:
    engine = Engine(path, threads=threads, parallel_calls=parallel_calls, compiled=False)
    compiled = Engine(path, threads=threads, parallel_calls=parallel_calls)
    card = engine.card
    evaluations = INTERNAL_STEPS // card.evaluate_every
    graph = graph_for_card(card)
    model = onnx.load(str(path))
    ops = collections.Counter(node.op_type for node in model.graph.node)
    results: dict = {
        "model": str(path),
        "network_update_s": card.network_update_s,
        "nodes": len(model.graph.node),
        "network_evaluations": evaluations,
        "nodes_per_evaluation": round(len(model.graph.node) / evaluations, 1),
        "top_ops": ops.most_common(8),
        "latency": {},
    }
    print(f"{path}: network every {results['network_update_s']} s, {results['nodes']} nodes")
    for n_agents in (1, 8, 10, 16, 20, 32, 50, 64, 100):
        batch = example_inputs(1, n_agents, 4, 2, seed=n_agents, window_steps=engine.window_steps)
        tensors = tuple(torch.from_numpy(batch[name]) for name in INPUT_NAMES)
        ort_samples = timed(lambda b=batch: engine.run_padded(b), 200 if n_agents <= 20 else 50)
        bucket = compiled.compiled.bucket_for(batch) if compiled.compiled.available else None
        compiled_samples = (timed(lambda b=batch: compiled.run_padded(b),
                                  200 if n_agents <= 20 else 50) if bucket else None)

        def eager(t=tensors) -> None:
            with torch.no_grad():
                graph(*t)

        torch_samples = timed(eager, 20 if n_agents <= 20 else 5)
        row = {"ort": summary_ms(ort_samples), "torch_eager": summary_ms(torch_samples),
               "compiled": summary_ms(compiled_samples) if compiled_samples else None,
               "bucket": bucket.agents if bucket else None}
        row["speedup"] = row["torch_eager"]["median_ms"] / row["ort"]["median_ms"]
        flops = flops_per_agent_step(n_agents, 6) * n_agents * evaluations
        row["mflop"] = flops / 1e6
        results["latency"][n_agents] = row
        print(f"  A={n_agents:3d}: ORT {row['ort']['median_ms']:.2f} ms (p99 "
              f"{row['ort']['p99_ms']:.2f}), torch eager {row['torch_eager']['median_ms']:.1f} "
              f"ms, {row['speedup']:.1f}x, {row['mflop']:.1f} MFLOP" + (
                  f"; compiled (bucket {row['bucket']}) {row['compiled']['median_ms']:.2f} ms "
                  f"(p99 {row['compiled']['p99_ms']:.2f}), "
                  f"{row['compiled']['median_ms'] / row['ort']['median_ms']:.2f}x ORT"
                  if row["compiled"] else "; no bucket: ONNX Runtime"))
    throughput = {}
    for per_batch in (50, 200):
        batches = [example_inputs(per_batch, 20, 4, 2, seed=i, window_steps=engine.window_steps)
                   for i in range(1000 // per_batch)]
        started = time.perf_counter()
        for batch in batches:
            engine.run_padded(batch)
        seconds = time.perf_counter() - started
        throughput[f"sequential_batches_of_{per_batch}"] = {
            "seconds": seconds, "agent_horizons_per_s": 20_000 / seconds}
        print(f"  1000 scenes x 20 agents, batches of {per_batch} on one thread: "
              f"{seconds:.2f} s, {20_000 / seconds:.0f} agent-horizons/s")
    scenes = [s for i in range(20) for s in scenes_of(example_inputs(
        50, 20, 4, 2, seed=i, window_steps=engine.window_steps))]
    engine.predict(scenes[:100])  # warm every thread
    started = time.perf_counter()
    engine.predict(scenes)
    seconds = time.perf_counter() - started
    throughput["engine_predict"] = {"seconds": seconds, "agent_horizons_per_s": 20_000 / seconds,
                                    "parallel_calls": engine.parallel_calls}
    print(f"  Engine.predict of 1000 scenes x 20 agents, {engine.parallel_calls} calls at a "
          f"time: {seconds:.2f} s, {20_000 / seconds:.0f} agent-horizons/s")
    results["throughput_1000x20"] = throughput
    print(f"  {results['nodes_per_evaluation']} nodes per network evaluation; top ops "
          f"{results['top_ops']}")
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--models", default=SHIPPED, help="comma-separated .onnx files")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--threads", type=int, default=1, help="ORT intra-op and torch threads")
    parser.add_argument("--parallel-calls", type=int, default=usable_cpus(),
                        help="Engine.predict calls at a time in the throughput run")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    results = {
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        "threads": args.threads,
        "models": [bench_model(Path(p), args.threads, args.parallel_calls)
                   for p in args.models.split(",")],
    }
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
