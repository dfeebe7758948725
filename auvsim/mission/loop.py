"""The mission loop: physics, vehicle, camera, detector, mapper and planner at fixed rates."""

from __future__ import annotations

import copy
import json
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from auvsim.atomic import atomic_write_text
from auvsim.config import Config, to_toml
from auvsim.errors import ConfigError
from auvsim.geometry.point_grid import OccupiedCells
from auvsim.mission.log import (
    OBSERVATION_COLUMNS,
    TRAJECTORY_COLUMNS,
    MissionLog,
    RunStreams,
    TrajectoryRecord,
    VideoWriter,
    csv_cell,
    trajectory_row,
)
from auvsim.mission.scoring import MissionScoring, NavErrorTally
from auvsim.planning import PlanCommand, make_planner
from auvsim.routes import PriorMap, Route, make_prior
from auvsim.scene.names import VEHICLE_PREFIX
from auvsim.types import Detection, NavEstimate, Posterior, TruthState


@dataclass(frozen=True)
class MissionObservation:
    """What the autonomy knows after a camera frame (estimates only; no ground truth)."""

    t_s: float
    nav: NavEstimate
    posterior: Posterior
    detection: Detection | None
    # The planner's next leg (None before the first frame and once the mission has ended).
    planner_command: PlanCommand | None
    mode: str
    rgb: np.ndarray | None = None  # the camera image when the mission renders


@dataclass(frozen=True)
class StepResult:
    """One camera frame of `Mission.step`: the observation, the simulator's truth and how the episode stands.

    `truth`, `true_camera_pose` and `seen_m` are simulator side (scoring, logs, rewards): an autonomy must not read them.
    """

    observation: MissionObservation
    truth: TruthState
    true_camera_pose: Any
    seen_m: np.ndarray  # (K, 2) exposed-cable arc intervals inside this frame's true footprint
    returning: bool  # the frame belonged to the return pass (eq. 3 counts the main pass only)
    terminated: bool  # the planner ended the mission (reached the end, or the cable was not found)
    truncated: bool  # the time limit ended it
    end_status: str  # "" while running

    @property
    def done(self) -> bool:
        return self.terminated or self.truncated


def _check_camera_rate(cfg: Config) -> int:
    """Physics steps per camera frame; the camera period must be a whole multiple of the physics step."""
    steps = 1.0 / (cfg.camera.rate_hz * cfg.run.physics_dt_s)
    if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
        raise ConfigError(
            f"camera.rate_hz = {cfg.camera.rate_hz!r}: the camera period must be a whole multiple of "
            f"run.physics_dt_s = {cfg.run.physics_dt_s!r}"
        )
    return round(steps)


def default_time_limit_s(route: Route, cfg: Config) -> float:
    """Long enough to search the whole route at the steepest zig-zag, with margin."""
    if cfg.run.time_limit_s > 0:
        return cfg.run.time_limit_s
    along = route.along_length_m
    factor = 2.0 if cfg.planner.return_pass else 1.0
    return factor * (4.0 * along / cfg.vehicle.speed_mps) + 1800.0


class Mission(MissionScoring):
    """One cable search-and-inspection mission, built from a config.

    Drive it frame by frame with `reset(seed)` and `step(command)`, or whole with `run()`. The scene (terrain,
    cable, clutter) is built once; `reset` rebuilds everything a seed draws (prior map, navigation errors,
    detector and image noise) and the autonomy's state, so `Mission(cfg).reset(s)` replays a mission with
    `run.seed = s`. Use it as a context manager, or call `close()`, when it renders.
    """

    def __init__(self, cfg: Config, *, render: bool | None = None) -> None:
        from auvsim.camera import Intrinsics
        from auvsim.scene import build_scene
        from auvsim.scene.shared import shared_truth
        from auvsim.vehicle import VehicleParams

        self.cfg = cfg
        self.steps_per_frame = _check_camera_rate(cfg)
        # Route, terrain and cable profile depend on the route and scene config alone: the missions of a
        # process on one route (a sweep worker's runs) share them and what they cache (relief cells, nav tiles).
        self.truth = shared_truth(cfg)
        self.route: Route = self.truth.route
        needs_images = cfg.detector.kind != "oracle" or cfg.run.video
        self.render = needs_images if render is None else render
        # The scene draws from scene.seed only (run.seed just places qpos0, which reset overrides). Clutter is
        # seen by the camera and felt by the cable tracker (metal debris); a mission with neither skips it.
        with_clutter = self.render or cfg.tracker.use != "off"
        if cfg.scene.tile_length_m > 0:
            from auvsim.scene.tiles import TiledScene

            # Truth whole, render model per tile near the camera (none at all if nothing renders): flat in length.
            self.scene = TiledScene(
                self.route, cfg, clutter=with_clutter, terrain=self.truth.terrain, profile=self.truth.profile
            )
        else:
            self.scene = build_scene(self.route, cfg, clutter=with_clutter, terrain=self.truth.terrain)
        # Physics steps the vehicle-only model (flat cost in route length); the render model follows by `sync`.
        self.phys_model, self.phys_data = self.scene.physics_model, self.scene.physics_data
        self.params = VehicleParams.load(_resolve_model(cfg.vehicle.model))
        self.intrinsics = Intrinsics.from_config(cfg.camera)
        self.renderer = None
        self.renderer_rebind_s: list[float] = []  # uploads of a new tile's render model to the renderer
        self.time_limit_s = default_time_limit_s(self.route, cfg)
        # Truth for scoring (the metric reads ground truth only).
        self._arc_m = self.route.arc_m
        self._cable_xy = self.route.points_enu_m[:, :2]
        self._exposed = self.route.exposed_intervals_m
        self._spacing_m = self.route.spacing_m
        self._cable_tree = cKDTree(self._cable_xy)
        self._cable_cells = OccupiedCells(self._cable_xy)  # most frames see no cable: skips their tree query
        self._fresh_data = True
        self.reset()

    def reset(self, seed: int | None = None) -> MissionObservation:
        """Start the mission again (with `run.seed = seed` when given); returns the first observation."""
        from auvsim.camera.render import camera_mount
        from auvsim.mapping import CableMapper
        from auvsim.perception import make_detector
        from auvsim.vehicle import VehicleSim

        if seed is not None and int(seed) != self.cfg.run.seed:
            self.cfg = copy.deepcopy(self.cfg)
            self.cfg.run.seed = int(seed)
        cfg = self.cfg
        self.close()
        if not self._fresh_data:
            self.scene.reset_data()
        self._fresh_data = False
        self.prior: PriorMap = make_prior(self.route, cfg.displacement, seed=cfg.run.seed)
        rng_nav = np.random.default_rng([cfg.run.seed, cfg.displacement.trial, 1])
        self.vehicle = VehicleSim(
            self.phys_model,
            self.phys_data,
            self.params,
            cfg.vehicle,
            cfg.run,
            rng_nav,
            prefix=VEHICLE_PREFIX,
            terrain_height_m=self.scene.terrain_height_m,
            seabed_depth_m=self.route.depth_m,
            terrain_tiles=self.truth.nav_tiles,
        )
        self.detector = make_detector(cfg, self.route, self.intrinsics, scene=self.scene)
        self.mapper = CableMapper(self.prior, cfg.mapper)
        along = self.prior.frame.to_cable(self.prior.points_enu_m)[:, 0]
        self.along_start_m, self.along_end_m = float(along.min()), float(along.max())
        self.planner = make_planner(cfg.planner, self.prior, self.along_start_m, self.along_end_m)
        self.tracker_rig = self._make_tracker_rig()
        self.log = MissionLog()
        self.nav_tally = NavErrorTally()
        if getattr(self, "_streams", None) is not None:
            self._streams.close()  # a reset mission starts a new log; stream_to() again to stream it
        self._streams: RunStreams | None = None
        self.frame_dt_s = 1.0 / cfg.camera.rate_hz
        self.n_frames = int(np.ceil(self.time_limit_s / self.frame_dt_s))
        self.frames_done = 0
        self.mode = "search"
        self.end_status = ""
        self._planned: PlanCommand | None = None
        if self.n_frames < 1:
            self.end_status = "time_limit"
        self._start()
        self._mount = camera_mount(self.phys_model, self.scene.camera_name)
        nav = self.vehicle.nav()
        return MissionObservation(nav.t_s, nav, self.posterior, None, None, self.mode)

    @property
    def done(self) -> bool:
        return bool(self.end_status)

    def close(self) -> None:
        """Release the renderer (an EGL context); the mission can still be reset."""
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None

    def __enter__(self) -> Mission:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _start(self) -> None:
        frame = self.prior.frame
        an = frame.to_cable(self.prior.points_enu_m)
        start_xy = frame.to_world(an[int(np.argmin(an[:, 0]))])  # the prior point furthest back along
        z = (
            float(self.scene.terrain_height_m(np.array(start_xy[0]), np.array(start_xy[1])))
            + self.cfg.vehicle.altitude_m
        )
        self.vehicle.reset(np.array([start_xy[0], start_xy[1], z]), float(frame.bearing_rad))
        self.posterior = self.mapper.posterior()

    def _open_renderer(self) -> None:
        """The EGL renderer, opened at the first frame (a mission that is only built holds no GL context)."""
        from auvsim.camera import CameraRenderer

        cfg = self.cfg
        # No segmentation pass: the detector must not see labels, and scoring uses the true footprint.
        self.renderer = CameraRenderer(
            self.scene.model,
            cfg.camera,
            self.scene.camera_name,
            water=self.scene_water(),
            route_depth_m=self.route.depth_m,
            seed=cfg.run.seed,
            segmentation=False,
        )

    def step(self, command: PlanCommand | None = None) -> StepResult:
        """Fly one camera frame along `command` (None: the planner's leg from the previous frame) and sense.

        The planner runs every frame whoever steers: its mode and end decide when the mission ends, and its
        next leg comes back as `observation.planner_command`.
        """
        from auvsim.camera import CameraFrame, camera_pose_from_data, camera_pose_from_nav
        from auvsim.vehicle import GuidanceTarget

        if self.done:
            raise RuntimeError(f"Mission.step: the mission has ended ({self.end_status}); call reset()")
        cfg = self.cfg
        if self.render and self.renderer is None:
            self._open_renderer()
        target = command if command is not None else self._planned
        if target is not None:
            self.vehicle.set_target(
                GuidanceTarget(
                    target.start_xy_enu_m, target.end_xy_enu_m, cfg.vehicle.speed_mps, cfg.vehicle.altitude_m
                )
            )
        tracker_det = self._advance_and_track()
        truth: TruthState = self.vehicle.truth()
        nav: NavEstimate = self.vehicle.nav()
        # The footprint (scoring, oracle) needs the camera's own height over the terrain below
        # it, not the DVL's: the two sit 0.15 m apart along the hull.
        cam_xyz = self.phys_data.camera(self.scene.camera_name).xpos
        cam_alt = float(cam_xyz[2] - self.scene.terrain_height_m(np.array(cam_xyz[0]), np.array(cam_xyz[1])))
        true_pose = camera_pose_from_data(self.phys_model, self.phys_data, self.scene.camera_name, cam_alt)
        est_pose = camera_pose_from_nav(nav, self.phys_model, self.scene.camera_name, mount=self._mount)
        if self.renderer is not None:
            if self.scene.leaves_tile():
                self.renderer.release_model()  # the old tile's model goes before the next one compiles
            self.scene.sync()
            # Cable chunks and clutter near the camera only: drawing the whole route's would dominate
            # the frame (a mound shows with its chunk, so the cable never looks unburied).
            radius_m = self.scene.clutter_radius_m(cam_alt)
            self.scene.cull(cam_xyz[:2], radius_m, radius_m)
            if self.renderer.model is not self.scene.model:
                t0 = time.perf_counter()
                self.renderer.set_model(self.scene.model)  # the camera moved into a new tile
                self.renderer_rebind_s.append(time.perf_counter() - t0)
            cam_frame = self.renderer.render(self.scene.data, truth.t_s, true_pose)
        else:
            cam_frame = CameraFrame(truth.t_s, None, None, None, true_pose)
        returning = self.mode == "return_pass"
        seen = self._score(true_pose, returning)
        self.log.n_frames_cable_in_view += int(len(seen) > 0)
        # tracker_only: the camera images the seabed (scoring) but the autonomy does not use it.
        det: Detection | None = (
            None if cfg.tracker.use == "tracker_only" else self.detector.detect(cam_frame, est_pose, nav)
        )
        if (
            self.log.first_camera_observation_m is None
            and len(seen)
            and (det is not None or cfg.tracker.use == "tracker_only")
        ):
            # The camera's own first find: its first true detection (tracker_only: its first sight of exposed cable).
            self.log.first_camera_observation_m = float(seen[:, 0].min())
        rig = self.tracker_rig
        if rig is not None and self.log.first_observation_m is None and rig.log.first_contact_arc_m is not None:
            # Eq. (3) counts from where the AUV first finds the cable, by whichever sensor finds it first.
            self.log.first_observation_m = rig.log.first_contact_arc_m
            self.log.first_observation_t_s = rig.log.first_contact_t_s
        if det is not None:
            self.log.n_detections += 1
            self.log.n_true_detections += int(len(seen) > 0)
            if self.log.first_observation_m is None and len(seen):
                # Eq. (3) counts from where the AUV first finds the cable: a true detection.
                self.log.first_observation_m = float(seen[:, 0].min())
                self.log.first_observation_t_s = truth.t_s
            self._score_detection(det, est_pose, true_pose, returning)
            self._record_observation(det)
            self.mapper.add_observation(det.observation, nav)
        # Every frame: the bound relative to the vehicle grows with the drift since each observation.
        self.posterior = self.mapper.update(nav)
        self.nav_tally.add(truth.position_enu_m[:2], nav.position_enu_m[:2], self.mapper.vehicle_position_enu(nav))
        if det is not None and self.log.first_posterior is None:
            self.log.first_posterior = self.posterior
            self.log.snapshots.append(self.mapper.snapshot())
        plan_det = det
        if plan_det is None and tracker_det is not None and cfg.tracker.guide_planner:
            plan_det = tracker_det
        cmd: PlanCommand = self.planner.step(nav, self.posterior, plan_det)
        if plan_det is not None and plan_det is tracker_det and cmd.mode == "track":
            # Tracking on the tracker's contact alone (the camera sees no cable): the planner's tracker mode.
            cmd = replace(cmd, mode="tracker")
        self.mode = cmd.mode
        rec = TrajectoryRecord.from_states(truth, nav, self.mode, det is not None)
        self.log.trajectory.append(rec)
        if self._streams is not None:
            self._streams.write_row("trajectory.csv", trajectory_row(rec))
        self.frames_done += 1
        terminated = bool(cmd.done)
        truncated = False
        if terminated:
            self.end_status = cmd.end_status
            self._planned = None
        else:
            self._planned = cmd
            if len(self.log.trajectory) % 60 == 0:
                self.log.snapshots.append(self.mapper.snapshot())
            if self.frames_done >= self.n_frames:
                truncated = True
                self.end_status = "time_limit"
        if self.done:
            self.scene.sync()  # the render model shows where the mission ended
        obs = MissionObservation(truth.t_s, nav, self.posterior, det, self._planned, self.mode, rgb=cam_frame.rgb)
        return StepResult(obs, truth, true_pose, seen, returning, terminated, truncated, self.end_status)

    def _make_tracker_rig(self) -> Any:
        """The cable tracker of `tracker.use != off` (None when off)."""
        cfg = self.cfg
        if cfg.tracker.use == "off":
            self._tracker_records_per_frame = 0
            return None
        from auvsim.sensors import TrackerRig

        per_frame = cfg.tracker.rate_hz / cfg.camera.rate_hz  # whole (config/io.py _cross_checks)
        self._tracker_records_per_frame = round(per_frame)
        along = self.mapper.posterior().along_m
        rng = np.random.default_rng([cfg.run.seed, cfg.displacement.trial, 0x7AC, cfg.tracker.seed])
        return TrackerRig.from_scene(cfg, self.scene, self.prior.frame, along, rng)

    def _advance_and_track(self) -> Detection | None:
        """Fly one camera frame; with a tracker, in record periods, each record a mapper observation.

        Returns the frame's last usable tracker record (the planner's contact), or None.
        """
        rig = self.tracker_rig
        if rig is None:
            self.vehicle.advance(self.frame_dt_s)
            return None
        n = self._tracker_records_per_frame
        last = None
        for _ in range(n):
            self.vehicle.advance(self.frame_dt_s / n)
            nav = self.vehicle.nav()
            d = rig.sense(self.vehicle.truth(), nav)
            if d is not None:
                self.mapper.add_observation(d.observation, nav)
                last = d
        return last

    def run(
        self, progress: bool = False, video_path: Path | None = None, mcap_path: Path | None = None
    ) -> dict[str, Any]:
        """Step the mission to its end from where it stands (a fresh mission: from the start); returns results.

        With `video_path` / `mcap_path`, also write the camera video / the MCAP log (see auvsim.mcap_log).
        """
        wall0 = time.perf_counter()
        bar = _progress_bar(self.n_frames - self.frames_done, progress)
        writer = VideoWriter(video_path, self.cfg.camera.rate_hz) if video_path else None
        mcap = None
        if mcap_path is not None:
            from auvsim.mcap_log import McapLog

            run = self.cfg.run
            mcap = McapLog(
                mcap_path, self, posterior_period_s=run.mcap_posterior_period_s, jpeg_quality=run.mcap_jpeg_quality
            )
        finished = False
        try:
            while not self.done:
                res = self.step()
                if writer is not None and res.observation.rgb is not None:
                    writer.add(res.observation.rgb, res.observation.detection, res.observation.mode)
                if mcap is not None:
                    mcap.add(res)
                if bar is not None and not res.terminated:
                    bar.update(1)
            finished = True
        finally:
            self.close()
            if bar is not None:
                bar.close()
            if writer is not None:
                writer.close(keep=finished)
            if mcap is not None:
                mcap.close(keep=finished)
        self.log.snapshots.append(self.mapper.snapshot())
        return self._results(self.end_status, time.perf_counter() - wall0)

    def scene_water(self) -> Any:
        from auvsim.camera.water import water_for_route

        return water_for_route(self.cfg.water, self.route.depth_m)

    def stream_to(self, out_dir: Path) -> None:
        """Stream trajectory, observation and snapshot rows into `out_dir` as the mission runs.

        They go to ``<name>.partial`` files (kept by a killed mission) that `write` moves onto their
        final names; observation rows then are not also held in memory.
        """
        self._streams = RunStreams(
            out_dir, {"trajectory.csv": TRAJECTORY_COLUMNS, "observations.csv": ",".join(OBSERVATION_COLUMNS)}
        )
        for rec in self.log.trajectory:
            self._streams.write_row("trajectory.csv", trajectory_row(rec))
        for o in self.log.observations:
            self._streams.write_row("observations.csv", ",".join(csv_cell(o[c]) for c in OBSERVATION_COLUMNS))
        self.log.observations = []
        snaps = self.log.snapshots
        snaps._stream = self._streams.files["posterior_snapshots.jsonl"]
        snaps._stream.write(snaps.jsonl())

    def _record_observation(self, det: Detection) -> None:
        obs = det.observation
        for p, c in zip(obs.points_enu_m, obs.covariances_m2, strict=True):
            if self._streams is not None:
                row = (obs.t_s, p[0], p[1], c[0, 0], c[0, 1], c[1, 1], det.confidence)
                self._streams.write_row("observations.csv", ",".join(csv_cell(float(v)) for v in row))
                continue
            self.log.observations.append(
                {
                    "t_s": obs.t_s,
                    "x_m": float(p[0]),
                    "y_m": float(p[1]),
                    "cov_xx_m2": float(c[0, 0]),
                    "cov_xy_m2": float(c[0, 1]),
                    "cov_yy_m2": float(c[1, 1]),
                    "confidence": float(det.confidence),
                }
            )

    def write(self, out_dir: Path, results: dict[str, Any]) -> None:
        """Write the run folder: config, results, trajectory, observations, posterior snapshots, figures."""
        out_dir.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out_dir / "config.toml", to_toml(self.cfg))
        if self._streams is not None and self._streams.out_dir == out_dir:
            self._streams.finish()  # streamed during the mission: move the finished files into place
            self._streams = None
        else:
            traj_rows = [TRAJECTORY_COLUMNS] + [trajectory_row(r) for r in self.log.trajectory]
            atomic_write_text(out_dir / "trajectory.csv", "\n".join(traj_rows) + "\n")
            obs_rows = [",".join(OBSERVATION_COLUMNS)] + [
                ",".join(csv_cell(o[c]) for c in OBSERVATION_COLUMNS) for o in self.log.observations
            ]
            atomic_write_text(out_dir / "observations.csv", "\n".join(obs_rows) + "\n")
            atomic_write_text(out_dir / "posterior_snapshots.jsonl", self.log.snapshots.jsonl())
        if self.tracker_rig is not None:
            cols = ["t_s", "lateral_left_m", "vertical_m", "cover_m", "one_sided"]
            cols += ["true_lateral_left_m", "true_vertical_m", "true_arc_m"]
            rows = [",".join(cols)] + [",".join(csv_cell(r[c]) for c in cols) for r in self.tracker_rig.log.rows]
            atomic_write_text(out_dir / "tracker.csv", "\n".join(rows) + "\n")
        observed = getattr(self, "observed_intervals_m", np.zeros((0, 2)))
        atomic_write_text(out_dir / "observed_intervals.json", json.dumps(observed.tolist()))
        if self.route.geo is not None:  # a route file in a CRS: the estimate back in that CRS for GIS tools
            from auvsim.geodesy import posterior_geojson_text

            atomic_write_text(
                out_dir / "posterior.geojson", posterior_geojson_text(self.route.geo, self.posterior, self.prior.frame)
            )
        if self.cfg.run.figures:
            self.write_figures(out_dir)
        atomic_write_text(out_dir / "results.json", json.dumps(results, indent=2))

    def write_figures(self, out_dir: Path) -> None:
        """Figs. 7/8 style: track, observations, prior, posterior with 3-sigma band, truth with buried sections."""
        from auvsim.mapping import plot_posterior

        track = self.log.trajectory_columns("est_x_m", "est_y_m") if self.log.trajectory else None
        obs = self.mapper.observations
        buried = self.route.is_buried(self.route.arc_m)
        truth_xy = self.route.points_enu_m[:, :2]
        name = self.route.name
        if self.log.first_posterior is not None:
            t1 = self.log.first_posterior.t_s
            n1 = sum(1 for r in self.log.trajectory if r.t_s <= t1 + 1e-9)
            plot_posterior(
                out_dir / "fig_first_observation.png", self.prior, self.log.first_posterior,
                observations=[o for o in obs if o.t_s <= t1 + 1e-9], truth_xy_enu=truth_xy,
                auv_track_enu=None if track is None else track[:n1], buried_mask=buried,
                title=f"{name}: after the first observation (t = {t1:.0f} s)",
            )  # fmt: skip
        plot_posterior(
            out_dir / "fig_last_observation.png", self.prior, self.posterior, observations=obs,
            truth_xy_enu=truth_xy, auv_track_enu=track, buried_mask=buried,
            title=f"{name}: end of mission (t = {self.posterior.t_s:.0f} s)",
        )  # fmt: skip


def run_mission(cfg: Config, out_dir: Path | None = None, *, progress: bool = False) -> dict[str, Any]:
    """Run one mission; with `out_dir`, write the run folder. Returns the results dict."""
    mission = Mission(cfg)
    if out_dir is not None:
        mission.stream_to(Path(out_dir))  # a killed mission keeps the rows it logged
    video = (Path(out_dir) / "camera.mp4") if (out_dir is not None and cfg.run.video) else None
    mcap = (Path(out_dir) / "mission.mcap") if (out_dir is not None and cfg.run.mcap) else None
    results = mission.run(progress=progress, video_path=video, mcap_path=mcap)
    if out_dir is not None:
        mission.write(Path(out_dir), results)
    return results


def _resolve_model(model: str) -> Path:
    p = Path(model)
    if p.is_file():
        return p
    packaged = Path(__file__).resolve().parents[2] / model
    if packaged.is_file():
        return packaged
    raise ConfigError(
        f"vehicle.model = {model!r}: file not found (expected a vehicle parameter file such as models/auv.json)"
    )


def _progress_bar(total: int, enabled: bool) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="frame", desc="mission", dynamic_ncols=True)
