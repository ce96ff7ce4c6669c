"""Metrics and baselines on synthetic scenes with known motion."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sfmgnet.cli import main
from sfmgnet.data.base import Recording, Tracks
from sfmgnet.evaluate.harness import evaluate, format_table
from sfmgnet.evaluate.metrics import near_collision_rate, near_collisions
from sfmgnet.evaluate.predictors import ConstantVelocity
from sfmgnet.evaluate.sfmg_baseline import SFMGBaseline
from sfmgnet.evaluate.windows import build_windows


def straight_line_recording(n_agents: int = 3, n_steps: int = 30) -> Recording:
    """Agents walking at constant velocity, 2 m apart, annotated every 10 frames."""
    frame, agent, position = [], [], []
    for a in range(n_agents):
        velocity = np.array([1.2, 0.1 * a]) * 0.4  # metres per 0.4 s step
        for k in range(n_steps):
            frame.append(10 * k)
            agent.append(a + 1)
            position.append(np.array([0.0, 2.0 * a]) + k * velocity)
    return Recording("line", Tracks(np.array(frame), np.array(agent), np.array(position), 10,
                                    0.4))


def test_constant_velocity_is_exact_on_constant_velocity_motion():
    windows = build_windows(straight_line_recording(), "line")
    assert windows.n_windows == 3 * (30 - 20 + 1)
    results = evaluate({"line": windows}, [ConstantVelocity("cv", 1), ConstantVelocity("cv3", 3)])
    for name in ("cv", "cv3"):
        assert results["scenes"]["line"][name]["ade"] == pytest.approx(0.0, abs=1e-12)
        assert results["scenes"]["line"][name]["fde"] == pytest.approx(0.0, abs=1e-12)
        assert results["scenes"]["line"][name]["collision_rate"] == 0.0
    assert "| line | 0.000/0.000 | 0.000/0.000 |" in format_table(results)


def test_sfmg_baseline_keeps_a_lone_walker_straight():
    recording = straight_line_recording(n_agents=1)
    windows = build_windows(recording, "line")
    prediction = SFMGBaseline().predict(windows)
    # A lone walker at its desired speed heading to its goal feels no force: it goes straight.
    result = evaluate({"line": windows}, [SFMGBaseline()])["scenes"]["line"]["sfmg"]
    assert result["ade"] < 1e-9
    assert prediction.forces.shape == (windows.n_scenes, 1, 12, 5, 2)
    np.testing.assert_allclose(prediction.forces[..., 4, :], 0.0, atol=1e-9)


def test_near_collision_hand_case():
    positions = np.zeros((2, 3, 2, 2))
    positions[0, 1, :, 0] = [0.05, 0.5]  # scene 0: agent 1 is 5 cm from agent 0 at step 0 only
    positions[0, 2, :, 0] = [3.0, 3.0]
    positions[1, :, :, 0] = np.array([0.0, 1.0, 2.0])[:, None]
    valid = np.ones((2, 3, 2), bool)
    assert near_collisions(positions, valid).tolist() == [[True, False], [False, False]]
    # Scene 0 has 2 targets, scene 1 one: (2 × ½ + 1 × 0) / 3.
    target = np.array([[True, True, False], [True, False, False]])
    assert near_collision_rate(positions, valid, target) == pytest.approx(1 / 3)
    # An invalid (absent) agent collides with nobody.
    valid[0, 1] = False
    assert near_collision_rate(positions, valid, target) == 0.0


def test_evaluate_cli_json_contract(data_root, tmp_path, capsys):
    out = tmp_path / "out.json"
    assert main(["evaluate", "--data-root", str(data_root), "--scenes", "eth,zara01,hotel",
                 "--predictors", "cv,cv3", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "| average |" in printed and "unavailable" in printed
    results = json.loads(out.read_text())
    assert results["protocol"] == {"obs": 8, "pred": 12, "step_s": 0.4, "name": "rollout"}
    assert set(results["scenes"]) == {"eth", "zara01"}
    assert results["unavailable"] == ["hotel"]
    for scene in ("eth", "zara01"):
        for name in ("cv", "cv3"):
            entry = results["scenes"][scene][name]
            assert set(entry) == {"ade", "fde", "windows", "collision_rate", "col1", "col2",
                                  "by_speed"}
            bands = entry["by_speed"]
            assert list(bands) == ["standing", "slow", "walking", "fast"]
            assert sum(band["windows"] for band in bands.values()) == entry["windows"]
            weighted = sum(band["ade"] * band["windows"] for band in bands.values()
                           if band["windows"])
            assert weighted / entry["windows"] == pytest.approx(entry["ade"])
    cv = results["average"]["cv"]
    assert cv["ade"] == pytest.approx((results["scenes"]["eth"]["cv"]["ade"]
                                       + results["scenes"]["zara01"]["cv"]["ade"]) / 2)
    # cv3 is much stronger on eth, weaker on zara01 (annotation noise).
    assert results["scenes"]["eth"]["cv3"]["ade"] < results["scenes"]["eth"]["cv"]["ade"] - 0.05
    assert results["scenes"]["zara01"]["cv3"]["ade"] > results["scenes"]["zara01"]["cv"]["ade"]


def test_evaluate_cli_errors(data_root, tmp_path, capsys, monkeypatch):
    assert main(["evaluate", "--data-root", str(data_root), "--predictors", "oracle"]) == 1
    assert "--predictors: unknown oracle" in capsys.readouterr().err
    assert main(["evaluate", "--data-root", str(tmp_path), "--scenes", "eth"]) == 1
    assert "none of eth is available" in capsys.readouterr().err
    monkeypatch.delenv("SFMGNET_DATA", raising=False)
    assert main(["evaluate"]) == 1
    assert "--data-root DIR or set SFMGNET_DATA" in capsys.readouterr().err


def test_plot_scene_cli(data_root, tmp_path, capsys):
    out = tmp_path / "eth.png"
    assert main(["plot-scene", "--data-root", str(data_root), "--scene", "eth",
                 "--frames", "4630:4880", "--out", str(out)]) == 0
    assert out.read_bytes()[:4] == b"\x89PNG" and out.stat().st_size > 50_000
    assert main(["plot-scene", "--data-root", str(data_root), "--scene", "eth",
                 "--frames", "1:2", "--out", str(out)]) == 1
    assert "no annotation of seq_eth" in capsys.readouterr().err
    assert main(["plot-scene", "--data-root", str(data_root), "--scene", "univ",
                 "--recording", "students02", "--frames", "1:2"]) == 1
    assert "no recording 'students02'" in capsys.readouterr().err


def test_network_predictor_runs_through_the_harness(tmp_path):
    import torch

    from sfmgnet.evaluate.registry import network_predictors
    from sfmgnet.nn.modules import SFMGNet
    from sfmgnet.nn.weights import load_network

    torch.manual_seed(0)
    path = tmp_path / "sfmgnet.pt"
    torch.save(SFMGNet().state_dict(), path)
    predictors = network_predictors(path)
    assert set(predictors) == {"sfmgnet", "sfmgnet-att", "sfmgnet-abr", "sfmgnet-abrpr",
                               "sfmgnet-kinematic"}
    windows = build_windows(straight_line_recording(n_agents=3), "line")
    prediction = predictors["sfmgnet-att"].predict(windows)
    assert prediction.positions.shape == (windows.n_scenes, 3, 12, 2)
    assert np.isfinite(prediction.positions).all()
    assert not prediction.forces[..., 1:4, :].any()  # att: the goal module alone
    results = evaluate({"line": windows}, [predictors["sfmgnet"]])
    assert results["scenes"]["line"]["sfmgnet"]["windows"] == windows.n_windows
    with pytest.raises(FileNotFoundError, match="no such file"):
        load_network(tmp_path / "missing.pt")
    torch.save({"weights": torch.zeros(3)}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="does not hold SFMGNet weights"):
        load_network(tmp_path / "other.pt")


@pytest.mark.slow
def test_plot_case_cli(data_root, tmp_path, capsys):
    out, forces = tmp_path / "case.png", tmp_path / "forces.png"
    assert main(["plot-case", "--data-root", str(data_root), "--out", str(out),
                 "--out-forces", str(forces)]) == 0
    assert "observed from frame" in capsys.readouterr().out
    for path in (out, forces):
        assert path.read_bytes()[:4] == b"\x89PNG" and path.stat().st_size > 30_000
    assert main(["plot-case", "--data-root", str(data_root), "--focus", "5",
                 "--out", str(out), "--out-forces", str(forces)]) == 1
    assert "pedestrian 5 is not in the chosen scene" in capsys.readouterr().err
    assert main(["plot-case", "--data-root", str(data_root), "--frames", "1:10"]) == 1
    assert "no window of eth" in capsys.readouterr().err
