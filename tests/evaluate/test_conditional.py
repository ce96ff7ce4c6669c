"""The conditional protocol (sfmgnet.evaluate.conditional) on a real scene."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sfmgnet.config import GoalConfig
from sfmgnet.data import load_scene
from sfmgnet.evaluate.conditional import (
    CONDITION_RADIUS_M,
    _copies,
    conditional_errors,
    conditional_pairs,
    conditional_positions,
    conditional_summary,
    partner_in_group,
)
from sfmgnet.evaluate.graph_predictor import network_inputs
from sfmgnet.evaluate.registry import network_predictors
from sfmgnet.evaluate.windows import scene_windows


@pytest.fixture(scope="module")
def eth(data_root):
    windows = scene_windows(load_scene(data_root, "eth"))
    return windows.select(np.arange(120, 220))  # a stretch with crowds and groups


def test_each_conditioned_target_gets_its_nearest_partner_within_a_metre(eth):
    pairs = conditional_pairs(eth)
    assert len(pairs) > 20
    known = eth.future_mask.all(axis=-1) & eth.agent_mask
    conditioned = set(zip(pairs.entry.tolist(), pairs.target.tolist(), strict=True))
    for s, a in zip(*np.nonzero(eth.target_mask), strict=True):
        gaps = np.linalg.norm(eth.future[s, a][None] - eth.future[s], axis=-1).min(axis=-1)
        gaps[~known[s]] = np.inf
        gaps[a] = np.inf
        assert ((s, a) in conditioned) == (gaps.min() < CONDITION_RADIUS_M)
    for s, a, b in zip(pairs.entry, pairs.target, pairs.partner, strict=True):
        gaps = np.linalg.norm(eth.future[s, a][None] - eth.future[s], axis=-1).min(axis=-1)
        gaps[~known[s]] = np.inf
        gaps[a] = np.inf
        assert b == gaps.argmin() and known[s, b] and b != a


def test_a_stride_keeps_exactly_the_pairs_of_every_kth_start_frame(eth):
    every = conditional_pairs(eth)
    strided = conditional_pairs(eth, stride=4)
    kept = every.entry % 4 == 0
    assert 0 < len(strided) < len(every)
    np.testing.assert_array_equal(strided.entry, every.entry[kept])
    np.testing.assert_array_equal(strided.target, every.target[kept])
    np.testing.assert_array_equal(strided.partner, every.partner[kept])
    with pytest.raises(ValueError, match="stride"):
        conditional_pairs(eth, stride=0)


def test_a_partner_is_a_group_mate_exactly_when_both_rows_carry_one_group(eth):
    pairs = conditional_pairs(eth)
    in_group = partner_in_group(eth, pairs)
    assert 0 < in_group.sum() < len(pairs)  # this stretch has both kinds
    for s, a, b, mate in zip(pairs.entry, pairs.target, pairs.partner, in_group, strict=True):
        g = eth.group_id[s, a]
        assert mate == (g >= 0 and g == eth.group_id[s, b])


def test_the_summary_of_a_subset_is_its_own_mean(eth):
    pairs = conditional_pairs(eth)
    plain = np.repeat(eth.future[:, :, -1:], 12, axis=2)  # standing at the endpoint
    conditioned = eth.future[pairs.entry, pairs.target] + 0.1  # 0.1 m off everywhere
    e = conditional_errors(eth, pairs, plain, conditioned)
    chosen = partner_in_group(eth, pairs)
    part = conditional_summary(e, chosen, eth.n_scenes)
    assert part["targets"] == chosen.sum()
    np.testing.assert_allclose(part["ade_with"], np.hypot(0.1, 0.1))
    assert part["ade_without"] == pytest.approx(e.ade_without[chosen].mean())
    assert conditional_summary(e, None, eth.n_scenes)["targets"] == len(pairs)


def test_a_copy_gives_only_the_partner_its_true_future(eth):
    pairs = conditional_pairs(eth)
    inputs = network_inputs(eth, GoalConfig(), "heading3", "full", 29)
    copies = _copies(inputs, eth, pairs, slice(0, 10))
    for row in range(10):
        s, b = pairs.entry[row], pairs.partner[row]
        assert copies["plan_mask"][row].sum() == 1 and copies["plan_mask"][row, b]
        np.testing.assert_array_equal(copies["plan"][row, b], eth.future[s, b])
        width = copies["window"].shape[1]
        np.testing.assert_array_equal(copies["window"][row], inputs["window"][s, :width])


def test_a_model_with_every_force_off_cannot_use_a_plan(eth):
    predictor = network_predictors(Path("models/sfmgnet.pt"))["sfmgnet-kinematic"]
    pairs = conditional_pairs(eth)
    plain = predictor.predict(eth).positions
    errors = conditional_errors(eth, pairs, plain, conditional_positions(predictor, eth, pairs))
    np.testing.assert_allclose(errors.ade_with, errors.ade_without, atol=1e-12)
    np.testing.assert_allclose(errors.fde_with, errors.fde_without, atol=1e-12)


def _cell(ratio: float, targets: int) -> dict:
    interval = {"ratio": ratio, "low": ratio - 0.05, "high": ratio + 0.05}
    return {"targets": targets, "ade_without": 1.0, "ade_with": ratio, "fde_without": 2.0,
            "fde_with": 2 * ratio, "ade_ratio": interval, "fde_ratio": interval}


def test_the_table_over_seeds_keeps_the_partner_split_and_its_spread():
    from sfmgnet.cli.conditional import conditional_over_seeds, format_conditional

    runs = [{"conditional": {"eth": {"targets": 10, "targets_with_group_mate": 6, "sfmgnet": {
        **_cell(ratio, 10), "by_partner": {"group-mate": _cell(ratio - 0.1, 6),
                                           "stranger": _cell(1.0, 4)}}}}}
        for ratio in (0.8, 0.9)]
    table = conditional_over_seeds(runs)["eth"]
    assert set(table) == {"sfmgnet", "sfmgnet, partner a group-mate",
                          "sfmgnet, partner a stranger"}
    assert table["sfmgnet"]["ade_ratio"] == pytest.approx(0.85)
    assert table["sfmgnet"]["ade_ratio_sd"] == pytest.approx(np.std([0.8, 0.9], ddof=1))
    assert table["sfmgnet, partner a group-mate"]["targets"] == 6
    assert table["sfmgnet, partner a stranger"]["ade_ratio_sd"] == 0.0
    printed = format_conditional(runs[0]["conditional"])
    assert "| eth | 4 | sfmgnet, partner a stranger | 1.000 → 1.000 |" in printed
