"""``sfmgnet score`` on recordings without a future: observation windows, Parquet and
Trajnet++ out, and clear errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sfmgnet.cli import main
from sfmgnet.data import load_scene
from sfmgnet.evaluate.windows import (
    MIN_HISTORY_STEPS,
    OBSERVED_STEPS,
    observation_windows,
    scene_windows,
)


def test_observation_windows_hold_every_protocol_window_with_its_history(data_root):
    scene = load_scene(data_root, "zara01")
    scored, observed = scene_windows(scene), observation_windows(scene)
    assert not observed.future_mask.any()
    # Everyone annotated at the last two observed steps is a target.
    last_two = observed.history_mask[:, :, OBSERVED_STEPS - MIN_HISTORY_STEPS:].all(axis=2)
    np.testing.assert_array_equal(observed.target_mask, last_two & observed.agent_mask)
    row_of = {(r, int(f)): i for i, (r, f) in enumerate(zip(observed.recording,
                                                            observed.start_frame, strict=True))}
    for s, a in zip(*np.nonzero(scored.target_mask), strict=True):
        i = row_of[(scored.recording[s], int(scored.start_frame[s]))]
        slot = int(np.flatnonzero(observed.agent_id[i] == scored.agent_id[s, a])[0])
        assert observed.target_mask[i, slot]
        np.testing.assert_array_equal(observed.history[i, slot], scored.history[s, a])
    assert observed.n_windows > scored.n_windows  # people seen without 12 future steps too


def test_score_a_tracks_file_as_trajnet(tmp_path: Path, capsys):
    rows = [f"{10 * k} {p} {0.5 * k + p} {0.1 * p}" for k in range(12) for p in (1, 2)]
    (tmp_path / "robot_log.txt").write_text("\n".join(rows) + "\n")
    main(["score", "--tracks", str(tmp_path / "robot_log.txt"), "--predictor", "cv",
          "--out", str(tmp_path / "out.ndjson")])
    lines = [json.loads(line) for line in (tmp_path / "out.ndjson").read_text().splitlines()]
    scenes = [r["scene"] for r in lines if "scene" in r]
    tracks = [r["track"] for r in lines if "track" in r]
    # Every frame from the second on is a "now" of both walkers (two observations suffice),
    # the first 2.8 s of the file included.
    assert len(scenes) == 2 * 11
    assert len(tracks) == len(scenes) * 2 * 12
    assert scenes[0]["s"] == 0 and scenes[0]["e"] == 130
    first = [t for t in tracks if t["scene_id"] == 0 and t["p"] == scenes[0]["p"]]
    assert [t["f"] for t in first] == list(range(20, 140, 10))
    # cv of a walker at 0.5 m a step, seen at frames 0 and 10: 0.5 m further each step.
    assert first[0]["x"] == pytest.approx(1.0 + scenes[0]["p"])
    assert "22 targets at 11 frames of robot_log" in capsys.readouterr().out


@pytest.mark.parametrize("argv, message", [
    (["--scenes", "zara01", "--out", "x.csv"], "--out: .csv"),
    (["--out", "x.parquet"], "nothing to score"),
    (["--tracks", "missing.txt", "--out", "x.parquet"], "--tracks: no such file"),
    (["--scenes", "nowhere", "--out", "x.parquet"], "--scenes: "),
    (["--scenes", "zara01", "--predictor", "nope", "--out", "x.parquet"], "--predictor: "),
    (["--scenes", "zara01", "--onnx-model", "no.onnx", "--out", "x.parquet"],
     "--onnx-model: "),
])
def test_score_errors_name_the_flag(argv, message, data_root, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("SFMGNET_DATA", str(data_root))
    argv = [str(tmp_path / a) if a.startswith(("x.", "missing", "no.")) else a for a in argv]
    assert main(["score", *argv]) == 1
    assert message in capsys.readouterr().err
