"""Seafloor scene: terrain, cable meshes with buried sections, the attached vehicle, lights and camera."""

from auvsim.scene.build import SCENE_VERSION, Scene, build_scene
from auvsim.scene.cable import CableCacheWarning

__all__ = ["SCENE_VERSION", "CableCacheWarning", "Scene", "build_scene"]
