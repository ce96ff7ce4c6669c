"""`sfmgnet goals-eval`: the JSON contract, and the IMM against the heading where it must win."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from sfmgnet.cli import main
from sfmgnet.config import CrowdConfig, GoalConfig, SFMGParams
from sfmgnet.evaluate.goals import (
    angular_errors_deg,
    observed_social_accelerations,
    scene_goal_errors,
    synthetic_windows,
)
from sfmgnet.sim.crowd import SyntheticCrowd, generate_crowd


def test_angular_errors_by_hand():
    errors = angular_errors_deg(np.array([[1.0, 0.0], [0.0, 2.0], [0.0, 0.0]]),
                                np.array([[1.0, 1.0], [0.0, 1.0], [1.0, 0.0]]))
    np.testing.assert_allclose(errors, [45.0, 0.0, 90.0])


@pytest.fixture(scope="module")
def crowd_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("crowd") / "crowd.npz"
    generate_crowd(CrowdConfig(n_sims=150, seed=11), SFMGParams()).save(path)
    return path


@pytest.mark.slow
def test_goals_eval_json_shape(data_root, crowd_file, tmp_path, capsys):
    out = tmp_path / "goals.json"
    assert main(["goals-eval", "--data-root", str(data_root), "--scenes", "eth,zara01",
                 "--synthetic", str(crowd_file), "--json", str(out)]) == 0
    assert "| eth |" in capsys.readouterr().out
    results = json.loads(out.read_text())
    assert set(results["scenes"]) == {"eth", "zara01", "synthetic", "synthetic+noise5cm"}
    for scene in ("eth", "zara01", "synthetic"):
        for method in ("imm", "heading", "imm+destinations", "imm-without-social-forces"):
            entry = results["scenes"][scene][method]
            assert set(entry) == {"mean_deg", "median_deg", "windows"}
            assert 0 < entry["median_deg"] < 90 and 0 < entry["mean_deg"] < 90
    assert results["scenes"]["eth"]["imm"]["windows"] > 2000
    # eth has destinations, zara01 has none: there the two IMM entries must coincide.
    zara = results["scenes"]["zara01"]
    assert zara["imm"] == zara["imm+destinations"]


@pytest.mark.slow
def test_imm_beats_the_heading_on_synthetic_windows(crowd_file):
    """With the observed social forces as known inputs, on exact positions and under 5 cm of
    annotation noise (what the issue asks; measured on the test split in docs/experiments.md)."""
    crowd = SyntheticCrowd.load(crowd_file)
    windows = synthetic_windows(crowd.arrays(), np.arange(crowd.n_runs), crowd.dt_s, 0.4)
    assert windows.n_windows > 200
    clean = scene_goal_errors(windows, GoalConfig())
    assert clean["imm"]["mean_deg"] < clean["heading"]["mean_deg"]
    noise = np.random.default_rng(0).normal(0, 0.05, windows.history.shape)
    noisy = scene_goal_errors(replace(windows, history=windows.history + noise), GoalConfig())
    assert noisy["imm"]["mean_deg"] < 0.8 * noisy["heading"]["mean_deg"]


def test_synthetic_windows_match_the_crowd(crowd_file):
    crowd = SyntheticCrowd.load(crowd_file)
    windows = synthetic_windows(crowd.arrays(), np.array([0, 1]), crowd.dt_s, 0.4)
    first = np.flatnonzero(windows.recording == "run0")[0]
    slot = np.flatnonzero(windows.agent_mask[first])[0]
    agent, start = windows.agent_id[first, slot], windows.start_frame[first]
    # Annotation step k of the window is simulator step 4 (start + k).
    np.testing.assert_allclose(windows.history[first, slot],
                               crowd.position[0, 4 * (start + np.arange(8)), agent])
    np.testing.assert_array_equal(windows.segments[first], crowd.segments[0])


def test_social_accelerations_push_apart_and_ignore_padding():
    from sfmgnet.data.base import Recording, Tracks
    from sfmgnet.evaluate.windows import build_windows

    # Two walkers 0.6 m apart walking side by side in +x, annotated for 20 steps.
    frames = np.repeat(np.arange(20), 2)
    ids = np.tile([1, 2], 20)
    pos = np.stack([0.5 * frames, np.where(ids == 1, 0.0, 0.6)], 1)
    windows = build_windows(Recording("pair", Tracks(frames, ids, pos, 1, 0.4)))
    social = observed_social_accelerations(windows)
    assert np.all(social[:, :, 0] == 0)  # no velocity at the first step
    assert np.all(social[:, 0, 1:, 1] < 0) and np.all(social[:, 1, 1:, 1] > 0)


def test_goals_eval_needs_something(tmp_path, capsys):
    assert main(["goals-eval", "--data-root", str(tmp_path), "--scenes", "eth"]) == 1
    assert "nothing to evaluate" in capsys.readouterr().err
