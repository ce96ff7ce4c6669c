"""Hand-computed cases for every force of Eqs. 2–10."""

from __future__ import annotations

import math

import pytest
import torch

from sfmgnet.config import SFMGParams
from sfmgnet.physics.forces import Obstacles, group_force, sfmg_forces
from sfmgnet.physics.geometry import group_geometry
from sfmgnet.physics.integrate import SemiImplicitEuler, State, clamp_speed

P = SFMGParams()
DTYPE = torch.float64


def scene(
    pos: list[list[float]],
    goal: list[list[float]],
    vel: list[list[float]] | None = None,
    speed: list[float] | None = None,
    group: list[int] | None = None,
    mask: list[bool] | None = None,
    obstacles: Obstacles | None = None,
    params: SFMGParams = P,
    neighbour_limit: int | None = None,
):
    n = len(pos)
    return sfmg_forces(
        torch.tensor([pos], dtype=DTYPE),
        torch.tensor([vel or [[0.0, 0.0]] * n], dtype=DTYPE),
        torch.tensor([goal], dtype=DTYPE),
        torch.tensor([speed or [1.3] * n], dtype=DTYPE),
        torch.tensor([mask or [True] * n]),
        torch.tensor([group or [-1] * n]),
        obstacles or Obstacles.empty(1, DTYPE),
        params,
        neighbour_limit=neighbour_limit,
    )


def segments(*segs: list[list[float]]) -> Obstacles:
    return Obstacles(
        torch.tensor([list(segs)], dtype=DTYPE).reshape(1, len(segs), 2, 2),
        torch.ones(1, len(segs), dtype=torch.bool),
        torch.zeros(1, 0, 3, dtype=DTYPE),
        torch.zeros(1, 0, dtype=torch.bool),
    )


def circles(*rows: list[float]) -> Obstacles:
    return Obstacles(
        torch.zeros(1, 0, 2, 2, dtype=DTYPE),
        torch.zeros(1, 0, dtype=torch.bool),
        torch.tensor([list(rows)], dtype=DTYPE),
        torch.ones(1, len(rows), dtype=torch.bool),
    )


def close(actual: torch.Tensor, expected: list[float], atol: float = 1e-12) -> None:
    torch.testing.assert_close(actual, torch.tensor(expected, dtype=DTYPE), atol=atol, rtol=0)


def test_lone_agent_feels_only_the_goal_force():
    f = scene([[0.0, 0.0]], [[3.0, 4.0]], vel=[[0.5, 0.0]], speed=[1.2])
    # f = (v0 e − v) / τ with e = (0.6, 0.8)
    close(f.goal[0, 0], [(1.2 * 0.6 - 0.5) / 0.5, (1.2 * 0.8) / 0.5])
    for other in (f.obstacle, f.pedestrian, f.group, f.noise):
        close(other[0, 0], [0.0, 0.0])
    close(f.total[0, 0], f.goal[0, 0].tolist())


def test_agent_half_a_metre_from_a_wall_is_pushed_away():
    wall = segments([[-5.0, 1.0], [5.0, 1.0]])
    f = scene([[0.0, 0.5]], [[10.0, 0.5]], obstacles=wall)
    # nearest point (0, 1), d = 0.5, η = (0, −1): f = U0 e^{−d/R} η
    close(f.obstacle[0, 0], [0.0, -P.U0 * math.exp(-0.5 / P.R)])


def test_wall_end_point_is_the_nearest_point_past_the_segment():
    wall = segments([[1.0, 1.0], [5.0, 1.0]])
    f = scene([[0.0, 0.0]], [[-10.0, 0.0]], obstacles=wall)
    d = math.sqrt(2.0)
    magnitude = P.U0 * math.exp(-d / P.R)
    close(f.obstacle[0, 0], [-magnitude / d, -magnitude / d])


def test_circle_obstacle_pushes_radially():
    f = scene([[0.0, 0.0]], [[0.0, 10.0]], obstacles=circles([2.0, 0.0, 0.5]))
    # d = |p − c| − r = 1.5, η = (−1, 0)
    close(f.obstacle[0, 0], [-P.U0 * math.exp(-1.5 / P.R), 0.0])


def test_nearest_of_a_segment_and_a_circle_wins():
    both = Obstacles(
        torch.tensor([[[[-5.0, 2.0], [5.0, 2.0]]]], dtype=DTYPE),
        torch.ones(1, 1, dtype=torch.bool),
        torch.tensor([[[0.0, -1.0, 0.25]]], dtype=DTYPE),
        torch.ones(1, 1, dtype=torch.bool),
    )
    f = scene([[0.0, 0.0]], [[10.0, 0.0]], obstacles=both)
    close(f.obstacle[0, 0], [0.0, P.U0 * math.exp(-0.75 / P.R)])


def test_zero_obstacles_and_masked_obstacles_give_no_force():
    assert torch.all(scene([[0.0, 0.0]], [[1.0, 0.0]]).obstacle == 0)
    masked = segments([[-5.0, 0.1], [5.0, 0.1]])._replace(
        segment_mask=torch.zeros(1, 1, dtype=torch.bool)
    )
    assert torch.all(scene([[0.0, 0.0]], [[1.0, 0.0]], obstacles=masked).obstacle == 0)


def test_head_on_pair_is_symmetric():
    f = scene([[-1.0, 0.0], [1.0, 0.0]], [[10.0, 0.0], [-10.0, 0.0]])
    # Each sees the other straight ahead: F = 1, d = 2, η from the other to itself.
    magnitude = P.V0 * math.exp(-2.0 / P.sigma)
    close(f.pedestrian[0, 0], [-magnitude, 0.0])
    close(f.pedestrian[0, 1], [magnitude, 0.0])
    close(f.total[0, 0], (-f.total[0, 1]).tolist())


def test_neighbour_behind_weighs_lambda_of_one_in_front():
    ahead = scene([[0.0, 0.0], [1.0, 0.0]], [[10.0, 0.0], [1.0, 10.0]])
    behind = scene([[0.0, 0.0], [-1.0, 0.0]], [[10.0, 0.0], [-1.0, 10.0]])
    front = torch.linalg.vector_norm(ahead.pedestrian[0, 0])
    back = torch.linalg.vector_norm(behind.pedestrian[0, 0])
    assert back < front
    close(back / front, P.lambda_)
    # Side-on: cos φ = 0, F = λ + (1 − λ)/2.
    side = scene([[0.0, 0.0], [0.0, 1.0]], [[10.0, 0.0], [10.0, 1.0]])
    expected = P.V0 * math.exp(-1.0 / P.sigma) * (P.lambda_ + (1 - P.lambda_) / 2)
    close(side.pedestrian[0, 0], [0.0, -expected])


def test_group_member_behind_triggers_the_gaze_force():
    # B is straight behind A: the centroid of the others is 180° off, θ = 180° − 90° = π/2.
    # The centroid of both is 0.4 m away, below d = (2 − 1)/2 = 0.5 m: no attraction.
    f = scene([[0.0, 0.0], [-0.8, 0.0]], [[10.0, 0.0], [10.0, 0.0]], speed=[1.2, 1.2],
              group=[0, 0])
    close(f.group[0, 0], [-P.S_vis * (math.pi / 2) * 1.2, 0.0])


def test_group_member_beyond_d_is_attracted_to_the_centroid():
    # B is side-on (90°: inside the field of view, θ = 0) and the centroid is 1.5 m away ≥ 0.5 m.
    f = scene([[0.0, 0.0], [0.0, 3.0]], [[10.0, 0.0], [10.0, 3.0]], group=[0, 0])
    close(f.group[0, 0], [0.0, P.S_att])
    close(f.group[0, 1], [0.0, -P.S_att])


def test_group_parts_separately():
    pos = torch.tensor([[[0.0, 0.0], [-3.0, 0.0], [-3.0, 1.0]]], dtype=DTYPE)
    heading = torch.tensor([[[1.0, 0.0]] * 3], dtype=DTYPE)
    speed = torch.tensor([[1.0, 1.0, 1.0]], dtype=DTYPE)
    geometry = group_geometry(pos, torch.ones(1, 3, dtype=torch.bool), torch.tensor([[0, 0, 0]]))
    parts = group_force(pos, heading, speed, geometry, P.S_vis, P.S_att, P.fov_half_angle_rad,
                        1e-9)
    # Agent 0: others' centroid (−3, 0.5) is 180° − atan(0.5/3) off the heading.
    theta = math.pi - math.atan2(0.5, 3.0) - math.pi / 2
    close(parts.vis[0, 0], [-P.S_vis * theta, 0.0])
    # All three: centroid (−2, 1/3), distance > d = 1 m.
    centroid = torch.tensor([-2.0, 1.0 / 3.0], dtype=DTYPE)
    n = centroid / torch.linalg.vector_norm(centroid)
    close(parts.att[0, 0], (P.S_att * n).tolist())


def test_group_of_one_and_no_group_feel_nothing():
    f = scene([[0.0, 0.0], [-3.0, 0.0]], [[10.0, 0.0], [10.0, 0.0]], group=[0, 1])
    assert torch.all(f.group == 0)
    # A member whose partner is padding is alone too.
    g = scene([[0.0, 0.0], [-3.0, 0.0]], [[10.0, 0.0], [10.0, 0.0]], group=[0, 0],
              mask=[True, False])
    assert torch.all(g.group == 0)


def test_one_agent_scene_and_padding_exert_nothing():
    f = scene([[0.0, 0.0], [0.3, 0.0]], [[10.0, 0.0], [10.0, 0.0]], mask=[True, False])
    assert torch.all(f.pedestrian == 0)
    assert torch.all(f.total[0, 1] == 0)


def test_neighbour_limit_keeps_the_nearest():
    pos = [[0.0, 0.0]] + [[0.5 + 0.5 * k, 0.0] for k in range(11)]
    goal = [[100.0, 0.0]] * 12
    everyone = scene(pos, goal)
    nine = scene(pos, goal, neighbour_limit=9)
    one = scene(pos, goal, neighbour_limit=1)
    # Agent 0: each neighbour k is straight ahead at 0.5 + 0.5 k m.
    expected_nine = -sum(P.V0 * math.exp(-(0.5 + 0.5 * k) / P.sigma) for k in range(9))
    close(nine.pedestrian[0, 0], [expected_nine, 0.0])
    close(one.pedestrian[0, 0], [-P.V0 * math.exp(-0.5 / P.sigma), 0.0])
    assert everyone.pedestrian[0, 0, 0] < nine.pedestrian[0, 0, 0]
    # Fewer agents than slots is fine.
    two = scene(pos[:2], goal[:2], neighbour_limit=9)
    close(two.pedestrian[0, 0], [-P.V0 * math.exp(-0.5 / P.sigma), 0.0])


def test_noise_enters_the_total_and_is_masked():
    n = 2
    noise = torch.tensor([[[0.1, -0.2], [5.0, 5.0]]], dtype=DTYPE)
    f = sfmg_forces(
        torch.tensor([[[0.0, 0.0], [9.0, 9.0]]], dtype=DTYPE), torch.zeros(1, n, 2, dtype=DTYPE),
        torch.tensor([[[1.0, 0.0], [9.0, 8.0]]], dtype=DTYPE), torch.ones(1, n, dtype=DTYPE),
        torch.tensor([[True, False]]), torch.tensor([[-1, -1]]), Obstacles.empty(1, DTYPE), P,
        noise=noise,
    )
    close(f.noise[0, 0], [0.1, -0.2])
    close(f.noise[0, 1], [0.0, 0.0])
    close(f.total[0, 0], (f.goal[0, 0] + noise[0, 0]).tolist())


def test_components_sum_to_the_total_in_a_busy_scene():
    torch.manual_seed(0)
    pos = torch.rand(3, 7, 2, dtype=DTYPE) * 4
    f = sfmg_forces(
        pos, torch.randn(3, 7, 2, dtype=DTYPE), torch.rand(3, 7, 2, dtype=DTYPE) * 4,
        torch.full((3, 7), 1.3, dtype=DTYPE), torch.rand(3, 7) > 0.2,
        torch.randint(-1, 2, (3, 7)), Obstacles.empty(3, DTYPE)._replace(
            segments=torch.tensor([[[0.0, -1.0], [4.0, -1.0]]], dtype=DTYPE).expand(3, 1, 2, 2),
            segment_mask=torch.ones(3, 1, dtype=torch.bool)),
        P,
    )
    torch.testing.assert_close(f.stacked().sum(2), f.total, atol=1e-12, rtol=0)
    assert torch.isfinite(f.stacked()).all()


def test_speed_clamp_and_semi_implicit_step():
    vel = torch.tensor([[[3.0, 4.0], [0.3, 0.4], [0.0, 0.0]]], dtype=DTYPE)
    clamped = clamp_speed(vel, torch.tensor([[1.0, 1.0, 1.0]], dtype=DTYPE))
    close(clamped[0], [[0.6, 0.8], [0.3, 0.4], [0.0, 0.0]])
    state = State(torch.zeros(1, 1, 2, dtype=DTYPE), torch.tensor([[[1.0, 0.0]]], dtype=DTYPE))
    moved = SemiImplicitEuler().step(state, torch.tensor([[[1.0, 0.0]]], dtype=DTYPE),
                                     torch.tensor([[10.0]], dtype=DTYPE), 0.1)
    close(moved.vel[0, 0], [1.1, 0.0])
    close(moved.pos[0, 0], [0.11, 0.0], atol=1e-15)


@pytest.mark.parametrize("bad", [{"tau": 0.0}, {"lambda_": 1.5}, {"U0": -1.0},
                                 {"fov_half_angle_rad": 4.0}])
def test_params_reject_bad_values_by_name(bad):
    name = next(iter(bad))
    with pytest.raises(ValueError, match=name):
        SFMGParams(**bad)
