"""Parameters of the social force model with groups, and of the synthetic crowd.

Frozen dataclasses with literature defaults; every value carries its unit. Nothing here
imports torch or numpy, so every layer can read it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any


@dataclass(frozen=True)
class SFMGParams:
    """Parameters of the SFMG force model (paper section 3, Eqs. 1–10).

    Attributes:
        tau: relaxation time of the goal acceleration, Eq. 2 [s]. The paper fixes 0.5 s
            (Helbing & Molnár 1995 use the same value).
        U0: strength of the repulsion from the nearest obstacle point, Eq. 3 [m/s²]: the
            force's magnitude at zero distance. Helbing & Molnár (1995) write the boundary
            potential U(d) = 10 m²/s² · exp(−d / 0.2 m), as does the `socialforce` simulator
            the paper extended; its force is (10 / 0.2) exp(−d / R), hence U0 = 50 m/s².
        R: range of the obstacle repulsion, Eq. 3 [m] (Helbing & Molnár 1995: 0.2 m).
        V0: strength of the pedestrian repulsion, Eq. 4 [m/s²], the force at zero distance;
            from the potential 2.1 m²/s² · exp(−d / 0.3 m) of Helbing & Molnár (1995):
            V0 = 2.1 / 0.3 = 7 m/s².
        sigma: range of the pedestrian repulsion, Eq. 4 [m] (Helbing & Molnár 1995: 0.3 m).
        lambda_: anisotropy λ of Eq. 5, the weight of a neighbour straight behind relative to
            one straight ahead (dimensionless, in [0, 1]). Fits of the social force model to
            video data report values of this order (e.g. Johansson, Helbing & Shukla 2007).
        S_vis: strength of the gaze (visibility) force, Eq. 8 [1/s per rad]. Moussaïd et al.
            (2010) give β1 = 4.
        S_att: strength of the group attraction, Eq. 9 [m/s²]. Moussaïd et al. (2010) give
            β2 = 3.
        fov_half_angle_rad: half-angle of the field of view used for the gaze force [rad].
            Moussaïd et al. (2010): 90°.
        max_speed_factor: speeds are clamped at this multiple of the desired speed
            (dimensionless; Helbing & Molnár 1995 use 1.3).
        noise_std: standard deviation of each component of the fluctuation ξ of Eq. 10
            [m/s²]. Zero by default so that tests are deterministic.
        distance_eps_m: smallest distance used when normalising a direction [m]; keeps unit
            vectors finite when two points coincide.
    """

    tau: float = 0.5
    U0: float = 50.0
    R: float = 0.2
    V0: float = 7.0
    sigma: float = 0.3
    lambda_: float = 0.2
    S_vis: float = 4.0
    S_att: float = 3.0
    fov_half_angle_rad: float = math.pi / 2
    max_speed_factor: float = 1.3
    noise_std: float = 0.0
    distance_eps_m: float = 1e-6

    def __post_init__(self) -> None:
        positive = ("tau", "R", "sigma", "max_speed_factor", "distance_eps_m")
        for name in positive:
            value = getattr(self, name)
            if not value > 0:
                raise ValueError(f"SFMGParams.{name} must be > 0, got {value!r}")
        for name in ("U0", "V0", "S_vis", "S_att", "noise_std"):
            value = getattr(self, name)
            if not value >= 0:
                raise ValueError(f"SFMGParams.{name} must be >= 0, got {value!r}")
        if not 0.0 <= self.lambda_ <= 1.0:
            raise ValueError(f"SFMGParams.lambda_ must be in [0, 1], got {self.lambda_!r}")
        if not 0.0 < self.fov_half_angle_rad <= math.pi:
            raise ValueError(
                f"SFMGParams.fov_half_angle_rad must be in (0, pi], got {self.fov_half_angle_rad!r}"
            )

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class CrossingConfig:
    """Geometry of the closed "crossing passageways" environment (paper section 5.1).

    Two perpendicular corridors of equal width cross at the origin; each of the four arms is
    closed by an end wall. Walls are line segments.

    Attributes:
        corridor_width_m: clear width of each corridor [m].
        arm_length_m: distance from the crossing's centre to each end wall [m].
        start_zone_depth_m: depth of the start zone at each corridor end, measured from
            ``start_zone_offset_m`` in front of the end wall [m].
        start_zone_offset_m: gap between the end wall and the start zone [m].
        wall_clearance_m: start points and destinations keep at least this distance to every
            wall [m].
    """

    corridor_width_m: float = 4.0
    arm_length_m: float = 8.0
    start_zone_depth_m: float = 1.5
    start_zone_offset_m: float = 0.5
    wall_clearance_m: float = 0.5

    def __post_init__(self) -> None:
        half = self.corridor_width_m / 2
        if not self.corridor_width_m > 2 * self.wall_clearance_m:
            raise ValueError("CrossingConfig: corridor_width_m must exceed 2 * wall_clearance_m")
        if not self.arm_length_m > half + self.start_zone_offset_m + self.start_zone_depth_m:
            raise ValueError("CrossingConfig: arm_length_m too short for the start zones")


@dataclass(frozen=True)
class CrowdConfig:
    """How the synthetic crowd is drawn (paper section 5.1).

    Attributes:
        n_sims: number of independent simulation runs.
        duration_s: simulated time of each run [s].
        dt_s: integration and recording step [s].
        seed: root seed; run ``r`` draws from ``SeedSequence(seed).spawn`` child ``r``, so a run
            does not depend on how many others are simulated with it.
        min_agents, max_agents: number of agents per run, uniform, both inclusive.
        group_probability: probability that a run contains one group.
        min_group_size, max_group_size: group size, uniform, both inclusive (capped at the
            run's agent count).
        min_goal_distance_m, max_goal_distance_m: straight-line distance from an agent's start
            to its destination [m], uniform, both inclusive.
        desired_speed_mean_mps, desired_speed_std_mps: normal distribution of desired speeds
            [m/s]; Helbing et al. (2000), after Weidmann's data: mean 1.34 m/s, std 0.26 m/s.
        min_desired_speed_mps, max_desired_speed_mps: truncation of that distribution [m/s].
        goal_radius_m: an agent that comes this close to its destination has arrived and
            leaves the scene [m].
        min_start_separation_m: smallest distance between two start positions [m].
        group_spread_m: group members start within this radius of the group's anchor [m].
        initial_speed_fraction: agents start walking towards their goal at this fraction of
            their desired speed (dimensionless).
        train_fraction, dev_fraction: shares of runs in the train and dev splits; the rest is
            the test split. The split is by run, never by agent or time step.
    """

    n_sims: int = 1000
    duration_s: float = 30.0
    dt_s: float = 0.1
    seed: int = 0
    min_agents: int = 2
    max_agents: int = 10
    group_probability: float = 0.5
    min_group_size: int = 2
    max_group_size: int = 4
    min_goal_distance_m: float = 7.0
    max_goal_distance_m: float = 10.0
    desired_speed_mean_mps: float = 1.34
    desired_speed_std_mps: float = 0.26
    min_desired_speed_mps: float = 0.6
    max_desired_speed_mps: float = 1.9
    goal_radius_m: float = 0.3
    min_start_separation_m: float = 0.6
    group_spread_m: float = 0.9
    initial_speed_fraction: float = 1.0
    train_fraction: float = 0.5
    dev_fraction: float = 0.25
    crossing: CrossingConfig = field(default_factory=CrossingConfig)

    def __post_init__(self) -> None:
        if self.n_sims < 1:
            raise ValueError(f"CrowdConfig.n_sims must be >= 1, got {self.n_sims}")
        if not self.duration_s > 0 or not self.dt_s > 0:
            raise ValueError("CrowdConfig.duration_s and dt_s must be > 0")
        if not self.dt_s <= self.duration_s:
            raise ValueError("CrowdConfig.dt_s must not exceed duration_s")
        if not 1 <= self.min_agents <= self.max_agents:
            raise ValueError("CrowdConfig: need 1 <= min_agents <= max_agents")
        if not 2 <= self.min_group_size <= self.max_group_size:
            raise ValueError("CrowdConfig: need 2 <= min_group_size <= max_group_size")
        if not 0.0 <= self.group_probability <= 1.0:
            raise ValueError("CrowdConfig.group_probability must be in [0, 1]")
        if not 0 < self.min_goal_distance_m <= self.max_goal_distance_m:
            raise ValueError("CrowdConfig: need 0 < min_goal_distance_m <= max_goal_distance_m")
        if not 0 < self.min_desired_speed_mps <= self.max_desired_speed_mps:
            raise ValueError("CrowdConfig: need 0 < min_desired_speed_mps <= max_desired_speed_mps")
        if not (self.train_fraction > 0 and self.dev_fraction >= 0
                and self.train_fraction + self.dev_fraction <= 1):
            raise ValueError("CrowdConfig: train_fraction and dev_fraction must split [0, 1]")

    @property
    def n_steps(self) -> int:
        """Number of recorded steps per run."""
        return round(self.duration_s / self.dt_s)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class GoalConfig:
    """The IMM goal estimator (paper section 4.5): CTRV goal hypotheses, one goal-directed
    Kalman filter per hypothesis, mixed by a sticky Markov chain.

    Attributes:
        n_hypotheses: K, CTRV hypotheses per track (destinations of the scene come on top).
        max_turn_rad: the CTRV turn over the horizon spans [−max, +max] in K equal steps [rad].
        look_ahead_m: arc length of every CTRV rollout [m] (≈ a walker's 4.8 s).
        tau_s: relaxation time of the goal-directed motion model [s] (the SFMG τ).
        accel_std_mps2: std of the white acceleration noise of the motion model [m/s²].
        position_std_m: std of the position measurement noise [m].
        initial_speed_std_mps: std of the first velocity estimate, from two positions [m/s].
        stay_probability: diagonal of the transition matrix (the rest spread evenly).
        regenerate_angle_rad: hypotheses are regenerated when the estimated heading is more
            than this away from the direction to every CTRV hypothesis [rad] ...
        regenerate_distance_fraction: ... or when the most probable CTRV hypothesis is closer
            than this fraction of ``look_ahead_m`` (the walker has nearly reached it).
        min_speed_mps: below this speed the heading is undefined: hypotheses are kept [m/s].
        forget_after_s: a track unseen for longer than this is dropped [s].
    """

    n_hypotheses: int = 9
    max_turn_rad: float = math.pi / 2
    look_ahead_m: float = 8.0
    tau_s: float = 0.5
    accel_std_mps2: float = 1.0
    position_std_m: float = 0.1
    initial_speed_std_mps: float = 0.5
    stay_probability: float = 0.9
    regenerate_angle_rad: float = math.pi / 3
    regenerate_distance_fraction: float = 0.5
    min_speed_mps: float = 0.2
    forget_after_s: float = 2.0

    def __post_init__(self) -> None:
        if self.n_hypotheses < 1:
            raise ValueError(f"GoalConfig.n_hypotheses must be >= 1, got {self.n_hypotheses}")
        for name in ("look_ahead_m", "tau_s", "accel_std_mps2", "position_std_m",
                     "initial_speed_std_mps", "forget_after_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"GoalConfig.{name} must be > 0, got {getattr(self, name)!r}")
        if not 0 < self.stay_probability <= 1:
            raise ValueError("GoalConfig.stay_probability must be in (0, 1]")
        if not 0 <= self.max_turn_rad <= math.pi:
            raise ValueError("GoalConfig.max_turn_rad must be in [0, pi]")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)
