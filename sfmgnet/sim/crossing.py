"""The "crossing passageways" environment and the draw of one run's agents (paper section 5.1).

Two perpendicular corridors cross at the origin; each arm is closed by an end wall, so the
environment is closed. Walls are line segments. Agents start in one of four start zones at the
corridor ends; each destination lies 7–10 m from its start, inside the corridors and in
straight line of sight of the start (an agent of the social force model has no path planner, so a
destination around a corner would leave it pressed against the wall). With probability 0.5 a run
has one group of 2–4 members who start together and share a destination.

numpy only: this draws initial conditions; the simulation itself is batched torch code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sfmgnet.config import CrossingConfig, CrowdConfig
from sfmgnet.contract import NO_GROUP

#: Candidates drawn at once when rejection-sampling a position.
_CANDIDATES_PER_DRAW = 256
#: Rejection rounds before giving up on a draw (never reached with sane configs).
_MAX_DRAWS = 64

#: Rotations (quarter turns) of the east arm that give the four arms: east, north, west, south.
_ARM_QUARTER_TURNS = (0, 1, 2, 3)


def _rotation(quarter_turns: int) -> np.ndarray:
    angle = quarter_turns * np.pi / 2
    c, s = round(np.cos(angle)), round(np.sin(angle))
    return np.array([[c, -s], [s, c]], dtype=np.float64)


def crossing_walls(cfg: CrossingConfig) -> np.ndarray:
    """Wall segments of the crossing, (12, 2, 2) [m]: per arm two side walls and an end wall."""
    half = cfg.corridor_width_m / 2
    length = cfg.arm_length_m
    east_arm = np.array(
        [
            [[half, half], [length, half]],  # north side wall of the east arm
            [[half, -half], [length, -half]],  # south side wall
            [[length, -half], [length, half]],  # end wall
        ],
        dtype=np.float64,
    )
    walls = [east_arm @ _rotation(k).T for k in _ARM_QUARTER_TURNS]
    return np.concatenate(walls, axis=0)


def start_zones(cfg: CrossingConfig) -> np.ndarray:
    """Axis-aligned start boxes at the four corridor ends, (4, 2, 2): ``[zone, min|max, x|y]``."""
    half = cfg.corridor_width_m / 2 - cfg.wall_clearance_m
    outer = cfg.arm_length_m - cfg.start_zone_offset_m
    inner = outer - cfg.start_zone_depth_m
    east = np.array([[inner, -half], [outer, half]], dtype=np.float64)
    zones = []
    for k in _ARM_QUARTER_TURNS:
        corners = east @ _rotation(k).T
        zones.append(np.stack([corners.min(axis=0), corners.max(axis=0)]))
    return np.stack(zones)


def is_walkable(points: np.ndarray, cfg: CrossingConfig, clearance_m: float) -> np.ndarray:
    """True where a point lies inside the corridors, at least ``clearance_m`` from every wall.

    Args:
        points: (..., 2) [m].

    Returns:
        (...) bool.
    """
    half = cfg.corridor_width_m / 2 - clearance_m
    reach = cfg.arm_length_m - clearance_m
    x, y = np.abs(points[..., 0]), np.abs(points[..., 1])
    return ((x <= reach) & (y <= half)) | ((y <= reach) & (x <= half))


def segments_intersect(p: np.ndarray, q: np.ndarray, walls: np.ndarray) -> np.ndarray:
    """Whether each segment p→q crosses any wall (proper or touching intersection).

    Args:
        p: (N, 2) or (2,) start points; q: (N, 2) end points; walls: (W, 2, 2).

    Returns:
        (N,) bool.
    """
    p = np.broadcast_to(p, q.shape)[:, None, :]
    q = q[:, None, :]
    a, b = walls[None, :, 0, :], walls[None, :, 1, :]

    def cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]

    d1 = cross(b - a, p - a)
    d2 = cross(b - a, q - a)
    d3 = cross(q - p, a - p)
    d4 = cross(q - p, b - p)
    return ((d1 * d2 <= 0) & (d3 * d4 <= 0)).any(axis=1)


@dataclass(frozen=True)
class RunAgents:
    """Initial conditions of one run's agents (numbers of agents n).

    Attributes:
        start: (n, 2) start positions [m].
        goal: (n, 2) destinations [m].
        desired_speed: (n,) v⁰ [m/s].
        group_id: (n,) 0 for members of the run's group, −1 for everyone else.
        start_zone: (n,) index of the start zone (0 east, 1 north, 2 west, 3 south).
    """

    start: np.ndarray
    goal: np.ndarray
    desired_speed: np.ndarray
    group_id: np.ndarray
    start_zone: np.ndarray


def _sample_in_box(rng: np.random.Generator, box: np.ndarray, n: int) -> np.ndarray:
    return rng.uniform(box[0], box[1], size=(n, 2))


def _place(
    rng: np.random.Generator,
    box: np.ndarray,
    placed: list[np.ndarray],
    min_separation_m: float,
    anchor: np.ndarray | None = None,
    spread_m: float = 0.0,
) -> np.ndarray | None:
    """A point in ``box`` (and within ``spread_m`` of ``anchor``) apart from every placed point."""
    others = np.array(placed).reshape(-1, 2)
    for _ in range(_MAX_DRAWS):
        candidates = _sample_in_box(rng, box, _CANDIDATES_PER_DRAW)
        ok = np.ones(len(candidates), dtype=bool)
        if anchor is not None:
            ok &= np.linalg.norm(candidates - anchor, axis=1) <= spread_m
        if len(others):
            gaps = np.linalg.norm(candidates[:, None, :] - others[None, :, :], axis=2)
            ok &= (gaps >= min_separation_m).all(axis=1)
        hits = np.flatnonzero(ok)
        if len(hits):
            return candidates[hits[0]]
    return None


def sample_destination(
    rng: np.random.Generator, start: np.ndarray, cfg: CrowdConfig, walls: np.ndarray
) -> np.ndarray:
    """A destination at a uniform distance in [min, max] goal distance from ``start``, walkable
    with the wall clearance, and in straight line of sight of ``start``."""
    for _ in range(_MAX_DRAWS):
        distance = rng.uniform(cfg.min_goal_distance_m, cfg.max_goal_distance_m,
                               _CANDIDATES_PER_DRAW)
        angle = rng.uniform(0.0, 2 * np.pi, _CANDIDATES_PER_DRAW)
        candidates = start + distance[:, None] * np.stack([np.cos(angle), np.sin(angle)], axis=1)
        ok = is_walkable(candidates, cfg.crossing, cfg.crossing.wall_clearance_m)
        ok[ok] &= ~segments_intersect(start, candidates[ok], walls)
        hits = np.flatnonzero(ok)
        if len(hits):
            return candidates[hits[0]]
    raise RuntimeError(
        f"no destination {cfg.min_goal_distance_m}-{cfg.max_goal_distance_m} m from {start} "
        "is walkable and in sight; the crossing is too small for these goal distances"
    )


def sample_desired_speeds(rng: np.random.Generator, n: int, cfg: CrowdConfig) -> np.ndarray:
    """Desired speeds from the truncated normal distribution of the config [m/s]."""
    speeds = np.empty(0)
    while len(speeds) < n:
        draw = rng.normal(cfg.desired_speed_mean_mps, cfg.desired_speed_std_mps, 4 * n)
        keep = (draw >= cfg.min_desired_speed_mps) & (draw <= cfg.max_desired_speed_mps)
        speeds = np.concatenate([speeds, draw[keep]])
    return speeds[:n]


def sample_run(rng: np.random.Generator, cfg: CrowdConfig, walls: np.ndarray) -> RunAgents:
    """Draw the agents of one run. Group members come first (indices 0..g−1)."""
    zones = start_zones(cfg.crossing)
    n_agents = int(rng.integers(cfg.min_agents, cfg.max_agents + 1))
    group_size = 0
    if n_agents >= cfg.min_group_size and rng.random() < cfg.group_probability:
        group_size = int(rng.integers(cfg.min_group_size,
                                      min(cfg.max_group_size, n_agents) + 1))
    speeds = sample_desired_speeds(rng, n_agents, cfg)
    start: list[np.ndarray] = []
    goal: list[np.ndarray] = []
    zone_of: list[int] = []
    if group_size:
        zone = int(rng.integers(len(zones)))
        anchor = _sample_in_box(rng, zones[zone], 1)[0]
        shared_goal = sample_destination(rng, anchor, cfg, walls)
        for _ in range(group_size):
            point = _place(rng, zones[zone], start, cfg.min_start_separation_m, anchor,
                           cfg.group_spread_m)
            if point is None:  # the spread is too tight for this many members: drop the bound
                point = _place(rng, zones[zone], start, cfg.min_start_separation_m)
            if point is None:
                raise RuntimeError("start zone too small for the group")
            start.append(point)
            goal.append(shared_goal)
            zone_of.append(zone)
        # A group walks at the pace of its slowest member (Moussaïd et al. 2010 find groups
        # slower than individuals).
        speeds[:group_size] = speeds[:group_size].min()
    for _ in range(_MAX_DRAWS * n_agents):
        if len(start) == n_agents:
            break
        zone = int(rng.integers(len(zones)))
        point = _place(rng, zones[zone], start, cfg.min_start_separation_m)
        if point is None:
            continue  # that zone is full; draw another
        start.append(point)
        goal.append(sample_destination(rng, point, cfg, walls))
        zone_of.append(zone)
    if len(start) < n_agents:
        raise RuntimeError(f"could not place {n_agents} agents in the start zones")
    group_id = np.full(n_agents, NO_GROUP, dtype=np.int64)
    group_id[:group_size] = 0
    return RunAgents(
        start=np.array(start),
        goal=np.array(goal),
        desired_speed=speeds,
        group_id=group_id,
        start_zone=np.array(zone_of, dtype=np.int64),
    )
