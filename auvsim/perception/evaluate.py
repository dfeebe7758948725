"""Detector evaluation on rendered frames: estimated pose in, truth-scored precision, recall, FPR and errors per cell."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from auvsim.camera import CameraRenderer, camera_pose_from_data, make_labels
from auvsim.camera.intrinsics import Intrinsics
from auvsim.camera.render import CameraMount, CameraPose, camera_mount, camera_pose_from_nav
from auvsim.camera.water import JERLOV
from auvsim.config import Config, VehicleConfig
from auvsim.errors import UserError
from auvsim.geometry.rotations import rpy_to_matrix, rpy_to_quat
from auvsim.metrics import points_in_quad
from auvsim.perception.projection import footprint_quad, pixel_to_seafloor, seafloor_to_pixel
from auvsim.routes import reference_route, route_from_config
from auvsim.scene.names import VEHICLE_PREFIX
from auvsim.types import Detection, NavEstimate

# What counts (also printed with every report, see DEFINITIONS):
# - A frame is POSITIVE when the segmentation render shows >= MIN_VISIBLE_PX cable pixels.
# - A detection is TRUE when its seabed points, taken back to pixels through the ESTIMATED pose the detector was
#   given and re-projected through the TRUE pose (which removes the navigation error the detector cannot know),
#   lie within MATCH_LATERAL_M (median distance) of the visible true cable in the footprint, and its direction is
#   within MATCH_HEADING_DEG of the cable's. Any other detection is FALSE: on a cable-free frame, on a distractor,
#   on a buried stretch, or beside the cable.
# - precision = TP / (TP + FP) over all frames of the cell; recall = TP / positive frames;
#   FPR = detections on cable-free frames (condition `absent`) / cable-free frames.
MATCH_LATERAL_M = 0.10  # four diameters of the 25 mm cable: a detection on a rope 0.3 m beside it is false
MATCH_HEADING_DEG = 10.0
MIN_VISIBLE_PX = 30  # fewer visible cable pixels than this: a sliver no detector is expected to report

DEFINITIONS = (
    f"positive frame: >= {MIN_VISIBLE_PX} cable pixels in the segmentation render. "
    "true detection: its seabed points, mapped back to pixels through the estimated pose the detector was given "
    "and re-projected through the true pose (removing the navigation error), lie within "
    f"{MATCH_LATERAL_M:g} m (median) of the visible true cable and within {MATCH_HEADING_DEG:g} deg of its "
    "direction; every other detection is false (cable-free frame, distractor, buried stretch, beside the cable). "
    "precision = TP / (TP + FP); recall = TP / positive frames; "
    "fpr = detections on cable-free (absent) frames / cable-free frames."
)

# Share of each frame condition in a cell (fixed counts, not draws, so every cell has cable-free frames).
CONDITION_SHARES = (("exposed", 0.45), ("partly_buried", 0.15), ("absent", 0.40))

# Cable looks cycled through the frames of a cell, (jacket RGB, share of the surface fouled): black polyethylene,
# armoured grey, yellow marker jacket, black half under biofouling and fully fouled (the fouling colour is the
# scene's `scene.cable_fouling_rgb`). The look replaces the clutter preset's fouling for that frame.
CABLE_LOOKS: dict[str, tuple[tuple[float, float, float], float]] = {
    "black": ((0.06, 0.06, 0.07), 0.0),
    "grey": ((0.42, 0.42, 0.40), 0.0),
    "yellow": ((0.80, 0.68, 0.12), 0.0),
    "half_fouled": ((0.06, 0.06, 0.07), 0.5),
    "fouled": ((0.06, 0.06, 0.07), 1.0),
}


# ----------------------------------------------------------------------------------------------- inputs


def clutter_presets() -> tuple[str, ...]:
    """The scene's clutter presets (`scene.clutter` choices); ('none',) on a tree without the clutter knob."""
    from auvsim.config import SceneConfig

    f = {x.name: x for x in dataclasses.fields(SceneConfig)}.get("clutter")
    return tuple(f.metadata["choices"]) if f is not None and f.metadata.get("choices") else ("none",)


def altitude_limits_m(cfg: Config) -> tuple[float, float]:
    """Altitudes the camera can be flown at: the `vehicle.altitude_m` knob's range inside the clip planes."""
    f = {x.name: x for x in dataclasses.fields(VehicleConfig)}["altitude_m"]
    return max(float(f.metadata["lo"]), cfg.camera.znear_m), min(float(f.metadata["hi"]), cfg.camera.zfar_m)


def parse_altitudes(text: str, step_m: float, cfg: Config) -> tuple[float, ...]:
    """'1.5' -> (1.5,); '1,1.5,3' -> those; 'A:B' -> A, A + step, ..., B (B included when on the step)."""
    lo, hi = altitude_limits_m(cfg)
    what = f"--altitude {text!r}"
    try:
        if ":" in text:
            a_s, b_s = text.split(":", 1)
            a, b = float(a_s), float(b_s)
            if not step_m > 0:
                raise UserError(f"--altitude-step {step_m:g}: expected a positive step in metres")
            if b < a:
                raise UserError(f"{what}: expected A:B with A <= B (metres)")
            n = int(math.floor((b - a) / step_m + 1e-9))
            alts = tuple(round(a + k * step_m, 6) for k in range(n + 1))
        else:
            alts = tuple(float(t) for t in text.split(",") if t.strip())
    except ValueError:
        raise UserError(f"{what}: expected an altitude in metres, a list 1,2,3 or a range A:B") from None
    if not alts:
        raise UserError(f"{what}: expected an altitude in metres, a list 1,2,3 or a range A:B")
    for alt in alts:
        if not (lo <= alt <= hi) or not math.isfinite(alt):
            raise UserError(f"{what}: {alt:g} m is outside the camera's altitude range {lo:g}-{hi:g} m")
    return tuple(dict.fromkeys(alts))


def parse_clutter(text: str) -> tuple[str, ...]:
    """'typical' or 'none,heavy' or 'all' -> preset names (validated against `scene.clutter`)."""
    presets = clutter_presets()
    names = presets if text.strip() == "all" else tuple(t.strip() for t in text.split(",") if t.strip())
    for n in names:
        if n not in presets:
            raise UserError(f"--clutter {n!r}: unknown clutter preset; expected {', '.join(presets)} or all")
    if not names:
        raise UserError(f"--clutter {text!r}: expected {', '.join(presets)} or all")
    return tuple(dict.fromkeys(names))


def parse_waters(text: str) -> tuple[str, ...]:
    names = tuple(t.strip() for t in text.split(",") if t.strip())
    for w in names:
        if w not in JERLOV:
            raise UserError(f"--water {w!r}: unknown Jerlov water type; expected names from {', '.join(JERLOV)}")
    if not names:
        raise UserError(f"--water {text!r}: expected names from {', '.join(JERLOV)}")
    return tuple(dict.fromkeys(names))


@dataclasses.dataclass(frozen=True)
class EvalSpec:
    """The grid: water types x altitudes x clutter presets, frames per cell, detector, seed, navigation error."""

    waters: tuple[str, ...] = ("I", "II", "1C", "5C", "9C")
    altitudes_m: tuple[float, ...] = (1.5,)
    clutters: tuple[str, ...] = ("none",)
    frames: int = 20
    kind: str = "opencv"
    seed: int = 0
    paths: tuple[int, ...] = ()  # reference paths; empty: the configured route
    nav_distance_m: float = 1000.0  # distance since the last position fix is drawn uniformly in [0, this]

    def key(self, cfg: Config) -> str:
        """Hash of everything that decides a cell's numbers (for resuming a results file)."""
        blob = json.dumps([dataclasses.asdict(self), cfg.to_dict()], sort_keys=True, default=str)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


# ----------------------------------------------------------------------------------------------- poses


@dataclasses.dataclass(frozen=True)
class FramePlan:
    """One evaluation frame: where the camera is (truth), what it should see, and the cable's look."""

    condition: str  # exposed | partly_buried | absent
    camera_xy_enu_m: np.ndarray
    altitude_m: float
    rpy_rad: np.ndarray  # vehicle roll, pitch, yaw
    look: str  # key of CABLE_LOOKS


def _heading(points: np.ndarray, i: int) -> np.ndarray:
    a, b = points[max(i - 5, 0), :2], points[min(i + 5, len(points) - 1), :2]
    d = b - a
    return d / max(float(np.linalg.norm(d)), 1e-9)


def condition_counts(n: int) -> dict[str, int]:
    """Frames per condition in a cell of `n` (largest remainders; at least one cable-free frame when n >= 2)."""
    raw = {c: s * n for c, s in CONDITION_SHARES}
    counts = {c: int(math.floor(v)) for c, v in raw.items()}
    for c in sorted(raw, key=lambda c: raw[c] - counts[c], reverse=True)[: n - sum(counts.values())]:
        counts[c] += 1
    if n >= 2 and counts["absent"] == 0:
        counts["absent"], counts["exposed"] = 1, counts["exposed"] - 1
    return counts


def _candidates(scene: Any, condition: str) -> tuple[np.ndarray, np.ndarray]:
    """Route sample indices to aim a frame of `condition` at, and the route points."""
    route = scene.route
    arc, pts = route.arc_m, route.points_enu_m
    exposure = scene.cable_exposure(arc)
    inner = (arc > 3.0) & (arc < arc[-1] - 3.0)
    if condition == "exposed":
        cand = np.flatnonzero(inner & (exposure >= 0.999))
    elif condition == "partly_buried":
        cand = np.flatnonzero(inner & (exposure > 0.02) & (exposure < 0.98))
        edges = np.asarray(route.buried_intervals_m, float).ravel()
        if len(cand) == 0 and len(edges):  # no transition zones: straddle a burial boundary instead
            cand = np.flatnonzero(inner & (np.min(np.abs(arc[:, None] - edges[None, :]), axis=1) < 0.3))
    else:
        cand = np.flatnonzero(inner)
    if len(cand) == 0:
        cand = np.flatnonzero(inner) if inner.any() else np.arange(len(arc))
    return cand, pts


def plan_frame(rng: np.random.Generator, scene: Any, altitude_m: float, condition: str, look: str) -> FramePlan:
    """One frame of `condition` at `altitude_m`.

    Headings mix inspection passes (along the cable, 12 deg sigma) and search crossings (25-90 deg), both
    directions; roll and pitch jitter by 2 deg (1 sigma) as a hovering vehicle's do. Cable-free frames keep
    the footprint's diagonal (plus 0.5 m) clear of the cable.
    """
    cand, pts = _candidates(scene, condition)
    clear_m = 1.25 * altitude_m * 0.72 + 0.5  # 0.72: tan of the half diagonal field of view (60 x 46 deg)
    for _attempt in range(100):
        i = int(rng.choice(cand))
        d = _heading(pts, i)
        normal = np.array([-d[1], d[0]])
        if condition == "absent":
            offset = rng.choice([-1.0, 1.0]) * (clear_m + rng.uniform(0.2, 3.0))
        else:
            offset = rng.uniform(-0.35, 0.35) * altitude_m  # cable within the middle of the footprint
        xy = pts[i, :2] + offset * normal
        if condition != "absent" or np.min(np.linalg.norm(pts[:, :2] - xy, axis=1)) >= clear_m:
            break
    if rng.random() < 0.6:
        rel = rng.normal(0.0, math.radians(12.0))
    else:
        rel = rng.choice([-1.0, 1.0]) * math.radians(rng.uniform(25.0, 90.0))
    yaw = math.atan2(d[1], d[0]) + rel + rng.choice([0.0, math.pi])
    rp = np.clip(rng.normal(0.0, math.radians(2.0), 2), -math.radians(6.0), math.radians(6.0))
    return FramePlan(condition, xy, altitude_m, np.array([rp[0], rp[1], yaw]), look)


def plan_frames(rng: np.random.Generator, scene: Any, altitude_m: float, n: int) -> list[FramePlan]:
    """`n` frames at `altitude_m`: exposed cable, burial transitions and cable-free seabed, cable looks cycled."""
    looks = list(CABLE_LOOKS)
    out: list[FramePlan] = []
    for cond, count in condition_counts(n).items():
        for _ in range(count):
            out.append(plan_frame(rng, scene, altitude_m, cond, looks[len(out) % len(looks)]))
    return out


def place_camera(scene: Any, plan: FramePlan, mount: CameraMount) -> CameraPose:
    """Put the vehicle so that its camera is `plan.altitude_m` above the terrain below it; the TRUE camera pose."""
    model, data = scene.model, scene.data
    r_wb = rpy_to_matrix(plan.rpy_rad)
    x, y = (float(v) for v in plan.camera_xy_enu_m)
    cam_xyz = np.array([x, y, float(scene.terrain_height_m(np.array([x]), np.array([y]))[0]) + plan.altitude_m])
    body = cam_xyz - r_wb @ mount.pos_root_m
    jnt = model.joint(VEHICLE_PREFIX + "root")
    adr, dof = int(jnt.qposadr[0]), int(jnt.dofadr[0])
    data.qpos[adr : adr + 7] = [*body, *rpy_to_quat(plan.rpy_rad)]
    data.qvel[dof : dof + 6] = 0.0
    mujoco.mj_forward(model, data)
    return camera_pose_from_data(model, data, scene.camera_name, plan.altitude_m)


# ----------------------------------------------------------------------------------------------- navigation


@dataclasses.dataclass(frozen=True)
class NavErrorModel:
    """The vehicle's navigation errors for one frame, as the mission's sensor model draws them.

    Horizontal: start sigma and drift per distance (vehicle.start_sigma_m, vehicle.nav_drift_frac) over a
    distance since the last fix drawn in [0, distance_max_m]; heading: the run's AHRS heading bias (its
    share of the drift, `DriftModel`) plus AHRS noise; roll and pitch: AHRS attitude noise; altitude: DVL
    range noise (`NavSensors`).
    """

    sensors: Any  # auvsim.vehicle.params.Sensors
    drift_frac: float
    start_sigma_m: float
    distance_max_m: float

    @classmethod
    def from_config(cls, cfg: Config, distance_max_m: float) -> NavErrorModel:
        from auvsim.mission.loop import _resolve_model
        from auvsim.vehicle.params import VehicleParams

        params = VehicleParams.load(_resolve_model(cfg.vehicle.model))
        return cls(params.sensors, cfg.vehicle.nav_drift_frac, cfg.vehicle.start_sigma_m, distance_max_m)

    def draw(
        self, rng: np.random.Generator, body_enu_m: np.ndarray, rpy_rad: np.ndarray, dvl_altitude_m: float
    ) -> NavEstimate:
        """An estimate of the true vehicle pose (body origin ENU, rpy) with this frame's navigation error."""
        from auvsim.vehicle.navigation import DriftModel, NavSensors

        s = self.sensors
        drift = DriftModel.from_drift(self.drift_frac, s.heading_share_of_drift)
        sensors = NavSensors(s, drift, rng)
        sensors.draw_errors()
        distance = float(rng.uniform(0.0, self.distance_max_m))
        sigma = math.hypot(self.start_sigma_m, self.drift_frac * distance)
        err = rng.normal(0.0, sigma, 2)
        rpy_est, _ = sensors.ahrs(tuple(float(v) for v in rpy_rad), (0.0, 0.0, 0.0))
        _, _, alt = sensors.dvl((0.0, 0.0, 0.0), (0.0, 0.0), dvl_altitude_m)
        if not math.isfinite(alt):  # out of DVL range: the estimate keeps the true altitude's order
            alt = dvl_altitude_m
        pos = np.asarray(body_enu_m, float) + np.array([err[0], err[1], 0.0])
        return NavEstimate(0.0, pos, np.array(rpy_est), np.zeros(3), float(alt), 0.0, np.eye(2) * sigma**2, distance)


# ----------------------------------------------------------------------------------------------- scoring


def truth_line(det: Detection, est_pose: CameraPose, true_pose: CameraPose, intr: Intrinsics) -> np.ndarray:
    """(N, 2) the detection's seabed points with the navigation error removed.

    The points were placed on the seabed through the estimated pose; taken back to pixels through that
    pose and out again through the true one, they are where the detector's image line really lies.
    """
    pts = np.asarray(det.observation.points_enu_m, float)[:, :2]
    uv = seafloor_to_pixel(pts, est_pose, intr)
    return pixel_to_seafloor(uv, true_pose, intr)[:, :2]


def truth_errors(pts_xy: np.ndarray, scene: Any, quad: np.ndarray, threshold: float) -> tuple[float, float] | None:
    """(median distance of the points to the visible true cable in the footprint, heading error deg) or None."""
    route = scene.route
    vis = scene.cable_exposure(route.arc_m) >= threshold
    xy = route.points_enu_m[:, :2]
    idx = np.flatnonzero(vis & points_in_quad(xy, quad))
    seg = idx[idx < len(xy) - 1]
    if len(seg) < 1 or len(pts_xy) < 1:
        return None
    # Distance to the polyline (segments between consecutive samples), not to the samples themselves.
    a, ab = xy[seg], xy[seg + 1] - xy[seg]
    t = np.clip(
        np.einsum("nsk,sk->ns", pts_xy[:, None, :] - a[None], ab) / np.maximum(np.sum(ab * ab, axis=1), 1e-12), 0, 1
    )
    closest = a[None] + t[..., None] * ab[None]
    dist = np.linalg.norm(pts_xy[:, None, :] - closest, axis=2)
    near = seg[np.argmin(dist, axis=1)]
    lateral = float(np.median(np.min(dist, axis=1)))
    if len(pts_xy) < 2:
        return lateral, float("nan")
    d_det = pts_xy[-1] - pts_xy[0]
    n = float(np.linalg.norm(d_det))
    if n < 1e-9:
        return lateral, float("nan")
    d_true = _heading(route.points_enu_m, int(np.median(near)))
    cosang = min(1.0, abs(float(np.dot(d_true, d_det / n))))
    return lateral, math.degrees(math.acos(cosang))


def is_true_detection(err: tuple[float, float] | None) -> bool:
    """Within the lateral and heading tolerances (a single-point detection has no heading to fail)."""
    if err is None:
        return False
    lateral, heading = err
    return lateral <= MATCH_LATERAL_M and not (heading > MATCH_HEADING_DEG)


@dataclasses.dataclass
class Cell:
    """Counts and errors of one water x altitude x clutter cell."""

    tp: int = 0
    fp: int = 0
    fn: int = 0
    n_pos: int = 0
    n_absent: int = 0
    fp_absent: int = 0
    fp_distractor: int = 0  # false detections whose line lies on a distractor's pixels
    lateral_m: list = dataclasses.field(default_factory=list)
    heading_deg: list = dataclasses.field(default_factory=list)
    ms: list = dataclasses.field(default_factory=list)
    snr: list = dataclasses.field(default_factory=list)  # cable_snr of the positive frames
    look_pos: dict = dataclasses.field(default_factory=dict)
    look_tp: dict = dataclasses.field(default_factory=dict)
    frames: int = 0

    def add(self, positive: bool, absent: bool, look: str, detected: bool, matched: bool, on_distractor: bool) -> None:
        """One frame: `matched` = the detection lies on the visible true cable (within the tolerances)."""
        self.frames += 1
        self.n_pos += int(positive)
        self.n_absent += int(absent)
        if positive:
            self.look_pos[look] = self.look_pos.get(look, 0) + 1
        if detected and matched and positive:
            self.tp += 1
            self.look_tp[look] = self.look_tp.get(look, 0) + 1
        elif detected and not matched:
            self.fp += 1
            self.fp_absent += int(absent)
            self.fp_distractor += int(on_distractor)
        # A matched detection on a frame under MIN_VISIBLE_PX (a sliver) is neither rewarded nor punished.
        self.fn += int(positive and not (detected and matched))

    def row(self) -> dict[str, Any]:
        det = self.tp + self.fp
        lat, hd = np.array(self.lateral_m), np.array(self.heading_deg)
        nan = float("nan")
        return {
            "frames": self.frames,
            "with_cable": self.n_pos,
            "cable_free": self.n_absent,
            "tp": self.tp,
            "fp": self.fp,
            "fn": self.fn,
            "precision": self.tp / det if det else nan,
            "recall": self.tp / self.n_pos if self.n_pos else nan,
            "fpr": self.fp_absent / self.n_absent if self.n_absent else nan,
            "fp_on_distractor": self.fp_distractor,
            "lateral_err_median_m": float(np.median(lat)) if len(lat) else nan,
            "lateral_err_p90_m": float(np.percentile(lat, 90)) if len(lat) else nan,
            "heading_err_median_deg": float(np.median(hd)) if len(hd) else nan,
            "ms_per_frame": float(np.median(self.ms)) if self.ms else nan,
            "cable_snr_median": float(np.nanmedian(self.snr)) if np.isfinite(self.snr).any() else nan,
            "recall_by_look": {k: self.look_tp.get(k, 0) / v for k, v in sorted(self.look_pos.items())},
        }


# ----------------------------------------------------------------------------------------------- the run

DetectorFactory = Callable[[Config, Any, Intrinsics, Any], Any]


def _default_factory(cfg: Config, route: Any, intr: Intrinsics, scene: Any) -> Any:
    from auvsim.perception import make_detector

    return make_detector(cfg, route, intr, scene=scene)


class CableLooks:
    """Re-textures the scene's cable per frame (jacket colour and fouling) without rebuilding the scene."""

    def __init__(self, scene: Any, scene_cfg: Any) -> None:
        from auvsim.scene.build import cable_texture

        self.model = scene.model
        self.sc = scene_cfg
        self.tex_id = int(self.model.texture("cable").id)
        self.adr = int(self.model.tex_adr[self.tex_id])
        self.textures: dict[str, np.ndarray] = {}
        for name, (rgb, fouling) in CABLE_LOOKS.items():
            sc = dataclasses.replace(scene_cfg, cable_rgba=[*rgb, 1.0])
            # The scene's own texture seed: only colour and fouling differ from the built cable.
            self.textures[name] = cable_texture(sc, fouling, np.random.default_rng([scene_cfg.seed, 0xF0C1])).ravel()
        self.current: str | None = None

    def apply(self, look: str, cam: CameraRenderer) -> None:
        """Write the look's texture into the model and upload it to the renderer's GL context."""
        if look == self.current:
            return
        tex = self.textures[look]
        self.model.tex_data[self.adr : self.adr + len(tex)] = tex
        fouling = CABLE_LOOKS[look][1]
        self.model.mat("cable").specular = self.sc.cable_specular * (1.0 - fouling)  # fouling is matte
        # The renderer keeps textures on the GPU: re-upload (its GL context and MjrContext are private to it).
        cam._ctx.make_current()
        mujoco.mjr_uploadTexture(self.model, cam._mjr, self.tex_id)
        self.current = look

    def reset(self) -> None:
        """Forget the uploaded look (a new renderer starts from the model's texture data)."""
        self.current = None


def distractor_mask(segmentation: np.ndarray, scene: Any) -> np.ndarray | None:
    """(H, W) bool: pixels of distractor classes (rocks, linear debris, scars, gravel, biota); None without any."""
    table = getattr(scene, "geom_class", None)
    if table is None or not len(table):
        return None
    from auvsim.camera.labels import SEG_CLASSES, class_map

    distractors = np.array([c.id for c in SEG_CLASSES if c.distractor], np.uint8)
    return np.isin(class_map(segmentation, table), distractors)


def _on_mask(det: Detection, est_pose: CameraPose, intr: Intrinsics, mask: np.ndarray | None) -> bool:
    """Whether most of the detection's image points fall on `mask` (within 2 px)."""
    if mask is None or not mask.any():
        return False
    import cv2

    uv = seafloor_to_pixel(np.asarray(det.observation.points_enu_m)[:, :2], est_pose, intr)
    grown = cv2.dilate(mask.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    h, w = mask.shape
    u = np.clip(np.round(uv[:, 0]).astype(int), 0, w - 1)
    v = np.clip(np.round(uv[:, 1]).astype(int), 0, h - 1)
    return bool(np.mean(grown[v, u]) > 0.5)


def _scene_cfg(cfg: Config, clutter: str) -> Config:
    if "clutter" not in {f.name for f in dataclasses.fields(cfg.scene)}:
        return cfg
    return dataclasses.replace(cfg, scene=dataclasses.replace(cfg.scene, clutter=clutter))


def _water_cfg(cfg: Config, water: str) -> Any:
    return dataclasses.replace(cfg.water, jerlov=water)


def render_one(
    scene: Any,
    cam: CameraRenderer,
    plan: FramePlan,
    mount: CameraMount,
    nav_model: NavErrorModel,
    nav_rng: np.random.Generator,
    looks: CableLooks | None = None,
) -> dict[str, Any]:
    """Place, colour and render one planned frame; the estimated pose carries a fresh navigation error."""
    if looks is not None:
        looks.apply(plan.look, cam)
    true_pose = place_camera(scene, plan, mount)
    scene.cull(plan.camera_xy_enu_m, 1.5 * plan.altitude_m + 1.0)
    if hasattr(scene, "cull_clutter"):
        scene.cull_clutter(plan.camera_xy_enu_m, scene.clutter_radius_m(plan.altitude_m))
    dvl = scene.data.site(VEHICLE_PREFIX + "dvl").xpos
    dvl_alt = float(dvl[2] - scene.terrain_height_m(np.array([dvl[0]]), np.array([dvl[1]]))[0])
    body = np.array(scene.data.body(scene.vehicle_body).xpos)
    nav = nav_model.draw(nav_rng, body, plan.rpy_rad, dvl_alt)
    est_pose = camera_pose_from_nav(nav, scene.model, scene.camera_name, mount=mount)
    frame = cam.render(scene.data, 0.0, true_pose)
    labels = make_labels(frame.segmentation, scene.cable_geom_ids)
    return {"plan": plan, "frame": frame, "labels": labels, "true_pose": true_pose, "est_pose": est_pose, "nav": nav}


def open_renderer(cfg: Config, scene: Any, water: str, seed: int) -> CameraRenderer:
    """A renderer with segmentation and the water type's image formation (the camera's auto-exposure)."""
    return CameraRenderer(
        scene.model,
        cfg.camera,
        scene.camera_name,
        water=_water_cfg(cfg, water),
        segmentation=True,
        seed=seed,
        route_depth_m=scene.route.depth_m,
    )


def iter_frames(
    cfg: Config,
    spec: EvalSpec,
    scene: Any,
    clutter: str,
    altitude_m: float,
    water: str,
    nav_model: NavErrorModel,
    *,
    path_id: int,
    looks: CableLooks | None = None,
) -> Iterator[dict[str, Any]]:
    """Render the cell's frames: yields the plan, the frame, labels, the true and estimated camera poses."""
    # Seeded by the cell's own values (not its place in the grid): a cell has the same frames in any grid.
    ci, ai = clutter_presets().index(clutter), round(altitude_m * 1000)
    wi = list(JERLOV).index(water)
    # Poses and nav errors depend on clutter and altitude only: every water type sees the same frames.
    pose_rng = np.random.default_rng([spec.seed, path_id, ci, ai, 1])
    nav_rng = np.random.default_rng([spec.seed, path_id, ci, ai, 2])
    plans = plan_frames(pose_rng, scene, altitude_m, spec.frames)
    mount = camera_mount(scene.model, scene.camera_name)
    if looks is not None:
        looks.reset()
    with open_renderer(cfg, scene, water, spec.seed * 1000 + wi) as cam:
        for plan in plans:
            yield render_one(scene, cam, plan, mount, nav_model, nav_rng, looks)


def _routes(cfg: Config, spec: EvalSpec) -> list[Any]:
    if spec.paths:
        return [reference_route(p, cfg.route.seed, cfg.route.bend_radius_m) for p in spec.paths]
    return [route_from_config(cfg.route)]


def evaluate_detector(
    cfg: Config,
    spec: EvalSpec,
    *,
    factory: DetectorFactory | None = None,
    out_path: str | Path | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Score the detector on every water x altitude x clutter cell; `out_path` keeps finished cells (resume)."""
    from auvsim.atomic import atomic_write_text
    from auvsim.scene import build_scene

    factory = factory or _default_factory
    cfg = dataclasses.replace(cfg, detector=dataclasses.replace(cfg.detector, kind=spec.kind))
    # Frames are independent random poses: temporal gating would judge each by an unrelated one.
    cfg = dataclasses.replace(cfg, detector=dataclasses.replace(cfg.detector, temporal_gating=False))
    intr = Intrinsics.from_config(cfg.camera)
    nav_model = NavErrorModel.from_config(cfg, spec.nav_distance_m)
    key = spec.key(cfg)
    done = _resumable_cells(out_path, key)
    rows: list[dict[str, Any]] = []
    routes = _routes(cfg, spec)

    def result() -> dict[str, Any]:
        return {
            "key": key,
            "definitions": DEFINITIONS,
            "match_lateral_m": MATCH_LATERAL_M,
            "match_heading_deg": MATCH_HEADING_DEG,
            "min_visible_px": MIN_VISIBLE_PX,
            "condition_shares": dict(CONDITION_SHARES),
            "cable_looks": list(CABLE_LOOKS),
            "spec": dataclasses.asdict(spec),
            "rows": rows,
        }

    for clutter in spec.clutters:
        ccfg = _scene_cfg(cfg, clutter)
        cells: dict[tuple[str, float], Cell] = {}
        todo = [
            (a, w)
            for a in spec.altitudes_m
            for w in spec.waters
            if _cell_id({"water": w, "altitude_m": a, "clutter": clutter}) not in done
        ]
        if todo:
            for route in routes:
                scene = build_scene(route, ccfg)
                looks = CableLooks(scene, ccfg.scene)
                det = factory(ccfg, route, intr, scene)
                for alt, water in todo:
                    cell = cells.setdefault((water, alt), Cell())
                    _run_cell(
                        ccfg, spec, scene, clutter, alt, water, nav_model, det, intr, cell, route.path_id or 0, looks
                    )
        for alt in spec.altitudes_m:
            for water in spec.waters:
                cid = _cell_id({"water": water, "altitude_m": alt, "clutter": clutter})
                if cid in done:
                    rows.append(done[cid])
                    continue
                row = {"detector": spec.kind, "water": water, "altitude_m": alt, "clutter": clutter}
                row.update(cells[(water, alt)].row())
                rows.append(row)
                if progress is not None:
                    progress(f"{water} {alt:g} m {clutter}: P {row['precision']:.2f} R {row['recall']:.2f}")
        if out_path is not None:
            atomic_write_text(out_path, json.dumps(_clean(result()), indent=1) + "\n")
    return result()


def _resumable_cells(out_path: str | Path | None, key: str) -> dict[str, dict[str, Any]]:
    """The finished cells an existing `out_path` grid file holds for `key`.

    A file that is no grid of this command, or one made with other settings, is refused rather than
    overwritten: either would silently destroy finished work (a mistyped --out, or a changed flag).
    """
    if out_path is None or not Path(out_path).exists():
        return {}
    path = Path(out_path)
    if path.is_dir():
        raise UserError(f"--out {str(path)!r}: is a folder; expected a .json grid file")
    try:
        prev = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        prev = None
    if not (isinstance(prev, dict) and isinstance(prev.get("key"), str) and isinstance(prev.get("rows"), list)):
        raise UserError(
            f"--out {str(path)!r}: exists and is not an eval-detector grid file (JSON with key and rows); "
            "choose another file or delete it"
        )
    if prev["key"] != key:
        raise UserError(
            f"--out {str(path)!r}: holds a grid made with other settings (detector, frames, water, altitude, "
            "clutter, paths, seed, nav distance or config); rerun with those, choose another file or delete it"
        )
    try:
        return {_cell_id(r): r for r in prev["rows"]}
    except (KeyError, TypeError, ValueError):
        raise UserError(
            f"--out {str(path)!r}: damaged grid file (a row lacks water, altitude_m or clutter); delete it and rerun"
        ) from None


def cable_snr(rgb: np.ndarray, mask: np.ndarray) -> float:
    """|mean grey of the cable - mean of a ring around it| / grey std in the ring (nan under MIN_VISIBLE_PX).

    Detector-independent: how far the cable stands out of its surroundings' noise and texture in the image
    itself. Near 0 the signal is gone and no detector can find the cable, whatever its rules.
    """
    import cv2

    if int(mask.sum()) < MIN_VISIBLE_PX:
        return float("nan")
    g = cv2.cvtColor(rgb if rgb.dtype == np.uint8 else (rgb >> 8).astype(np.uint8), cv2.COLOR_RGB2GRAY)
    m = mask.astype(np.uint8)
    near = cv2.dilate(m, np.ones((5, 5), np.uint8))
    ring = (cv2.dilate(m, np.ones((17, 17), np.uint8)) > 0) & (near == 0)
    if ring.sum() < MIN_VISIBLE_PX:
        return float("nan")
    gf = g.astype(np.float32)
    std = float(gf[ring].std())
    return abs(float(gf[ring].mean()) - float(gf[mask].mean())) / max(std, 0.5)


def _cell_id(r: dict[str, Any]) -> str:
    return f"{r['water']}|{float(r['altitude_m']):g}|{r['clutter']}"


def _run_cell(
    cfg: Config,
    spec: EvalSpec,
    scene: Any,
    clutter: str,
    alt: float,
    water: str,
    nav_model: NavErrorModel,
    detector: Any,
    intr: Intrinsics,
    cell: Cell,
    path_id: int,
    looks: CableLooks | None = None,
) -> None:
    for item in iter_frames(cfg, spec, scene, clutter, alt, water, nav_model, path_id=path_id, looks=looks):
        plan, frame, labels = item["plan"], item["frame"], item["labels"]
        true_pose, est_pose, nav = item["true_pose"], item["est_pose"], item["nav"]
        t0 = time.perf_counter()
        det = detector.detect(frame, est_pose, nav)
        cell.ms.append(1e3 * (time.perf_counter() - t0))
        positive = labels.visible_px >= MIN_VISIBLE_PX
        absent = plan.condition == "absent"
        if positive:
            cell.snr.append(cable_snr(frame.rgb, labels.mask))
        true, on_distractor = False, False
        if det is not None:
            quad = footprint_quad(true_pose, intr)
            err = truth_errors(
                truth_line(det, est_pose, true_pose, intr), scene, quad, cfg.detector.oracle_exposure_threshold
            )
            true = is_true_detection(err)
            if true and positive:
                cell.lateral_m.append(err[0])
                if not math.isnan(err[1]):
                    cell.heading_deg.append(err[1])
            if not true:
                on_distractor = _on_mask(det, est_pose, intr, distractor_mask(frame.segmentation, scene))
        cell.add(positive, absent, plan.look, det is not None, true, on_distractor)


def _clean(obj: Any) -> Any:
    if isinstance(obj, float):
        return None if math.isnan(obj) else obj
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


def clean_for_json(obj: Any) -> Any:
    """NaN -> None recursively (JSON has no NaN)."""
    return _clean(obj)


def plot_evaluation(result: dict[str, Any], path: str) -> None:
    """Recall vs altitude, one curve per water type, one panel per clutter preset (precision below)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = result["rows"]
    clutters = list(dict.fromkeys(r["clutter"] for r in rows))
    waters = list(dict.fromkeys(r["water"] for r in rows))
    fig, axes = plt.subplots(2, len(clutters), figsize=(3.6 * len(clutters) + 1, 6.4), squeeze=False, sharey=True)
    cmap = plt.get_cmap("viridis")
    for j, clutter in enumerate(clutters):
        for k, water in enumerate(waters):
            sel = sorted(
                (r for r in rows if r["clutter"] == clutter and r["water"] == water), key=lambda r: r["altitude_m"]
            )
            alt = [r["altitude_m"] for r in sel]
            colour = cmap(k / max(1, len(waters) - 1))
            for i, key in enumerate(("recall", "precision")):
                vals = [np.nan if r[key] is None else r[key] for r in sel]
                axes[i, j].plot(alt, vals, "o-", color=colour, label=water, ms=4)
        axes[0, j].set_title(f"clutter: {clutter}")
        for i in range(2):
            axes[i, j].set_ylim(-0.03, 1.03)
            axes[i, j].grid(alpha=0.3)
            axes[i, j].set_xlabel("altitude [m]")
        axes[0, 0].set_ylabel("recall")
        axes[1, 0].set_ylabel("precision")
    axes[0, -1].legend(title="Jerlov", fontsize=7, loc="lower left")
    n = rows[0]["frames"] if rows else 0
    fig.suptitle(
        f"{rows[0]['detector'] if rows else ''} detector, estimated pose, {n} frames per point "
        f"(true: <= {MATCH_LATERAL_M:g} m, <= {MATCH_HEADING_DEG:g} deg)",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
