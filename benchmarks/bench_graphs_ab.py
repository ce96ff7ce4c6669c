"""Two exports of the same graph against each other in one process, each measurement
alternated between them, so that a busy moment hits both alike: one ONNX Runtime call of 50
scenes × 20 agents on one thread, ``Engine.predict`` of 1000 × 20 (its calls two at a time),
and one compiled 20-agent scene (``run_padded`` in its bucket).

Run (the commit before's models from a worktree, against today's):
    git worktree add /tmp/before HEAD~1
    .venv/bin/python benchmarks/bench_graphs_ab.py /tmp/before/models models [--graph sfmgnet]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from bench_engine import scenes_of

from model_export.onnx_export import example_inputs
from sfmgnet.engine import Engine


def seconds(call) -> float:
    started = time.perf_counter()
    call()
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("before", type=Path, help="folder of the first export")
    parser.add_argument("after", type=Path, help="folder of the second export")
    parser.add_argument("--graph", default="sfmgnet", help="the .onnx file's stem")
    parser.add_argument("--rounds", type=int, default=4)
    args = parser.parse_args()
    folders = {"before": args.before, "after": args.after}
    ort = {k: Engine(f / f"{args.graph}.onnx", threads=1, parallel_calls=2, compiled=False)
           for k, f in folders.items()}
    compiled = {k: Engine(f / f"{args.graph}.onnx", threads=1, parallel_calls=2)
                for k, f in folders.items()}
    steps = ort["after"].window_steps
    batch = example_inputs(50, 20, 4, 2, seed=1, window_steps=steps)
    single = example_inputs(1, 20, 4, 2, seed=20, window_steps=steps)
    scenes = scenes_of(example_inputs(1000, 20, 4, 2, seed=2, window_steps=steps))
    samples: dict[str, dict[str, list[float]]] = {k: {"batch": [], "predict": [], "single": []}
                                                  for k in folders}
    for k in folders:  # warm every session, bucket and thread
        ort[k].run_padded(batch)
        compiled[k].run_padded(single)
        ort[k].predict(scenes[:100])
    for _ in range(args.rounds):
        for k in folders:
            samples[k]["batch"].append(seconds(lambda k=k: ort[k].run_padded(batch)))
            samples[k]["predict"].append(seconds(lambda k=k: ort[k].predict(scenes)))
            samples[k]["single"].append(statistics.median(
                seconds(lambda k=k: compiled[k].run_padded(single)) for _ in range(100)))
    for k, folder in folders.items():
        batch_s, predict_s, single_s = (statistics.median(samples[k][m])
                                        for m in ("batch", "predict", "single"))
        print(f"{args.graph} {k} ({folder}): one call of 50 x 20 {1e3 * batch_s:.0f} ms; "
              f"Engine.predict of 1000 x 20 {20_000 / predict_s:,.0f} agent-horizons/s; "
              f"compiled 20 agents {1e3 * single_s:.2f} ms")


if __name__ == "__main__":
    main()
