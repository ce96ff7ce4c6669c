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
