"""Image formation from IOPs: contrast falls as exp(-c r), lamps and backscatter scale with power, noise only in the dark."""

import dataclasses

import cv2
import mujoco
import numpy as np
import pytest

from auvsim.camera import CameraRenderer, Intrinsics
from auvsim.camera.optics import GL_LIGHT_LEVEL, JERLOV, Lamp, hg_backscatter_fraction
from auvsim.camera.water import ImageFormation
from auvsim.config import CameraConfig, WaterConfig
from auvsim.testing.tiny_scene import VEHICLE_XML, tiny_scene

CAM = CameraConfig(width_px=160, height_px=120)
QUIET = dict(forward_scatter=False, blur_sigma_px=0.0)


def target_scene(daylight: bool, box_m: float = 0.06):
    """Grey seabed (albedo 0.5), a black square target at the origin, the vehicle; optional daylight."""
    spec = mujoco.MjSpec()
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 160, 120
    spec.visual.headlight.active = 0
    spec.stat.extent = 10.0
    spec.worldbody.add_geom(name="seabed", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[30, 30, 0.1], rgba=[0.5] * 3 + [1])
    spec.worldbody.add_geom(
        name="target", type=mujoco.mjtGeom.mjGEOM_BOX, size=[box_m, box_m, 0.001], pos=[0, 0, 0.001], rgba=[0, 0, 0, 1]
    )
    if daylight:
        spec.worldbody.add_light(
            name="downwelling", type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, pos=[0, 0, 50], dir=[0, 0, -1]
        )
    spec.worldbody.add_frame().attach_body(mujoco.MjSpec.from_file(str(VEHICLE_XML)).body("auv"), "auv/", "")
    model = spec.compile()
    return model, mujoco.MjData(model)


def place(model, data, cam_height_m: float) -> None:
    cam_z = float(model.camera("auv/camera").pos[2])
    q = data.qpos[:7]
    q[:] = [-float(model.camera("auv/camera").pos[0]), 0, cam_height_m - cam_z, 1, 0, 0, 0]  # camera above the target
    mujoco.mj_forward(model, data)


def formation(jerlov="II", lamps=None, daylight=False, route_depth_m=None, **kw) -> ImageFormation:
    cfg = WaterConfig(jerlov=jerlov, **kw)
    return ImageFormation(
        cfg, Intrinsics.from_config(CAM), lamps or [], np.random.default_rng(0), route_depth_m, CAM, daylight=daylight
    )


@pytest.mark.parametrize("jerlov", list(JERLOV))
def test_apparent_contrast_of_a_black_target_falls_as_exp_minus_c_r(jerlov):
    model, data = target_scene(daylight=True)
    form = formation(jerlov, daylight=True, route_depth_m=10.0, **QUIET)
    c = np.array(JERLOV[jerlov].c_rgb)
    diffs = {}
    with CameraRenderer(model, CAM, "auv/camera", water=form) as cam:
        for h in (1.0, 2.0, 3.0):
            place(model, data, h)
            rgb, depth = cam.render_raw(data)
            lum = form.radiance(rgb, depth, cam.up_in_camera(data)).astype(float)
            target = lum[59:62, 79:82].mean(axis=(0, 1))
            vv, uu = np.mgrid[:120, :160]
            rad = np.hypot(vv - 60, uu - 80)
            ring = lum[(rad > 16) & (rad < 24)].mean(axis=0)  # seabed at (almost) the target's range
            diffs[h] = ring - target  # the seabed's direct signal over the black target
            # Over the black target only the single-scattered daylight is left.
            veil = form.daylight_veil(np.array([[h]], np.float32))[0, 0]
            np.testing.assert_allclose(target, veil, rtol=0.05, atol=1e-9, err_msg=f"{jerlov} veil")
            if h == 1.0:
                # Absolute level: rho / pi x E_day x exp(-c r) over the black target's (veil only).
                r = 1.0 * np.sqrt(1 + (20 / cam.intr.fx) ** 2)
                want = 0.5 / np.pi * form.e_day * np.exp(-c * r)
                np.testing.assert_allclose(diffs[h], want, rtol=0.1, err_msg=jerlov)
    for h in (2.0, 3.0):
        want = np.exp(-c * (h - 1.0))
        np.testing.assert_allclose(diffs[h] / diffs[1.0], want, rtol=0.15, err_msg=f"{jerlov} at {h} m")


def test_doubling_lamp_power_doubles_direct_signal_and_backscatter():
    lamp = Lamp(np.array([0.0, 0.25, 0.0]), np.array([0.0, -0.1, -1.0]) / np.sqrt(1.01), 2.0, np.radians(55), 10.0)
    depth = np.full((120, 160), 2.0, np.float32)
    one = formation("5C", [lamp]).coarse_terms(depth)
    two = formation("5C", [dataclasses.replace(lamp, power=20.0)]).coarse_terms(depth)
    assert one["direct"].max() > 0 and one["back"].max() > 0
    np.testing.assert_allclose(two["direct"], 2 * one["direct"], rtol=1e-5)
    np.testing.assert_allclose(two["back"], 2 * one["back"], rtol=1e-5)


def test_backscatter_grows_with_scattering_and_range_and_needs_lamps():
    lamp = Lamp(np.array([0.0, 0.25, 0.0]), np.array([0.0, 0.0, -1.0]), 2.0, np.radians(55), 10.0)
    near, far = np.full((120, 160), 0.5, np.float32), np.full((120, 160), 3.0, np.float32)
    b_ii = formation("II", [lamp]).coarse_terms(far)["back"].mean()
    b_3c = formation("3C", [lamp]).coarse_terms(far)["back"].mean()
    assert b_3c > b_ii > 0
    # Relative to what the lamps still light on the seabed, the veil is far stronger in turbid water.
    d_ii = formation("II", [lamp]).coarse_terms(far)["direct"].mean()
    d_3c = formation("3C", [lamp]).coarse_terms(far)["direct"].mean()
    assert b_3c / d_3c > 10 * b_ii / d_ii
    f = formation("3C", [lamp])
    assert f.coarse_terms(far)["back"].mean() > f.coarse_terms(near)["back"].mean()
    assert formation("3C", []).coarse_terms(far)["back"].max() == 0


def test_lamps_off_and_no_daylight_give_noise_only():
    s = tiny_scene(size_px=(160, 120))
    s.place_vehicle(np.array([0.0, 0.2]), 1.5, 0.0)
    form = formation("II", [])
    with CameraRenderer(s.model, CAM, s.camera_name, water=form, keep_clean=True) as cam:
        frame = cam.render(s.data, 0.0)
    img = frame.rgb.astype(float)
    assert form.sensor.last.saturated  # nothing to expose for: exposure and gain at their limits
    assert 0 < img.std() and img.mean() < 3
    assert frame.rgb_clean.max() == 0  # the GL pass lit nothing either
    with CameraRenderer(s.model, CAM, s.camera_name, water=WaterConfig(jerlov="II")) as cam:
        clean = cam.render(s.data, 0.0).rgb.astype(float)  # the same view with the lamps on
    assert clean.std() > 5  # the scene has structure (sediment, cable) the dark image does not show
    corr = np.corrcoef(img[..., 1].ravel(), clean[..., 1].ravel())[0, 1]
    assert abs(corr) < 0.05


def test_turbid_water_at_range_loses_the_cable_clear_water_keeps_it():
    s = tiny_scene(size_px=(160, 120))
    contrast = {}
    for jerlov, alt in (("II", 1.5), ("9C", 3.0)):
        s.place_vehicle(np.array([0.0, 0.0]), alt, 0.0)
        with CameraRenderer(s.model, CAM, s.camera_name, water=WaterConfig(jerlov=jerlov), segmentation=True) as cam:
            frame = cam.render(s.data, 0.0)
        on = np.isin(frame.segmentation[..., 0], s.cable_geom_ids)
        near = cv2.dilate(on.astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool) & ~on
        g = frame.rgb[..., 1].astype(float)
        contrast[jerlov] = (g[near].mean() - g[on].mean()) / g[near].mean()  # Weber contrast of the cable
    assert contrast["II"] > 0.3
    assert abs(contrast["9C"]) < 0.02  # only backscatter and noise are left


def test_daylight_reaches_the_seabed_attenuated_by_kd_with_depth():
    f15 = formation("5C", daylight=True, route_depth_m=15.0)
    f30 = formation("5C", daylight=True, route_depth_m=30.0)
    np.testing.assert_allclose(f30.e_day / f15.e_day, np.exp(-15 * np.array(JERLOV["5C"].kd_rgb)), rtol=1e-5)
    assert np.all(formation("5C", daylight=False, route_depth_m=15.0).e_day == 0)


def test_forward_scatter_blur_grows_with_range_and_scattering():
    ii, c9 = formation("II"), formation("9C")
    # Small-angle random walk: sigma^2 = b eta <theta^2> / 2 x r / 3 (green), in pixels.
    b_g = JERLOV["II"].b_rgb[1]
    want = ii.intr.fx * np.sqrt(b_g * float(ii._fs_eta) * float(ii._fs_msq) / 2 * 2.0 / 3)
    assert ii.forward_scatter_sigma_px(2.0) == pytest.approx(want, rel=1e-5)
    assert ii.forward_scatter_sigma_px(3.0) > ii.forward_scatter_sigma_px(1.0) > 0
    assert c9.forward_scatter_sigma_px(1.0) > 2.5 * ii.forward_scatter_sigma_px(1.0)
    # The blurred light keeps its energy: a flat scene stays flat and as bright.
    rgb = np.full((120, 160, 3), 100, np.uint8)
    depth = np.full((120, 160), 1.5, np.float32)
    on = formation("II", daylight=True, route_depth_m=5.0, blur_sigma_px=0.0).radiance(rgb, depth).copy()
    patch = on[40:80, 50:110]
    assert np.all(patch.std(axis=(0, 1)) / patch.mean(axis=(0, 1)) < 0.01)


def test_marine_snow_adds_light_only_and_is_seeded():
    lamp = Lamp(np.array([0.0, 0.25, 0.0]), np.array([0.0, 0.0, -1.0]), 2.0, np.radians(55), 10.0)
    rgb = np.full((120, 160, 3), 60, np.uint8)
    depth = np.full((120, 160), 1.5, np.float32)
    clean = formation("II", [lamp]).radiance(rgb, depth).copy()
    a = formation("II", [lamp], marine_snow=True, marine_snow_per_frame=40).radiance(rgb, depth).copy()
    b = formation("II", [lamp], marine_snow=True, marine_snow_per_frame=40).radiance(rgb, depth).copy()
    assert np.array_equal(a, b)
    assert np.all(a >= clean - 1e-7)
    lit = (a - clean).max(axis=-1) > 0.1 * clean.max()
    assert 0 < lit.mean() < 0.2  # particles light up pixels but do not veil the frame


def test_same_seed_same_frames_and_successive_frames_have_fresh_noise():
    s = tiny_scene(size_px=(160, 120))
    s.place_vehicle(np.array([0.0, 0.2]), 1.5, 0.0)
    runs = []
    for _ in range(2):
        with CameraRenderer(s.model, CAM, s.camera_name, water=WaterConfig(seed=3)) as cam:
            runs.append([cam.render(s.data, float(k)).rgb for k in range(2)])
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])
    assert not np.array_equal(runs[0][0], runs[0][1])


def test_lamp_shadow_darkens_the_floor_beside_a_post_and_labels_are_unchanged():
    spec = mujoco.MjSpec()
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 160, 120
    spec.visual.headlight.active = 0
    spec.stat.extent = 10.0
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[30, 30, 0.1], rgba=[0.5, 0.5, 0.5, 1])
    spec.worldbody.add_geom(
        name="post", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.03, 0.03, 0.25], pos=[0.0, 0.0, 0.25], rgba=[0.5] * 3 + [1]
    )
    spec.worldbody.add_frame().attach_body(mujoco.MjSpec.from_file(str(VEHICLE_XML)).body("auv"), "auv/", "")
    model = spec.compile()
    data = mujoco.MjData(model)
    place(model, data, 1.2)
    out = {}
    for shadows in ("none", "one"):
        cfg = dataclasses.replace(CAM, lamp_shadows=shadows)
        with CameraRenderer(model, cfg, "auv/camera", water=WaterConfig(), segmentation=True) as cam:
            rgb, _ = cam.render_raw(data)
            out[shadows] = (rgb.astype(float), cam.render_segmentation(data))
    floor = out["none"][1][..., 0] != model.geom("post").id
    darker = (out["none"][0] - out["one"][0]).max(axis=-1) > 10
    assert (darker & floor).sum() > 20  # the forward lamp's shadow of the post falls on the floor
    assert np.array_equal(out["none"][1], out["one"][1])


def test_fused_apply_equals_sensor_on_the_radiance():
    lamp = Lamp(np.array([0.0, 0.25, 0.0]), np.array([0.0, 0.0, -1.0]), 2.0, np.radians(55), 10.0)
    rng = np.random.default_rng(1)
    rgb = rng.integers(20, 200, (120, 160, 3)).astype(np.uint8)
    depth = np.full((120, 160), 1.5, np.float32)
    fused = formation("3C", [lamp]).apply(rgb, depth).astype(float)
    ref_form = formation("3C", [lamp])
    ref = ref_form.sensor.expose(ref_form.radiance(rgb, depth).copy()).astype(float)
    # Same exposure and signal; the two paths draw their own noise, so compare means and spreads.
    assert abs(fused.mean() - ref.mean()) < 0.02 * ref.mean()
    np.testing.assert_allclose(fused.mean(axis=(0, 1)), ref.mean(axis=(0, 1)), rtol=0.03)
    assert fused.std() == pytest.approx(ref.std(), rel=0.05)


def test_direct_signal_is_inverse_square_and_attenuated_by_c_on_both_legs():
    # A lamp at the camera pointing down at a flat floor: on the axis the GL pass draws rho x level, and the
    # water turns it into rho / pi x I / d^2 x exp(-c d) x exp(-c r) with d = r = the floor's distance.
    lamp = Lamp(np.zeros(3), np.array([0.0, 0.0, -1.0]), 2.0, np.radians(60), 10.0)
    f = formation("5C", [lamp])
    c = np.array(JERLOV["5C"].c_rgb)
    for z in (1.0, 2.5):
        terms = f.coarse_terms(np.full((120, 160), z, np.float32))
        gi, gj = np.unravel_index(np.argmin(terms["range_m"]), terms["range_m"].shape)
        r = float(terms["range_m"][gi, gj])
        want = lamp.intensity_w_sr / (GL_LIGHT_LEVEL * r * r) * np.exp(-2 * c * r) / np.pi
        np.testing.assert_allclose(terms["direct"][gi, gj], want, rtol=0.02, err_msg=str(z))
        # Forward-scattered light: the same, attenuated by a + (1 - eta) b instead of c on the camera leg.
        c_fs = np.array(JERLOV["5C"].a_rgb) + (1 - float(f._fs_eta)) * np.array(JERLOV["5C"].b_rgb)
        want_fs = lamp.intensity_w_sr / (GL_LIGHT_LEVEL * r * r) * np.exp(-c * r) / np.pi
        want_fs = want_fs * (np.exp(-c_fs * r) - np.exp(-c * r))
        np.testing.assert_allclose(terms["fs"][gi, gj], want_fs, rtol=0.02, err_msg=str(z))


def test_backscatter_equals_a_brute_force_single_scattering_integral():
    lamp = Lamp(np.array([0.0, 0.25, 0.0]), np.array([0.0, -0.1, -1.0]) / np.sqrt(1.01), 2.0, np.radians(55), 10.0)
    f = formation("3C", [lamp])
    iop = JERLOV["3C"]
    b, c = np.array(iop.b_rgb), np.array(iop.c_rgb)
    for r_m in (0.35, 0.8, 2.0):
        back = f.backscatter(np.full(f._dir.shape[:2], r_m, np.float32))
        for gi, gj in ((0, 0), (4, 5), (7, 9)):
            ray = f._dir[gi, gj].astype(float)
            t = (np.arange(20000) + 0.5) / 20000 * r_m
            p = ray[None, :] * t[:, None]
            v = p - lamp.position_cam_m[None, :]
            d = np.linalg.norm(v, axis=1)
            u = v / d[:, None]
            cos_axis = u @ lamp.axis_cam
            cut, inner = np.cos(lamp.cutoff_rad), np.cos(lamp.cutoff_rad - np.radians(8))
            beam = np.where(cos_axis >= cut, np.clip(cos_axis, 0, 1) ** 2, 0) * np.clip(
                (cos_axis - cut) / (inner - cut), 0, 1
            )
            g = 0.924
            mu = u @ -ray
            phase = (1 - g * g) / (4 * np.pi * (1 + g * g - 2 * g * mu) ** 1.5)
            w = lamp.intensity_w_sr * beam * phase / d**2
            want = (w[:, None] * np.exp(-(d + t)[:, None] * c[None, :])).sum(axis=0) * (r_m / 20000) * b
            np.testing.assert_allclose(
                back[gi, gj], want, rtol=0.05, atol=1e-6 * want.max(), err_msg=f"{r_m} {gi} {gj}"
            )


def test_backscatter_per_ray_equals_the_cached_table():
    """Datasets integrate each ray to its own range (no table): the same values as reading the table.

    Tolerance: float32 rounding of two summation paths, 1e-5 relative (a 8-bit frame's quantum is ~4e-3).
    """
    lamps = [
        Lamp(np.array([0.3, 0.25, 0.0]), np.array([-0.1, -0.1, -1.0]) / np.sqrt(1.02), 2.0, np.radians(50), 10.0),
        Lamp(np.array([-0.3, 0.25, 0.0]), np.array([0.1, -0.1, -1.0]) / np.sqrt(1.02), 3.0, np.radians(40), 6.0),
    ]
    table = formation("5C", lamps)
    per_ray = formation("5C", lamps)
    per_ray.cache_backscatter = False
    rng = np.random.default_rng(2)
    shape = table._dir.shape[:2]
    t_samples = table._backscatter_table()[0]
    ranges = [
        rng.uniform(0.5, 6.0, shape),  # a seabed at 1-4 m altitude
        np.full(shape, 0.0),  # at the lens
        np.full(shape, 1e4),  # beyond the last sample: clipped as the table clips
        np.full(shape, float(t_samples[40])),  # exactly on a sample (~1.4 m)
        rng.uniform(0.0, float(t_samples[-1]), shape),
    ]
    for r in ranges:
        r = r.astype(np.float32)
        want = table.backscatter(r)
        got = per_ray.backscatter(r)
        assert per_ray._bs_table is None  # nothing tabulated
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5 * float(want.max()) + 1e-30)
        assert want.max() > 0 or float(r.max()) == 0.0


def test_daylight_veil_is_single_scattered_diffuse_daylight():
    f = formation("5C", daylight=True, route_depth_m=12.0)
    iop = JERLOV["5C"]
    c = np.array(iop.c_rgb)
    bb = np.array(iop.b_rgb) * hg_backscatter_fraction(0.924)
    veil = f.daylight_veil(np.array([[2.0]], np.float32))[0, 0]
    np.testing.assert_allclose(veil, bb * f.e_day / (2 * np.pi * c) * (1 - np.exp(-2.0 * c)), rtol=1e-4)


def test_lens_blur_spreads_a_point_at_the_default_sub_pixel_sigma():
    lamp = Lamp(np.array([0.0, 0.25, 0.0]), np.array([0.0, 0.0, -1.0]), 2.0, np.radians(55), 10.0)
    rgb = np.zeros((120, 160, 3), np.uint8)
    rgb[60, 80] = 255
    depth = np.full((120, 160), 1.5, np.float32)
    sharp = formation("I", [lamp], blur_sigma_px=0.0, forward_scatter=False).radiance(rgb, depth)
    soft = formation("I", [lamp], blur_sigma_px=WaterConfig().blur_sigma_px, forward_scatter=False).radiance(rgb, depth)
    assert WaterConfig().blur_sigma_px < 1.0
    assert sharp[60, 81].max() < 0.01 * sharp[60, 80].max()
    assert soft[60, 81].max() > 0.05 * soft[60, 80].max()  # a 0.7 px sigma moves light into the neighbours
