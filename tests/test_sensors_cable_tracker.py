"""Cable tracker: the manual's tables, the sensing geometry, noise, drop-outs, fusion and the mission mode."""

import csv
import json
from dataclasses import replace

import numpy as np
import pytest

from auvsim.config import Config, TrackerConfig, load_config
from auvsim.mapping import CableMapper
from auvsim.mission import run_mission
from auvsim.routes import PriorMap, route_from_config
from auvsim.sensors import BurialDepthMap, CableTracker, table_errors_m, tracker_detection
from auvsim.sensors.cable_tracker import (
    LATERAL_ERROR_M,
    LATERAL_SIGMA_M,
    VERTICAL_ERROR_M,
    VERTICAL_SIGMA_M,
    metal_points_xy,
)
from auvsim.types import NavEstimate

EYE = np.eye(3)


def _straight_cable(y_m: float = 1.0, z_m: float = -0.3, yaw_rad: float = 0.0, length_m: float = 40.0):
    """A straight conductor through (0, y) at height z, along `yaw_rad`, sampled every 0.1 m."""
    s = np.arange(-0.5 * length_m, 0.5 * length_m, 0.1)
    d = np.array([np.cos(yaw_rad), np.sin(yaw_rad)])
    xy = np.array([0.0, y_m]) + s[:, None] * d
    return np.column_stack([xy, np.full(len(s), z_m)]), s - s[0]


def _tracker(xyz, arc, metal=None, seed=0, **cfg):
    metal = np.zeros((0, 2)) if metal is None else metal
    base = dict(noise_scale=1e-6, metal_dropout_prob=0.0)
    base.update(cfg)
    return CableTracker(xyz, arc, metal, replace(TrackerConfig(), **base), np.random.default_rng(seed))


def _rz(yaw):
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


# --- the manual's tables ---------------------------------------------------------------------------------------


def test_tables_equal_the_manuals_printed_values():
    # Table 8-1 (vertical errors, cm): row 500 cm at lateral -800 / 0; row 100 cm at -400; row 300 at 0.
    assert VERTICAL_ERROR_M[-1, -1] == pytest.approx(-1.29)
    assert VERTICAL_ERROR_M[-1, 0] == pytest.approx(-0.01)
    assert VERTICAL_ERROR_M[0, -3] == pytest.approx(0.01)
    assert VERTICAL_ERROR_M[7, 0] == pytest.approx(0.11)
    # Table 8-2 (lateral errors, cm): row 200 cm at -800 = 239; row 500 at -20 = -5; row 100 at -400 = 81.
    assert LATERAL_ERROR_M[5, -1] == pytest.approx(2.39)
    assert LATERAL_ERROR_M[-1, 1] == pytest.approx(-0.05)
    assert LATERAL_ERROR_M[0, -3] == pytest.approx(0.81)
    # 'o/s' cells: one-sided only, at short vertical range and long offsets.
    assert np.isnan(VERTICAL_ERROR_M[0, -1]) and np.isnan(LATERAL_ERROR_M[3, -1])
    assert not np.isnan(LATERAL_ERROR_M[3, -2])  # row 160 cm, -600: 149 cm


def test_reading_scatter_is_centimetres_inside_the_quality_envelope():
    assert np.all((VERTICAL_SIGMA_M > 0.003) & (VERTICAL_SIGMA_M < 0.03))
    assert np.all((LATERAL_SIGMA_M > 0.003) & (LATERAL_SIGMA_M < 0.06))


def test_table_errors_interpolate_and_flag_one_sided():
    vb, lb, _, _, one = table_errors_m(5.0, 8.0)
    assert (vb, lb, one) == (pytest.approx(-1.29), pytest.approx(-0.48), False)
    assert table_errors_m(1.2, 7.5)[4] is True
    # Halfway between the 2 m and 2.5 m rows at 0 offset: (7 + 6) / 2 cm.
    assert table_errors_m(2.25, 0.0)[0] == pytest.approx(0.065)


# --- geometry -------------------------------------------------------------------------------------------------


def test_reads_offset_and_depth_of_a_buried_cable_to_port():
    # Seabed at z = 0, vehicle at 1.5 m (DVL altitude 1.5), coil array 0.1 m lower, conductor 0.3 m under.
    xyz, arc = _straight_cable(y_m=1.0, z_m=-0.3)
    trk = _tracker(xyz, arc, mount_below_m=0.1)
    r = trk.measure(0.0, np.array([0.0, 0.0, 1.5]), EYE, altitude_m=1.5)
    vb, lb, _, _, _ = table_errors_m(1.7, 1.0)
    assert r.lateral_left_m == pytest.approx(1.0 + lb, abs=1e-4)  # port (left) is +y
    assert r.vertical_m == pytest.approx(1.7 + vb, abs=1e-4)
    # Cover = vertical range - coil altitude (1.5 - 0.1).
    assert r.cover_m == pytest.approx(0.3 + vb, abs=1e-4)


def test_heading_turns_the_offset_into_the_body_frame():
    xyz, arc = _straight_cable(y_m=0.0, yaw_rad=np.pi / 2)  # along north through x = 0
    xyz[:, 0] += 1.0  # now at x = +1: to the right of a vehicle heading north
    trk = _tracker(xyz, arc)
    r = trk.measure(0.0, np.array([0.0, 0.0, 1.5]), _rz(np.pi / 2), altitude_m=1.8)
    assert r.lateral_left_m < -0.9


def test_offset_is_where_the_cable_crosses_under_the_array_not_the_closest_point():
    # A cable at 45 degrees through (0, 2): the array's transverse line meets it 2 m to port; its closest
    # point is only 1.41 m away.
    xyz, arc = _straight_cable(y_m=2.0, z_m=0.0, yaw_rad=np.pi / 4)
    r = _tracker(xyz, arc).true_target(np.array([0.0, 0.0, 1.5]), EYE)
    assert r.lateral_left_m == pytest.approx(2.0, abs=0.02)


def test_out_of_range_and_past_the_cable_end_give_no_record():
    xyz, arc = _straight_cable(y_m=9.0)
    assert _tracker(xyz, arc).measure(0.0, np.array([0.0, 0.0, 1.5]), EYE, 1.8) is None
    xyz, arc = _straight_cable(y_m=0.0, z_m=-6.0)
    assert _tracker(xyz, arc).measure(0.0, np.array([0.0, 0.0, 1.5]), EYE, 7.5) is None
    xyz, arc = _straight_cable(y_m=1.0)
    assert _tracker(xyz, arc, max_lateral_m=0.5).measure(0.0, np.array([0.0, 0.0, 1.5]), EYE, 1.8) is None
    xyz, arc = _straight_cable(y_m=1.0, length_m=10.0)  # ends at x = 5
    assert _tracker(xyz, arc).measure(0.0, np.array([12.0, 0.0, 1.5]), EYE, 1.8) is None


def test_one_sided_cells_report_the_side_only():
    xyz, arc = _straight_cable(y_m=-7.5, z_m=0.3)
    r = _tracker(xyz, arc).measure(0.0, np.array([0.0, 0.0, 1.3]), EYE, 1.2)
    assert r.one_sided and r.lateral_left_m == -np.inf


# --- noise, drop-outs, determinism ----------------------------------------------------------------------------


def _many(trk, n=400, pos=(0.0, 0.0, 1.5)):
    return [trk.measure(0.0, np.array(pos), EYE, 1.8) for _ in range(n)]


def test_noise_scatter_follows_the_table_and_the_scale():
    xyz, arc = _straight_cable(y_m=1.0, z_m=0.0)
    rs = _many(_tracker(xyz, arc, noise_scale=3.0))
    lat = np.array([r.lateral_left_m for r in rs])
    _, lb, _, ls, _ = table_errors_m(1.6, 1.0)
    assert lat.mean() == pytest.approx(1.0 + lb, abs=0.02)
    assert lat.std() == pytest.approx(3.0 * ls, rel=0.2)
    # The sigma the autonomy is told covers the systematic error too.
    assert rs[0].lateral_sigma_m >= abs(lb)


def test_metal_nearby_drops_records_and_rope_is_not_metal():
    xyz, arc = _straight_cable(y_m=0.5)
    metal = np.array([[0.5, -0.5]])
    assert all(r is None for r in _many(_tracker(xyz, arc, metal, metal_dropout_prob=1.0), 20))
    assert all(r is not None for r in _many(_tracker(xyz, arc, metal, metal_dropout_prob=0.0), 20))
    far = _tracker(xyz, arc, np.array([[30.0, 0.0]]), metal_dropout_prob=1.0)
    assert all(r is not None for r in _many(far, 20))

    class _M:
        def __init__(self, material):
            self.material, self.vertices = material, np.array([[1.0, 2.0, 0.0]] * 8)

    class _C:
        def __init__(self):
            self.meshes = [_M("debris_rope_000"), _M("debris_chain_001"), _M("debris_old_cable_002"), _M("rock_3")]

    pts = metal_points_xy(_C())
    assert len(pts) == 4  # chain + old cable, every fourth vertex of 16; rope and rock are not metal
    assert metal_points_xy(None).shape == (0, 2)


def test_same_seed_same_records_and_dropouts_do_not_shift_later_noise():
    xyz, arc = _straight_cable(y_m=1.0)
    a = [r.lateral_left_m for r in _many(_tracker(xyz, arc, seed=5, noise_scale=1.0), 50)]
    b = [r.lateral_left_m for r in _many(_tracker(xyz, arc, seed=5, noise_scale=1.0), 50)]
    assert a == b
    d = _many(_tracker(xyz, arc, seed=5, noise_scale=1.0, dropout_prob=0.5), 50)
    kept = [(i, r.lateral_left_m) for i, r in enumerate(d) if r is not None]
    assert 5 < len(kept) < 45 and all(a[i] == v for i, v in kept)


# --- fusion -----------------------------------------------------------------------------------------------


def _nav(xy=(0.0, 0.0), yaw=0.0, cov=0.01):
    return NavEstimate(0.0, np.array([*xy, 1.5]), np.array([0, 0, yaw]), np.zeros(3), 1.8, 10.0, cov * np.eye(2), 0.0)


def test_a_record_becomes_a_seabed_point_from_the_estimated_pose():
    xyz, arc = _straight_cable(y_m=1.0)
    r = _tracker(xyz, arc).measure(0.0, np.array([0.0, 0.0, 1.5]), EYE, 1.8)
    det = tracker_detection(r, _nav(xy=(5.0, 0.0), yaw=np.pi / 2), 0.1)  # nav thinks: 5 m east, heading north
    assert det.observation.source == "tracker"
    p = det.observation.points_enu_m[0]
    assert p == pytest.approx([5.0 - r.lateral_left_m, 0.0], abs=1e-6)  # port of north is west
    one_sided = replace(r, one_sided=True, lateral_left_m=np.inf)
    assert tracker_detection(one_sided, _nav(), 0.1) is None


def test_mapper_weighs_tracker_factors_with_their_own_loss():
    from auvsim.cable_frame import CableFrame

    pts = np.column_stack([np.linspace(0, 30, 31), np.zeros(31)])
    prior = PriorMap(pts, np.full(31, 1.0), CableFrame((0.0, 0.0), 0.0), "high", 0.0, 3.0)
    cfg = Config().mapper
    cfg = replace(cfg, robust_loss="huber", robust_k=2.0, tracker_robust_loss="cauchy", tracker_robust_k=1.0)
    m = CableMapper(prior, cfg)
    assert m._robust_weight(4.0, "camera") == pytest.approx(0.5)
    assert m._robust_weight(4.0, "tracker") == pytest.approx(1.0 / 17.0)
    assert m._robust_weight(0.5, "tracker") == pytest.approx(0.8)


def test_burial_map_is_the_inverse_variance_mean_per_station():
    from auvsim.cable_frame import CableFrame

    frame = CableFrame((0.0, 0.0), 0.0)
    bm = BurialDepthMap(frame, np.arange(0.0, 10.0, 1.0))
    bm.add(np.array([3.1, 0.2]), 0.2, 0.1)
    bm.add(np.array([2.9, -0.1]), 0.5, 0.2)
    bm.add(np.array([50.0, 0.0]), 9.0, 0.1)  # beyond the stations: ignored
    a, c, s = bm.estimate()
    assert a.tolist() == [3.0]
    assert c[0] == pytest.approx((0.2 / 0.01 + 0.5 / 0.04) / (1 / 0.01 + 1 / 0.04))
    assert s[0] == pytest.approx(1 / np.sqrt(1 / 0.01 + 1 / 0.04))


# --- in the mission -------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def tracker_route(short_route_csv):
    return short_route_csv


def _cfg(route_file, *extra):
    sets = [
        f"route.file={json.dumps(str(route_file))}",
        "route.burial_intervals_m=[[16.0, 22.0]]",
        "route.depth_m=15",
        "route.initial_uncertainty_m=1.5",
        "displacement.level=high",
        "run.time_limit_s=900",
        "scene.clutter=none",
        *extra,
    ]
    return load_config(None, sets)


@pytest.fixture(scope="module")
def tracked(tracker_route, tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    return run_mission(_cfg(tracker_route, "tracker.use=both"), out), out


def test_tracker_keeps_tracking_through_burial_and_maps_the_cover(tracked):
    res, out = tracked
    assert res["end_status"] == "reached_end" and res["tracker_records"] > 100
    rows = list(csv.DictReader((out / "trajectory.csv").open()))
    x = np.array([float(r["true_x_m"]) for r in rows])
    modes = np.array([r["mode"] for r in rows])
    # Inside the buried section (x in [-2.5, -0.5]) the camera sees nothing: the tracker holds the track.
    assert (modes[(x > -2.5) & (x < -0.5)] == "tracker").any()
    assert res["burial_cover_rms_m"] is not None and res["burial_cover_rms_m"] < 0.2
    trk = list(csv.DictReader((out / "tracker.csv").open()))
    assert len(trk) >= res["tracker_records"] * 0.9
    err = [abs(float(r["lateral_left_m"]) - float(r["true_lateral_left_m"])) for r in trk if r["one_sided"] == "0"]
    assert np.median(err) < 0.2


def test_in_tracker_mode_the_vehicle_stays_over_the_buried_cable(tracked, tracker_route):
    res, out = tracked
    rows = list(csv.DictReader((out / "trajectory.csv").open()))
    xy = np.array([[float(r["true_x_m"]), float(r["true_y_m"])] for r in rows])
    on_tracker = np.array([r["mode"] == "tracker" for r in rows])
    cable_xy = route_from_config(_cfg(tracker_route).route).points_enu_m[:, :2]
    off_m = np.min(np.linalg.norm(xy[on_tracker, None, :] - cable_xy[None], axis=2), axis=1)
    # Within half the camera's swath (1.7 m footprint) the whole way: the camera sees the cable where it emerges.
    assert on_tracker.sum() > 10 and off_m.max() < 0.5
    # Eq. (3) starts at the first find by either sensor; the camera-start variant is reported beside it.
    assert 0.0 < res["efficiency_from_camera_find_frac"] <= 1.0


def test_tracker_only_ignores_the_camera_but_still_scores_it(tracker_route):
    res = run_mission(_cfg(tracker_route, "tracker.use=tracker_only"))
    assert res["n_observations"] == 0  # no camera detection reached the autonomy
    assert res["observation_efficiency"] > 0.5  # the camera still imaged the cable the tracker led it along


def test_camera_only_has_no_tracker_metrics(tracker_route):
    res = run_mission(_cfg(tracker_route))
    assert "tracker_records" not in res and res["buried_within_0p5m_relative_frac"] is not None
    assert res["efficiency_from_camera_find_frac"] == res["observation_efficiency"]  # no tracker: the same start


@pytest.mark.parametrize(
    "setting, field",
    [
        ("tracker.max_vertical_m=-1", "tracker.max_vertical_m"),
        ("tracker.noise_scale=0", "tracker.noise_scale"),
        ("tracker.use=magic", "tracker.use"),
        ("tracker.rate_hz=2.5", "tracker.rate_hz"),
    ],
)
def test_bad_tracker_parameters_are_one_line_errors(auvsim_cli, tracker_route, tmp_path, setting, field):
    cmd = ["run", "--set", f"route.file={json.dumps(str(tracker_route))}"]
    cmd += ["--set", "route.initial_uncertainty_m=1.5", "--set", "run.time_limit_s=2", "--set", "tracker.use=both"]
    cmd += ["--set", setting, "--json", "--out", str(tmp_path / "run")]
    rc, err = auvsim_cli(cmd)
    assert rc == 2, err
    lines = [ln for ln in err.strip().splitlines() if ln]
    assert len(lines) == 1 and field in lines[0] and "Traceback" not in err


def test_an_oracle_mission_with_a_tracker_builds_the_clutter_it_can_feel(tracker_route):
    from auvsim.mission import Mission

    m = Mission(_cfg(tracker_route, "tracker.use=both", "scene.clutter=heavy", "run.time_limit_s=2"))
    assert not m.render and m.scene.clutter is not None
    metal = metal_points_xy(m.scene.clutter)
    assert (m.tracker_rig.tracker._metal_tree is not None) == (len(metal) > 0)


@pytest.mark.slow
def test_on_path_1_high_the_tracker_costs_the_improved_planner_no_eq3():
    # Trial 4 is where tracking a record's point on the map's bearing lost 9.8 m of the re-emerging cable
    # (eq. 3 82.6 % against 100 % camera only): the vehicle left a buried bend 1.9 m off the cable.
    base = ["planner.kind=improved", "detector.kind=oracle", "scene.clutter=typical", "route.path=1"]
    base += ["displacement.level=high", "displacement.trial=4"]
    camera = run_mission(load_config(None, [*base, "tracker.use=off"]))
    both = run_mission(load_config(None, [*base, "tracker.use=both"]))
    assert both["observation_efficiency"] >= camera["observation_efficiency"] - 1e-9
    assert both["observation_efficiency"] > 0.99
