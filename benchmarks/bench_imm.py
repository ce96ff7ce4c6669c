"""Time one GoalTracker update (predict + update of every track) for 10, 100 and 1000 tracks
× 9 hypotheses, beside filterpy's IMMEstimator stepping one track.

Run: .venv/bin/python benchmarks/bench_imm.py
Prints Markdown rows for docs/benchmarks.md.
"""

from __future__ import annotations

import os
import time

import numpy as np
from filterpy.kalman import IMMEstimator, KalmanFilter

from sfmgnet.config import GoalConfig
from sfmgnet.goals.tracker import GoalTracker

STEP_S = 0.4


def time_tracker(n_tracks: int, n_updates: int = 200) -> tuple[float, float]:
    rng = np.random.default_rng(0)
    start = rng.normal(0, 5, (n_tracks, 2))
    velocity = rng.normal(0, 1, (n_tracks, 2))
    ids = [f"ped{i}" for i in range(n_tracks)]
    tracker = GoalTracker(GoalConfig())
    for k in range(3):
        tracker.update(ids, start + velocity * STEP_S * k, STEP_S * k)
    timings = []
    for k in range(3, 3 + n_updates):
        z = start + velocity * STEP_S * k + rng.normal(0, 0.05, (n_tracks, 2))
        began = time.perf_counter()
        tracker.update(ids, z, STEP_S * k)
        timings.append(time.perf_counter() - began)
    return float(np.median(timings) * 1e3), float(np.percentile(timings, 99) * 1e3)


def time_filterpy_one_track(n_modes: int = 9, n_updates: int = 200) -> float:
    """filterpy's IMM with the same 4-d model, one track: median ms per step."""
    filters = []
    for _ in range(n_modes):
        kf = KalmanFilter(dim_x=4, dim_z=2, dim_u=1)
        kf.x, kf.P = np.zeros(4), np.eye(4)
        kf.H = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
        kf.F = np.eye(4)
        kf.F[0, 2] = kf.F[1, 3] = STEP_S
        kf.R *= 0.01
        kf.B = np.zeros((4, 1))
        filters.append(kf)
    M = np.full((n_modes, n_modes), 0.1 / (n_modes - 1)) + np.eye(n_modes) * (0.9 - 0.1 / 8)
    imm = IMMEstimator(filters, np.full(n_modes, 1 / n_modes), M)
    timings = []
    for k in range(n_updates):
        began = time.perf_counter()
        imm.predict(u=np.array([1.0]))
        imm.update(np.array([k * 0.5, 0.0]))
        timings.append(time.perf_counter() - began)
    return float(np.median(timings) * 1e3)


def main() -> None:
    print(f"{os.cpu_count()} cores; numpy {np.__version__}")
    print("| tracks × hypotheses | median [ms] | p99 [ms] | per track [µs] |")
    print("|---|---|---|---|")
    for n in (10, 100, 1000):
        median, p99 = time_tracker(n)
        print(f"| {n} × 9 | {median:.2f} | {p99:.2f} | {1e3 * median / n:.1f} |")
    print(f"| filterpy, 1 × 9 | {time_filterpy_one_track():.2f} | | |")


if __name__ == "__main__":
    main()
