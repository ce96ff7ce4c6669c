"""The synthetic crowd over a full default simulation (1000 runs x 30 s at 0.1 s), and its file."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
import torch

from sfmgnet.config import CrowdConfig, SFMGParams
from sfmgnet.contract import FORCE_COMPONENTS
from sfmgnet.physics.geometry import nearest_obstacle_point
from sfmgnet.sim.crossing import crossing_walls, is_walkable, segments_intersect, start_zones
from sfmgnet.sim.crowd import SyntheticCrowd, generate_crowd


@pytest.fixture(scope="module")
def crowd() -> SyntheticCrowd:
    """The default crowd of `sfmgnet simulate` (about 10 s on 2 cores)."""
    return generate_crowd(CrowdConfig(), SFMGParams())


def test_shape_and_counts(crowd):
    cfg = CrowdConfig()
    assert crowd.position.shape == (1000, 300, 10, 2)
    assert crowd.forces.shape == (1000, 300, 10, len(FORCE_COMPONENTS), 2)
    agents = crowd.agent_mask.sum(axis=1)
    assert agents.min() == cfg.min_agents and agents.max() == cfg.max_agents
    # Every agent slot in use is active at t = 0, none of the padding ever is.
    assert np.array_equal(crowd.active[:, 0], crowd.agent_mask)
    assert not crowd.active[~np.broadcast_to(crowd.agent_mask[:, None], crowd.active.shape)].any()


@pytest.mark.slow
def test_no_agent_ends_up_in_or_beyond_a_wall(crowd):
    walls = crossing_walls(CrowdConfig().crossing)
    active = crowd.active
    positions = crowd.position[active]
    assert is_walkable(positions, CrowdConfig().crossing, clearance_m=0.0).all()
    # ... nor does any step cross a wall between two recorded positions.
    moving = active[:, 1:] & active[:, :-1]
    before, after = crowd.position[:, :-1][moving], crowd.position[:, 1:][moving]
    crossed = segments_intersect(before, after, walls) if len(before) else np.array([])
    assert not crossed.any()
    pos = torch.as_tensor(crowd.position.reshape(crowd.n_runs, -1, 2))
    near = nearest_obstacle_point(pos, torch.as_tensor(crowd.segments),
                                  torch.as_tensor(crowd.segment_mask),
                                  torch.as_tensor(crowd.circles),
                                  torch.as_tensor(crowd.circle_mask))
    distance = near.distance.reshape(crowd.active.shape).numpy()[active]
    assert distance.min() > 0.2  # measured: 0.48 m with the default parameters


def test_agents_reach_their_goals(crowd):
    arrived = crowd.arrived_step[crowd.agent_mask] >= 0
    runs_all_arrived = ((crowd.arrived_step >= 0) | ~crowd.agent_mask).all(axis=1)
    # Measured with the defaults: 100% of agents, 100% of runs.
    assert arrived.mean() >= 0.95
    assert runs_all_arrived.mean() >= 0.90
    # Whoever arrived left near its goal, and is inactive from then on.
    run, slot = np.nonzero((crowd.arrived_step >= 0) & crowd.agent_mask)
    last = crowd.arrived_step[run, slot] - 1
    gap = np.linalg.norm(crowd.position[run, last, slot] - crowd.goal[run, slot], axis=-1)
    assert gap.max() < 0.3 + 1.3 * 1.9 * 0.1  # goal radius + one step at the top speed
    assert not crowd.active[run, np.minimum(last + 1, 299), slot][last + 1 < 300].any()


def test_components_add_up_to_the_recorded_acceleration(crowd):
    np.testing.assert_allclose(crowd.forces.sum(axis=3), crowd.total, atol=1e-5, rtol=0)
    # Inactive agents feel nothing; the noise component is zero at the default noise_std = 0.
    assert not crowd.forces[~crowd.active].any()
    assert not crowd.force("noise").any()
    for name in ("goal", "obstacle", "pedestrian", "group"):
        assert np.abs(crowd.force(name)[crowd.active]).mean() > 1e-3, name


def test_motion_follows_the_recorded_acceleration_and_speed_clamp(crowd):
    dt = 0.1
    both = crowd.active[:, 1:] & crowd.active[:, :-1]
    v_next = crowd.velocity[:, 1:][both]
    # Semi-implicit Euler: x(t+1) = x(t) + v(t+1) dt
    np.testing.assert_allclose(crowd.position[:, :-1][both] + v_next * dt,
                               crowd.position[:, 1:][both], atol=1e-4, rtol=0)
    # v(t+1) = clamp(v(t) + a(t) dt): equal to the unclamped update wherever under the cap.
    speed = np.linalg.norm(crowd.velocity, axis=-1)
    cap = np.broadcast_to(1.3 * crowd.desired_speed[:, None, :], speed.shape)
    assert (speed[crowd.active] <= cap[crowd.active] * (1 + 1e-5)).all()
    unclamped = crowd.velocity[:, :-1][both] + crowd.total[:, :-1][both] * dt
    under = np.linalg.norm(unclamped, axis=-1) < cap[:, 1:][both]
    np.testing.assert_allclose(v_next[under], unclamped[under], atol=1e-4, rtol=0)


def test_groups_start_together_and_share_a_destination(crowd):
    zones = start_zones(CrowdConfig().crossing)
    has_group = (crowd.group_id >= 0).any(axis=1)
    assert 0.4 < has_group.mean() < 0.6  # probability 0.5
    for run in np.flatnonzero(has_group)[:200]:
        members = np.flatnonzero(crowd.group_id[run] >= 0)
        assert 2 <= len(members) <= 4
        assert np.ptp(crowd.goal[run, members], axis=0).max() == 0
        start = crowd.position[run, 0, members]
        inside = [((z[0] <= start) & (start <= z[1])).all(axis=1) for z in zones]
        assert any(zone_hits.all() for zone_hits in inside)


def test_destinations_are_7_to_10_m_away_in_sight(crowd):
    walls = crossing_walls(CrowdConfig().crossing)
    start = crowd.position[:, 0][crowd.agent_mask]
    goal = crowd.goal[crowd.agent_mask]
    distance = np.linalg.norm(goal - start, axis=1)
    # Group members share the anchor's destination, so theirs may be off by the group spread.
    solo = (crowd.group_id < 0)[crowd.agent_mask]
    assert distance[solo].min() >= 7.0 - 1e-5 and distance[solo].max() <= 10.0 + 1e-5
    assert distance.min() >= 7.0 - 0.9 and distance.max() <= 10.0 + 0.9
    assert not segments_intersect(start[solo], goal[solo], walls).any()
    speeds = crowd.desired_speed[crowd.agent_mask]
    assert 1.2 < speeds.mean() < 1.4 and speeds.min() >= 0.6 and speeds.max() <= 1.9


def test_split_is_50_25_25_by_run_and_deterministic(crowd):
    sizes = [len(crowd.runs_in(name)) for name in ("train", "dev", "test")]
    assert sizes == [500, 250, 250]
    assert len(set(np.concatenate([crowd.runs_in(n) for n in ("train", "dev", "test")]))) == 1000
    with pytest.raises(ValueError, match="split"):
        crowd.runs_in("validation")


def test_metadata_records_how_it_was_made(crowd):
    meta = crowd.metadata
    assert meta["seed"] == 0
    assert meta["crowd"]["n_sims"] == 1000 and meta["crowd"]["dt_s"] == 0.1
    assert meta["sfmg"]["tau"] == 0.5
    assert meta["force_components"] == list(FORCE_COMPONENTS)
    assert len(meta["code_sha256"]) == 64 and len(meta["content_sha256"]) == 64


def test_same_seed_gives_identical_bytes_and_another_seed_does_not(tmp_path):
    cfg = CrowdConfig(n_sims=12, duration_s=3.0)
    paths = []
    for name, seed in (("a", 7), ("b", 7), ("c", 8)):
        path = tmp_path / f"{name}.npz"
        generate_crowd(CrowdConfig(**{**cfg.to_dict(), "seed": seed,
                                      "crossing": cfg.crossing}), SFMGParams()).save(path)
        paths.append(hashlib.sha256(path.read_bytes()).hexdigest())
    assert paths[0] == paths[1]
    assert paths[0] != paths[2]


def test_file_round_trip_and_corruption_is_detected(tmp_path):
    original = generate_crowd(CrowdConfig(n_sims=6, duration_s=2.0, seed=3),
                              SFMGParams(noise_std=0.2))
    path = tmp_path / "crowd.npz"
    original.save(path)
    loaded = SyntheticCrowd.load(path)
    for name, array in original.arrays().items():
        np.testing.assert_array_equal(loaded.arrays()[name], array, err_msg=name)
    assert loaded.metadata == original.metadata
    assert loaded.force("noise")[loaded.active].std() == pytest.approx(0.2, rel=0.2)
    # Same arrays, tampered positions: the content hash catches it.
    arrays = dict(np.load(path))
    arrays["position"] = arrays["position"] + 1.0
    np.savez(tmp_path / "tampered.npz", **arrays)
    with pytest.raises(ValueError, match="content hash"):
        SyntheticCrowd.load(tmp_path / "tampered.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ValueError, match="missing"):
        SyntheticCrowd.load(tmp_path / "other.npz")


@pytest.mark.parametrize("bad", [{"n_sims": 0}, {"min_agents": 5, "max_agents": 3},
                                 {"group_probability": 1.5}, {"dt_s": 0.0}])
def test_crowd_config_rejects_bad_values(bad):
    with pytest.raises(ValueError, match="CrowdConfig"):
        CrowdConfig(**bad)
