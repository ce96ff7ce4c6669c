"""The crossing-passageways geometry."""

from __future__ import annotations

import numpy as np

from sfmgnet.config import CrossingConfig
from sfmgnet.sim.crossing import crossing_walls, is_walkable, segments_intersect, start_zones


def test_walls_close_the_plus_shape():
    walls = crossing_walls(CrossingConfig())
    assert walls.shape == (12, 2, 2)
    # Every wall end point is shared by exactly two walls: the outline is closed.
    ends = np.round(walls.reshape(-1, 2), 9)
    _, counts = np.unique(ends, axis=0, return_counts=True)
    assert (counts == 2).all()


def test_walkable_region_and_line_of_sight():
    cfg = CrossingConfig()
    points = np.array([[0.0, 0.0], [7.0, 1.0], [7.0, 3.0], [3.0, 3.0], [-1.0, -7.5]])
    assert is_walkable(points, cfg, 0.0).tolist() == [True, True, False, False, True]
    walls = crossing_walls(cfg)
    # Straight across the crossing is in sight; around the corner is not.
    assert not segments_intersect(np.array([7.0, 0.0]), np.array([[-3.0, 0.0]]), walls)[0]
    assert segments_intersect(np.array([7.0, 0.0]), np.array([[0.0, 7.0]]), walls)[0]


def test_start_zones_lie_at_the_four_ends():
    zones = start_zones(CrossingConfig())
    centres = zones.mean(axis=1)
    np.testing.assert_allclose(np.abs(centres).max(axis=1), 6.75)
    for zone in zones:
        assert is_walkable(zone, CrossingConfig(), 0.5).all()
