"""Trajnet++ interoperability: our windows written as Trajnet++ files read back as the same
windows, and the same predictions scored by Trajnet++'s own metrics (trajnetplusplustools,
the evaluator's loop of trajnetplusplusbaselines) and by ours agree to 1e-6: ADE, FDE, Col-I
and Col-II."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trajnetplusplustools as trajnet

from sfmgnet.cli import main
from sfmgnet.data import load_scene
from sfmgnet.data.trajnet import (
    TrajnetFormatError,
    read_trajnet,
    write_predictions,
    write_trajnet,
)
from sfmgnet.evaluate.harness import evaluate_windows
from sfmgnet.evaluate.predictors import ConstantVelocity, Prediction
from sfmgnet.evaluate.trajnet import predictions_as_trajnet, trajnet_windows, windows_as_trajnet
from sfmgnet.evaluate.windows import scene_windows


def trajnet_evaluator(ground_truth_file: Path, prediction_file: Path) -> dict[str, float]:
    """ADE, FDE, Col-I and Col-II as trajnetplusplusbaselines' trajnet_evaluator.py computes
    them, through trajnetplusplustools' reader and metrics."""
    gt_reader = trajnet.Reader(str(ground_truth_file), scene_type="paths")
    scenes_gt = list(gt_reader.scenes())
    sub = {scene_id: paths for scene_id, paths in
           trajnet.Reader(str(prediction_file), scene_type="paths").scenes()}
    ade = fde = 0.0
    col1 = col1_scenes = col2 = 0
    for scene_id, ground_truth in scenes_gt:
        primary = [t for t in sub[scene_id][0] if t.scene_id == scene_id]
        neighbours = [[t for t in path if t.scene_id == scene_id] for path in sub[scene_id][1:]]
        neighbours = [n for n in neighbours if n]
        assert [t.frame for t in ground_truth[0]][-12:] == [t.frame for t in primary]
        ade += trajnet.metrics.average_l2(ground_truth[0], primary, n_predictions=12)
        fde += trajnet.metrics.final_l2(ground_truth[0], primary)
        col2 += any(trajnet.metrics.collision(primary, ground_truth[j], n_predictions=12)
                    for j in range(1, len(ground_truth)))
        if neighbours:
            col1_scenes += 1
            col1 += any(trajnet.metrics.collision(primary, n, n_predictions=12)
                        for n in neighbours)
    n = len(scenes_gt)
    return {"ade": ade / n, "fde": fde / n, "col1": 100 * col1 / col1_scenes,
            "col2": 100 * col2 / n}


@pytest.fixture(scope="module")
def converted(data_root, tmp_path_factory):
    """60 zara01 windows (its busiest ones: collisions to count) as a Trajnet++ file."""
    windows = scene_windows(load_scene(data_root, "zara01"))
    busy = np.argsort(-windows.agent_mask.sum(axis=1), kind="stable")[:60]
    folder = tmp_path_factory.mktemp("trajnet")
    write_trajnet(folder / "zara01_busy.ndjson", windows_as_trajnet(windows.select(busy)))
    return windows.select(busy), folder


def test_written_windows_read_back_as_the_same_windows(converted):
    windows, folder = converted
    scenes = read_trajnet(folder / "zara01_busy.ndjson")
    back, usable = trajnet_windows(scenes, "zara01_busy")
    assert len(usable) == int(windows.target_mask.sum()) == back.n_scenes
    targets = np.nonzero(windows.target_mask)
    np.testing.assert_allclose(back.history[:, 0], windows.history[targets])
    np.testing.assert_allclose(back.future[:, 0], windows.future[targets])


class Wobbly:
    """Constant velocity turned by a fixed 40°: wrong enough to run into people."""

    name = "wobbly"

    def predict(self, windows):
        cv = ConstantVelocity("cv", 1).predict(windows).positions
        now = windows.history[:, :, -1:]
        c, s = np.cos(0.7), np.sin(0.7)
        d = cv - now
        return Prediction(now + np.stack([c * d[..., 0] - s * d[..., 1],
                                          s * d[..., 0] + c * d[..., 1]], axis=-1))


@pytest.mark.parametrize("predictor", [ConstantVelocity("cv", 1), ConstantVelocity("cv3", 3),
                                       Wobbly()], ids=lambda p: p.name)
@pytest.mark.slow
def test_our_scores_are_trajnets_to_1e6(converted, predictor, tmp_path):
    _, folder = converted
    truth = folder / "zara01_busy.ndjson"
    scenes = read_trajnet(truth)
    windows, usable = trajnet_windows(scenes, "zara01_busy")
    ours = evaluate_windows(windows, predictor)
    predicted = tmp_path / "predicted.ndjson"
    write_predictions(predicted, predictions_as_trajnet(windows, usable, scenes,
                                                        predictor.predict(windows).positions))
    theirs = trajnet_evaluator(truth, predicted)
    for key in ("ade", "fde", "col1", "col2"):
        assert ours[key] == pytest.approx(theirs[key], abs=1e-6), key
    if predictor.name == "wobbly":
        assert ours["col1"] > 0 and ours["col2"] > 0  # the test counts something


def test_evaluate_and_predict_trajnet_on_a_folder(converted, tmp_path, capsys):
    _, folder = converted
    assert main(["evaluate", "--format", "trajnet", "--data-root", str(folder),
                 "--predictors", "cv,cv3", "--json", str(tmp_path / "r.json")]) == 0
    printed = capsys.readouterr().out
    assert "Col-I / Col-II" in printed and "zara01_busy" in printed
    scores = json.loads((tmp_path / "r.json").read_text())["scenes"]["zara01_busy"]["cv"]
    assert {"ade", "fde", "col1", "col2"} <= set(scores)
    out = tmp_path / "out"
    assert main(["predict-trajnet", "--data-root", str(folder), "--out", str(out),
                 "--predictor", "cv"]) == 0
    written = trajnet.Reader(str(out / "zara01_busy.ndjson"), scene_type="paths")
    assert len(written.scenes_by_id) == scores["windows"]


def test_a_broken_line_names_the_file_and_line(tmp_path):
    path = tmp_path / "bad.ndjson"
    path.write_text('{"scene": {"id": 0, "p": 1, "s": 0, "e": 20}}\n\n{"track": {"f": 0}}\n')
    with pytest.raises(TrajnetFormatError, match=r"bad\.ndjson:3"):
        read_trajnet(path)
    assert main(["evaluate", "--format", "trajnet", "--data-root", str(tmp_path)]) == 1
