"""Scoring on Ray Data gives the single process's results: the same numbers in the same
order, on a local Ray with 2 CPUs (the CI machine's), for evaluate and score."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest
import ray  # the [scale] extra: `make test` installs it, so a missing Ray fails here

from sfmgnet.cli import main
from sfmgnet.data import load_scene
from sfmgnet.evaluate.harness import evaluate
from sfmgnet.evaluate.ray_predictions import (
    PredictorSpec,
    RayScoring,
    cut_into_blocks,
    gathered_predictors,
)
from sfmgnet.evaluate.registry import build_predictors
from sfmgnet.evaluate.windows import scene_windows

pytestmark = pytest.mark.slow
NAMES = ("cv", "cv3", "cv-spread", "sfmgnet-onnx")


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def scenes(data_root: Path):
    return {name: scene_windows(load_scene(data_root, name)) for name in ("eth", "zara01")}


def test_blocks_cover_every_entry_once_in_order(scenes):
    blocks = cut_into_blocks(scenes, 50)
    for name, windows in scenes.items():
        mine = [b for b in blocks if b.scene == name]
        assert mine[0].start == 0 and mine[-1].stop == windows.n_scenes
        assert all(a.stop == b.start for a, b in itertools.pairwise(mine))
        assert max(b.stop - b.start for b in mine) == 50


def test_predictions_gathered_from_ray_are_the_single_process_ones(local_ray, scenes):
    local, _ = build_predictors(list(NAMES))
    # 37 entries a block: blocks of uneven size, several per actor, the last one short.
    remote = gathered_predictors(scenes, PredictorSpec(NAMES), RayScoring("local", 2, 37))
    for here, there in zip(local, remote, strict=True):
        assert here.name == there.name
        for windows in scenes.values():
            mine, theirs = here.predict(windows), there.predict(windows)
            np.testing.assert_allclose(theirs.positions, mine.positions, rtol=0, atol=1e-12)
            assert (mine.covariance is None) == (theirs.covariance is None)
            if mine.covariance is not None:
                np.testing.assert_allclose(theirs.covariance, mine.covariance, rtol=0,
                                           atol=1e-12)
    assert (json.dumps(evaluate(scenes, remote)) == json.dumps(evaluate(scenes, local)))


def test_evaluate_and_score_cli_with_ray_equal_without(local_ray, data_root, tmp_path,
                                                       capsys):
    common = ["--data-root", str(data_root), "--scenes", "zara01"]
    main(["evaluate", *common, "--predictors", "cv,sfmgnet-onnx", "--json",
          str(tmp_path / "plain.json")])
    main(["evaluate", *common, "--predictors", "cv,sfmgnet-onnx", "--json",
          str(tmp_path / "ray.json"), "--ray", "local", "--ray-block-entries", "64"])
    assert (json.loads((tmp_path / "ray.json").read_text())
            == json.loads((tmp_path / "plain.json").read_text()))
    import pyarrow.parquet as pq

    main(["score", *common, "--out", str(tmp_path / "plain.parquet")])
    main(["score", *common, "--out", str(tmp_path / "ray.parquet"), "--ray", "local"])
    plain, there = (pq.read_table(tmp_path / f"{n}.parquet") for n in ("plain", "ray"))
    assert plain.num_rows > 50_000 and plain.schema.equals(there.schema)
    # The same rows in the same order; the numbers to 1e-12 (Ray's blocks are graph calls of
    # other shapes than the single process's, whose kernels may round differently).
    for name in plain.column_names:
        mine, theirs = plain[name].to_numpy(), there[name].to_numpy()
        if mine.dtype.kind == "f":
            np.testing.assert_allclose(theirs, mine, rtol=0, atol=1e-12, err_msg=name)
        else:
            np.testing.assert_array_equal(theirs, mine, err_msg=name)
    assert "on Ray local" in capsys.readouterr().out


def test_an_empty_scene_beside_others_gets_empty_predictions(local_ray, scenes):
    some = {"empty": scenes["zara01"].select(np.arange(0)),
            "few": scenes["zara01"].select(np.arange(5))}
    (remote,) = gathered_predictors(some, PredictorSpec(("cv",)), RayScoring("local", 2, 2))
    slots = some["empty"].agent_mask.shape[1]
    assert remote.predict(some["empty"]).positions.shape == (0, slots, 12, 2)
    (local,), _ = build_predictors(["cv"])
    np.testing.assert_array_equal(remote.predict(some["few"]).positions,
                                  local.predict(some["few"]).positions)


def test_ray_refuses_what_it_does_not_predict(data_root, capsys):
    assert main(["evaluate", "--data-root", str(data_root), "--scenes", "zara01",
                 "--predictors", "cv", "--modes", "3", "--ray", "local"]) == 1
    assert "--ray: not with --modes" in capsys.readouterr().err
