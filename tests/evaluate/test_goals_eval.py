"""`sfmgnet goals-eval`: the JSON contract, and the IMM against the heading where it must win."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sfmgnet.cli import main
from sfmgnet.config import CrowdConfig, GoalConfig, SFMGParams
from sfmgnet.evaluate.goals import angular_errors_deg, goal_direction_errors, synthetic_windows
from sfmgnet.sim.crowd import generate_crowd


def test_angular_errors_by_hand():
    errors = angular_errors_deg(np.array([[1.0, 0.0], [0.0, 2.0], [0.0, 0.0]]),
                                np.array([[1.0, 1.0], [0.0, 1.0], [1.0, 0.0]]))
    np.testing.assert_allclose(errors, [45.0, 0.0, 90.0])


@pytest.fixture(scope="module")
def crowd_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("crowd") / "crowd.npz"
    generate_crowd(CrowdConfig(n_sims=80, seed=11), SFMGParams()).save(path)
    return path


def test_goals_eval_json_shape(data_root, crowd_file, tmp_path, capsys):
    out = tmp_path / "goals.json"
    assert main(["goals-eval", "--data-root", str(data_root), "--scenes", "eth,zara01",
                 "--synthetic", str(crowd_file), "--json", str(out)]) == 0
    assert "| eth |" in capsys.readouterr().out
    results = json.loads(out.read_text())
    assert set(results["scenes"]) == {"eth", "zara01", "synthetic", "synthetic+noise5cm"}
    for scene in ("eth", "zara01"):
        for method in ("imm", "heading", "imm+destinations"):
            entry = results["scenes"][scene][method]
            assert set(entry) == {"mean_deg", "median_deg", "windows"}
            assert 0 < entry["median_deg"] < 90 and 0 < entry["mean_deg"] < 90
    assert results["scenes"]["eth"]["imm"]["windows"] > 2000
    # eth has destinations, zara01 has none: there the two IMM entries must coincide.
    zara = results["scenes"]["zara01"]
    assert zara["imm"] == zara["imm+destinations"]


def test_imm_beats_the_heading_under_annotation_noise(crowd_file):
    """On synthetic windows with 5 cm of position noise. (On the simulator's exact positions
    the last heading is better: see docs/experiments.md.)"""
    from sfmgnet.sim.crowd import SyntheticCrowd

    crowd = SyntheticCrowd.load(crowd_file)
    history, future_end = synthetic_windows(crowd.position, crowd.active, 0.1, 0.4)
    noisy = history + np.random.default_rng(0).normal(0, 0.05, history.shape)
    results = goal_direction_errors(noisy, np.ones(history.shape[:2], bool), future_end, 0.4,
                                    GoalConfig())
    assert results["imm"]["windows"] > 100
    assert results["imm"]["mean_deg"] < 0.8 * results["heading"]["mean_deg"]


def test_goals_eval_needs_something(tmp_path, capsys):
    assert main(["goals-eval", "--data-root", str(tmp_path), "--scenes", "eth"]) == 1
    assert "nothing to evaluate" in capsys.readouterr().err
