"""Throughput of sfmgnet-onnx predictions on Ray Data against the single process: univ's
windows (28,324 targets, 946 start frames × 75 slots) with 1 and 2 actors on a local Ray.

Run: SFMGNET_DATA=../shared/datasets/opentraj .venv/bin/python benchmarks/bench_ray.py
     [--address ADDRESS] [--workers 1,2] [--repeats 2]
Each run is one whole `RayScoring.predict` (the actors' start and engine load included:
what a user waits for). Prints Markdown rows for docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import ray

from sfmgnet.data import load_scene
from sfmgnet.data.base import resolve_data_root
from sfmgnet.evaluate.ray_predictions import DEFAULT_BLOCK_ENTRIES, PredictorSpec, RayScoring
from sfmgnet.evaluate.registry import build_predictors
from sfmgnet.evaluate.windows import scene_windows

NAME = "sfmgnet-onnx"


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--address", default="local")
    parser.add_argument("--workers", default="1,2")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--block-entries", type=int, default=DEFAULT_BLOCK_ENTRIES)
    parser.add_argument("--skip-single", action="store_true")
    args = parser.parse_args()
    windows = scene_windows(load_scene(resolve_data_root(None), "univ"))
    scenes = {"univ": windows}
    targets = windows.n_windows
    (local,), _ = build_predictors([NAME], engine_calls=1)
    rows = []
    for repeat in range(1 if args.skip_single else args.repeats):
        started = time.perf_counter()
        reference = local.predict(windows).positions
        rows.append(("single process, 1 graph call at a time", repeat,
                     time.perf_counter() - started))
    if args.address == "local":
        ray.init(num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False)
    else:
        ray.init(address=args.address, log_to_driver=False)
    steady: dict[int, list[float]] = {}
    for workers in [int(w) for w in args.workers.split(",")]:
        for repeat in range(args.repeats):
            scoring = RayScoring("local" if args.address == "local" else args.address,
                                 workers, args.block_entries)
            started = time.perf_counter()
            predicted = scoring.predict(scenes, PredictorSpec((NAME,)))
            seconds = time.perf_counter() - started
            assert np.abs(predicted["univ"][NAME].positions - reference).max() <= 1e-12
            rows.append((f"Ray, {workers} actor{'s' * (workers > 1)}", repeat, seconds))
            first, last = scoring.arrivals_s[0], scoring.arrivals_s[-1]
            per_block = (last - first) / (len(scoring.arrivals_s) - 1)
            steady.setdefault(workers, []).append(windows.n_windows / len(scoring.arrivals_s)
                                                  / per_block)
            print(f"{workers} actors: first block after {first:.1f} s, then {per_block:.3f} s "
                  "a block", flush=True)
    print(f"| run | repeat | seconds | targets/s |  ({targets} targets, {os.cpu_count()} CPUs)")
    print("|---|---|---|---|")
    for name, repeat, seconds in rows:
        print(f"| {name} | {repeat} | {seconds:.1f} | {targets / seconds:.0f} |")
    by_run: dict[str, list[float]] = {}
    for name, _, seconds in rows:
        by_run.setdefault(name, []).append(targets / seconds)
    one, two = by_run.get("Ray, 1 actor"), by_run.get("Ray, 2 actors")
    if one and two:
        print(f"2 actors / 1 actor, whole runs (best of each): {max(two) / max(one):.2f}x")
    for workers, rates in steady.items():
        print(f"steady rate after the first block, {workers} actor(s): "
              f"{', '.join(f'{r:.0f}' for r in rates)} targets/s")
    if 1 in steady and 2 in steady:
        print(f"2 actors / 1 actor, steady (best of each): "
              f"{max(steady[2]) / max(steady[1]):.2f}x")


if __name__ == "__main__":
    main()
