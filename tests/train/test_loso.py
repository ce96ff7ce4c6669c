"""Leave one scene out over several seeds (sfmgnet.train.loso): the mean and spread."""

from __future__ import annotations

import pytest

from sfmgnet.train.loso import mean_over_seeds


def test_numbers_are_averaged_with_their_spread_and_the_rest_kept():
    rows = [{"ade": 0.5, "fde": 1.0, "windows": 10, "by_speed": {"standing": {"ade": 0.1}},
             "name": "a"},
            {"ade": 0.7, "fde": 1.2, "windows": 10, "by_speed": {"standing": {"ade": 0.3}},
             "name": "a"}]
    merged = mean_over_seeds(rows)
    assert merged["ade"] == pytest.approx(0.6) and merged["fde"] == pytest.approx(1.1)
    assert merged["sd"]["ade"] == pytest.approx(0.1414213, rel=1e-5)
    assert merged["sd"]["windows"] == 0.0 and merged["windows"] == 10
    assert merged["by_speed"]["standing"]["ade"] == pytest.approx(0.2)
    assert merged["by_speed"]["standing"]["sd"]["ade"] == pytest.approx(0.1414213, rel=1e-5)
    assert merged["name"] == "a"


def test_one_seed_has_no_spread():
    assert mean_over_seeds([{"ade": 0.5}]) == {"ade": 0.5, "sd": {"ade": 0.0}}


@pytest.mark.slow
def test_resume_scores_the_model_trained_before_and_only_one_trained_exactly_so(
        data_root, tmp_path):
    from dataclasses import replace
    from pathlib import Path

    import numpy as np

    from sfmgnet.data import load_scene
    from sfmgnet.evaluate.windows import scene_windows
    from sfmgnet.train.loso import reusable_fold_card, seed_folder, train_and_score
    from sfmgnet.train.real import RealTrainConfig

    scenes = {name: scene_windows(load_scene(data_root, name)).select(np.arange(0, 300, 10))
              for name in ("eth", "zara01")}
    init = Path("models/sfmgnet-synthetic.pt")
    config = RealTrainConfig(steps=2, entries_per_scene=4, validate_every=1)
    trained, record = train_and_score("eth", 0, scenes, init, config, tmp_path)
    assert record["reused"] is False
    training = {"zara01": scenes["zara01"]}
    folder = seed_folder(tmp_path, "eth", 0)
    assert reusable_fold_card(folder, training, init, replace(config, seed=0)) is not None
    again, reused = train_and_score("eth", 0, scenes, init, config, tmp_path, resume=True)
    assert reused["reused"] is True and reused["goal_source"] == record["goal_source"]
    assert again["sfmgnet"]["ade"] == trained["sfmgnet"]["ade"]
    assert again["sfmgnet"]["fde"] == trained["sfmgnet"]["fde"]
    # Another seed, other settings or other training windows are not the model asked for.
    assert reusable_fold_card(folder, training, init, replace(config, seed=1)) is None
    assert reusable_fold_card(folder, training, init, replace(config, seed=0, lr=1e-4)) is None
    fewer = {"zara01": scenes["zara01"].select(np.arange(5))}
    assert reusable_fold_card(folder, fewer, init, replace(config, seed=0)) is None
    (folder / "sfmgnet.pt").write_bytes(b"not the weights the card names")
    assert reusable_fold_card(folder, training, init, replace(config, seed=0)) is None
