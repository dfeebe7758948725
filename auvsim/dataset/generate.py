"""Render and label one dataset frame: place the vehicle, randomise, render RGB + depth + segmentation, derive labels."""

from __future__ import annotations

import math
import os
import threading
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from auvsim.config import Config, apply_dict, validate
from auvsim.dataset.randomize import (
    CableTexture,
    FrameRandomization,
    RandomizationRanges,
    apply_to_formation,
    apply_to_model,
    draw_frame,
    water_summary,
)
from auvsim.dataset.trajectories import FramePose, TrajectoryParams, body_position_enu_m
from auvsim.dataset.writer import depth_to_png16, encode_npy, encode_png, encode_rle, mask_bbox
from auvsim.geometry.rotations import rpy_to_matrix, rpy_to_quat
from auvsim.routes import Route, reference_route
from auvsim.scene.names import VEHICLE_PREFIX

# v2: IOP optics, clutter presets, class maps, distractor categories; v3: stratified pass kinds (every kind per route)
DATASET_VERSION = "cable-dataset-v3"
EXPOSED_THRESHOLD = 0.5  # a cable sample counts as visible when at least half its section shows

# Seed-sequence tags keep the independent random streams apart.
_TAG_POSES = 0x7A0
_TAG_FRAME = 0xF2A
_TAG_NOISE_BANK = 0xB0B
_TAG_DIAMETER = 0xD1A
_TAG_CLUTTER = 0xC1A


_CONFIG_CACHE: dict[str, Config] = {}


def config_from_dict(d: dict[str, Any]) -> Config:
    """The validated config of a settings dict (cached: validation resolves type hints, ~0.2-1 s a call here)."""
    import copy
    import json

    key = json.dumps(d, sort_keys=True, default=str)
    if key not in _CONFIG_CACHE:
        _CONFIG_CACHE.clear()
        _CONFIG_CACHE[key] = validate(apply_dict(Config(), d, source="dataset manifest"))
    return copy.deepcopy(_CONFIG_CACHE[key])


def dataset_route(cfg: Config, path: int) -> Route:
    return reference_route(path, cfg.route.seed, cfg.route.bend_radius_m, cfg.route.sample_spacing_m)


def _r(v: Any, nd: int = 6) -> Any:
    """Round floats (recursively) so metadata stays compact; rounding is deterministic."""
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, dict):
        return {k: _r(x, nd) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_r(x, nd) for x in v]
    if isinstance(v, (float, np.floating)):
        return None if not math.isfinite(float(v)) else round(float(v), nd)
    if isinstance(v, np.integer):
        return int(v)
    return v


@dataclass
class RenderContext:
    """One route's scene with its renderer (one per worker process or thread; rebuilt when the shard's key changes)."""

    key: tuple
    cfg: Config
    route: Route
    scene: Any
    renderer: Any
    base_lamps: list
    camera_in_body_m: np.ndarray
    intr: Any
    cable_texture: CableTexture | None = None
    clutter: str = "none"
    _closed: bool = field(default=False, repr=False)

    def close(self) -> None:
        if not self._closed:
            self.renderer.close()
            self._closed = True


def has_clutter_knob(cfg: Config) -> bool:
    return hasattr(cfg.scene, "clutter")


@dataclass
class SceneBuild:
    """A shard's scene without a renderer (no GL context): what a parent process builds once and forks."""

    cfg: Config
    route: Route
    scene: Any
    camera_in_body_m: np.ndarray


def build_scene_only(
    cfg_dict: dict[str, Any], route_path: int, cable_diameter_m: float, clutter: str | None = None
) -> SceneBuild:
    """The route's scene at this cable diameter and clutter preset, compiled, with the camera mount measured."""
    from auvsim.scene import build_scene

    cfg = config_from_dict(cfg_dict)
    cfg.scene.cable_diameter_m = cable_diameter_m
    if clutter is not None and has_clutter_knob(cfg):
        cfg.scene.clutter = clutter
    route = dataset_route(cfg, route_path)
    scene = build_scene(route, cfg)
    model, data = scene.model, scene.data
    # Camera mount in the body frame, measured with the vehicle at the origin, level.
    jnt = model.joint(VEHICLE_PREFIX + "root")
    adr = int(jnt.qposadr[0])
    data.qpos[adr : adr + 7] = [0, 0, 0, 1, 0, 0, 0]
    mujoco.mj_forward(model, data)
    cam_in_body = np.array(data.camera(scene.camera_name).xpos) - np.array(data.body(scene.vehicle_body).xpos)
    return SceneBuild(cfg, route, scene, cam_in_body)


def build_context(
    cfg_dict: dict[str, Any],
    route_path: int,
    cable_diameter_m: float,
    seed: int,
    clutter: str | None = None,
    built: SceneBuild | None = None,
) -> RenderContext:
    """Scene for the route at this cable diameter and clutter preset, and a renderer with image formation.

    `built`: that scene already built (`build_scene_only`, e.g. by the parent of a forked worker); only the
    renderer is made here then.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    from auvsim.camera.render import CameraRenderer

    b = build_scene_only(cfg_dict, route_path, cable_diameter_m, clutter) if built is None else built
    cfg, route, scene = b.cfg, b.route, b.scene
    model = scene.model
    # The sensor-noise bank depends on the seed and resolution only, so every worker draws the same one.
    rng = np.random.default_rng([seed, _TAG_NOISE_BANK])
    renderer = CameraRenderer(
        model, cfg.camera, scene.camera_name, water=cfg.water, rng=rng, route_depth_m=route.depth_m, segmentation=True
    )
    # Every frame draws new water and lamps: a backscatter table would be built for one frame and thrown
    # away, so each frame integrates its rays up to their ranges instead (the same values, fewer samples).
    renderer.water.cache_backscatter = False
    key = (route_path, cable_diameter_m, seed, id(cfg_dict), clutter)
    tex = CableTexture(model, cfg.scene)
    return RenderContext(
        key,
        cfg,
        route,
        scene,
        renderer,
        list(renderer.lamps),
        b.camera_in_body_m,
        renderer.intr,
        tex,
        str(getattr(cfg.scene, "clutter", "none")),
    )


_local = threading.local()

# Contexts a worker keeps (route x cable diameter): shards of a route come in diameter order, so a worker
# mostly reuses the last one; a few more cover a pool handing shards out of order.
CONTEXT_CACHE_SIZE = 3

# llvmpipe (Mesa's CPU rasteriser) starts LP_NUM_THREADS rasteriser threads per GL context, by default one
# per core. At 640x480 its binning and hand-over cost more than they save: measured here (Mesa 22.3.6, 2 cores)
# LP_NUM_THREADS=0 (rasterise in the calling thread) renders the dataset scene ~1.2-1.8x faster than the
# default, and leaves the other core to a second worker instead of competing with it.
RENDER_THREADS_ENV = "LP_NUM_THREADS"
DEFAULT_RENDER_THREADS = 0


def set_render_threads(n: int | None) -> None:
    """Set llvmpipe's rasteriser threads for GL contexts this process creates from now on.

    Mesa reads LP_NUM_THREADS when it creates its screen (the first GL context of the process), so call
    this before any rendering. None keeps an LP_NUM_THREADS already in the environment, else sets the default.
    """
    if n is None:
        os.environ.setdefault(RENDER_THREADS_ENV, str(DEFAULT_RENDER_THREADS))
    else:
        os.environ[RENDER_THREADS_ENV] = str(int(n))


# Scenes built before the worker processes were forked (key: `_context_key`): a forked worker finds its
# shard's scene here, copy-on-write, and opens only its renderer. Filled by `prebuild_scenes` in the parent.
PREBUILT_SCENES: dict[tuple, SceneBuild] = {}


def _context_key(
    cfg_dict: dict[str, Any], route_path: int, cable_diameter_m: float, seed: int, clutter: str | None
) -> tuple:
    key_dict = repr(sorted((k, sorted(v.items())) for k, v in cfg_dict.items()))
    return (route_path, cable_diameter_m, seed, key_dict, clutter)


def prebuild_scenes(cfg_dict: dict[str, Any], seed: int, scenes: list[tuple[int, float, str | None]]) -> None:
    """Build (route, cable diameter, clutter) scenes in this process for workers forked afterwards (no GL here)."""
    for route_path, diameter_m, clutter in scenes:
        key = _context_key(cfg_dict, route_path, diameter_m, seed, clutter)
        if key not in PREBUILT_SCENES:
            PREBUILT_SCENES[key] = build_scene_only(cfg_dict, route_path, diameter_m, clutter)


def release_prebuilt_scenes() -> None:
    PREBUILT_SCENES.clear()


def worker_context(
    cfg_dict: dict[str, Any], route_path: int, cable_diameter_m: float, seed: int, clutter: str | None = None
) -> RenderContext:
    """The calling thread's context for route, diameter, clutter and settings, from a small cache (GL is per thread)."""
    from collections import OrderedDict

    cache: OrderedDict | None = getattr(_local, "cache", None)
    if cache is None:
        cache = _local.cache = OrderedDict()
    key = _context_key(cfg_dict, route_path, cable_diameter_m, seed, clutter)
    ctx = cache.get(key)
    if ctx is not None:
        cache.move_to_end(key)
        return ctx
    while len(cache) >= CONTEXT_CACHE_SIZE:
        _, old = cache.popitem(last=False)
        old.close()
    ctx = build_context(cfg_dict, route_path, cable_diameter_m, seed, clutter, PREBUILT_SCENES.pop(key, None))
    ctx.key = key
    if not getattr(_local, "atexit", False):
        import atexit

        # Free the GL contexts before interpreter teardown (worker processes never return to us).
        atexit.register(release_worker_context)
        _local.atexit = True
    cache[key] = ctx
    return ctx


def release_worker_context() -> None:
    cache = getattr(_local, "cache", None)
    while cache:
        _, ctx = cache.popitem()
        ctx.close()


def route_poses(cfg: Config, route: Route, n_route_frames: int, seed: int) -> list[FramePose]:
    from auvsim.dataset.trajectories import sample_frame_poses

    rng = np.random.default_rng([seed, int(route.path_id or 0), _TAG_POSES])
    return sample_frame_poses(route, n_route_frames, rng, TrajectoryParams())


def frame_randomization(seed: int, index: int, ranges: RandomizationRanges, n_lamps: int) -> FrameRandomization:
    return draw_frame(np.random.default_rng([seed, index, _TAG_FRAME]), ranges, n_lamps)


def cable_diameter_for_shard(seed: int, shard: int, ranges: RandomizationRanges) -> float:
    from auvsim.dataset.randomize import draw_cable_diameter_m

    return draw_cable_diameter_m(np.random.default_rng([seed, shard, _TAG_DIAMETER]), ranges)


def clutter_for_shard(seed: int, shard: int, ranges: RandomizationRanges) -> str:
    from auvsim.dataset.randomize import draw_clutter_preset

    return draw_clutter_preset(np.random.default_rng([seed, shard, _TAG_CLUTTER]), ranges)


def _polyline_runs(uv: np.ndarray, keep: np.ndarray) -> list[list[list[float]]]:
    """Split projected points into runs of consecutive kept samples (each at least two points)."""
    runs, cur = [], []
    for p, k in zip(uv, keep, strict=True):
        if k:
            cur.append([round(float(p[0]), 2), round(float(p[1]), 2)])
        elif cur:
            runs.append(cur)
            cur = []
    if cur:
        runs.append(cur)
    return [r for r in runs if len(r) >= 2]


def cable_in_image(ctx: RenderContext, cam_pos: np.ndarray, r_world_cam: np.ndarray) -> dict[str, Any]:
    """The cable axis projected into the image: visible and buried polylines, visible share of the cable in view."""
    prof = ctx.scene.profile
    centre = prof.centre_enu_m
    near = np.linalg.norm(centre[:, :2] - cam_pos[None, :2], axis=1) < 4.0 * max(
        1.0, float(cam_pos[2] - prof.surface_z_m.min())
    )
    idx = np.flatnonzero(near)
    out: dict[str, Any] = {
        "cable_polyline_px": [],
        "buried_polyline_px": [],
        "visible_fraction": None,
        "cable_in_view_m": 0.0,
    }
    if idx.size == 0:
        return out
    p_cam = (centre[idx] - cam_pos[None, :]) @ r_world_cam
    in_front = p_cam[:, 2] < -1e-3
    uv = np.full((len(idx), 2), np.nan)
    uv[in_front] = ctx.intr.project_cam(p_cam[in_front])
    w, h = ctx.intr.width, ctx.intr.height
    inside = in_front & (uv[:, 0] >= -0.5) & (uv[:, 0] <= w - 0.5) & (uv[:, 1] >= -0.5) & (uv[:, 1] <= h - 0.5)
    # Consecutive samples only: gaps in `idx` (the route leaving and re-entering the radius) split runs.
    breaks = np.concatenate([[False], np.diff(idx) > 1])
    exposed = prof.exposure[idx] >= EXPOSED_THRESHOLD
    vis, bur = inside & exposed, inside & ~exposed
    vis[breaks] = False
    bur[breaks] = False
    out["cable_polyline_px"] = _polyline_runs(uv, vis)
    out["buried_polyline_px"] = _polyline_runs(uv, bur)
    if inside.any():
        spacing = float(np.median(np.diff(prof.arc_m)))
        out["cable_in_view_m"] = round(float(inside.sum()) * spacing, 3)
        out["visible_fraction"] = round(float(np.mean(exposed[inside])), 4)
    return out


def class_instances(class_map_u8: np.ndarray) -> dict[str, Any]:
    """Per segmentation class present (other than seabed, cable and vehicle): area, bbox and COCO RLE."""
    import cv2
    from pycocotools import mask as mask_util

    from auvsim.camera.labels import SEG_CLASSES

    out: dict[str, Any] = {}
    # Pixel counts per class id (cv2's histogram: exact below 2^24 pixels, ~2x np.bincount on uint8 here).
    present = cv2.calcHist([np.ascontiguousarray(class_map_u8)], [0], None, [256], [0, 256]).ravel().astype(np.int64)
    # COCO RLE runs down the columns: compare in the transposed map, whose C-ordered masks are the F-ordered
    # (H, W) masks pycocotools reads, instead of one Fortran copy per class (same RLE as `encode_rle`).
    cm_t = None
    for c in SEG_CLASSES:
        if c.name in ("seabed", "cable", "vehicle") or present[c.id] == 0:
            continue
        if cm_t is None:
            cm_t = np.ascontiguousarray(class_map_u8.T)
        m_t = (cm_t == c.id).view(np.uint8)
        # In the transposed map x runs along the image's rows: (x, y, w, h) there is (y, x, h, w) here.
        yt, xt, ht, wt = cv2.boundingRect(m_t)
        rle = mask_util.encode(m_t.T)
        out[c.name] = {
            "id": c.id,
            "area_px": int(present[c.id]),
            "bbox_px": [int(xt), int(yt), int(wt), int(ht)],
            "rle": {"size": [int(v) for v in rle["size"]], "counts": rle["counts"].decode("ascii")},
        }
    return out


@dataclass(frozen=True)
class FrameResult:
    """Encoded files (relative path -> bytes) and the metadata record of one frame."""

    files: dict[str, bytes]
    record: dict[str, Any]


def render_frame(
    ctx: RenderContext,
    pose: FramePose,
    fr: FrameRandomization,
    *,
    index: int,
    split: str,
    shard: int,
    depth: str,
) -> FrameResult:
    """Place the vehicle at `pose`, apply `fr`, render and label the frame."""
    from auvsim.camera.labels import make_labels
    from auvsim.camera.render import camera_pose_from_data
    from auvsim.perception.projection import footprint_quad

    scene, model, data = ctx.scene, ctx.scene.model, ctx.scene.data
    body_pos = body_position_enu_m(pose, ctx.camera_in_body_m, scene.terrain_height_m)
    quat = rpy_to_quat(pose.rpy_rad)
    jnt = model.joint(VEHICLE_PREFIX + "root")
    adr, dof = int(jnt.qposadr[0]), int(jnt.dofadr[0])
    data.qpos[adr : adr + 7] = [*body_pos, *quat]
    data.qvel[dof : dof + 6] = 0.0
    mujoco.mj_forward(model, data)

    apply_to_model(model, fr, "sediment")
    if ctx.cable_texture is not None:
        ctx.cable_texture.apply(fr.cable_rgb, fr.fouling, ctx.renderer)
    form = ctx.renderer.water
    apply_to_formation(form, ctx.cfg.water, ctx.base_lamps, fr, pose.altitude_m)
    scene.cull(pose.camera_xy_enu_m, 1.5 * pose.altitude_m + 1.0)
    if hasattr(scene, "cull_clutter"):
        scene.cull_clutter(pose.camera_xy_enu_m, scene.clutter_radius_m(pose.altitude_m))

    true_pose = camera_pose_from_data(model, data, scene.camera_name, pose.altitude_m)
    t_s = index / ctx.cfg.camera.rate_hz
    # The segmentation undecoded: the mask and class map are one table lookup per pixel from it.
    frame = ctx.renderer.render(data, t_s, true_pose, seg_index=True)
    quad = footprint_quad(true_pose, ctx.intr)
    geom_class = getattr(scene, "geom_class", None)
    labels = make_labels(
        frame.seg_index,
        scene.cable_geom_ids,
        ctx.route,
        quad,
        scene.cable_exposure,
        geom_class=geom_class if geom_class is not None and len(geom_class) else None,
    )
    mask = labels.mask

    frame_id = f"{index:07d}"
    files: dict[str, bytes] = {}
    paths = {"image": f"{split}/images/{frame_id}.png", "mask": f"{split}/masks/{frame_id}.png"}
    files[paths["image"]] = encode_png(frame.rgb, photo=True)
    files[paths["mask"]] = encode_png(mask.astype(np.uint8) * np.uint8(255))
    classes: dict[str, Any] = {}
    if labels.classes is not None:
        paths["classes"] = f"{split}/classes/{frame_id}.png"
        files[paths["classes"]] = encode_png(labels.classes)
        classes = class_instances(labels.classes)
    if depth == "png":
        paths["depth"] = f"{split}/depth/{frame_id}.png"
        files[paths["depth"]] = encode_png(depth_to_png16(frame.depth_m))
    elif depth == "npy":
        paths["depth"] = f"{split}/depth/{frame_id}.npy"
        files[paths["depth"]] = encode_npy(frame.depth_m.astype(np.float32))

    # Estimated pose: the truth with this frame's navigation error (what a vehicle would log).
    est_rpy = np.array(pose.rpy_rad, float) + np.array([0.0, 0.0, fr.nav_heading_error_rad])
    est_body = body_pos + np.array([*fr.nav_error_enu_m, 0.0])
    est_cam = est_body + rpy_to_matrix(est_rpy) @ ctx.camera_in_body_m
    intr = ctx.intr
    cam_view = cable_in_image(ctx, true_pose.position_enu_m, true_pose.R_world_cam)
    area = int(mask.sum())
    record = {
        "index": index,
        "frame_id": frame_id,
        "split": split,
        "route": int(ctx.route.path_id or 0),
        "shard": shard,
        "kind": pose.kind,
        "pass_index": pose.pass_index,
        "t_s": _r(t_s),
        "files": paths,
        "intrinsics": {
            "fx": _r(intr.fx),
            "fy": _r(intr.fy),
            "cx": _r(intr.cx),
            "cy": _r(intr.cy),
            "width": intr.width,
            "height": intr.height,
        },
        "true_pose": {
            "vehicle_position_enu_m": _r(body_pos),
            "vehicle_quat_wxyz": _r(quat, 9),
            "vehicle_rpy_rad": _r(pose.rpy_rad),
            "camera_position_enu_m": _r(true_pose.position_enu_m),
            "R_world_cam": _r(true_pose.R_world_cam, 9),
        },
        "estimated_pose": {
            "vehicle_position_enu_m": _r(est_body),
            "vehicle_rpy_rad": _r(est_rpy),
            "camera_position_enu_m": _r(est_cam),
            "position_cov_m2": _r(np.eye(2) * fr.nav_sigma_m**2),
        },
        "altitude_m": _r(pose.altitude_m),
        "target_arc_m": _r(pose.target_arc_m),
        "cable_diameter_m": ctx.cfg.scene.cable_diameter_m,
        "water": water_summary(form),
        "lamps": [
            {"position_cam_m": _r(lp.position_cam_m), "axis_cam": _r(lp.axis_cam), "power": _r(lp.power)}
            for lp in form.lamps
        ],
        "randomization": _r(fr.to_dict()),
        "clutter": ctx.clutter,
        "label": {
            "classes": classes,
            "area_px": area,
            "bbox_px": mask_bbox(mask),
            "rle": encode_rle(mask),
            "centreline_px": _r(labels.centreline_px, 2),
            "buried_fraction": _r(labels.buried_fraction, 4),
            "cable_in_footprint_m": _r(labels.cable_in_footprint_m, 3),
            **cam_view,
        },
    }
    return FrameResult(files, record)
