"""Pixel <-> flat-seabed projection from a camera pose and intrinsics, footprints and pixel-error covariances."""

from __future__ import annotations

import functools

import numpy as np

from auvsim.camera.intrinsics import Intrinsics
from auvsim.camera.render import CameraPose
from auvsim.types import CableObservation

# Rays closer to the horizon than this never reach a finite footprint; they are clipped there.
_MIN_DOWN_COMPONENT = 1e-3


def pixel_to_seafloor(uv_px: np.ndarray, pose: CameraPose, intr: Intrinsics) -> np.ndarray:
    """(N, 2) pixels -> (N, 3) ENU points on the flat seabed `pose.altitude_m` below the camera."""
    return _rays_to_seafloor(intr.rays_cam(uv_px), pose)


def _rays_to_seafloor(rays_cam: np.ndarray, pose: CameraPose) -> np.ndarray:
    rays_w = rays_cam @ pose.R_world_cam.T
    down = np.maximum(-rays_w[:, 2], _MIN_DOWN_COMPONENT)
    t = pose.altitude_m / down
    return pose.position_enu_m[None, :] + t[:, None] * rays_w


@functools.lru_cache(maxsize=16)
def _corner_rays_cam(intr: Intrinsics) -> np.ndarray:
    rays = intr.rays_cam(intr.corners_px())
    rays.flags.writeable = False
    return rays


def seafloor_to_pixel(points_enu_m: np.ndarray, pose: CameraPose, intr: Intrinsics) -> np.ndarray:
    """(N, 2) seabed points (z from the flat seabed) or (N, 3) ENU points -> (N, 2) pixels."""
    p = np.asarray(points_enu_m, float)
    if p.shape[-1] == 2:
        z = np.full((len(p), 1), pose.position_enu_m[2] - pose.altitude_m)
        p = np.hstack([p, z])
    cam = (p - pose.position_enu_m[None, :]) @ pose.R_world_cam
    return intr.project_cam(cam)


def footprint_quad(pose: CameraPose, intr: Intrinsics) -> np.ndarray:
    """(4, 2) ENU corners of the image on a flat seabed at the pose's altitude (TL, TR, BR, BL), read-only.

    Kept on the pose for its intrinsics: a mission frame asks for the true footprint twice (scoring and the
    oracle detector), and a pose is a value (its arrays are never changed after it is made).
    """
    memo = pose.__dict__.get("_footprint_quad")
    if memo is not None and (memo[0] is intr or memo[0] == intr):
        return memo[1]
    quad = _rays_to_seafloor(_corner_rays_cam(intr), pose)[:, :2]
    quad.flags.writeable = False
    object.__setattr__(pose, "_footprint_quad", (intr, quad))  # a frozen dataclass: set past its __setattr__
    return quad


def seafloor_jacobian(uv_px: np.ndarray, pose: CameraPose, intr: Intrinsics, step_px: float = 0.5) -> np.ndarray:
    """(N, 2, 2) d(east, north)/d(u, v) of the pixel -> seabed map, by central differences."""
    uv = np.asarray(uv_px, float).reshape(-1, 2)
    jac = np.empty((len(uv), 2, 2))
    for k in range(2):
        d = np.zeros(2)
        d[k] = step_px
        plus = pixel_to_seafloor(uv + d, pose, intr)[:, :2]
        minus = pixel_to_seafloor(uv - d, pose, intr)[:, :2]
        jac[:, :, k] = (plus - minus) / (2 * step_px)
    return jac


def pixel_cov_to_seafloor(
    uv_px: np.ndarray, pose: CameraPose, intr: Intrinsics, sigma_px: float, altitude_sigma_m: float = 0.0
) -> np.ndarray:
    """(N, 2, 2) ENU covariance of seabed points from isotropic pixel error (and optional altitude error)."""
    jac = seafloor_jacobian(uv_px, pose, intr)
    cov = sigma_px**2 * np.einsum("nik,njk->nij", jac, jac)
    if altitude_sigma_m > 0:
        # A range error scales the offset from the nadir point: d(point)/d(altitude) = offset / altitude.
        pts = pixel_to_seafloor(uv_px, pose, intr)[:, :2] - pose.position_enu_m[None, :2]
        g = pts / max(pose.altitude_m, 1e-6)
        cov += altitude_sigma_m**2 * np.einsum("ni,nj->nij", g, g)
    return cov


def line_observation(
    endpoints_px: np.ndarray,
    est_pose: CameraPose,
    intrinsics: Intrinsics,
    pixel_sigma_px: float,
    spacing_m: float,
    confidence: float = 1.0,
) -> CableObservation:
    """Seabed points every `spacing_m` along an image line, projected through the ESTIMATED pose, with covariances.

    `t_s` is 0 and `nav_cov_m2` zero here: detectors fill both from their navigation estimate.
    """
    ends_px = np.asarray(endpoints_px, float).reshape(2, 2)
    ends_w = pixel_to_seafloor(ends_px, est_pose, intrinsics)[:, :2]
    length = float(np.linalg.norm(ends_w[1] - ends_w[0]))
    k = max(2, int(np.ceil(length / spacing_m)) + 1)
    t = np.linspace(0.0, 1.0, k)[:, None]
    uv = ends_px[0][None, :] * (1 - t) + ends_px[1][None, :] * t
    pts = pixel_to_seafloor(uv, est_pose, intrinsics)[:, :2]
    cov = pixel_cov_to_seafloor(uv, est_pose, intrinsics, pixel_sigma_px)
    d = pts[-1] - pts[0]
    direction = d / max(float(np.linalg.norm(d)), 1e-9)
    return CableObservation(0.0, pts, cov, np.zeros((2, 2)), float(confidence), direction)
