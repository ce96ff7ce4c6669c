from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Point(_message.Message):
    __slots__ = ("x", "y")
    X_FIELD_NUMBER: _ClassVar[int]
    Y_FIELD_NUMBER: _ClassVar[int]
    x: float
    y: float
    def __init__(self, x: _Optional[float] = ..., y: _Optional[float] = ...) -> None: ...

class Segment(_message.Message):
    __slots__ = ("a", "b")
    A_FIELD_NUMBER: _ClassVar[int]
    B_FIELD_NUMBER: _ClassVar[int]
    a: Point
    b: Point
    def __init__(self, a: _Optional[_Union[Point, _Mapping]] = ..., b: _Optional[_Union[Point, _Mapping]] = ...) -> None: ...

class Circle(_message.Message):
    __slots__ = ("center", "radius")
    CENTER_FIELD_NUMBER: _ClassVar[int]
    RADIUS_FIELD_NUMBER: _ClassVar[int]
    center: Point
    radius: float
    def __init__(self, center: _Optional[_Union[Point, _Mapping]] = ..., radius: _Optional[float] = ...) -> None: ...

class Obstacles(_message.Message):
    __slots__ = ("segments", "circles")
    SEGMENTS_FIELD_NUMBER: _ClassVar[int]
    CIRCLES_FIELD_NUMBER: _ClassVar[int]
    segments: _containers.RepeatedCompositeFieldContainer[Segment]
    circles: _containers.RepeatedCompositeFieldContainer[Circle]
    def __init__(self, segments: _Optional[_Iterable[_Union[Segment, _Mapping]]] = ..., circles: _Optional[_Iterable[_Union[Circle, _Mapping]]] = ...) -> None: ...

class Group(_message.Message):
    __slots__ = ("ids",)
    IDS_FIELD_NUMBER: _ClassVar[int]
    ids: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, ids: _Optional[_Iterable[str]] = ...) -> None: ...

class Plan(_message.Message):
    __slots__ = ("id", "trajectory")
    ID_FIELD_NUMBER: _ClassVar[int]
    TRAJECTORY_FIELD_NUMBER: _ClassVar[int]
    id: str
    trajectory: _containers.RepeatedCompositeFieldContainer[Point]
    def __init__(self, id: _Optional[str] = ..., trajectory: _Optional[_Iterable[_Union[Point, _Mapping]]] = ...) -> None: ...

class Candidate(_message.Message):
    __slots__ = ("plans",)
    PLANS_FIELD_NUMBER: _ClassVar[int]
    plans: _containers.RepeatedCompositeFieldContainer[Plan]
    def __init__(self, plans: _Optional[_Iterable[_Union[Plan, _Mapping]]] = ...) -> None: ...

class SceneOptions(_message.Message):
    __slots__ = ("groups", "obstacles", "destinations", "horizon_steps", "modules", "frame_id", "modes", "plans", "candidates", "clearance_m")
    GROUPS_FIELD_NUMBER: _ClassVar[int]
    OBSTACLES_FIELD_NUMBER: _ClassVar[int]
    DESTINATIONS_FIELD_NUMBER: _ClassVar[int]
    HORIZON_STEPS_FIELD_NUMBER: _ClassVar[int]
    MODULES_FIELD_NUMBER: _ClassVar[int]
    FRAME_ID_FIELD_NUMBER: _ClassVar[int]
    MODES_FIELD_NUMBER: _ClassVar[int]
    PLANS_FIELD_NUMBER: _ClassVar[int]
    CANDIDATES_FIELD_NUMBER: _ClassVar[int]
    CLEARANCE_M_FIELD_NUMBER: _ClassVar[int]
    groups: _containers.RepeatedCompositeFieldContainer[Group]
    obstacles: Obstacles
    destinations: _containers.RepeatedCompositeFieldContainer[Point]
    horizon_steps: int
    modules: _containers.RepeatedScalarFieldContainer[str]
    frame_id: str
    modes: int
    plans: _containers.RepeatedCompositeFieldContainer[Plan]
    candidates: _containers.RepeatedCompositeFieldContainer[Candidate]
    clearance_m: float
    def __init__(self, groups: _Optional[_Iterable[_Union[Group, _Mapping]]] = ..., obstacles: _Optional[_Union[Obstacles, _Mapping]] = ..., destinations: _Optional[_Iterable[_Union[Point, _Mapping]]] = ..., horizon_steps: _Optional[int] = ..., modules: _Optional[_Iterable[str]] = ..., frame_id: _Optional[str] = ..., modes: _Optional[int] = ..., plans: _Optional[_Iterable[_Union[Plan, _Mapping]]] = ..., candidates: _Optional[_Iterable[_Union[Candidate, _Mapping]]] = ..., clearance_m: _Optional[float] = ...) -> None: ...

class FieldError(_message.Message):
    __slots__ = ("field", "reason")
    FIELD_FIELD_NUMBER: _ClassVar[int]
    REASON_FIELD_NUMBER: _ClassVar[int]
    field: str
    reason: str
    def __init__(self, field: _Optional[str] = ..., reason: _Optional[str] = ...) -> None: ...

class Problem(_message.Message):
    __slots__ = ("type", "title", "status", "code", "detail", "errors")
    TYPE_FIELD_NUMBER: _ClassVar[int]
    TITLE_FIELD_NUMBER: _ClassVar[int]
    STATUS_FIELD_NUMBER: _ClassVar[int]
    CODE_FIELD_NUMBER: _ClassVar[int]
    DETAIL_FIELD_NUMBER: _ClassVar[int]
    ERRORS_FIELD_NUMBER: _ClassVar[int]
    type: str
    title: str
    status: int
    code: str
    detail: str
    errors: _containers.RepeatedCompositeFieldContainer[FieldError]
    def __init__(self, type: _Optional[str] = ..., title: _Optional[str] = ..., status: _Optional[int] = ..., code: _Optional[str] = ..., detail: _Optional[str] = ..., errors: _Optional[_Iterable[_Union[FieldError, _Mapping]]] = ...) -> None: ...

class SnapshotAgent(_message.Message):
    __slots__ = ("id", "position")
    ID_FIELD_NUMBER: _ClassVar[int]
    POSITION_FIELD_NUMBER: _ClassVar[int]
    id: str
    position: Point
    def __init__(self, id: _Optional[str] = ..., position: _Optional[_Union[Point, _Mapping]] = ...) -> None: ...

class Snapshot(_message.Message):
    __slots__ = ("session_id", "timestamp", "agents", "options")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    TIMESTAMP_FIELD_NUMBER: _ClassVar[int]
    AGENTS_FIELD_NUMBER: _ClassVar[int]
    OPTIONS_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    timestamp: float
    agents: _containers.RepeatedCompositeFieldContainer[SnapshotAgent]
    options: SceneOptions
    def __init__(self, session_id: _Optional[str] = ..., timestamp: _Optional[float] = ..., agents: _Optional[_Iterable[_Union[SnapshotAgent, _Mapping]]] = ..., options: _Optional[_Union[SceneOptions, _Mapping]] = ...) -> None: ...

class Observation(_message.Message):
    __slots__ = ("t", "x", "y")
    T_FIELD_NUMBER: _ClassVar[int]
    X_FIELD_NUMBER: _ClassVar[int]
    Y_FIELD_NUMBER: _ClassVar[int]
    t: float
    x: float
    y: float
    def __init__(self, t: _Optional[float] = ..., x: _Optional[float] = ..., y: _Optional[float] = ...) -> None: ...

class HistoryAgent(_message.Message):
    __slots__ = ("id", "history")
    ID_FIELD_NUMBER: _ClassVar[int]
    HISTORY_FIELD_NUMBER: _ClassVar[int]
    id: str
    history: _containers.RepeatedCompositeFieldContainer[Observation]
    def __init__(self, id: _Optional[str] = ..., history: _Optional[_Iterable[_Union[Observation, _Mapping]]] = ...) -> None: ...

class PredictRequest(_message.Message):
    __slots__ = ("timestamp", "agents", "options")
    TIMESTAMP_FIELD_NUMBER: _ClassVar[int]
    AGENTS_FIELD_NUMBER: _ClassVar[int]
    OPTIONS_FIELD_NUMBER: _ClassVar[int]
    timestamp: float
    agents: _containers.RepeatedCompositeFieldContainer[HistoryAgent]
    options: SceneOptions
    def __init__(self, timestamp: _Optional[float] = ..., agents: _Optional[_Iterable[_Union[HistoryAgent, _Mapping]]] = ..., options: _Optional[_Union[SceneOptions, _Mapping]] = ...) -> None: ...

class Future(_message.Message):
    __slots__ = ("id", "positions")
    ID_FIELD_NUMBER: _ClassVar[int]
    POSITIONS_FIELD_NUMBER: _ClassVar[int]
    id: str
    positions: _containers.RepeatedCompositeFieldContainer[Point]
    def __init__(self, id: _Optional[str] = ..., positions: _Optional[_Iterable[_Union[Point, _Mapping]]] = ...) -> None: ...

class BatchScene(_message.Message):
    __slots__ = ("scene", "future")
    SCENE_FIELD_NUMBER: _ClassVar[int]
    FUTURE_FIELD_NUMBER: _ClassVar[int]
    scene: PredictRequest
    future: _containers.RepeatedCompositeFieldContainer[Future]
    def __init__(self, scene: _Optional[_Union[PredictRequest, _Mapping]] = ..., future: _Optional[_Iterable[_Union[Future, _Mapping]]] = ...) -> None: ...

class BatchRequest(_message.Message):
    __slots__ = ("scenes",)
    SCENES_FIELD_NUMBER: _ClassVar[int]
    scenes: _containers.RepeatedCompositeFieldContainer[BatchScene]
    def __init__(self, scenes: _Optional[_Iterable[_Union[BatchScene, _Mapping]]] = ...) -> None: ...

class ForceSeries(_message.Message):
    __slots__ = ("goal", "obstacle", "pedestrian", "group", "total")
    GOAL_FIELD_NUMBER: _ClassVar[int]
    OBSTACLE_FIELD_NUMBER: _ClassVar[int]
    PEDESTRIAN_FIELD_NUMBER: _ClassVar[int]
    GROUP_FIELD_NUMBER: _ClassVar[int]
    TOTAL_FIELD_NUMBER: _ClassVar[int]
    goal: _containers.RepeatedCompositeFieldContainer[Point]
    obstacle: _containers.RepeatedCompositeFieldContainer[Point]
    pedestrian: _containers.RepeatedCompositeFieldContainer[Point]
    group: _containers.RepeatedCompositeFieldContainer[Point]
    total: _containers.RepeatedCompositeFieldContainer[Point]
    def __init__(self, goal: _Optional[_Iterable[_Union[Point, _Mapping]]] = ..., obstacle: _Optional[_Iterable[_Union[Point, _Mapping]]] = ..., pedestrian: _Optional[_Iterable[_Union[Point, _Mapping]]] = ..., group: _Optional[_Iterable[_Union[Point, _Mapping]]] = ..., total: _Optional[_Iterable[_Union[Point, _Mapping]]] = ...) -> None: ...

class Goal(_message.Message):
    __slots__ = ("position", "direction", "probability")
    POSITION_FIELD_NUMBER: _ClassVar[int]
    DIRECTION_FIELD_NUMBER: _ClassVar[int]
    PROBABILITY_FIELD_NUMBER: _ClassVar[int]
    position: Point
    direction: Point
    probability: float
    def __init__(self, position: _Optional[_Union[Point, _Mapping]] = ..., direction: _Optional[_Union[Point, _Mapping]] = ..., probability: _Optional[float] = ...) -> None: ...

class Covariance(_message.Message):
    __slots__ = ("sxx", "sxy", "syy")
    SXX_FIELD_NUMBER: _ClassVar[int]
    SXY_FIELD_NUMBER: _ClassVar[int]
    SYY_FIELD_NUMBER: _ClassVar[int]
    sxx: float
    sxy: float
    syy: float
    def __init__(self, sxx: _Optional[float] = ..., sxy: _Optional[float] = ..., syy: _Optional[float] = ...) -> None: ...

class Mode(_message.Message):
    __slots__ = ("probability", "trajectory", "forces", "covariance")
    PROBABILITY_FIELD_NUMBER: _ClassVar[int]
    TRAJECTORY_FIELD_NUMBER: _ClassVar[int]
    FORCES_FIELD_NUMBER: _ClassVar[int]
    COVARIANCE_FIELD_NUMBER: _ClassVar[int]
    probability: float
    trajectory: _containers.RepeatedCompositeFieldContainer[Point]
    forces: ForceSeries
    covariance: _containers.RepeatedCompositeFieldContainer[Covariance]
    def __init__(self, probability: _Optional[float] = ..., trajectory: _Optional[_Iterable[_Union[Point, _Mapping]]] = ..., forces: _Optional[_Union[ForceSeries, _Mapping]] = ..., covariance: _Optional[_Iterable[_Union[Covariance, _Mapping]]] = ...) -> None: ...

class AgentPrediction(_message.Message):
    __slots__ = ("id", "status", "needs", "trajectory", "forces", "goal", "ade_m", "fde_m", "modes", "mode_remainder", "min_ade_m", "min_fde_m", "covariance")
    ID_FIELD_NUMBER: _ClassVar[int]
    STATUS_FIELD_NUMBER: _ClassVar[int]
    NEEDS_FIELD_NUMBER: _ClassVar[int]
    TRAJECTORY_FIELD_NUMBER: _ClassVar[int]
    FORCES_FIELD_NUMBER: _ClassVar[int]
    GOAL_FIELD_NUMBER: _ClassVar[int]
    ADE_M_FIELD_NUMBER: _ClassVar[int]
    FDE_M_FIELD_NUMBER: _ClassVar[int]
    MODES_FIELD_NUMBER: _ClassVar[int]
    MODE_REMAINDER_FIELD_NUMBER: _ClassVar[int]
    MIN_ADE_M_FIELD_NUMBER: _ClassVar[int]
    MIN_FDE_M_FIELD_NUMBER: _ClassVar[int]
    COVARIANCE_FIELD_NUMBER: _ClassVar[int]
    id: str
    status: str
    needs: str
    trajectory: _containers.RepeatedCompositeFieldContainer[Point]
    forces: ForceSeries
    goal: Goal
    ade_m: float
    fde_m: float
    modes: _containers.RepeatedCompositeFieldContainer[Mode]
    mode_remainder: float
    min_ade_m: float
    min_fde_m: float
    covariance: _containers.RepeatedCompositeFieldContainer[Covariance]
    def __init__(self, id: _Optional[str] = ..., status: _Optional[str] = ..., needs: _Optional[str] = ..., trajectory: _Optional[_Iterable[_Union[Point, _Mapping]]] = ..., forces: _Optional[_Union[ForceSeries, _Mapping]] = ..., goal: _Optional[_Union[Goal, _Mapping]] = ..., ade_m: _Optional[float] = ..., fde_m: _Optional[float] = ..., modes: _Optional[_Iterable[_Union[Mode, _Mapping]]] = ..., mode_remainder: _Optional[float] = ..., min_ade_m: _Optional[float] = ..., min_fde_m: _Optional[float] = ..., covariance: _Optional[_Iterable[_Union[Covariance, _Mapping]]] = ...) -> None: ...

class ModelInfo(_message.Message):
    __slots__ = ("name", "version", "sha256")
    NAME_FIELD_NUMBER: _ClassVar[int]
    VERSION_FIELD_NUMBER: _ClassVar[int]
    SHA256_FIELD_NUMBER: _ClassVar[int]
    name: str
    version: str
    sha256: str
    def __init__(self, name: _Optional[str] = ..., version: _Optional[str] = ..., sha256: _Optional[str] = ...) -> None: ...

class CandidatePrediction(_message.Message):
    __slots__ = ("agents", "min_distance_m", "closest_agent", "closest_step", "first_step_within_clearance")
    AGENTS_FIELD_NUMBER: _ClassVar[int]
    MIN_DISTANCE_M_FIELD_NUMBER: _ClassVar[int]
    CLOSEST_AGENT_FIELD_NUMBER: _ClassVar[int]
    CLOSEST_STEP_FIELD_NUMBER: _ClassVar[int]
    FIRST_STEP_WITHIN_CLEARANCE_FIELD_NUMBER: _ClassVar[int]
    agents: _containers.RepeatedCompositeFieldContainer[AgentPrediction]
    min_distance_m: float
    closest_agent: str
    closest_step: int
    first_step_within_clearance: int
    def __init__(self, agents: _Optional[_Iterable[_Union[AgentPrediction, _Mapping]]] = ..., min_distance_m: _Optional[float] = ..., closest_agent: _Optional[str] = ..., closest_step: _Optional[int] = ..., first_step_within_clearance: _Optional[int] = ...) -> None: ...

class Prediction(_message.Message):
    __slots__ = ("session_id", "timestamp", "step_s", "frame_id", "model", "agents", "candidates", "velocity_noise")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    TIMESTAMP_FIELD_NUMBER: _ClassVar[int]
    STEP_S_FIELD_NUMBER: _ClassVar[int]
    FRAME_ID_FIELD_NUMBER: _ClassVar[int]
    MODEL_FIELD_NUMBER: _ClassVar[int]
    AGENTS_FIELD_NUMBER: _ClassVar[int]
    CANDIDATES_FIELD_NUMBER: _ClassVar[int]
    VELOCITY_NOISE_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    timestamp: float
    step_s: float
    frame_id: str
    model: ModelInfo
    agents: _containers.RepeatedCompositeFieldContainer[AgentPrediction]
    candidates: _containers.RepeatedCompositeFieldContainer[CandidatePrediction]
    velocity_noise: VelocityNoise
    def __init__(self, session_id: _Optional[str] = ..., timestamp: _Optional[float] = ..., step_s: _Optional[float] = ..., frame_id: _Optional[str] = ..., model: _Optional[_Union[ModelInfo, _Mapping]] = ..., agents: _Optional[_Iterable[_Union[AgentPrediction, _Mapping]]] = ..., candidates: _Optional[_Iterable[_Union[CandidatePrediction, _Mapping]]] = ..., velocity_noise: _Optional[_Union[VelocityNoise, _Mapping]] = ...) -> None: ...

class VelocityNoise(_message.Message):
    __slots__ = ("ratio", "history_snapshots")
    RATIO_FIELD_NUMBER: _ClassVar[int]
    HISTORY_SNAPSHOTS_FIELD_NUMBER: _ClassVar[int]
    ratio: float
    history_snapshots: int
    def __init__(self, ratio: _Optional[float] = ..., history_snapshots: _Optional[int] = ...) -> None: ...

class BatchMetrics(_message.Message):
    __slots__ = ("ade", "fde", "agents", "min_ade", "min_fde")
    ADE_FIELD_NUMBER: _ClassVar[int]
    FDE_FIELD_NUMBER: _ClassVar[int]
    AGENTS_FIELD_NUMBER: _ClassVar[int]
    MIN_ADE_FIELD_NUMBER: _ClassVar[int]
    MIN_FDE_FIELD_NUMBER: _ClassVar[int]
    ade: float
    fde: float
    agents: int
    min_ade: float
    min_fde: float
    def __init__(self, ade: _Optional[float] = ..., fde: _Optional[float] = ..., agents: _Optional[int] = ..., min_ade: _Optional[float] = ..., min_fde: _Optional[float] = ...) -> None: ...

class BatchResponse(_message.Message):
    __slots__ = ("results", "metrics", "scene_metrics")
    RESULTS_FIELD_NUMBER: _ClassVar[int]
    METRICS_FIELD_NUMBER: _ClassVar[int]
    SCENE_METRICS_FIELD_NUMBER: _ClassVar[int]
    results: _containers.RepeatedCompositeFieldContainer[Prediction]
    metrics: BatchMetrics
    scene_metrics: _containers.RepeatedCompositeFieldContainer[BatchMetrics]
    def __init__(self, results: _Optional[_Iterable[_Union[Prediction, _Mapping]]] = ..., metrics: _Optional[_Union[BatchMetrics, _Mapping]] = ..., scene_metrics: _Optional[_Iterable[_Union[BatchMetrics, _Mapping]]] = ...) -> None: ...

class StreamReply(_message.Message):
    __slots__ = ("prediction", "error")
    PREDICTION_FIELD_NUMBER: _ClassVar[int]
    ERROR_FIELD_NUMBER: _ClassVar[int]
    prediction: Prediction
    error: Problem
    def __init__(self, prediction: _Optional[_Union[Prediction, _Mapping]] = ..., error: _Optional[_Union[Problem, _Mapping]] = ...) -> None: ...

class SessionRequest(_message.Message):
    __slots__ = ("session_id",)
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    def __init__(self, session_id: _Optional[str] = ...) -> None: ...

class TrackState(_message.Message):
    __slots__ = ("id", "observations", "last_seen", "goal", "hypotheses", "probabilities")
    ID_FIELD_NUMBER: _ClassVar[int]
    OBSERVATIONS_FIELD_NUMBER: _ClassVar[int]
    LAST_SEEN_FIELD_NUMBER: _ClassVar[int]
    GOAL_FIELD_NUMBER: _ClassVar[int]
    HYPOTHESES_FIELD_NUMBER: _ClassVar[int]
    PROBABILITIES_FIELD_NUMBER: _ClassVar[int]
    id: str
    observations: int
    last_seen: float
    goal: Goal
    hypotheses: _containers.RepeatedCompositeFieldContainer[Point]
    probabilities: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, id: _Optional[str] = ..., observations: _Optional[int] = ..., last_seen: _Optional[float] = ..., goal: _Optional[_Union[Goal, _Mapping]] = ..., hypotheses: _Optional[_Iterable[_Union[Point, _Mapping]]] = ..., probabilities: _Optional[_Iterable[float]] = ...) -> None: ...

class SessionState(_message.Message):
    __slots__ = ("session_id", "frame_id", "last_timestamp", "snapshots", "tracks", "noise_history")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    FRAME_ID_FIELD_NUMBER: _ClassVar[int]
    LAST_TIMESTAMP_FIELD_NUMBER: _ClassVar[int]
    SNAPSHOTS_FIELD_NUMBER: _ClassVar[int]
    TRACKS_FIELD_NUMBER: _ClassVar[int]
    NOISE_HISTORY_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    frame_id: str
    last_timestamp: float
    snapshots: int
    tracks: _containers.RepeatedCompositeFieldContainer[TrackState]
    noise_history: _containers.RepeatedCompositeFieldContainer[NoiseBin]
    def __init__(self, session_id: _Optional[str] = ..., frame_id: _Optional[str] = ..., last_timestamp: _Optional[float] = ..., snapshots: _Optional[int] = ..., tracks: _Optional[_Iterable[_Union[TrackState, _Mapping]]] = ..., noise_history: _Optional[_Iterable[_Union[NoiseBin, _Mapping]]] = ...) -> None: ...

class NoiseBin(_message.Message):
    __slots__ = ("start_s", "lag0_m2", "lag1_m2")
    START_S_FIELD_NUMBER: _ClassVar[int]
    LAG0_M2_FIELD_NUMBER: _ClassVar[int]
    LAG1_M2_FIELD_NUMBER: _ClassVar[int]
    start_s: float
    lag0_m2: float
    lag1_m2: float
    def __init__(self, start_s: _Optional[float] = ..., lag0_m2: _Optional[float] = ..., lag1_m2: _Optional[float] = ...) -> None: ...

class DeleteSessionResponse(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...
