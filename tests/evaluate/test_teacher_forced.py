"""The paper's teacher-forced protocol: it hands every step the true velocity, so it scores
what a forecast could not know; it must never be mistaken for the rollout."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from sfmgnet.data.base import Recording, Tracks
from sfmgnet.evaluate.harness import evaluate
from sfmgnet.evaluate.network_predictor import SFMGNetPredictor
from sfmgnet.evaluate.predictors import ConstantVelocity
from sfmgnet.evaluate.teacher_forced import (
    TeacherForcedConstantVelocity,
    TeacherForcedSFMGNet,
    true_velocities,
)
from sfmgnet.evaluate.windows import build_windows
from sfmgnet.nn.modules import SFMGNet


def turning_recording(n_steps: int = 30) -> Recording:
    """Two walkers on circles (radius 6 m, 1.2 m/s), 3 m apart, annotated every 0.4 s."""
    frame, agent, position = [], [], []
    for a in range(2):
        for k in range(n_steps):
            angle = 1.2 * 0.4 * k / 6.0
            frame.append(10 * k)
            agent.append(a + 1)
            position.append([6.0 * np.sin(angle), 6.0 * (1 - np.cos(angle)) + 3.0 * a])
    return Recording("turn", Tracks(np.array(frame), np.array(agent), np.array(position), 10,
                                    0.4))


def test_true_velocities_are_central_differences_around_the_previous_step():
    windows = build_windows(turning_recording(), "turn")
    velocity, known = true_velocities(windows)
    assert known[windows.target_mask].all()
    truth = np.concatenate([windows.history, windows.future], axis=2)
    np.testing.assert_allclose(velocity[:, :, 3], (truth[:, :, 11] - truth[:, :, 9]) / 0.8)


def test_teacher_forced_cv_beats_honest_cv_by_knowing_the_future():
    windows = build_windows(turning_recording(), "turn")
    results = evaluate({"turn": windows}, [ConstantVelocity("cv", 1)])
    forced = evaluate({"turn": windows}, [TeacherForcedConstantVelocity()])
    honest, leaked = results["scenes"]["turn"]["cv"], forced["scenes"]["turn"]["cv"]
    assert leaked["ade"] < 0.2 * honest["ade"], (leaked, honest)


@pytest.mark.slow
def test_teacher_forced_network_depends_on_the_future_and_the_rollout_does_not():
    torch.manual_seed(0)
    net = SFMGNet().double().eval()
    windows = build_windows(turning_recording(), "turn")
    shifted = replace(windows, future=windows.future + np.array([0.0, 0.5]))
    rollout = SFMGNetPredictor(net, goal_source="heading3")
    np.testing.assert_allclose(rollout.predict(windows).positions,
                               rollout.predict(shifted).positions)
    forced = TeacherForcedSFMGNet(net, goal_source="heading3")
    a, b = forced.predict(windows).positions, forced.predict(shifted).positions
    assert a.shape == (windows.n_scenes, windows.agent_mask.shape[1], 12, 2)
    assert np.abs(a - b).max() > 0.01
    assert np.isfinite(a).all()


def test_the_cli_labels_the_protocol(data_root, capsys):
    from sfmgnet.cli import main

    assert main(["evaluate", "--data-root", str(data_root), "--scenes", "eth",
                 "--predictors", "cv", "--protocol", "teacher-forced"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("TEACHER-FORCED")
    assert main(["evaluate", "--data-root", str(data_root), "--scenes", "eth",
                 "--predictors", "cv3", "--protocol", "teacher-forced"]) == 1
    assert "unknown cv3 under the teacher-forced protocol" in capsys.readouterr().err
