"""The CPUs this process may use (its affinity, capped by a container's CPU quota), so that
thread pools follow them, not ``os.cpu_count()``: a service limited to 2 CPUs on a 64-core
host must not start 64-core-sized pools. stdlib only."""

from __future__ import annotations

import math
import os
from pathlib import Path


def allowed_cpus() -> frozenset[int] | None:
    """The CPUs the calling thread may run on (None where the OS does not say: not Linux)."""
    return frozenset(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None


def cpu_quota(cgroup_cpu_max: Path = Path("/sys/fs/cgroup/cpu.max")) -> float | None:
    """The CPUs a container's cgroup (v2) quota grants, ``quota / period`` of ``cpu.max``;
    None without a quota (``max``) or a readable file."""
    try:
        quota, period = cgroup_cpu_max.read_text().split()[:2]
    except (OSError, ValueError):
        return None
    if quota == "max":
        return None
    try:
        return max(float(quota) / float(period), 0.0)
    except (ValueError, ZeroDivisionError):
        return None


def usable_cpus() -> int:
    """How many CPUs this process may really use: its affinity, capped by the container's
    CPU quota (a service limited to 2 CPUs on a 64-core host gets 2), at least 1."""
    allowed = allowed_cpus()
    count = len(allowed) if allowed else (os.cpu_count() or 1)
    quota = cpu_quota()
    if quota is not None:
        count = min(count, max(1, math.ceil(quota)))
    return max(1, count)


def set_thread_cpus(cpus: frozenset[int] | None) -> None:
    """Let the calling thread (only it, on Linux) run on ``cpus``; None or no OS support:
    nothing changes."""
    if cpus and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, cpus)
