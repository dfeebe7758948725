"""Off-screen camera renderer (EGL, OSMesa fallback): RGB + metric depth in one pass, optional segmentation."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import mujoco
import numpy as np

from auvsim.camera.intrinsics import Intrinsics
from auvsim.camera.optics import GL_LIGHT_LEVEL, Lamp
from auvsim.camera.segmentation import SegIndex, decode_segmentation, segmentation_index  # noqa: F401 (re-export)
from auvsim.camera.water import ImageFormation
from auvsim.config import CameraConfig, WaterConfig
from auvsim.errors import UserError
from auvsim.geometry.rotations import rpy_to_matrix
from auvsim.scene.names import VEHICLE_PREFIX
from auvsim.types import NavEstimate

# The scene's daylight (a directional light from the surface on shallow routes, scene/build.py).
DAYLIGHT_NAME = "downwelling"


class RenderBackendError(UserError):
    """No off-screen OpenGL backend could be started."""


@dataclass(frozen=True)
class CameraPose:
    """Camera pose in the world: optical centre (ENU m), rotation camera -> world, height above the seabed."""

    position_enu_m: np.ndarray  # (3,)
    R_world_cam: np.ndarray  # (3, 3) columns: camera x (image right), y (image up), z (backward) in ENU
    altitude_m: float  # camera height above the (locally flat) seabed


@dataclass(frozen=True)
class CameraFrame:
    """One camera frame; rgb/depth/segmentation are None when nothing was rendered (oracle runs)."""

    t_s: float
    rgb: np.ndarray | None  # (H, W, 3) uint8, underwater image formation applied
    depth_m: np.ndarray | None  # (H, W) float32, distance along the optical axis
    segmentation: np.ndarray | None  # (H, W, 2) int32 (object id, object type), -1 background
    true_pose: CameraPose | None  # for labels and metrics only; detectors other than the oracle must not read it
    rgb_clean: np.ndarray | None = None  # the render before image formation (datasets, debugging)
    seg_index: SegIndex | None = None  # the segmentation undecoded (render(seg_index=True), datasets)


def _quat_to_matrix(q: np.ndarray) -> np.ndarray:
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.asarray(q, float))
    return m.reshape(3, 3)


def _camera_id(model: mujoco.MjModel, camera_name: str) -> int:
    try:
        return int(model.camera(camera_name).id)
    except KeyError:
        names = [model.camera(i).name for i in range(model.ncam)]
        raise UserError(f"camera {camera_name!r} not in the model (cameras: {', '.join(names) or 'none'})") from None


def _mount_in_root(model: mujoco.MjModel, cam_id: int) -> tuple[int, np.ndarray, np.ndarray]:
    """(root body id, camera position, R_root_cam) of the camera relative to its top-level (free) body."""
    body = int(model.cam_bodyid[cam_id])
    pos, rot = np.array(model.cam_pos[cam_id], float), _quat_to_matrix(model.cam_quat[cam_id])
    while int(model.body_parentid[body]) != 0:
        r_b = _quat_to_matrix(model.body_quat[body])
        pos, rot = r_b @ pos + model.body_pos[body], r_b @ rot
        body = int(model.body_parentid[body])
    return body, pos, rot


def _site_in_root(model: mujoco.MjModel, root: int, name: str) -> np.ndarray | None:
    try:
        site = model.site(name)
    except KeyError:
        return None
    body, pos = int(site.bodyid[0]), np.array(site.pos, float)
    while body != root and body != 0:
        pos = _quat_to_matrix(model.body_quat[body]) @ pos + model.body_pos[body]
        body = int(model.body_parentid[body])
    return pos if body == root else None


def camera_pose_from_data(
    model: mujoco.MjModel, data: mujoco.MjData, camera_name: str, altitude_m: float
) -> CameraPose:
    """The TRUE camera pose (needs kinematics, e.g. after mj_forward); `altitude_m` of the camera from truth."""
    cam = data.camera(camera_name)
    return CameraPose(np.array(cam.xpos, float), np.array(cam.xmat, float).reshape(3, 3), float(altitude_m))


@dataclass(frozen=True)
class CameraMount:
    """Where the camera (and the DVL altitude reference) sit on the vehicle: constant per model."""

    pos_root_m: np.ndarray  # camera position in the vehicle (root body) frame
    r_root_cam: np.ndarray  # camera orientation in the vehicle frame
    altitude_ref_m: np.ndarray  # DVL site in the vehicle frame (zeros: the vehicle origin)


def camera_mount(model: mujoco.MjModel, camera_name: str, dvl_site: str | None = None) -> CameraMount:
    """Walk the body tree once for the camera and DVL mount (the mission reuses it every frame)."""
    cam_id = _camera_id(model, camera_name)
    root, pos_root, r_root_cam = _mount_in_root(model, cam_id)
    if dvl_site is None:
        prefix = camera_name.rsplit("/", 1)[0] + "/" if "/" in camera_name else ""
        dvl_site = prefix + "dvl"
    ref = _site_in_root(model, root, dvl_site)
    return CameraMount(pos_root, r_root_cam, np.zeros(3) if ref is None else ref)


def camera_pose_from_nav(
    nav: NavEstimate,
    model: mujoco.MjModel,
    camera_name: str,
    dvl_site: str | None = None,
    *,
    mount: CameraMount | None = None,
) -> CameraPose:
    """The ESTIMATED camera pose: the navigation pose of the vehicle composed with the camera mount.

    `nav.altitude_m` is read as the vertical altitude of the DVL site (`<prefix>dvl`, next to the
    camera by default) or, without one, of the vehicle origin; the camera's own altitude follows from
    the estimated attitude and the mount offset. Pass a precomputed `mount` to skip the tree walk.
    """
    m = mount if mount is not None else camera_mount(model, camera_name, dvl_site)
    r_wb = rpy_to_matrix(nav.rpy_rad)
    offset = r_wb @ m.pos_root_m
    position = np.asarray(nav.position_enu_m, float) + offset
    altitude = float(nav.altitude_m) + float(offset[2]) - float((r_wb @ m.altitude_ref_m)[2])
    return CameraPose(position, r_wb @ m.r_root_cam, altitude)


def configure_camera(model: mujoco.MjModel, cfg: CameraConfig, camera_name: str) -> Intrinsics:
    """Give the model's camera the configured intrinsics (both fields of view exactly) and absolute clip planes."""
    intr = Intrinsics.from_config(cfg)
    cid = _camera_id(model, camera_name)
    model.cam_fovy[cid] = cfg.fovy_deg
    # MuJoCo's intrinsic camera: with sensorsize in pixel units the frustum is W/(2 fx) by H/(2 fy).
    model.cam_sensorsize[cid] = [intr.width, intr.height]
    model.cam_intrinsic[cid] = [intr.fx, intr.fy, 0.0, 0.0]
    model.cam_resolution[cid] = [intr.width, intr.height]
    # MuJoCo's clip planes are fractions of the model extent; make them absolute.
    extent = float(model.stat.extent)
    model.vis.map.znear = cfg.znear_m / extent
    model.vis.map.zfar = cfg.zfar_m / extent
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), intr.width)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), intr.height)
    model.vis.quality.offsamples = int(cfg.msaa_samples)
    return intr


def vehicle_lamps(model: mujoco.MjModel, camera_name: str, power_w: float | None = None) -> list[Lamp]:
    """The spot lamps mounted on the camera's vehicle, in the camera frame, at their mounted positions.

    `power_w` is each lamp's radiant flux (None: the Lamp default); the beam pattern (cos^exponent out to
    the cutoff) is the MJCF light's, so the GL pass and the water model draw the same beam.
    """
    cam_id = _camera_id(model, camera_name)
    root, cam_pos, r_root_cam = _mount_in_root(model, cam_id)
    lamps = []
    for i in range(model.nlight):
        body, pos, d = (
            int(model.light_bodyid[i]),
            np.array(model.light_pos[i], float),
            np.array(model.light_dir[i], float),
        )
        while body != root and body != 0:
            r_b = _quat_to_matrix(model.body_quat[body])
            pos, d = r_b @ pos + model.body_pos[body], r_b @ d
            body = int(model.body_parentid[body])
        if body != root:
            continue
        axis = r_root_cam.T @ (d / np.linalg.norm(d))
        extra = {} if power_w is None else {"power": float(power_w)}
        lamps.append(
            Lamp(
                r_root_cam.T @ (pos - cam_pos),
                axis,
                float(model.light_exponent[i]),
                math.radians(float(model.light_cutoff[i])),
                name=model.light(i).name,
                **extra,
            )
        )
    return lamps


def _gl_context(width: int, height: int) -> tuple[object, str]:
    """Start an off-screen GL context: MUJOCO_GL if it names egl/osmesa, else EGL then OSMesa."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    chosen = os.environ["MUJOCO_GL"].lower().strip()
    order = [chosen] if chosen in ("egl", "osmesa") else ["egl", "osmesa"]
    if chosen == "egl":
        order.append("osmesa")
    errors = []
    for backend in order:
        try:
            if backend == "egl":
                from mujoco.egl import GLContext
            else:
                from mujoco.osmesa import GLContext
            ctx = GLContext(width, height)
            ctx.make_current()
            return ctx, backend
        except Exception as exc:  # each backend fails in its own way (ImportError, OSError, RuntimeError, GLError)
            errors.append(f"{backend}: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")
    raise RenderBackendError(
        "no off-screen OpenGL for the camera ("
        + "; ".join(errors)
        + "): install EGL (apt install libegl1 libgl1, or a GPU driver) or OSMesa (apt install libosmesa6)"
        + " and PyOpenGL, then set MUJOCO_GL=egl or MUJOCO_GL=osmesa"
    )


class CameraRenderer:
    """Renders the vehicle camera: RGB + depth (+ segmentation) with underwater image formation.

    Use as a context manager; `close()` releases the GL context.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        cfg: CameraConfig,
        camera_name: str = VEHICLE_PREFIX + "camera",
        water: WaterConfig | ImageFormation | None = None,
        rng: np.random.Generator | None = None,
        *,
        route_depth_m: float | None = None,
        segmentation: bool | None = None,
        keep_clean: bool = False,
        seed: int | None = None,
    ) -> None:
        self._ctx = None
        self._mjr = None
        self.model = model
        self.cfg = cfg
        self.camera_name = camera_name
        self.intr = configure_camera(model, cfg, camera_name)
        self.cam_id = _camera_id(model, camera_name)
        self.segmentation = cfg.segmentation if segmentation is None else segmentation
        self.keep_clean = keep_clean
        self.lamps = vehicle_lamps(model, camera_name, cfg.lamp_power_w)
        shadow_names = {"none": [], "one": [lp.name for lp in self.lamps[:1]], "all": [lp.name for lp in self.lamps]}
        self._shadow_ids = {int(model.light(n).id) for n in shadow_names[cfg.lamp_shadows]}
        self._spot_names = frozenset(shadow_names[cfg.lamp_shadows])  # shadow maps need the spot's frustum
        try:
            self._day_id = int(model.light(DAYLIGHT_NAME).id)
        except KeyError:
            self._day_id = -1
        if isinstance(water, WaterConfig):
            if rng is None:
                rng = np.random.default_rng([water.seed] if seed is None else [water.seed, seed])
            water = ImageFormation(water, self.intr, self.lamps, rng, route_depth_m, cfg, daylight=self._day_id >= 0)
        if water is not None:
            water.gl_spot_lamps = self._spot_names
        self.water = water
        w, h = self.intr.width, self.intr.height
        # The shadow map is allocated with the GL context: size it first (MuJoCo's default 4096 costs ~4x).
        model.vis.quality.shadowsize = int(cfg.shadow_map_px)
        self._ctx, self.backend = _gl_context(w, h)
        self._mjr = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._mjr)
        self._mjr.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._scene = mujoco.MjvScene(model, maxgeom=max(1000, 2 * model.ngeom + 100))
        self._opt = mujoco.MjvOption()
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = self.cam_id
        self._rect = mujoco.MjrRect(0, 0, w, h)
        self._rgb = np.empty((h, w, 3), np.uint8)
        self._zbuf = np.empty((h, w), np.float32)

    def release_model(self) -> None:
        """Free the GL copy of the current model and drop the reference to it; `set_model` uploads the next.

        A tiled scene calls for this before it compiles the next tile, so two render models never coexist.
        """
        if self._mjr is not None and self._ctx is not None:
            self._ctx.make_current()
            self._mjr.free()
        self.model = None

    def set_model(self, model: mujoco.MjModel) -> None:
        """Draw `model` from now on (a scene tile rebuilt with the same vehicle, lights and textures).

        The GL context and the image formation (its noise stream included) carry on; the model's meshes and
        textures are uploaded again (a new MjrContext) and its camera gets the configured intrinsics.
        """
        if self._mjr is None or self._ctx is None:
            raise RuntimeError("CameraRenderer used after close()")
        self._ctx.make_current()
        self._mjr.free()
        self.model = model
        configure_camera(model, self.cfg, self.camera_name)
        self.cam_id = _camera_id(model, self.camera_name)
        self._cam.fixedcamid = self.cam_id
        shadow_names = {"none": [], "one": [lp.name for lp in self.lamps[:1]], "all": [lp.name for lp in self.lamps]}
        self._shadow_ids = {int(model.light(n).id) for n in shadow_names[self.cfg.lamp_shadows]}
        self._day_id = self._light_id(DAYLIGHT_NAME) if self._day_id >= 0 else -1
        model.vis.quality.shadowsize = int(self.cfg.shadow_map_px)
        self._mjr = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_100.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._mjr)
        self._mjr.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._scene = mujoco.MjvScene(model, maxgeom=max(1000, 2 * model.ngeom + 100))

    def __enter__(self) -> CameraRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        self.close()

    def close(self) -> None:
        if self._mjr is not None and self._ctx is not None:
            self._ctx.make_current()
            self._mjr.free()
        self._mjr = None
        if self._ctx is not None:
            self._ctx.free()
        self._ctx = None

    def _update(self, data: mujoco.MjData) -> None:
        mujoco.mjv_updateScene(
            self.model, data, self._opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL.value, self._scene
        )
        # Without image formation the model's own lights are kept. With it, the vehicle's lamps (and the
        # downwelling daylight) draw albedo x beam pattern x cosine of incidence, without distance falloff:
        # the water's inverse-square and exp(-c d) shares are applied by the image formation from depth.
        if self.water is None:
            return
        # Exactly the lamps the image formation models are lit (a formation without lamps: lamps off).
        lit = {self._light_id(lp.name) for lp in self.water.lamps}
        for k in range(self._scene.nlight):
            light = self._scene.lights[k]
            lid = int(light.id)
            ours = lid in lit or (lid == self._day_id and self._day_id >= 0)
            level = GL_LIGHT_LEVEL if ours and not light.headlight else 0.0
            light.diffuse[:] = level
            light.ambient[:] = 0.0
            light.specular[:] = 0.0
            light.attenuation[:] = [1.0, 0.0, 0.0]
            light.castshadow = int(lid in self._shadow_ids and not light.headlight)
            if lid in lit and lid not in self._shadow_ids:
                # MuJoCo lights per vertex: a spot's cone sampled at a coarse terrain's 2-3 m vertices misses
                # the lamp pool and steps in brightness where finer geometry begins. A directional light along
                # the lamp's axis is exact per vertex (cosine against a smooth normal); the image formation
                # applies the beam pattern and the true incidence per pixel (`ImageFormation.gl_spot_lamps`).
                light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL

    def _light_id(self, name: str) -> int:
        try:
            return int(self.model.light(name).id)
        except KeyError:
            return -2  # a lamp the model does not have: nothing to light in the GL pass

    def up_in_camera(self, data: mujoco.MjData) -> np.ndarray:
        """The world's up direction in the camera frame (for the daylight's shading)."""
        r = np.array(data.camera(self.camera_name).xmat).reshape(3, 3)
        return r.T @ np.array([0.0, 0.0, 1.0])

    def render_raw(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """(rgb uint8 (H, W, 3), depth_m float32 (H, W)) straight from one GL pass, top row first."""
        if self._mjr is None:
            raise RuntimeError("CameraRenderer used after close()")
        self._ctx.make_current()
        self._update(data)
        mujoco.mjr_render(self._rect, self._scene, self._mjr)
        mujoco.mjr_readPixels(self._rgb, self._zbuf, self._rect, self._mjr)
        rgb = self._rgb[::-1].copy()
        return rgb, self._linear_depth(self._zbuf[::-1])

    def _linear_depth(self, zbuf: np.ndarray) -> np.ndarray:
        # MuJoCo renders with reversed Z (mujoco.Renderer's conversion, in float32 like glFrustum).
        extent = self.model.stat.extent
        near = np.float32(self.model.vis.map.znear * extent)
        far = np.float32(self.model.vis.map.zfar * extent)
        c = -(far + near) / (far - near)
        d = -(np.float32(2) * far * near) / (far - near)
        c = np.float32(-0.5) * c - np.float32(0.5)
        d = np.float32(-0.5) * d
        out = np.add(zbuf, c, dtype=np.float32)  # one fresh array per frame (frames keep their depth)
        return np.divide(d, out, out=out)

    def render_segmentation(self, data: mujoco.MjData, update: bool = True) -> np.ndarray:
        """(H, W, 2) int32 (object id, object type); -1 where nothing was hit."""
        return self.render_segmentation_index(data, update).decode()

    def render_segmentation_index(self, data: mujoco.MjData, update: bool = True) -> SegIndex:
        """The segmentation pass undecoded (`SegIndex`): what labels need, one lookup per pixel."""
        self._ctx.make_current()
        if update:
            self._update(data)
        flags = self._scene.flags.copy()
        shadows = [int(self._scene.lights[k].castshadow) for k in range(self._scene.nlight)]
        try:
            for k in range(self._scene.nlight):
                self._scene.lights[k].castshadow = 0  # labels need no shadow map pass
            self._scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
            self._scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
            mujoco.mjr_render(self._rect, self._scene, self._mjr)
            mujoco.mjr_readPixels(self._rgb, None, self._rect, self._mjr)
        finally:
            np.copyto(self._scene.flags, flags)
            for k, cast in enumerate(shadows):
                self._scene.lights[k].castshadow = cast
        return segmentation_index(self._rgb[::-1], self._scene)

    def render(
        self, data: mujoco.MjData, t_s: float, true_pose: CameraPose | None = None, *, seg_index: bool = False
    ) -> CameraFrame:
        """Render one frame with image formation; `true_pose` travels along for labels and metrics.

        `seg_index=True` (with segmentation on) returns the segmentation undecoded as `frame.seg_index`
        (and `frame.segmentation` None): the dataset's labels need only that.
        """
        rgb, depth = self.render_raw(data)
        seg, index = None, None
        if self.segmentation:
            index = self.render_segmentation_index(data, update=False)
            seg = None if seg_index else index.decode()
        out = self.water.apply(rgb, depth, self.up_in_camera(data)) if self.water is not None else rgb
        if true_pose is None:
            cam = data.camera(self.camera_name)
            r = np.array(cam.xmat).reshape(3, 3)
            h, w = depth.shape
            # Seabed distance along the optical axis at the image centre, made vertical.
            true_pose = CameraPose(np.array(cam.xpos), r, float(depth[h // 2, w // 2]) * float(r[2, 2]))
        return CameraFrame(
            t_s, out, depth, seg, true_pose, rgb if self.keep_clean else None, index if seg_index else None
        )
