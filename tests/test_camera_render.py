"""Camera renderer: intrinsics as rendered, depth in metres, segmentation labels, determinism."""

import math

import numpy as np
import pytest

from auvsim.camera import CameraRenderer, Intrinsics, camera_pose_from_data, camera_pose_from_nav, make_labels
from auvsim.config import CameraConfig, WaterConfig
from auvsim.perception import seafloor_to_pixel
from auvsim.testing.tiny_scene import tiny_scene
from auvsim.types import NavEstimate


def small_camera(w: int = 160, h: int = 120) -> CameraConfig:
    return CameraConfig(width_px=w, height_px=h)


@pytest.fixture(scope="module")
def scene():
    return tiny_scene(size_px=(160, 120))


def test_intrinsics_default_fields_of_view():
    intr = Intrinsics.from_config(CameraConfig())
    assert intr.width == 640 and intr.height == 480
    assert intr.fovx_deg == pytest.approx(60.0) and intr.fovy_deg == pytest.approx(46.0)


def test_depth_is_metric_and_cable_projects_where_rendered(scene):
    cfg = small_camera()
    scene.place_vehicle(np.array([0.0, 0.3]), 1.5, 0.4)
    with CameraRenderer(scene.model, cfg, scene.camera_name, water=None, segmentation=True) as cam:
        _rgb, depth = cam.render_raw(scene.data)
        seg = cam.render_segmentation(scene.data)
    pose = camera_pose_from_data(
        scene.model,
        scene.data,
        scene.camera_name,
        1.5 + scene.model.site("auv/dvl").pos[2] - scene.model.camera("auv/camera").pos[2],
    )
    # The camera looks straight down: depth at the centre is the camera height above the seabed.
    assert depth[60, 80] == pytest.approx(pose.position_enu_m[2], abs=0.01)
    mask = make_labels(seg, scene.cable_geom_ids).mask
    assert mask.sum() > 50
    # The cable axis (y = 0 on the seabed) projected with the intrinsics lands on the rendered cable.
    intr = cam.intr
    line = seafloor_to_pixel(np.column_stack([np.linspace(-3, 3, 400), np.zeros(400)]), pose, intr)
    inside = (line[:, 0] >= 0) & (line[:, 0] < 160) & (line[:, 1] >= 0) & (line[:, 1] < 120)
    uv = np.round(line[inside]).astype(int).clip(0, [159, 119])
    near = [mask[max(v - 1, 0) : v + 2, max(u - 1, 0) : u + 2].any() for u, v in uv]
    assert np.mean(near) > 0.95


def test_same_seed_same_image_other_seed_differs(scene):
    scene.place_vehicle(np.array([0.0, 0.2]), 1.5, 0.0)
    frames = []
    for seed in (3, 3, 4):
        with CameraRenderer(scene.model, small_camera(), scene.camera_name, water=WaterConfig(seed=seed)) as cam:
            frames.append(cam.render(scene.data, 0.0).rgb)
    assert np.array_equal(frames[0], frames[1])
    assert not np.array_equal(frames[0], frames[2])


def test_estimated_pose_equals_true_pose_for_perfect_navigation(scene):
    scene.place_vehicle(np.array([1.0, -0.5]), 1.5, 0.7)
    true = camera_pose_from_data(scene.model, scene.data, scene.camera_name, 0.0)
    body = scene.data.body("auv/auv")
    nav = NavEstimate(0.0, np.array(body.xpos), np.array([0.0, 0.0, 0.7]), np.zeros(3), 1.5, 0.0, np.eye(2))
    est = camera_pose_from_nav(nav, scene.model, scene.camera_name)
    np.testing.assert_allclose(est.position_enu_m, true.position_enu_m, atol=1e-9)
    np.testing.assert_allclose(est.R_world_cam, true.R_world_cam, atol=1e-9)
    # DVL and camera sit at the same height on the hull, so the camera altitude is the DVL's.
    assert est.altitude_m == pytest.approx(1.5)
    # Image up is body forward: the camera's y axis points along the heading.
    assert est.R_world_cam[:, 1] == pytest.approx([math.cos(0.7), math.sin(0.7), 0.0], abs=1e-9)


def test_no_gl_backend_gives_a_clear_error_naming_what_to_install(monkeypatch):
    import sys

    from auvsim.camera.render import RenderBackendError, _gl_context

    # Make both backends unavailable, as on a machine without EGL or OSMesa libraries.
    monkeypatch.setitem(sys.modules, "mujoco.egl", None)
    monkeypatch.setitem(sys.modules, "mujoco.osmesa", None)
    monkeypatch.setenv("MUJOCO_GL", "egl")
    with pytest.raises(RenderBackendError) as exc:
        _gl_context(64, 48)
    msg = str(exc.value)
    assert "\n" not in msg and "libegl1" in msg and "libosmesa6" in msg and "MUJOCO_GL" in msg


def _flat_bed_scene(cells: int) -> tuple:
    """The vehicle over a flat 6 m square seabed mesh of `cells` x `cells` squares (uniform albedo)."""
    import mujoco

    from auvsim.scene.names import VEHICLE_PREFIX
    from auvsim.testing.tiny_scene import VEHICLE_XML

    spec = mujoco.MjSpec()
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 80, 60
    spec.visual.headlight.active = 0
    spec.stat.extent, spec.stat.center = 10.0, [0.0, 0.0, 0.0]
    t = np.linspace(-3.0, 3.0, cells + 1)
    xx, yy = np.meshgrid(t, t, indexing="ij")
    v = np.column_stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)])
    i00 = (np.arange(cells)[:, None] * (cells + 1) + np.arange(cells)[None, :]).ravel()
    faces = np.concatenate(
        [np.column_stack([i00, i00 + cells + 1, i00 + cells + 2]), np.column_stack([i00, i00 + cells + 2, i00 + 1])]
    )
    spec.add_mesh(
        name="bed",
        uservert=v.ravel().tolist(),
        userface=faces.ravel().tolist(),
        usernormal=np.tile([0.0, 0.0, 1.0], len(v)).tolist(),
        inertia=mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL,
    )
    spec.worldbody.add_geom(name="bed", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="bed", rgba=[0.5, 0.45, 0.35, 1], contype=0, conaffinity=0)  # fmt: skip
    spec.worldbody.add_frame().attach_body(mujoco.MjSpec.from_file(str(VEHICLE_XML)).body("auv"), VEHICLE_PREFIX, "")
    model = spec.compile()
    data = mujoco.MjData(model)
    jnt = model.joint(VEHICLE_PREFIX + "root")
    data.qpos[jnt.qposadr[0] : jnt.qposadr[0] + 7] = [0.4, -0.3, 1.5, 1, 0, 0, 0]
    mujoco.mj_forward(model, data)
    return model, data, VEHICLE_PREFIX + "camera"


@pytest.mark.parametrize("shadows", ["none", "all"])
def test_lamp_light_on_the_seabed_does_not_depend_on_its_triangle_size(shadows):
    # MuJoCo lights per vertex: a spot lamp on 3 m triangles is sampled at their corners only, and the lamp
    # pool and its brightness differ from the same bed in 5 cm triangles (a step where the two meet). With the
    # lamps drawn as directional lights and their beam applied by the image formation the two agree; lamps
    # casting shadow maps stay spot lights (the shadow needs the lamp's frustum) and keep the dependence.
    cam_cfg = CameraConfig(width_px=80, height_px=60, lamp_shadows=shadows)
    water = WaterConfig(jerlov="I", marine_snow=False, forward_scatter=False, blur_sigma_px=0.0)
    imgs = []
    for cells in (2, 120):
        model, data, name = _flat_bed_scene(cells)
        with CameraRenderer(model, cam_cfg, name, water=water, seed=1) as cam:
            imgs.append(cam.water.radiance(*cam.render_raw(data))[..., 1])
    coarse, fine = imgs
    assert fine[30, 40] > 1.5 * fine[2, 2]  # the lamp pool: bright under the lamps, darker in the corners
    rel = np.abs(coarse - fine) / fine.max()
    if shadows == "none":
        assert rel.max() < 0.02
    else:
        assert rel.max() > 0.1  # per-vertex spot lights on 3 m triangles: the known limit with shadows on
