"""Grid terms of the image formation: lamp shares on tilted surfaces, grid coverage, near-lens veil, isotropic blur."""

import math

import numpy as np
import pytest

from auvsim.camera import Intrinsics
from auvsim.camera.optics import GL_LIGHT_LEVEL, JERLOV, Lamp
from auvsim.camera.water import ImageFormation
from auvsim.config import CameraConfig, WaterConfig

CAM = CameraConfig(width_px=160, height_px=120)
QUIET = dict(forward_scatter=False, blur_sigma_px=0.0)


def formation(jerlov="II", lamps=(), camera=CAM, **kw) -> ImageFormation:
    return ImageFormation(
        WaterConfig(jerlov=jerlov, **kw), Intrinsics.from_config(camera), list(lamps), np.random.default_rng(0), None,
        camera,
    )  # fmt: skip


def plane_depth(intr: Intrinsics, normal: np.ndarray, point_m: np.ndarray) -> np.ndarray:
    """(H, W) depth (m along -z) of the plane through `point_m` with `normal` (camera frame), per pixel."""
    vv, uu = np.indices((intr.height, intr.width), dtype=float)
    ray = np.stack([(uu - intr.cx) / intr.fx, -(vv - intr.cy) / intr.fy, -np.ones_like(uu)], axis=-1)
    return (np.dot(point_m, normal) / (ray @ normal)).astype(np.float32)


def ray_at(intr: Intrinsics, u, v) -> np.ndarray:
    return np.stack(np.broadcast_arrays((u - intr.cx) / intr.fx, -(v - intr.cy) / intr.fy, -1.0), axis=-1)


@pytest.mark.parametrize("gl", ["spot", "directional"])
@pytest.mark.parametrize(("grid_step_px", "depth_m"), [(16, 1.5), (1, 0.3)])
def test_two_lamps_on_a_tilted_seabed_weigh_by_their_incidence_on_it(grid_step_px, depth_m, gl):
    # A slope facing the port lamp: each lamp's share of the light is its beam x cos(incidence) on the slope's
    # true normal over d^2; a normal facing the camera instead would weigh the lamps differently. What the GL
    # pass drew is divided out: a spot lamp's beam x cos(incidence), or a directional light's cosine against its
    # axis (the lamps that cast no shadow). Close up on the finest grid the normals come from millimetre
    # differences and must still be unit vectors.
    normal = np.array([-1.0, 0.0, 1.2]) / math.hypot(1.0, 1.2)
    lamps = [
        Lamp(np.array([-0.3, 0.1, 0.0]), np.array([0.0, 0.0, -1.0]), 2.0, math.radians(80), 10.0, name="port"),
        Lamp(np.array([0.25, 0.0, 0.05]), np.array([0.1, 0.0, -1.0]) / math.hypot(0.1, 1.0), 2.0, math.radians(80),
             40.0, name="stbd"),
    ]  # fmt: skip
    f = formation("3C", lamps, grid_step_px=grid_step_px, **QUIET)
    if gl == "spot":
        f.gl_spot_lamps = frozenset({"port", "stbd"})
    intr = f.intr
    depth = plane_depth(intr, normal, np.array([0.0, 0.0, -depth_m]))
    terms = f.coarse_terms(depth)
    uu, vv = np.meshgrid(f._iu, f._iv)
    pts = ray_at(intr, uu, vv) * depth[vv, uu][..., None]
    c = np.array(JERLOV["3C"].c_rgb)
    num, den = np.zeros(pts.shape[:2] + (3,)), np.zeros(pts.shape[:2])
    for lamp in lamps:
        d = pts - lamp.position_cam_m
        dist = np.linalg.norm(d, axis=-1)
        u = d / dist[..., None]
        cos_axis = u @ lamp.axis_cam
        beam = np.where(cos_axis >= math.cos(lamp.cutoff_rad), np.clip(cos_axis, 0, 1) ** lamp.exponent, 0)
        geo = beam * np.clip(-(u @ normal), 0, None)
        den += GL_LIGHT_LEVEL * (geo if gl == "spot" else max(0.0, -float(lamp.axis_cam @ normal)))
        num += (lamp.intensity_w_sr * geo / dist**2)[..., None] * np.exp(-dist[..., None] * c)
    r = np.linalg.norm(pts, axis=-1)
    want = num / den[..., None] / math.pi * np.exp(-r[..., None] * c)
    assert np.all(den > 0.05)  # both lamps light the whole slope
    np.testing.assert_allclose(terms["direct"], want, rtol=2e-3)


def test_the_grid_reaches_the_last_pixel_when_the_width_is_not_a_multiple_of_the_step():
    # Nodes every 16 px from 8 px in: on a 161 x 113 frame the last ones would fall past the edge and are
    # moved onto the last pixel row and column, so the right and bottom edges are evaluated where they are.
    cam = CameraConfig(width_px=161, height_px=113)
    f = formation("II", [], camera=cam, **QUIET)
    vv, uu = np.indices((113, 161))
    depth = (1.0 + 0.01 * uu + 0.001 * vv).astype(np.float32)  # the depth encodes the pixel it is read at
    z = f.coarse_terms(depth)["range_m"] / np.linalg.norm(ray_at(f.intr, *np.meshgrid(f._iu, f._iv)), axis=-1)
    u_read = np.rint((z[0] - 1.0 - 0.001 * 8) / 0.01)
    v_read = np.rint((z[:, 0] - 1.0 - 0.01 * 8) / 0.001)
    np.testing.assert_array_equal(u_read, [*range(8, 161, 16), 160])
    np.testing.assert_array_equal(v_read, [*range(8, 113, 16), 112])


def test_a_lamp_beside_the_port_lights_the_first_centimetres_of_the_veil():
    # The lamp looks across the view right in front of the lens: much of the backscatter comes from the first
    # centimetre, which the table must integrate from the lens (t = 0), not from its first sample on.
    axis = np.array([0.0, -1.0, -0.3]) / math.hypot(1.0, 0.3)
    lamp = Lamp(np.array([0.0, 0.03, -0.003]), axis, 2.0, math.radians(70), 10.0)
    f = formation("3C", [lamp])
    iop = JERLOV["3C"]
    b, c = np.array(iop.b_rgb), np.array(iop.c_rgb)
    gi, gj = 3, 4
    ray = f._dir[gi, gj].astype(float)
    for r_m in (0.01, 0.05, 0.5):
        n = 200_000
        t = (np.arange(n) + 0.5) / n * r_m
        v = ray[None, :] * t[:, None] - lamp.position_cam_m
        d = np.linalg.norm(v, axis=1)
        u = v / d[:, None]
        cos_axis = u @ lamp.axis_cam
        cut, inner = math.cos(lamp.cutoff_rad), math.cos(lamp.cutoff_rad - math.radians(8))
        beam = np.where(cos_axis >= cut, np.clip(cos_axis, 0, 1) ** 2, 0) * np.clip(
            (cos_axis - cut) / (inner - cut), 0, 1
        )
        g = WaterConfig().phase_g
        phase = (1 - g * g) / (4 * np.pi * (1 + g * g - 2 * g * (u @ -ray)) ** 1.5)
        w = lamp.intensity_w_sr * beam * phase / d**2
        want = (w[:, None] * np.exp(-(d + t)[:, None] * c)).sum(axis=0) * (r_m / n) * b
        back = f.backscatter(np.full(f._dir.shape[:2], r_m, np.float32))[gi, gj]
        np.testing.assert_allclose(back, want, rtol=0.03, err_msg=str(r_m))


def test_forward_scatter_blurs_a_bright_patch_as_much_across_as_down():
    rgb = np.zeros((120, 160, 3), np.uint8)
    rgb[56:64, 76:84] = 255  # 8 x 8 px, aligned with the 1/4-resolution cells
    depth = np.full((120, 160), 1.0, np.float32)
    lamp = Lamp(np.zeros(3), np.array([0.0, 0.0, -1.0]), 2.0, math.radians(60), 10.0)
    form = formation("3C", [lamp], blur_sigma_px=0.0)
    on = form.radiance(rgb, depth).astype(float)
    off = formation("3C", [lamp], **QUIET).radiance(rgb, depth).astype(float)
    halo = (on - off)[..., 1]
    assert halo.min() >= -1e-6 * halo.max()
    vv, uu = np.indices(halo.shape)
    tot = halo.sum()
    mu, mv = (halo * uu).sum() / tot, (halo * vv).sum() / tot
    su = math.sqrt((halo * (uu - mu) ** 2).sum() / tot)
    sv = math.sqrt((halo * (vv - mv) ** 2).sum() / tot)
    sigma = form.last_terms["forward_scatter_sigma_px"]
    assert sigma > 4  # turbid water at 1 m: a blur of several pixels
    assert su == pytest.approx(sv, rel=0.05)
    # The patch (sigma^2 = 8^2 / 12) spread by the blur, and a little more by the 1/4 resampling.
    assert math.hypot(sigma, math.sqrt(64 / 12)) < su < 1.15 * math.hypot(sigma, math.sqrt(64 / 12))
