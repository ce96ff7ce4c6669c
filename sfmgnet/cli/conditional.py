"""The parts of ``sfmgnet evaluate`` that read per-window errors: the ADE by observed speed,
block-bootstrap intervals on the ratios that matter, and the conditional protocol
(``--condition nearest``)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

#: The baselines every network predictor is compared with, where they were evaluated.
COMPARED_WITH = ("cv", "cv3")


def format_speed_table(results: Mapping[str, Any]) -> str:
    """ADE [m] (windows) per band of the targets' observed mean speed, per scene."""
    names = list(results["average"])
    lines = ["| scene | band | " + " | ".join(names) + " |", "|---" * (len(names) + 2) + "|"]
    for scene, row in results["scenes"].items():
        for band in row[names[0]]["by_speed"]:
            cells = [row[n]["by_speed"][band] for n in names]
            lines.append(f"| {scene} | {band} ({cells[0]['windows']}) | "
                         + " | ".join(f"{c['ade']:.3f}" for c in cells) + " |")
    return "\n".join(lines)


def comparison_pairs(names: Sequence[str]) -> list[tuple[str, str]]:
    """(predictor, reference) pairs whose ADE ratio gets an interval: every network
    predictor against cv and cv3 and against its own forces-off ablation (``-kinematic``)."""
    pairs = []
    for name in names:
        if not name.startswith("sfmgnet") or name.endswith("-kinematic"):
            continue
        family = "sfmgnet-synthetic" if name.startswith("sfmgnet-synthetic") else "sfmgnet"
        for reference in (*COMPARED_WITH, f"{family}-kinematic"):
            if reference in names and reference != name:
                pairs.append((name, reference))
    return pairs


def ratio_intervals(scenes: Mapping[str, Any], errors: Mapping[str, Any],
                    names: Sequence[str]) -> dict[str, dict[str, Any]]:
    """scene → "A / B" → ADE and FDE ratios with their block-bootstrap intervals."""
    from sfmgnet.evaluate.bootstrap import ratio_interval

    out: dict[str, dict[str, Any]] = {}
    for scene, windows in scenes.items():
        kept = errors[scene]
        out[scene] = {}
        for name, reference in comparison_pairs(names):
            a, b = kept[name], kept[reference]
            out[scene][f"{name} / {reference}"] = {
                metric: ratio_interval(a.entry, getattr(a, metric), getattr(b, metric),
                                       windows.n_scenes).to_dict()
                for metric in ("ade", "fde")}
    return out


def format_intervals(intervals: Mapping[str, Mapping[str, Any]]) -> str:
    lines = ["| scene | ratio | ADE [95% interval] | FDE [95% interval] |",
             "|---|---|---|---|"]
    for scene, rows in intervals.items():
        for label, cell in rows.items():
            lines.append(f"| {scene} | {label} | " + " | ".join(
                _interval(cell[m]) for m in ("ade", "fde")) + " |")
    return "\n".join(lines)


def _interval(cell: Mapping[str, float]) -> str:
    inside = cell["low"] <= 1.0 <= cell["high"]
    return (f"{cell['ratio']:.3f} [{cell['low']:.3f}, {cell['high']:.3f}]"
            + (" (noise)" if inside else ""))


def evaluate_conditional(scenes: Mapping[str, Any], predictors: Sequence[Any],
                         errors: Mapping[str, Any], stride: int = 1
                         ) -> dict[str, dict[str, Any]]:
    """scene → predictor → the conditional protocol's numbers
    (``sfmgnet.evaluate.conditional``), for every predictor that reads plans; with
    ``stride`` > 1 over the targets of every ``stride``-th start frame."""
    from sfmgnet.evaluate.conditional import (
        conditional_errors,
        conditional_pairs,
        conditional_positions,
        conditional_summary,
        partner_in_group,
    )

    out: dict[str, dict[str, Any]] = {}
    for scene, windows in scenes.items():
        pairs = conditional_pairs(windows, stride=stride)
        in_group = partner_in_group(windows, pairs)
        out[scene] = {"targets": len(pairs), "targets_with_group_mate": int(in_group.sum()),
                      "start_frame_stride": stride}
        if not len(pairs):
            continue
        for predictor in predictors:
            if not hasattr(predictor, "run_inputs"):
                continue
            plain = errors[scene][predictor.name].positions
            e = conditional_errors(windows, pairs, plain,
                                   conditional_positions(predictor, windows, pairs))
            cell = conditional_summary(e, None, windows.n_scenes)
            cell["by_partner"] = {
                kind: conditional_summary(e, chosen, windows.n_scenes)
                for kind, chosen in (("group-mate", in_group), ("stranger", ~in_group))
                if chosen.any()}
            out[scene][predictor.name] = cell
    return out


def _labelled_parts(row: Mapping[str, Any]) -> list[tuple[str, Mapping[str, Any]]]:
    """One scene's conditional cells as (label, cell with its ``targets``): each predictor's,
    then its group-mate and stranger parts."""
    parts: list[tuple[str, Mapping[str, Any]]] = []
    for name, cell in row.items():
        if not isinstance(cell, Mapping):
            continue
        parts.append((name, {**cell, "targets": cell.get("targets", row["targets"])}))
        parts.extend((f"{name}, partner a {kind}", part)
                     for kind, part in cell.get("by_partner", {}).items())
    return parts


def format_conditional(conditional: Mapping[str, Mapping[str, Any]]) -> str:
    """The conditional table: every predictor's targets, then those whose partner walks in
    their group and the others (strangers), each with its own interval."""
    lines = ["| scene | targets | predictor | ADE without → with | ratio [95% interval] | "
             "FDE without → with | ratio |", "|---|---|---|---|---|---|---|"]
    for scene, row in conditional.items():
        for label, part in _labelled_parts(row):
            lines.append(
                f"| {scene} | {part['targets']} | {label} | "
                f"{part['ade_without']:.3f} → {part['ade_with']:.3f} | "
                f"{_interval(part['ade_ratio'])} | "
                f"{part['fde_without']:.3f} → {part['fde_with']:.3f} | "
                f"{_interval(part['fde_ratio'])} |")
    return "\n".join(lines)


def conditional_over_seeds(runs: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """scene → predictor → mean and sd over the runs (one per training seed) of the
    conditional protocol's ADE and FDE ratios, with each run's ratio and interval."""
    import numpy as np

    grouped: dict[str, dict[str, list[Mapping[str, Any]]]] = {}
    for run in runs:
        for scene, row in run.get("conditional", {}).items():
            for label, part in _labelled_parts(row):
                grouped.setdefault(scene, {}).setdefault(label, []).append(part)
    table: dict[str, dict[str, Any]] = {}
    for scene, by_name in grouped.items():
        table[scene] = {}
        for name, cells in by_name.items():
            ade = [c["ade_ratio"]["ratio"] for c in cells]
            fde = [c["fde_ratio"]["ratio"] for c in cells]
            table[scene][name] = {
                "runs": len(cells), "targets": cells[0]["targets"],
                "ade_ratio": float(np.mean(ade)), "ade_ratio_sd": float(np.std(ade, ddof=1))
                if len(ade) > 1 else 0.0,
                "fde_ratio": float(np.mean(fde)), "fde_ratio_sd": float(np.std(fde, ddof=1))
                if len(fde) > 1 else 0.0,
                "ade_intervals": [c["ade_ratio"] for c in cells]}
    return table


def format_conditional_over_seeds(table: Mapping[str, Mapping[str, Any]]) -> str:
    lines = ["| scene | targets | predictor | runs | ADE with / without (mean ± sd) | "
             "each run's 95% interval | FDE with / without |", "|---|---|---|---|---|---|---|"]
    for scene, by_name in table.items():
        for name, cell in by_name.items():
            intervals = ", ".join(f"[{i['low']:.3f}, {i['high']:.3f}]"
                                  for i in cell["ade_intervals"])
            lines.append(f"| {scene} | {cell['targets']} | {name} | {cell['runs']} | "
                         f"{cell['ade_ratio']:.3f} ± {cell['ade_ratio_sd']:.3f} | {intervals} | "
                         f"{cell['fde_ratio']:.3f} ± {cell['fde_ratio_sd']:.3f} |")
    return "\n".join(lines)


def cmd_conditional_table(args: Any) -> None:
    """The conditional protocol over several runs (`sfmgnet evaluate --condition nearest
    --json`, one per seed and left-out scene): each ratio's mean and sd over the seeds."""
    import json

    from sfmgnet.cli.common import CommandError

    runs = []
    for path in args.json:
        try:
            runs.append(json.loads(path.read_text()))
        except (OSError, ValueError) as error:
            raise CommandError(f"json: {path}: {error}") from error
    table = conditional_over_seeds(runs)
    if not table:
        raise CommandError("json: no run holds conditional results (evaluate with "
                           "--condition nearest --json)")
    print("CONDITIONAL, over runs: ADE and FDE with the nearest partner's true future over "
          "without it, mean ± sd over the runs (training seeds)")
    print(format_conditional_over_seeds(table))


def register(commands: Any) -> None:
    """Add ``conditional-table`` to ``commands`` (argparse subparsers)."""
    import argparse
    from pathlib import Path

    table = commands.add_parser(
        "conditional-table", help="the conditional protocol's ratios over several runs "
                                  "(mean ± sd over training seeds)",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    table.add_argument("json", type=Path, nargs="+",
                       help="`sfmgnet evaluate --condition nearest --json` outputs")
    table.set_defaults(handler=cmd_conditional_table)
