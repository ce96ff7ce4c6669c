"""Real pedestrian data: one reader interface (``base``), one module per dataset family."""

from sfmgnet.data.base import Recording, Scene, SceneUnavailableError, Tracks, resolve_data_root
from sfmgnet.data.opentraj import SCENES, available_scenes, load_scene

__all__ = [
    "SCENES",
    "Recording",
    "Scene",
    "SceneUnavailableError",
    "Tracks",
    "available_scenes",
    "load_scene",
    "resolve_data_root",
]
