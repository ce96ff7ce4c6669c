"""Training where the interaction signal is.

In a joint rollout every neighbour is itself a prediction, mostly constant velocity: the
loss rewards a pedestrian force only as far as a predicted neighbour's path is right, which
is why a force trained that way alone learns to do almost nothing. Two terms put the signal
back:

- **known futures** (teacher-forced neighbours, the case a robot's plan creates): in a share
  of the training entries a random half of the targets move along their true futures, given
  as plans, and the loss is over the other targets, who see where those neighbours really go;
- **a collision penalty**: at each output step a predicted pair pays the shortfall of its
  separation below a threshold: where both futures are known, the pair's own smallest true
  separation, capped at ``comfort_m`` (real people who passed each other 0.6 m apart must be
  predicted to pass with room, those who walked 0.3 m apart may); where one is not known,
  ``COLLISION_DISTANCE_M``: predicted people must not walk through each other.
"""

from __future__ import annotations

from typing import Final

import numpy as np
import torch
from torch import Tensor

from sfmgnet.evaluate.metrics import TRAJNET_PERSON_RADIUS_M
from sfmgnet.train.real_samples import SceneSamples

#: Share of a teacher-forced entry's targets that move along their true future.
PLANNED_TARGET_SHARE: Final = 0.5
#: A predicted pair whose true separation is not known is penalised closer than this [m]:
#: Trajnet++'s collision distance, twice a person radius of 0.1 m.
COLLISION_DISTANCE_M: Final = 2 * TRAJNET_PERSON_RADIUS_M
#: The default cap on a known pair's threshold [m]: closer than people pass each other at
#: ease (about a shoulder width and a half, centre to centre).
COMFORT_DISTANCE_M: Final = 0.5
#: Floor under a squared separation before its square root [m²]: a finite gradient where two
#: predicted positions coincide.
_GAP_SQ_FLOOR_M2: Final = 1e-8


def with_known_futures(samples: SceneSamples, rng: np.random.Generator, entry_share: float
                       ) -> SceneSamples:
    """``samples`` with a share ``entry_share`` of the entries giving a random
    ``PLANNED_TARGET_SHARE`` of their targets' true futures as plans (``plan``,
    ``plan_mask``); an entry whose targets would all be planned keeps none planned, so every
    entry has targets left to score."""
    targets = samples.target_mask.numpy()
    chosen = rng.random(len(targets)) < entry_share
    planned = (rng.random(targets.shape) < PLANNED_TARGET_SHARE) & targets & chosen[:, None]
    planned[~(targets & ~planned).any(axis=1)] = False
    planned_t = torch.from_numpy(planned)
    x = dict(samples.inputs)
    x["plan"] = torch.where(planned_t[..., None, None], samples.future.to(x["plan"].dtype),
                            x["plan"])
    x["plan_mask"] = planned_t
    return SceneSamples(x, samples.future, samples.target_mask, samples.n_agents)


def collision_penalty(predicted: Tensor, samples: SceneSamples,
                      comfort_m: float = COMFORT_DISTANCE_M) -> Tensor:
    """Mean over the predicted agents of Σ over the others and the 12 steps of
    max(threshold − gap, 0) / 12 [m], with gap a pair's predicted separation and threshold
    min(the pair's smallest true separation, ``comfort_m``) where both futures are known,
    else ``COLLISION_DISTANCE_M``.

    Args:
        predicted: (S, A, 12, 2) the rollout's positions [m] (plans for planned agents).
    """
    x = samples.inputs
    agents, planned = x["agent_mask"], x["plan_mask"]
    n_agents = agents.shape[1]
    difference = predicted[:, :, None] - predicted[:, None]  # (S, A, A, T, 2)
    gap = torch.sqrt((difference * difference).sum(-1) + _GAP_SQ_FLOOR_M2)
    known = samples.target_mask
    truth = torch.linalg.vector_norm(samples.future[:, :, None] - samples.future[:, None],
                                     dim=-1).amin(-1)  # (S, A, A)
    threshold = torch.where(known[:, :, None] & known[:, None], torch.clamp(truth, max=comfort_m),
                            COLLISION_DISTANCE_M)
    others = ~torch.eye(n_agents, dtype=torch.bool)[None]
    mover = agents & ~planned  # who the rollout predicts
    pair = mover[:, :, None] & agents[:, None] & others
    shortfall = torch.relu(threshold.unsqueeze(-1).to(gap.dtype) - gap)
    per_agent = torch.where(pair.unsqueeze(-1), shortfall, 0.0).sum(dim=(2, 3))
    per_agent = per_agent / predicted.shape[2]
    return per_agent[mover].mean() if mover.any() else per_agent.sum() * 0.0
