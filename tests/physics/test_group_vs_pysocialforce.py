"""The group gaze and coherence forces against an independent implementation, pysocialforce.

pysocialforce (Gao, after Moussaïd et al. 2010) writes the gaze force as
−factor · θ · e with the unit desired direction e and its coherence force as factor · n(A, C)
beyond (N − 1)/2 m. Ours uses V_desired = v⁰ e, so with v⁰ = 1 for every agent and the factors
and field of view aligned, the two must agree.
"""

from __future__ import annotations

import importlib
import os
from types import ModuleType

import numpy as np
import pytest
import torch

from sfmgnet.config import SFMGParams
from sfmgnet.physics.forces import desired_direction, group_force
from sfmgnet.physics.geometry import group_geometry


@pytest.fixture(scope="module")
def psf(tmp_path_factory) -> ModuleType:
    """pysocialforce, a test-only dependency (the dev extra; a missing install fails).

    Importing it opens a log file named file.log in the working directory, so it is imported
    from a temporary one.
    """
    here = os.getcwd()
    os.chdir(tmp_path_factory.mktemp("pysocialforce"))
    try:
        return importlib.import_module("pysocialforce")
    finally:
        os.chdir(here)


def random_configuration(rng: np.random.Generator):
    n = int(rng.integers(2, 9))
    pos = rng.uniform(-3, 3, (n, 2))
    vel = rng.normal(0, 1, (n, 2))
    goal = rng.uniform(-8, 8, (n, 2))
    # Partition agents into groups of 1–4 at random; singletons are "no group".
    order = rng.permutation(n)
    groups, cursor = [], 0
    while cursor < n:
        size = int(rng.integers(1, 5))
        groups.append(sorted(order[cursor:cursor + size].tolist()))
        cursor += size
    return pos, vel, goal, [g for g in groups if len(g) >= 2]


def pysocialforce_group_forces(psf, pos, vel, goal, groups, S_vis, S_att, fov_deg):
    state = np.concatenate([pos, vel, goal], axis=1)
    sim = psf.Simulator(state, groups=groups, obstacles=None)
    sim.config.config["group_gaze_force"] = {"factor": S_vis, "fov_phi": fov_deg}
    sim.config.config["group_coherence_force"] = {"factor": S_att}
    gaze, coherence = psf.forces.GroupGazeForce(), psf.forces.GroupCoherenceForce()
    gaze.init(sim, sim.config)
    coherence.init(sim, sim.config)
    return gaze.get_force(), coherence.get_force()


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(25))
def test_group_forces_match_pysocialforce(psf, seed):
    rng = np.random.default_rng(seed)
    pos, vel, goal, groups = random_configuration(rng)
    params = SFMGParams(S_vis=float(rng.uniform(1, 5)), S_att=float(rng.uniform(1, 5)),
                        fov_half_angle_rad=float(np.radians(rng.uniform(60, 120))))
    gaze, coherence = pysocialforce_group_forces(
        psf, pos, vel, goal, groups, params.S_vis, params.S_att,
        np.degrees(params.fov_half_angle_rad),
    )
    group_id = np.full(len(pos), -1)
    for k, members in enumerate(groups):
        group_id[members] = k
    t_pos = torch.tensor(pos[None])
    heading = desired_direction(t_pos, torch.tensor(goal[None]), params.distance_eps_m)
    geometry = group_geometry(t_pos, torch.ones(1, len(pos), dtype=torch.bool),
                              torch.tensor(group_id[None]))
    ours = group_force(t_pos, heading, torch.ones(1, len(pos), dtype=torch.float64), geometry,
                       params.S_vis, params.S_att, params.fov_half_angle_rad,
                       params.distance_eps_m)
    np.testing.assert_allclose(ours.vis[0].numpy(), gaze, atol=1e-9, rtol=0)
    np.testing.assert_allclose(ours.att[0].numpy(), coherence, atol=1e-9, rtol=0)


def test_the_comparison_exercises_both_forces(psf):
    """Across the seeds above, both the gaze and the coherence force are non-zero somewhere,
    so the agreement is not a comparison of zeros."""
    gaze_total = coherence_total = 0.0
    for seed in range(25):
        rng = np.random.default_rng(seed)
        pos, vel, goal, groups = random_configuration(rng)
        gaze, coherence = pysocialforce_group_forces(psf, pos, vel, goal, groups, 4.0, 3.0,
                                                     90.0)
        gaze_total += np.abs(gaze).sum()
        coherence_total += np.abs(coherence).sum()
    assert gaze_total > 1.0
    assert coherence_total > 1.0
