"""Cable detectors behind one interface (image + estimated pose in, Detection or None out) and projection."""

from __future__ import annotations

from typing import Any, Protocol

from auvsim.camera.intrinsics import Intrinsics
from auvsim.camera.render import CameraFrame, CameraPose
from auvsim.config import Config
from auvsim.perception.detector import EdgePairDetector, ImageLine, OpenCVDetector
from auvsim.perception.oracle import OracleDetector
from auvsim.perception.projection import (
    footprint_quad,
    pixel_cov_to_seafloor,
    pixel_to_seafloor,
    seafloor_to_pixel,
)
from auvsim.routes import Route
from auvsim.types import Detection, NavEstimate


class Detector(Protocol):
    def detect(self, frame: CameraFrame, est_pose: CameraPose, nav: NavEstimate) -> Detection | None: ...


def make_detector(cfg: Config, route: Route, intr: Intrinsics, scene: Any = None) -> Detector:
    """The configured detector; the oracle uses the scene's cable exposure when a scene is given.

    Any kind other than oracle and opencv is a plug-in (`auvsim.perception.plugins`).
    """
    if cfg.detector.kind not in ("oracle", "opencv"):
        from auvsim.perception.plugins import make_plugin_detector

        return make_plugin_detector(cfg.detector, intr)
    if cfg.detector.kind == "oracle":
        exposure = getattr(scene, "cable_exposure", None) if scene is not None else None
        profile = getattr(scene, "profile", None) if scene is not None else None
        top_z, r = None, 0.5 * cfg.scene.cable_diameter_m
        if profile is not None and len(profile.arc_m) == len(route.arc_m):
            top_z = profile.centre_enu_m[:, 2] + r
        return OracleDetector(route, intr, cfg.detector, exposure, top_z, r)
    cls = EdgePairDetector if cfg.detector.opencv_pipeline == "edge_pair" else OpenCVDetector
    return cls(intr, cfg.detector, cfg.scene.cable_diameter_m, seed=cfg.run.seed)


__all__ = [
    "Detector",
    "EdgePairDetector",
    "ImageLine",
    "OpenCVDetector",
    "OracleDetector",
    "footprint_quad",
    "make_detector",
    "pixel_cov_to_seafloor",
    "pixel_to_seafloor",
    "seafloor_to_pixel",
]
