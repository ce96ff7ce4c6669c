"""SFMG physics in torch: geometry, the forces of Eqs. 1–10, integration. ONNX-exportable."""

from sfmgnet.physics.forces import Obstacles, SFMGForces, sfmg_forces
from sfmgnet.physics.integrate import ExplicitEuler, SemiImplicitEuler, State, clamp_speed

__all__ = [
    "ExplicitEuler",
    "Obstacles",
    "SFMGForces",
    "SemiImplicitEuler",
    "State",
    "clamp_speed",
    "sfmg_forces",
]
