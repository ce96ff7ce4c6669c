"""Time the default synthetic crowd (`sfmgnet simulate` defaults: 1000 runs x 30 s at 0.1 s).

Run: .venv/bin/python benchmarks/bench_simulate.py [--repeats 3]
Prints a Markdown table row per repeat for docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

import torch

from sfmgnet.config import CrowdConfig, SFMGParams
from sfmgnet.sim.crowd import draw_runs, generate_crowd


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    cfg = CrowdConfig()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"torch {torch.__version__}, {torch.get_num_threads()} threads")
    print("| repeat | draw runs [s] | simulate + draw [s] | save [s] | total [s] | file [MB] |")
    print("|---|---|---|---|---|---|")
    for repeat in range(args.repeats):
        started = time.perf_counter()
        draw_runs(cfg)
        drawn = time.perf_counter()
        crowd = generate_crowd(cfg, SFMGParams())
        simulated = time.perf_counter()
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "synthetic.npz"
            crowd.save(path)
            saved = time.perf_counter()
            size_mb = path.stat().st_size / 1e6
        print(f"| {repeat} | {drawn - started:.2f} | {simulated - drawn:.2f} | "
              f"{saved - simulated:.2f} | {saved - drawn:.2f} | {size_mb:.1f} |")


if __name__ == "__main__":
    main()
