"""Pinhole intrinsics of the downward camera (pixel centres at integer indices, v down)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auvsim.config import CameraConfig


@dataclass(frozen=True)
class Intrinsics:
    """fx, fy, cx, cy in pixels; (u, v) = (column, row); camera frame x right, y up, z backward (MuJoCo)."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    @classmethod
    def from_config(cls, cfg: CameraConfig) -> Intrinsics:
        w, h = int(cfg.width_px), int(cfg.height_px)
        fx = 0.5 * w / math.tan(math.radians(cfg.fovx_deg) / 2)
        fy = 0.5 * h / math.tan(math.radians(cfg.fovy_deg) / 2)
        return cls(fx, fy, (w - 1) / 2.0, (h - 1) / 2.0, w, h)

    @property
    def fovx_deg(self) -> float:
        return math.degrees(2 * math.atan(0.5 * self.width / self.fx))

    @property
    def fovy_deg(self) -> float:
        return math.degrees(2 * math.atan(0.5 * self.height / self.fy))

    def scaled(self, factor: float) -> Intrinsics:
        """Intrinsics of the same camera resampled by `factor` (0.5 = half resolution)."""
        w, h = round(self.width * factor), round(self.height * factor)
        sx, sy = w / self.width, h / self.height
        return Intrinsics(self.fx * sx, self.fy * sy, (self.cx + 0.5) * sx - 0.5, (self.cy + 0.5) * sy - 0.5, w, h)

    def rays_cam(self, uv_px: np.ndarray) -> np.ndarray:
        """(N, 2) pixels -> (N, 3) camera-frame rays with z = -1 (the camera looks along -z)."""
        uv = np.asarray(uv_px, float).reshape(-1, 2)
        x = (uv[:, 0] - self.cx) / self.fx
        y = -(uv[:, 1] - self.cy) / self.fy
        return np.column_stack([x, y, -np.ones_like(x)])

    def project_cam(self, points_cam: np.ndarray) -> np.ndarray:
        """(N, 3) camera-frame points in front of the camera (z < 0) -> (N, 2) pixels."""
        p = np.asarray(points_cam, float).reshape(-1, 3)
        s = -p[:, 2]
        return np.column_stack([self.cx + self.fx * p[:, 0] / s, self.cy - self.fy * p[:, 1] / s])

    def ray_norm_grid(self, width: int | None = None, height: int | None = None) -> np.ndarray:
        """(H, W) float32 length of the z = 1 ray per pixel (range = depth * norm), optionally resampled."""
        intr = self if width is None else self.scaled(width / self.width)
        u = (np.arange(intr.width, dtype=np.float32) - intr.cx) / intr.fx
        v = (np.arange(intr.height, dtype=np.float32) - intr.cy) / intr.fy
        return np.sqrt(1.0 + u[None, :] ** 2 + v[:, None] ** 2).astype(np.float32)

    def corners_px(self) -> np.ndarray:
        """The four image corners (outer pixel edges) in the order TL, TR, BR, BL."""
        w, h = self.width - 0.5, self.height - 0.5
        return np.array([[-0.5, -0.5], [w, -0.5], [w, h], [-0.5, h]])
