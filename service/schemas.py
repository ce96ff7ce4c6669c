"""Request and response bodies of the REST API (pydantic). Field names are the API's."""

from __future__ import annotations

import itertools
import math
from typing import Annotated, Literal, Protocol, TypeVar

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictFloat,
    StrictInt,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError

from sfmgnet.config import GoalConfig
from sfmgnet.contract import HORIZON_STEPS, MAX_MODES, MODULE_NAMES, PREDICTED_FORCES
from sfmgnet.plans import plan_speeds_mps

#: A coordinate [m]: finite, within a 1000 km square (farther is a unit or frame mistake).
#: Numbers are Strict: JSON's true is not the number 1 (pydantic's lax mode would take it).
Coordinate = Annotated[StrictFloat, Field(allow_inf_nan=False, ge=-1e6, le=1e6)]
#: A time [s]: finite (epoch seconds are fine).
Timestamp = Annotated[StrictFloat, Field(allow_inf_nan=False)]
#: A point in the client's ground-plane frame [m].
Point = tuple[Coordinate, Coordinate]
#: Faster than this between two observations of one track is not a walking person [m/s].
MAX_SPEED_MPS = 15.0
AgentId = Annotated[str, Field(min_length=1, max_length=64)]
#: A module's name: ``contract.MODULE_NAMES`` as a type.
ModuleName = Literal[MODULE_NAMES]  # type: ignore[valid-type]
#: One predicted position's covariance [m²]: σxx, σxy, σyy.
Covariance = tuple[float, float, float]
#: What a ``covariance`` list is, for its field descriptions.
COVARIANCE_DESCRIPTION = (
    "[m²] per predicted position, its 2×2 covariance as [σxx, σxy, σyy] (a Gaussian about "
    "the position: the 50 % ellipse is where (p − x)ᵀ Σ⁻¹ (p − x) ≤ 1.386, the 90 % one ≤ "
    "4.605), fitted on the model's training scenes (the model card's `spread`); null when "
    "the model states none")


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


def field_error(field: str, reason: str) -> PydanticCustomError:
    """A cross-field rule's refusal that names its field (``plans[0].trajectory``), relative
    to the model the rule checks; service/core/errors.py ``validation_error`` puts the two
    together (``scenes[1].plans[0].trajectory``)."""
    return PydanticCustomError("field_rule", "{reason}", {"field": field, "reason": reason})


class Circle(Strict):
    center: Point
    radius: Annotated[StrictFloat, Field(gt=0, allow_inf_nan=False,
                                            description="[m], > 0")]


class ObstaclesIn(Strict):
    segments: list[tuple[Point, Point]] = Field(
        default_factory=list, description="wall segments, two end points each [m]")
    circles: list[Circle] = Field(default_factory=list)

    @model_validator(mode="after")
    def _segments_have_length(self) -> ObstaclesIn:
        for i, (a, b) in enumerate(self.segments):
            if a == b:
                raise field_error(f"segments[{i}]", "degenerate: both end points are "
                                  f"{list(a)}")
        return self


class PlanIn(Strict):
    """A known future: the agent moves along it instead of being predicted."""

    id: AgentId = Field(description="an agent of the request (the robot, or any agent the "
                                    "caller controls)")
    trajectory: list[Point] = Field(
        min_length=1, max_length=HORIZON_STEPS,
        description="its positions every 0.4 s from now on [m], exactly `horizon_steps` of "
                    f"them, none faster than {MAX_SPEED_MPS:g} m/s from the one before (the "
                    "first from the agent's position now)")


class CandidateIn(Strict):
    """One alternative the caller weighs: these plans (on top of the request's `plans`, a
    candidate's plan of the same id replacing it)."""

    plans: list[PlanIn] = Field(min_length=1)


#: Candidate plans one request may weigh.
MAX_CANDIDATES = 16


class SceneFields(Strict):
    """What a snapshot, a stateless prediction and a batch scene share."""

    groups: list[list[AgentId]] = Field(default_factory=list,
                                        description="agents walking together, by id")
    obstacles: ObstaclesIn | None = None
    destinations: list[Point] = Field(default_factory=list,
                                      description="known destinations (extra goal hypotheses)")
    horizon_steps: Annotated[StrictInt, Field(ge=1, le=HORIZON_STEPS)] = HORIZON_STEPS
    modules: list[ModuleName] = Field(default_factory=lambda: list(MODULE_NAMES))
    modes: Annotated[StrictInt, Field(ge=1, le=MAX_MODES)] = Field(
        default=1, description=(
            "futures per predicted agent. 1: the single future (`trajectory`). M > 1: also "
            "`modes`, the M most probable futures, most probable first, each with its "
            "probability, and `mode_remainder`, the probability of the futures not returned. "
            "A person's candidate futures are the single future's goal and the IMM's goal "
            "hypotheses, their probabilities calibrated on the model's training scenes (the "
            "card's `mode_calibration`). Mode m rolls out every person of the scene toward "
            "their own m-th mode, all M in one engine call: each person's probabilities are "
            "their own, not a joint distribution over people."))
    frame_id: str | None = Field(default=None, max_length=128)
    plans: list[PlanIn] = Field(default_factory=list, description=(
        "agents whose future is known (the robot's own plan): they move along it, everyone "
        "else reacts to them through the same pedestrian force, and they need no history "
        "beyond their position now"))
    candidates: list[CandidateIn] = Field(default_factory=list, max_length=MAX_CANDIDATES,
                                          description=(
        "alternative plans for the same scene, answered in the same engine call: each with "
        "everyone's predicted futures under it and how close it comes to them"))
    clearance_m: Annotated[StrictFloat, Field(gt=0, le=100, allow_inf_nan=False)] = Field(
        default=0.5, description="[m] a candidate's `first_step_within_clearance` is the first "
                                 "step some predicted person is closer than this")

    def _check_plans(self, now: dict[str, tuple[float, float]]) -> None:
        """Every plan (the request's and each candidate's): an agent of the request, once per
        list, ``horizon_steps`` positions long, no step faster than a walker could be driven.
        ``now``: each agent's position now."""
        lists = [("plans", self.plans)] + [(f"candidates[{c}].plans", candidate.plans)
                                           for c, candidate in enumerate(self.candidates)]
        for name, plans in lists:
            seen: set[str] = set()
            for i, plan in enumerate(plans):
                where = f"{name}[{i}]"
                if plan.id not in now:
                    raise field_error(f"{where}.id", f"unknown agent id {plan.id!r}")
                if plan.id in seen:
                    raise field_error(f"{where}.id", f"agent {plan.id!r} has two plans")
                seen.add(plan.id)
                if len(plan.trajectory) != self.horizon_steps:
                    raise field_error(f"{where}.trajectory", f"{len(plan.trajectory)} "
                                      f"positions, expected horizon_steps = "
                                      f"{self.horizon_steps}")
                speeds = plan_speeds_mps(np.asarray(now[plan.id]),
                                         np.asarray(plan.trajectory))
                if (fast := np.flatnonzero(speeds > MAX_SPEED_MPS)).size:
                    raise field_error(f"{where}.trajectory", f"{speeds[fast[0]]:.3g} m/s into "
                                      f"position {fast[0]}, more than {MAX_SPEED_MPS:g} m/s")

    def _check_groups(self, ids: list[str]) -> None:
        known = set(ids)  # unique: each request's own ``agents`` validator checks it
        seen: dict[str, int] = {}
        for g, members in enumerate(self.groups):
            for member in members:
                if member not in known:
                    raise field_error(f"groups[{g}]", f"unknown agent id {member!r}")
                if member in seen:
                    raise field_error(f"groups[{g}]", f"agent {member!r} is already in "
                                      f"groups[{seen[member]}]")
                seen[member] = g


class _WithId(Protocol):
    id: str


AgentT = TypeVar("AgentT", bound=_WithId)


def unique_ids(agents: list[AgentT]) -> list[AgentT]:
    """``agents`` if no two share an id (a field validator, so the error names ``agents``)."""
    ids = [a.id for a in agents]
    if len(set(ids)) != len(ids):
        duplicates = sorted({i for i in ids if ids.count(i) > 1})
        raise ValueError(f"duplicate id(s) {', '.join(duplicates)}")
    return agents


class SnapshotAgent(Strict):
    id: AgentId
    position: Point


class SnapshotRequest(SceneFields):
    timestamp: Timestamp = Field(description="[s], increasing within a session")
    agents: list[SnapshotAgent] = Field(min_length=1)
    _unique_agents = field_validator("agents")(unique_ids)

    @model_validator(mode="after")
    def _consistent(self) -> SnapshotRequest:
        self._check_groups([a.id for a in self.agents])
        self._check_plans({a.id: a.position for a in self.agents})
        return self


class HistoryAgent(Strict):
    id: AgentId
    history: list[tuple[Timestamp, Coordinate, Coordinate]] = Field(
        min_length=1, description=(
            "[[t, x, y], ...], t [s] increasing, positions [m]. Of a longer history the most "
            "recent 72 points are used (as many as a session keeps of a track: 3.6 s at "
            "20 Hz); more than the "
            "service's max_history_points (GET /v1/model) is refused"))

    @model_validator(mode="after")
    def _increasing(self) -> HistoryAgent:
        for (t0, x0, y0), (t1, x1, y1) in itertools.pairwise(self.history):
            if t1 <= t0:
                raise field_error("history", f"history of {self.id!r}: times must increase")
            speed = math.hypot(x1 - x0, y1 - y0) / (t1 - t0)
            if speed > MAX_SPEED_MPS:
                raise field_error("history", f"history of {self.id!r}: {speed:.3g} m/s between "
                                  f"t = {t0} and t = {t1}, more than {MAX_SPEED_MPS} m/s")
        return self


class PredictRequest(SceneFields):
    timestamp: Timestamp | None = Field(
        default=None, description="[s]; default the latest history time")
    agents: list[HistoryAgent] = Field(min_length=1)
    _unique_agents = field_validator("agents")(unique_ids)

    @model_validator(mode="after")
    def _consistent(self) -> PredictRequest:
        self._check_groups([a.id for a in self.agents])
        if self.timestamp is not None:
            late = [a.id for a in self.agents if a.history[-1][0] > self.timestamp]
            if late:
                raise field_error("timestamp", f"before the last history time of agents "
                                  f"{', '.join(late)}")
        self._check_plans({a.id: (a.history[-1][1], a.history[-1][2]) for a in self.agents})
        return self


class BatchScene(PredictRequest):
    future: dict[str, list[Point]] | None = Field(
        default=None, description="true future positions by id, one per 0.4 s step")


class BatchRequest(Strict):
    scenes: list[BatchScene] = Field(min_length=1)


class ModelInfo(BaseModel):
    name: str
    version: str
    sha256: str


_GOALS = GoalConfig()


class GoalOut(BaseModel):
    """The session's IMM goal estimate of one track (``GET /v1/sessions/{id}`` has all its
    hypotheses)."""

    position: tuple[float, float] = Field(description=(
        "[m] the most probable goal hypothesis: where a constant-turn-rate arc of "
        f"{_GOALS.look_ahead_m:g} m from the track's estimate ends, or one of the scene's "
        "destinations. A look-ahead point, not a destination: an arc's end is pushed back "
        f"out to {_GOALS.look_ahead_m:g} m once the walker comes within "
        f"{_GOALS.regenerate_distance_fraction * _GOALS.look_ahead_m:g} m of it."))
    direction: tuple[float, float] = Field(description=(
        "e_α, the unit mixture Σ μ_k e_k of the directions to every hypothesis"))
    probability: float = Field(description="the IMM probability μ of that hypothesis")


class ModeOut(BaseModel):
    """One of an agent's futures (``modes`` > 1)."""

    probability: float = Field(description="probability of this future; with the agent's "
                                           "other modes and `mode_remainder` they sum to 1")
    trajectory: list[Point]
    covariance: list[Covariance] | None = Field(default=None,
                                                description=COVARIANCE_DESCRIPTION)
    forces: dict[str, list[Point]] = Field(description="[m/s²] as the agent's `forces`")


class AgentPrediction(BaseModel):
    id: str
    status: Literal["predicted", "warming_up", "planned"] = Field(
        description="planned: the agent follows its plan (`trajectory` is the plan; no forces)")
    needs: str | None = Field(default=None, description="what a warming-up agent still needs")
    trajectory: list[Point] | None = None
    covariance: list[Covariance] | None = Field(default=None,
                                                description=COVARIANCE_DESCRIPTION)
    forces: dict[str, list[Point]] | None = Field(
        default=None,
        description=f"[m/s²] per predicted step, the accelerations at its start: "
                    f"{', '.join(PREDICTED_FORCES)}. With the default real-data model the four "
                    "forces are each one's contribution to the total and add up to it exactly "
                    "(total = goal + obstacle + pedestrian + group); with the paper's "
                    "synthetic-trained model (card architecture 'synthetic') the total is the "
                    "recombination of the four (the paper's Eq. 15), not their sum.")
    goal: GoalOut | None = None
    modes: list[ModeOut] | None = Field(default=None, description="the M most probable "
                                        "futures, most probable first (request `modes` > 1)")
    mode_remainder: float | None = Field(default=None, description="probability of the "
                                         "futures not in `modes`")
    ade_m: float | None = None
    fde_m: float | None = None
    min_ade_m: float | None = Field(default=None, description="/v1/batch with a future and "
                                    "`modes` > 1: the smallest ADE over the modes")
    min_fde_m: float | None = Field(default=None, description="... and the smallest FDE")


class CandidateOut(BaseModel):
    """Everyone's predicted futures under one candidate plan, and how close it comes."""

    agents: list[AgentPrediction] = Field(description="each agent's `trajectory` under this "
                                          "plan (forces and goals: the request's own answer)")
    min_distance_m: float | None = Field(description="smallest predicted distance between a "
                                         "planned agent and any person over the horizon [m] "
                                         "(null: nobody predicted)")
    closest_agent: str | None = Field(description="the person at that distance")
    closest_step: int | None = Field(description="its horizon step, 0-based")
    first_step_within_clearance: int | None = Field(
        description="first step (0-based) with a person closer than `clearance_m`; null: none")


class VelocityNoiseOut(BaseModel):
    """How the start velocities were estimated: a Kalman filter whose noise ratio is measured
    from the second differences of the tracks (sfmgnet/nn/kinematics.py)."""

    ratio: float = Field(description="λ = σ²/q, position noise over velocity change per 0.4 s "
                                     "(dimensionless): 0 follows the last displacement, "
                                     "larger fits a smoother line through the 2.8 s track")
    history_snapshots: int = Field(
        description="earlier snapshots of the session (one per 0.4 s, the last 30 s) pooled "
                    "with this one's tracks; 0 for a stateless request")


class PredictionResponse(BaseModel):
    session_id: str | None = None
    timestamp: float
    step_s: float
    frame_id: str | None = None
    model: ModelInfo
    agents: list[AgentPrediction]
    candidates: list[CandidateOut] | None = Field(
        default=None, description="one per request candidate, in order")
    velocity_noise: VelocityNoiseOut | None = Field(
        default=None, description="the velocity estimate's noise statistic; null where "
                                  "nothing was predicted")


class BatchMetrics(BaseModel):
    """Means over the agents with a future (min_*: over the scenes with ``modes`` > 1)."""

    ade: float | None
    fde: float | None
    agents: int
    min_ade: float | None = None
    min_fde: float | None = None


class BatchResponse(BaseModel):
    results: list[PredictionResponse]
    metrics: BatchMetrics
    scene_metrics: list[BatchMetrics] = Field(
        default_factory=list, description="the same means for each scene, in order")


class TrackState(BaseModel):
    id: str
    observations: int
    last_seen: float
    goal: GoalOut | None = None
    hypotheses: list[Point] = Field(default_factory=list)
    probabilities: list[float] = Field(default_factory=list)


class NoiseBinOut(BaseModel):
    """One 0.4 s bin of the session's noise history: the second-difference sums of the first
    snapshot in it that was predicted."""

    start_s: float = Field(description="when the bin starts [s]")
    lag0_m2: float = Field(description="Σ|Δd_k|² over the snapshot's 2.8 s tracks [m²]")
    lag1_m2: float = Field(description="Σ Δd_k·Δd_(k+1) over the same [m²]")


class SessionState(BaseModel):
    session_id: str
    frame_id: str | None
    last_timestamp: float | None
    snapshots: int
    tracks: list[TrackState]
    noise_history: list[NoiseBinOut] = Field(
        default_factory=list, description="what the session pools into the velocity "
                                          "filter's noise statistic (the last 30 s), oldest "
                                          "first")
