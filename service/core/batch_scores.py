"""``/v1/batch`` scoring: each predicted agent's ADE/FDE (and min ADE/FDE over its modes)
against the future the caller gave, and their means per scene and over the batch."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from sfmgnet.evaluate.metrics import displacement_errors

#: The target mask of one agent scored alone.
ONE_TARGET = np.ones((1, 1), dtype=bool)


def score_agent(agent: dict[str, Any], future: Sequence[Sequence[float]] | None
                ) -> dict[str, Any] | None:
    """Set a predicted agent's ADE/FDE (and min ADE/FDE over its modes) against its true
    ``future``; returns the agent, or None when there is nothing to score."""
    if future is None or agent["trajectory"] is None:
        return None
    truth = np.asarray(future, dtype=np.float64)[None, None]
    ade, fde = displacement_errors(agent["trajectory"][None, None], truth, ONE_TARGET)
    agent["ade_m"], agent["fde_m"] = float(ade[0]), float(fde[0])
    if agent["modes"]:
        errors = [displacement_errors(m["trajectory"][None, None], truth, ONE_TARGET)
                  for m in agent["modes"]]
        agent["min_ade_m"] = min(float(e[0][0]) for e in errors)
        agent["min_fde_m"] = min(float(e[1][0]) for e in errors)
    return agent


def batch_metrics(scored: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """A :class:`BatchMetrics` body: means over the scored agents."""
    def mean(key: str) -> float | None:
        values = [a[key] for a in scored if a[key] is not None]
        return float(np.mean(values)) if values else None

    return {"ade": mean("ade_m"), "fde": mean("fde_m"), "agents": len(scored),
            "min_ade": mean("min_ade_m"), "min_fde": mean("min_fde_m")}
