"""End-to-end missions on a short custom route: find, pass a buried section, re-find; determinism."""

import csv
import json

import numpy as np
import pytest

from auvsim.config import load_config
from auvsim.mission import run_mission
from auvsim.mission.log import read_snapshots


@pytest.fixture(scope="module")
def short_route(short_route_csv):
    return short_route_csv


def _cfg(route_file, **extra):
    sets = [
        f"route.file={json.dumps(str(route_file))}",
        "route.burial_intervals_m=[[16.0, 22.0]]",
        "route.depth_m=15",
        "route.initial_uncertainty_m=1.5",
        "displacement.level=high",
        "run.time_limit_s=900",
    ] + [f"{k}={v}" for k, v in extra.items()]
    return load_config(None, sets)


@pytest.fixture(scope="module")
def mission(short_route, tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    cfg = _cfg(short_route)
    return run_mission(cfg, out), out


def test_mission_finds_passes_burial_and_refinds(mission):
    results, out = mission
    assert results["end_status"] == "reached_end"
    assert results["time_to_first_detection_s"] is not None
    rows = list(csv.DictReader((out / "trajectory.csv").open()))
    detected = np.array([int(r["detected"]) for r in rows])
    x = np.array([float(r["true_x_m"]) for r in rows])
    # Route is centred on its mean: x in [-20, 20]; burial 16-22 m of cable length ~ x in [-4, 2];
    # the footprint reaches ~1 m ahead of the vehicle and the ends are half-sunk transitions.
    before = detected[x < -6].any()
    inside = detected[(x > -2.5) & (x < -0.5)].any()
    after = detected[x > 4].any()
    assert before and after and not inside
    assert results["observation_efficiency"] > 0.6
    # The oracle misses no frame with exposed cable in the footprint.
    assert results["n_frames_cable_in_view"] > 50 and results["detection_recall"] == 1.0


def test_metrics_beyond_eq3_are_reported_and_consistent(mission):
    res, out = mission
    on_disk = json.loads((out / "results.json").read_text())
    for key in (
        "coverage_exposed", "first_detection_arc_m", "first_detection_arc_frac", "time_to_first_detection_s",
        "distance_per_observed_m", "truth_in_band_frac", "truth_in_relative_band_frac", "truth_in_prior_band_frac",
        "mission_time_s", "detected_coverage_exposed", "detected_length_m", "detected_efficiency", "prior_model",
    ):  # fmt: skip
        assert key in res and on_disk[key] == res[key], key
    exposed_total = 40.0 - 6.0  # the short route: ~40 m of cable, [16, 22] buried
    first = res["first_detection_arc_m"]
    assert res["first_detection_arc_frac"] == pytest.approx(first / res["route_length_m"])
    assert res["exposed_length_m"] == pytest.approx(exposed_total, rel=0.03)
    # coverage counts everything eq. (3) counts plus what lay before the first find, over all exposed cable
    remaining = res["exposed_length_m"] - min(first, 16.0)
    lo = res["observation_efficiency"] * remaining / res["exposed_length_m"]
    assert lo - 1e-9 <= res["coverage_exposed"] <= lo + first / res["exposed_length_m"] + 1e-9
    assert res["distance_per_observed_m"] == pytest.approx(res["distance_m"] / res["observed_length_m"])
    # the all-cable reading of eq. (3): the same observed length over all cable after the first find
    assert first < 16.0  # found before the buried stretch: all exposed cable but [0, first] remains
    after_exposed, after_all = res["exposed_length_m"] - first, res["route_length_m"] - first
    assert res["efficiency_all_cable_frac"] == pytest.approx(res["observation_efficiency"] * after_exposed / after_all)
    assert res["efficiency_all_cable_frac"] < res["observation_efficiency"]
    # the oracle detects what its footprint holds
    assert res["detected_coverage_exposed"] == pytest.approx(res["coverage_exposed"], abs=0.03)
    for key in ("truth_in_band_frac", "truth_in_relative_band_frac", "truth_in_prior_band_frac"):
        assert 0.0 <= res[key] <= 1.0
    assert res["truth_in_prior_band_frac"] > 0.99  # the paper prior keeps the truth inside its +-U
    assert res["prior_model"] == "paper"


def test_detections_beside_the_cable_cover_nothing(short_route):
    from dataclasses import replace

    from auvsim.mission import Mission

    m = Mission(_cfg(short_route, **{"run.time_limit_s": 120}))
    real = m.detector.detect

    def shadow(frame, est_pose, nav):
        det = real(frame, est_pose, nav)
        if det is None:
            return None
        # the same line 0.4 m to the side: a detector locked on a shadow beside the cable
        obs = replace(det.observation, points_enu_m=det.observation.points_enu_m + np.array([0.0, 0.4]))
        return replace(det, observation=obs)

    m.detector.detect = shadow
    res = m.run()
    assert res["coverage_exposed"] > 0.1  # the footprint did hold cable
    assert res["detected_coverage_exposed"] == 0.0 and res["detected_length_m"] == 0.0


def test_run_folder_contents(mission):
    results, out = mission
    for name in (
        "config.toml",
        "results.json",
        "trajectory.csv",
        "observations.csv",
        "posterior_snapshots.jsonl",
        "fig_first_observation.png",
        "fig_last_observation.png",
    ):
        assert (out / name).is_file(), name
    assert json.loads((out / "results.json").read_text())["observation_efficiency"] == results["observation_efficiency"]
    snaps = read_snapshots(out / "posterior_snapshots.jsonl")
    assert len(snaps[-1]["along_m"]) == len(snaps[-1]["normal_mean_m"]) > 10
    assert not list(out.glob("*.partial"))  # streamed files moved onto their final names


def test_same_seed_same_mission(short_route, mission):
    import random

    np_state, py_state = np.random.get_state(), random.getstate()
    again = run_mission(_cfg(short_route), None)
    # Every random stage draws from generators seeded by the config; the global ones stay untouched.
    assert random.getstate() == py_state
    assert all(np.array_equal(x, y) for x, y in zip(np.random.get_state(), np_state, strict=True))
    first = dict(mission[0])
    for key in ("wall_time_s", "real_time_factor"):
        first.pop(key)
        again.pop(key)
    assert again == first


def test_cli_run_json_with_video(short_route, tmp_path, capsys):
    from auvsim.cli import main

    out = tmp_path / "cli_run"
    sets = [
        f"route.file={json.dumps(str(short_route))}",
        "route.burial_intervals_m=[[16.0, 22.0]]",
        "route.depth_m=15",
        "route.initial_uncertainty_m=1.5",
        "run.time_limit_s=40",
        "camera.width_px=160",
        "camera.height_px=120",
    ]
    argv = ["run", "--out", str(out), "--video", "--json"]
    for s in sets:
        argv += ["--set", s]
    assert main(argv) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["end_status"] == "time_limit" and printed["mission_time_s"] == pytest.approx(40.0)
    for key in ("coverage_exposed", "first_detection_arc_frac", "distance_per_observed_m", "truth_in_band_frac",
                "detected_coverage_exposed"):  # fmt: skip
        assert key in printed, key
    assert (out / "camera.mp4").stat().st_size > 1000
    import imageio.v2 as imageio

    frames = imageio.mimread(str(out / "camera.mp4"))
    assert len(frames) == 40 and frames[0].shape[:2] == (120, 160)


def test_route_in_a_projected_crs_gets_its_posterior_back_as_geojson(tmp_path):
    # The short route placed at UTM 30N (off Plymouth); the run folder gets the estimate in EPSG:32630.
    x = 420000.0 + np.linspace(0.0, 40.0, 81)
    y = 5573000.0 + 1.0 * np.sin(np.linspace(0.0, 40.0, 81) / 9.0)
    p = tmp_path / "utm.csv"
    p.write_text("x,y\n" + "\n".join(f"{a:.3f},{b:.4f}" for a, b in zip(x, y, strict=True)) + "\n")
    out = tmp_path / "run"
    run_mission(_cfg(p, **{"route.crs": '"EPSG:32630"', "run.time_limit_s": 120}), out)
    doc = json.loads((out / "posterior.geojson").read_text())
    assert doc["crs"]["properties"]["name"] == "urn:ogc:def:crs:EPSG::32630"
    mean = np.array(doc["features"][0]["geometry"]["coordinates"])
    # The posterior mean lies within the prior's 1.5 m (3 sigma) uncertainty of the file's cable, in UTM metres.
    assert mean[:, 0].min() > x.min() - 3 and mean[:, 0].max() < x.max() + 3
    assert np.abs(mean[:, 1] - np.interp(mean[:, 0], x, y)).max() < 3.0
    ring = np.array(doc["features"][1]["geometry"]["coordinates"][0])
    assert len(ring) == 2 * len(mean) + 1


def test_oracle_mission_steps_the_vehicle_alone_and_builds_no_clutter(short_route):
    from auvsim.mission import Mission

    m = Mission(_cfg(short_route, **{"run.time_limit_s": 5}))
    assert not m.render and m.scene.clutter is None and len(m.scene.clutter_geom_ids) == 0
    assert m.vehicle.model is m.scene.physics_model and m.vehicle.model.ngeom < m.scene.model.ngeom
    m.run()
    # The render model follows the physics at the end of the run.
    assert np.array_equal(m.scene.data.qpos, m.scene.physics_data.qpos)


def _strip_wall(res):
    return {k: v for k, v in res.items() if k not in ("wall_time_s", "real_time_factor")}


@pytest.mark.parametrize(
    "extra",
    [
        {"run.time_limit_s": 300},
        {"run.time_limit_s": 40, "detector.kind": "opencv", "camera.width_px": 160, "camera.height_px": 120},
    ],
    ids=["oracle", "rendered"],
)
def test_step_loop_replays_run(short_route, extra):
    """Driving the mission frame by frame gives what run() gives, for an oracle and a rendered mission."""
    from auvsim.mission import Mission

    cfg = _cfg(short_route, **extra)
    whole = Mission(cfg).run()
    with Mission(_cfg(short_route, **extra)) as m:
        steps = []
        while not m.done:
            steps.append(m.step())
    assert steps[-1].done and not any(s.done for s in steps[:-1])
    assert steps[-1].end_status == whole["end_status"]
    assert len(steps) == len(m.log.trajectory) and steps[-1].observation.t_s == pytest.approx(whole["mission_time_s"])
    m.log.snapshots.append(m.mapper.snapshot())
    assert _strip_wall(m._results(m.end_status, 1.0)) == _strip_wall(whole)
    if extra.get("detector.kind") == "opencv":
        assert steps[0].observation.rgb.shape == (120, 160, 3)
    with pytest.raises(RuntimeError, match="reset"):
        m.step()


def test_reset_seed_replays_a_fresh_mission(short_route):
    """reset(seed) on a used mission equals a new mission built with run.seed = seed; reset() again repeats it."""
    from auvsim.mission import Mission

    m = Mission(_cfg(short_route, **{"run.time_limit_s": 120}))
    first = m.run()
    obs = m.reset(seed=5)
    assert obs.detection is None and obs.planner_command is None and obs.t_s == 0.0
    assert m.cfg.run.seed == 5 and m.log.trajectory == [] and not m.done
    reseeded = m.run()
    fresh = Mission(_cfg(short_route, **{"run.time_limit_s": 120, "run.seed": 5})).run()
    assert _strip_wall(reseeded) == _strip_wall(fresh)
    assert _strip_wall(reseeded) != _strip_wall(first)  # the seed draws the prior map and navigation errors
    m.reset(seed=5)
    assert _strip_wall(m.run()) == _strip_wall(fresh)


def test_step_follows_an_outside_command(short_route):
    """A command given to step() steers the vehicle; the planner still proposes its own leg."""
    from auvsim.mission import Mission
    from auvsim.planning import PlanCommand

    m = Mission(_cfg(short_route, **{"run.time_limit_s": 120}))
    obs = m.reset()
    start = obs.nav.position_enu_m[:2].copy()
    # A leg straight north (the route runs east): the vehicle must turn off the planner's zig-zag.
    cmd = PlanCommand(start, start + np.array([0.0, 100.0]), "search")
    for _ in range(30):
        res = m.step(cmd)
    moved = res.truth.position_enu_m[:2] - start
    assert moved[1] > 4.0 and abs(moved[0]) < 0.25 * moved[1]  # 0.25 m/s for 30 s, turning first
    assert res.observation.planner_command is not None and res.observation.planner_command is not cmd


def test_trajectory_records_are_typed(mission, short_route):
    from auvsim.mission import TRAJECTORY_COLUMNS, Mission, TrajectoryRecord

    m = Mission(_cfg(short_route, **{"run.time_limit_s": 20}))
    m.run()
    rec = m.log.trajectory[-1]
    assert isinstance(rec, TrajectoryRecord) and rec.t_s == pytest.approx(20.0) and rec.mode in ("search", "track")
    xy = m.log.trajectory_columns("est_x_m", "est_y_m")
    assert xy.shape == (20, 2) and xy[-1].tolist() == [rec.est_x_m, rec.est_y_m]
    _, out = mission
    assert (out / "trajectory.csv").read_text().splitlines()[0] == TRAJECTORY_COLUMNS


def test_public_package_exports_the_mission_api():
    import auvsim
    from auvsim.mission import Mission, run_mission
    from auvsim.perception import make_detector
    from auvsim.planning import make_planner

    assert auvsim.Mission is Mission and auvsim.run_mission is run_mission
    assert auvsim.make_detector is make_detector and auvsim.make_planner is make_planner
    assert {"Mission", "run_mission", "make_detector", "make_planner"} <= set(auvsim.__all__)
    with pytest.raises(AttributeError):
        auvsim.not_a_name  # noqa: B018


def test_killed_mission_keeps_what_it_logged(short_route, tmp_path):
    """Rows stream to .partial files as the mission runs: stopping it midway leaves them on disk."""
    from auvsim.mission import Mission

    m = Mission(_cfg(short_route))
    m.stream_to(tmp_path)
    for _ in range(40):
        m.step()
    # No write(): as if the process died here.
    rows = list(csv.DictReader((tmp_path / "trajectory.csv.partial").open()))
    assert len(rows) == 40 and float(rows[-1]["t_s"]) == pytest.approx(m.log.trajectory[-1].t_s)
    assert not (tmp_path / "trajectory.csv").exists() and not (tmp_path / "results.json").exists()
    m.close()


def test_run_figures_off_writes_no_figures(short_route, tmp_path):
    run_mission(_cfg(short_route, **{"run.figures": "false", "run.time_limit_s": "60"}), tmp_path)
    assert (tmp_path / "results.json").is_file() and (tmp_path / "trajectory.csv").is_file()
    assert not list(tmp_path.glob("*.png"))


def test_rendered_mission_draws_only_the_cable_chunks_near_the_camera():
    from auvsim.mission import Mission
    from auvsim.scene.build import CABLE_GROUP, HIDDEN_GROUP

    cfg = load_config(None, ["route.path=3", "detector.kind=opencv", "run.time_limit_s=3", "scene.clutter=light"])
    mission = Mission(cfg)
    mission.run()
    scene = mission.scene
    groups = scene.model.geom_group[scene.cable_geom_ids]
    assert set(groups.tolist()) <= {CABLE_GROUP, HIDDEN_GROUP}
    shown = groups == CABLE_GROUP
    assert shown.sum() < len(shown) / 4  # a 10 m chunk or a few, not the whole route
    # The last frame's culling: chunks within the footprint's radius (+ half a chunk) show, the rest do not.
    cam = scene.data.camera(scene.camera_name).xpos
    radius = scene.clutter_radius_m(float(cam[2] - scene.terrain_height_m(np.array(cam[0]), np.array(cam[1]))))
    half = 0.5 * float(np.max(scene.chunk_arc_m[:, 1] - scene.chunk_arc_m[:, 0]))
    dist = np.linalg.norm(scene._chunk_centres_xy - cam[:2], axis=1)
    np.testing.assert_array_equal(shown, dist <= radius + half)


class _Everywhere:
    """Stand-in OccupiedCells that never rules a box out: the k-d tree query runs every frame."""

    def may_hold(self, *box):
        return True


def test_the_fast_paths_fly_the_reference_mission_exactly(short_route):
    """One compiled call per advance and the empty-box tests give the per-tick, query-every-frame mission."""
    import dataclasses

    from auvsim.mission import Mission

    cfg = _cfg(short_route, **{"run.time_limit_s": 300})
    fast = Mission(cfg)
    res_fast = fast.run()
    ref = Mission(_cfg(short_route, **{"run.time_limit_s": 300}))
    ref.vehicle.frame_loop = False
    ref._cable_cells = ref.detector._cells = _Everywhere()
    res_ref = ref.run()
    assert res_ref["n_observations"] > 5 and res_ref["n_frames_cable_in_view"] < len(ref.log.trajectory)
    assert _strip_wall(res_fast) == _strip_wall(res_ref)
    assert [dataclasses.astuple(r) for r in fast.log.trajectory] == [dataclasses.astuple(r) for r in ref.log.trajectory]
    assert fast.log.snapshots.jsonl() == ref.log.snapshots.jsonl()
    assert fast.vehicle._fast.loop_out[0] == fast.vehicle.step_count  # the fast mission ran frame_loop
    assert ref.vehicle._fast.loop_out[0] == 0  # the reference never did
