"""``sfmgnet plot-calibration`` draws the reliability curves of evaluate's JSON and refuses, in
one line naming the input, what it cannot draw; ``sfmgnet calibrate-spread`` names what is
missing; ``evaluate --predictors cv-spread`` needs a spread beside the weights."""

from __future__ import annotations

import json
import re
import shutil

import numpy as np

from sfmgnet.cli import main
from sfmgnet.evaluate.spread import spread_scores
from sfmgnet.uncertainty import position_covariance
from tests.test_uncertainty import _batch, calibration, walkers


def evaluate_json(path, scale: float) -> None:
    """An evaluate-shaped result whose spread is ``scale`` × the truth's own covariance."""
    rng = np.random.default_rng(0)
    window, positions = walkers(3000)
    sigma = position_covariance(calibration(), window, positions)
    truth = positions + rng.standard_normal(positions.shape) * np.sqrt(
        np.stack([sigma[..., 0], sigma[..., 2]], -1))
    scores = spread_scores(positions[:, None], scale * sigma[:, None], _batch(truth))
    path.write_text(json.dumps({"scenes": {"synthetic": {"model": {"spread": scores},
                                                         "cv": {"ade": 1.0}}}}))


def test_plot_calibration_draws_every_predictor_with_a_spread(tmp_path, capsys):
    evaluate_json(tmp_path / "a.json", 1.0)
    evaluate_json(tmp_path / "b.json", 0.3)
    out = tmp_path / "figure" / "calibration.png"
    assert main(["plot-calibration", str(tmp_path / "a.json"), str(tmp_path / "b.json"),
                 "--out", str(out)]) == 0
    assert out.stat().st_size > 10_000
    assert str(out) in capsys.readouterr().out


def test_plot_calibration_refuses_what_it_cannot_draw(tmp_path, capsys):
    (tmp_path / "bad.json").write_text("{not json")
    (tmp_path / "none.json").write_text(json.dumps({"scenes": {"eth": {"cv": {"ade": 1}}}}))
    for name, message in [("bad.json", "results: .*bad.json: not the JSON of `sfmgnet "
                                       "evaluate`"),
                          ("none.json", "results: no predictor with a spread")]:
        assert main(["plot-calibration", str(tmp_path / name),
                     "--out", str(tmp_path / "x.png")]) == 1
        error = capsys.readouterr().err
        assert error.count("\n") == 1 and re.search(message, error), error


def test_cv_spread_needs_a_spread_beside_the_weights(tmp_path, capsys, data_root):
    for name in ("sfmgnet.pt", "sfmgnet.train.json"):
        shutil.copy(f"models/{name}", tmp_path / name)
    assert main(["evaluate", "--data-root", str(data_root), "--scenes", "eth",
                 "--predictors", "cv-spread", "--model", str(tmp_path / "sfmgnet.pt")]) == 1
    error = capsys.readouterr().err
    assert "--model: cv-spread:" in error and "sfmgnet calibrate-spread" in error, error
