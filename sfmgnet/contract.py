"""The data contract every layer shares: axis letters, units, time constants (stdlib only).

Axis letters used in shapes and einsum strings throughout the code base:

- ``S``: scenes (simulation runs, evaluation windows) in a batch
- ``A``: agents (pedestrians) in a scene, padded; a boolean agent mask marks the real ones
- ``T``: time steps
- ``K``: neighbours of an agent, or goal hypotheses
- ``M``: line-segment obstacles; ``C``: circle obstacles

Units: positions in metres [m], velocities in [m/s], forces are accelerations in [m/s²]
(the social force model works per unit mass), times in seconds [s], angles in radians.
"""

from typing import Final

SCHEMA_VERSION: Final = "1"

#: Integration step of the simulator and of the network's rollout [s].
SIM_STEP_S: Final = 0.1

#: Annotation step of the ETH/UCY recordings [s], and the step of every predicted horizon.
ANNOTATION_STEP_S: Final = 0.4

#: Internal integration steps per annotation (and output) step: 0.4 s / 0.1 s.
SIM_STEPS_PER_ANNOTATION: Final = round(ANNOTATION_STEP_S / SIM_STEP_S)

#: Predicted steps of a horizon (4.8 s at ``ANNOTATION_STEP_S``).
HORIZON_STEPS: Final = 12

#: Observed annotation steps of the evaluation protocol (8 positions, 2.8 s of track).
OBSERVED_STEPS: Final = 8

#: The four modelled forces (modules net1-net4), in the order of every module mask.
MODULE_NAMES: Final = ("goal", "obstacle", "pedestrian", "group")
#: Module mask of each ablation (Table 2's, and "kinematic": every force off), in
#: ``MODULE_NAMES`` order: the graph's ``module_mask`` input.
ABLATIONS: Final = {
    "kinematic": (0.0, 0.0, 0.0, 0.0),
    "att": (1.0, 0.0, 0.0, 0.0),
    "abr": (1.0, 1.0, 0.0, 0.0),
    "abrpr": (1.0, 1.0, 1.0, 0.0),
    "full": (1.0, 1.0, 1.0, 1.0),
}

#: Names of the force components of Eq. 10, in the order they are stored on the force axis.
FORCE_COMPONENTS: Final = ("goal", "obstacle", "pedestrian", "group", "noise")

#: Group id of an agent that belongs to no group.
NO_GROUP: Final = -1

#: Per-force breakdown a predictor returns for each predicted step, in this order on its axis:
#: the four modelled forces and their recombined total (what moved the agent).
PREDICTED_FORCES: Final = ("goal", "obstacle", "pedestrian", "group", "total")

#: The goal point handed to the network lies this far along e_α [m], in training and at
#: inference alike (only its direction matters to the forces).
GOAL_DISTANCE_M: Final = 10.0

#: Where a rollout's goal direction comes from: the IMM's e_α, the last observed heading, or
#: the mean heading over the last three observed steps (the direction cv3 extrapolates).
GOAL_SOURCES: Final = ("imm", "heading", "heading3")
#: How far back each goal source's heading looks [s] ("imm" falls back on the last step's
#: heading where the IMM has no estimate yet).
HEADING_SPAN_S: Final = {"imm": ANNOTATION_STEP_S, "heading": ANNOTATION_STEP_S,
                         "heading3": 3 * ANNOTATION_STEP_S}
#: The network predictors' default goal source: the 1.2 s heading, which measured better than
#: the IMM on every real scene (docs/experiments.md); the IMM stays selectable.
DEFAULT_GOAL_SOURCE: Final = "heading3"

#: Most futures per person a request or ``sfmgnet evaluate --modes`` may ask for
#: (sfmgnet.goals.modes).
MAX_MODES: Final = 9

#: Spread of each mode's Gaussian per second of horizon in the NLL of ``sfmgnet evaluate
#: --modes`` [m/s]: σ_t = 0.2 m/s × t, 0.96 m at 4.8 s (about the single-future FDE of the
#: real scenes).
DEFAULT_MODE_SPREAD_MPS: Final = 0.2

#: How far back a session pools the velocity filter's noise statistic [s]: the second-difference
#: sums of every snapshot it answered in the last 30 s (one per 0.4 s), the service's sessions
#: and ``sfmgnet evaluate --alone`` alike.
NOISE_HISTORY_S: Final = 30.0
