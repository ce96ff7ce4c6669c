"""``sfmgnet evaluate --alone``: the one-person protocol (sfmgnet/evaluate/alone.py) over every
scene and network predictor, and its table."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from sfmgnet.cli.conditional import COMPARED_WITH, _interval

#: The variants of the protocol, in the table's order, with their column labels.
VARIANTS = {"crowd": "crowd", "crowd_history": "crowd + history", "alone_own": "alone",
            "alone_history": "alone + history"}


def evaluate_alone(scenes: Mapping[str, Any], predictors: Sequence[Any],
                   errors: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """scene → predictor → :func:`~sfmgnet.evaluate.alone.alone_summary`, for every predictor
    that rolls out graph-format inputs and states its noise sums; beside them the plain
    protocol's ADE/FDE of cv and cv3 where they ran (predicting one person alone changes
    neither)."""
    from sfmgnet.evaluate.alone import alone_errors, alone_summary

    out: dict[str, dict[str, Any]] = {}
    for scene, windows in scenes.items():
        kept = errors[scene]
        out[scene] = {name: {"ade": float(kept[name].ade.mean()),
                             "fde": float(kept[name].fde.mean())}
                      for name in COMPARED_WITH if name in kept}
        for predictor in predictors:
            plain = kept.get(predictor.name)
            if not hasattr(predictor, "run_inputs") or plain is None or plain.noise_sums is None:
                continue
            e = alone_errors(predictor, windows, plain.positions, plain.noise_sums)
            out[scene][predictor.name] = alone_summary(e, windows.n_scenes)
    return out


def format_alone(alone: Mapping[str, Mapping[str, Any]]) -> str:
    """ADE/FDE [m] of each variant per scene and network predictor, alone + history over
    crowd with its interval, and the better of cv and cv3."""
    lines = ["| scene | predictor | targets | " + " | ".join(VARIANTS.values())
             + " | alone + history / crowd ADE [95%] | FDE [95%] | best of cv, cv3 |",
             "|---" * (len(VARIANTS) + 6) + "|"]
    for scene, row in alone.items():
        baselines = {n: row[n] for n in COMPARED_WITH if n in row}
        best = (min(baselines.items(), key=lambda item: item[1]["ade"])
                if baselines else None)
        for name, cell in row.items():
            if name in COMPARED_WITH:
                continue
            lines.append(
                f"| {scene} | {name} | {cell['targets']} | "
                + " | ".join(f"{cell[v]['ade']:.3f}/{cell[v]['fde']:.3f}" for v in VARIANTS)
                + f" | {_interval(cell['ade_ratio'])} | {_interval(cell['fde_ratio'])} | "
                + (f"{best[0]} {best[1]['ade']:.3f}/{best[1]['fde']:.3f}" if best else "-")
                + " |")
    return "\n".join(lines)
