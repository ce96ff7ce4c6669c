"""A second, deliberately plain implementation of the protocol (loops, no shared helpers)
must agree with the harness on eth: window count, ADE and FDE of cv and cv3."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sfmgnet.data import load_scene
from sfmgnet.evaluate.harness import evaluate
from sfmgnet.evaluate.predictors import ConstantVelocity
from sfmgnet.evaluate.windows import scene_windows


def plain_eth_cv(path, stride: int, n_displacements: int) -> tuple[int, float, float]:
    tracks: dict[int, dict[int, tuple[float, float]]] = {}
    with open(path) as handle:
        for line in handle:
            parts = line.split()
            if len(parts) != 8:
                continue
            frame, pid = int(float(parts[0])), int(float(parts[1]))
            tracks.setdefault(pid, {})[frame] = (float(parts[2]), float(parts[4]))
    count, ade_sum, fde_sum = 0, 0.0, 0.0
    for frames in tracks.values():
        for start in sorted(frames):
            window = [start + k * stride for k in range(20)]
            if not all(f in frames for f in window):
                continue
            points = [frames[f] for f in window]
            vx = vy = 0.0
            for k in range(n_displacements):
                vx += points[7 - k][0] - points[6 - k][0]
                vy += points[7 - k][1] - points[6 - k][1]
            vx /= n_displacements
            vy /= n_displacements
            errors = []
            for k in range(12):
                px = points[7][0] + (k + 1) * vx
                py = points[7][1] + (k + 1) * vy
                errors.append(math.hypot(px - points[8 + k][0], py - points[8 + k][1]))
            count += 1
            ade_sum += sum(errors) / 12
            fde_sum += errors[-1]
    return count, ade_sum / count, fde_sum / count


@pytest.mark.parametrize(("name", "n"), [("cv", 1), ("cv3", 3)])
def test_harness_matches_the_plain_implementation_on_eth(data_root, name, n):
    count, ade, fde = plain_eth_cv(data_root / "ETH" / "seq_eth" / "obsmat.txt", 6, n)
    windows = scene_windows(load_scene(data_root, "eth"))
    result = evaluate({"eth": windows}, [ConstantVelocity(name, n)])["scenes"]["eth"][name]
    assert count == 2614 == result["windows"]
    assert result["ade"] == pytest.approx(ade, abs=1e-9)
    assert result["fde"] == pytest.approx(fde, abs=1e-9)


def test_window_totals_match_the_data_readme(data_root):
    totals = {name: scene_windows(load_scene(data_root, name)).n_windows
              for name in ("eth", "zara01", "univ")}
    assert totals == {"eth": 2614, "zara01": 2234, "univ": 28324}


def test_scene_membership(data_root):
    """Every agent of a window's scene is annotated at the last two observed steps; targets
    throughout; nobody else is left out."""
    windows = scene_windows(load_scene(data_root, "zara01"))
    assert windows.history_mask[windows.agent_mask][:, -2:].all()
    assert windows.history_mask[windows.target_mask].all()
    assert windows.future_mask[windows.target_mask].all()
    assert not windows.history_mask[~windows.agent_mask].any()
    # Scenes hold more than their targets: non-target neighbours are there too.
    assert (windows.agent_mask.sum() - windows.target_mask.sum()) > 0
    np.testing.assert_array_equal(np.unique(windows.recording), ["zara01"])
