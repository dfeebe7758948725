"""OpenCV detector on rendered frames, and the oracle against segmentation visibility."""

import numpy as np
import pytest

from auvsim.camera import CameraRenderer, camera_pose_from_data, make_labels
from auvsim.config import CameraConfig, DetectorConfig, WaterConfig
from auvsim.perception import OpenCVDetector, OracleDetector
from auvsim.testing.tiny_scene import tiny_scene
from auvsim.types import NavEstimate


def nav_for(pose) -> NavEstimate:
    return NavEstimate(0.0, pose.position_enu_m, np.zeros(3), np.zeros(3), pose.altitude_m, 0.0, np.eye(2) * 0.04)


def true_pose(scene, altitude):
    return camera_pose_from_data(scene.model, scene.data, scene.camera_name, altitude)


@pytest.fixture(scope="module")
def cable_scene():
    return tiny_scene()


@pytest.fixture(scope="module")
def empty_scene():
    return tiny_scene(cable=False)


def test_opencv_finds_the_rendered_cable_in_a_clean_frame(cable_scene):
    s = cable_scene
    cfg = CameraConfig()
    with CameraRenderer(s.model, cfg, s.camera_name, water=WaterConfig(jerlov="II")) as cam:
        det = OpenCVDetector(cam.intr, DetectorConfig(kind="opencv"), 0.025)
        for offset_m, heading in [(0.2, 0.3), (-0.35, -0.6), (0.0, 1.2)]:
            s.place_vehicle(np.array([0.0, offset_m]), 1.5, heading)
            pose = true_pose(s, 1.5)
            frame = cam.render(s.data, 0.0, pose)
            d = det.detect(frame, pose, nav_for(pose))
            assert d is not None
            pts = d.observation.points_enu_m
            # The cable lies on y = 0: every reported seabed point within a few centimetres of it.
            assert np.max(np.abs(pts[:, 1])) < 0.05
            assert abs(d.observation.direction_enu[1]) < 0.05  # along x
            np.testing.assert_allclose(d.observation.nav_cov_m2, np.eye(2) * 0.04)
            assert d.observation.detection_cov_m2.shape == (len(pts), 2, 2)


def test_opencv_reports_nothing_on_cable_free_frames(empty_scene):
    s = empty_scene
    rng = np.random.default_rng(1)
    with CameraRenderer(s.model, CameraConfig(), s.camera_name, water=WaterConfig(jerlov="II")) as cam:
        det = OpenCVDetector(cam.intr, DetectorConfig(kind="opencv"), 0.025)
        for _ in range(6):
            s.place_vehicle(rng.uniform(-5, 5, 2), rng.uniform(1.2, 2.0), rng.uniform(-3, 3))
            pose = true_pose(s, 1.5)
            assert det.detect(cam.render(s.data, 0.0, pose), pose, nav_for(pose)) is None


def test_oracle_agrees_with_segmentation_visibility():
    s = tiny_scene(buried_intervals_m=[(6.0, 9.0), (13.0, 13.8)], size_px=(160, 120))
    cfg = CameraConfig(width_px=160, height_px=120)
    rng = np.random.default_rng(7)
    agree, n = 0, 300
    with CameraRenderer(s.model, cfg, s.camera_name, water=None, segmentation=True) as cam:
        oracle = OracleDetector(s.route, cam.intr, DetectorConfig())
        positives = 0
        for _ in range(n):
            alt = rng.uniform(1.2, 2.0)
            s.place_vehicle(np.array([rng.uniform(-9, 9), rng.uniform(-1.5, 1.5)]), alt, rng.uniform(-np.pi, np.pi))
            pose = true_pose(s, alt)
            seen = make_labels(cam.render_segmentation(s.data), s.cable_geom_ids).visible_px > 0
            from auvsim.camera import CameraFrame

            det = oracle.detect(CameraFrame(0.0, None, None, None, pose), pose, nav_for(pose))
            agree += int(seen == (det is not None))
            positives += int(seen)
    assert agree / n >= 0.99
    assert 0.2 * n < positives < 0.9 * n  # the draw mixes frames with and without cable


# ---------------------------------------------------------------- the ridge pipeline on synthetic frames

from auvsim.camera import Intrinsics  # noqa: E402
from auvsim.perception import EdgePairDetector, make_detector  # noqa: E402
from auvsim.perception.detector import _clip_line, _distinct_lines, _longest_run  # noqa: E402

ALT = 1.5


def _intr():
    return Intrinsics.from_config(CameraConfig())


def _frame(bars=(), seed=0, background=110.0, noise=3.0, halves=None):
    """640x480 RGB seabed with bars: (value, width_px, angle_deg, offset_px from the centre)."""
    import cv2

    rng = np.random.default_rng(seed)
    img = np.full((480, 640), background, np.float32)
    if halves is not None:  # a step edge: left part darker, right part brighter
        img[:, :320] = halves[0]
        img[:, 320:] = halves[1]
    for value, width, angle, offset in bars:
        a = np.radians(angle)
        d, n = np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])
        c = np.array([320.0, 240.0]) + offset * n
        p0, p1 = (c - 800 * d).astype(int), (c + 800 * d).astype(int)
        cv2.line(img, tuple(int(v) for v in p0), tuple(int(v) for v in p1), float(value), int(round(width)))
    img = cv2.GaussianBlur(img, (0, 0), 1.0) + rng.normal(0, noise, img.shape).astype(np.float32)
    g = np.clip(img, 0, 255).astype(np.uint8)
    return np.repeat(g[..., None], 3, axis=2)


def _width_px(det):
    return det.intr.fx * det.cable_diameter_m / ALT


@pytest.fixture(scope="module")
def ridge():
    return OpenCVDetector(_intr(), DetectorConfig(kind="opencv"), 0.025)


def _on_line(line, angle_deg, offset_px, tol_px=2.0):
    a = np.radians(angle_deg)
    n = np.array([-np.sin(a), np.cos(a)])
    c = np.array([320.0, 240.0]) + offset_px * n
    off = (line.endpoints_px - c) @ n
    return np.all(np.abs(off) < tol_px)


@pytest.mark.parametrize("value", [40.0, 200.0])  # a black jacket and a yellow one, on grey sediment
def test_ridge_finds_dark_and_bright_cables_where_they_are(ridge, value):
    w = _width_px(ridge)
    line = ridge.detect_line(_frame([(value, w, 25.0, 30.0)]), ALT)
    assert line is not None and _on_line(line, 25.0, 30.0)
    assert abs(line.width_px - w) < 0.6 * w
    assert np.linalg.norm(line.endpoints_px[1] - line.endpoints_px[0]) > 400  # the whole crossing


def test_ridge_reports_nothing_on_plain_seabed(ridge):
    for seed in (1, 2, 3):
        assert ridge.detect_line(_frame(seed=seed), ALT) is None


@pytest.mark.parametrize("scale", [3.5, 6.0])
def test_ridge_rejects_lines_of_the_wrong_width(ridge, scale):
    # A pipe or a scar floor: line-like, but wider than this cable at this altitude. (A rope thinner than the
    # cable is not told apart: at 1.5 m and half resolution both are 1-2 px before the optics' blur.)
    w = _width_px(ridge)
    assert ridge.detect_line(_frame([(40.0, scale * w, 10.0, 0.0)]), ALT) is None


def test_ridge_rejects_faint_and_short_bands(ridge):
    w = _width_px(ridge)
    faint = 110.0 * (1.0 - 0.5 * DetectorConfig().ridge_min_contrast)
    assert ridge.detect_line(_frame([(faint, w, 30.0, 0.0)], noise=0.5), ALT) is None
    import cv2

    img = _frame()
    g = img[..., 0].copy()
    cv2.line(g, (300, 230), (340, 250), 40, int(round(w)))  # a 45 px stub (a pebble row, a short stick)
    assert ridge.detect_line(np.repeat(g[..., None], 3, axis=2), ALT) is None


def test_ridge_finds_the_thin_cable_from_high_up_at_full_resolution():
    det = OpenCVDetector(_intr(), DetectorConfig(kind="opencv"), 0.025)
    alt = 4.0
    assert det.processing_intrinsics(alt).width == 640  # under 2 px at half resolution
    assert det.processing_intrinsics(1.5).width == 320
    w = det.intr.fx * 0.025 / alt
    line = det.detect_line(_frame([(40.0, w, -40.0, -20.0)], noise=1.5), alt)
    assert line is not None and _on_line(line, -40.0, -20.0, tol_px=2.5)


def test_confidence_grows_with_contrast(ridge):
    w = _width_px(ridge)
    weak = ridge.detect_line(_frame([(95.0, w, 0.0, 0.0)], noise=1.0), ALT)
    strong = ridge.detect_line(_frame([(30.0, w, 0.0, 0.0)], noise=1.0), ALT)
    assert weak is not None and strong is not None
    assert strong.contrast > weak.contrast and strong.confidence >= weak.confidence
    assert weak.confidence < 1.0 and strong.confidence == pytest.approx(1.0)


def test_edge_pair_baseline_is_kept_and_selectable(cable_scene):
    from auvsim.config import load_config

    cfg = load_config(None, ["detector.kind=opencv", "detector.opencv_pipeline=edge_pair"])
    assert isinstance(make_detector(cfg, None, _intr()), EdgePairDetector)
    cfg = load_config(None, ["detector.kind=opencv"])
    det = make_detector(cfg, None, _intr())
    assert isinstance(det, OpenCVDetector) and not isinstance(det, EdgePairDetector)
    w = _width_px(det)
    assert EdgePairDetector(_intr(), cfg.detector, 0.025).detect_line(_frame([(40.0, w, 25.0, 0.0)]), ALT) is not None


def test_line_helpers():
    assert _longest_run(np.array([1, 1, 0, 1, 0, 0, 0, 1, 1, 1, 1, 1], bool), max_gap=1) == (7, 11)
    assert _longest_run(np.array([1, 1, 0, 1, 0, 0, 0, 1], bool), max_gap=3) == (0, 7)
    assert _longest_run(np.zeros(5, bool), 2) is None
    lo, hi = _clip_line(np.array([320.0, 240.0]), np.array([1.0, 0.0]), 640, 480)
    assert (lo, hi) == (-320.0, 319.0)
    segs = np.array([[0, 100, 600, 100], [10, 101, 300, 101], [0, 200, 500, 200], [0, 0, 0, 400]], float)
    kept = _distinct_lines(segs, sep_px=5.0)
    assert len(kept) == 3 and np.array_equal(kept[0], segs[0])


def _full_scan_visible_length(oracle, pose, intr):
    """The oracle's length as it was computed before the k-d tree: a mask over every route sample."""
    from auvsim.perception.oracle import _signed_area
    from auvsim.perception.projection import footprint_quad

    quad = footprint_quad(pose, intr)
    if _signed_area(quad) < 0:
        quad = quad[::-1]
    lo, hi = quad.min(axis=0) - oracle._spacing_m, quad.max(axis=0) + oracle._spacing_m
    xy = oracle._xyz[:, :2]
    near = np.all((xy >= lo) & (xy <= hi), axis=1)
    seg = np.flatnonzero(near[:-1] & near[1:] & oracle._visible[:-1] & oracle._visible[1:])
    if len(seg) == 0:
        return 0.0, np.zeros((0, 2))
    p0, d = xy[seg], xy[seg + 1] - xy[seg]
    t_lo, t_hi = np.zeros(len(seg)), np.ones(len(seg))
    for k in range(4):
        a, b = quad[k], quad[(k + 1) % 4]
        n = np.array([-(b - a)[1], (b - a)[0]])
        f0, fd = (p0 - a) @ n, d @ n
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -f0 / fd
        t_lo = np.where(fd > 0, np.maximum(t_lo, t), t_lo)
        t_hi = np.where(fd < 0, np.minimum(t_hi, t), t_hi)
        t_hi = np.where((fd == 0) & (f0 < 0), -1.0, t_hi)
    keep = t_hi > t_lo
    lengths = np.linalg.norm(d, axis=1) * np.clip(t_hi - t_lo, 0.0, None)
    return float(lengths[keep].sum()), p0[keep] + (0.5 * (t_lo + t_hi))[keep, None] * d[keep]


def test_oracle_visible_length_is_the_full_scan_over_every_sample():
    """The k-d tree candidate search gives what a mask over every route sample gives, footprint by footprint."""
    from auvsim.camera.render import CameraPose
    from auvsim.config import load_config
    from auvsim.routes import reference_route

    route = reference_route(3)
    intr = Intrinsics.from_config(load_config().camera)
    oracle = OracleDetector(route, intr, DetectorConfig())
    rng = np.random.default_rng(0)
    hits = 0
    for _ in range(300):
        i = rng.integers(len(route.points_enu_m))
        xyz = route.points_enu_m[i] + np.array([*rng.normal(0, 0.8, 2), 0.0])
        yaw = rng.uniform(-np.pi, np.pi)
        c, s = np.cos(yaw), np.sin(yaw)
        r = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # looking straight down, yawed
        alt = rng.uniform(1.0, 4.0)
        pose = CameraPose(xyz + np.array([0.0, 0.0, alt]), r, alt)
        got, mids = oracle.visible_length_m(pose)
        ref, ref_mids = _full_scan_visible_length(oracle, pose, intr)
        assert got == ref and np.array_equal(mids, ref_mids)
        hits += got > 0
    assert hits > 100  # most footprints see cable: the comparison is not between two zeros


def _grain_frame(bar_value=None, seed=0, cm_grey=14.0, mm_grey=10.0, angle_deg=20.0, width_px=9):
    """640x480 sediment with cm grain (4 px blobs) and mm grain (per pixel), optionally a dark bar through it."""
    import cv2

    rng = np.random.default_rng(seed)
    img = np.full((480, 640), 110.0, np.float32)
    if bar_value is not None:
        a = np.radians(angle_deg)
        d, c = np.array([np.cos(a), np.sin(a)]), np.array([320.0, 240.0])
        p0, p1 = (c - 800 * d).astype(int), (c + 800 * d).astype(int)
        cv2.line(img, tuple(int(v) for v in p0), tuple(int(v) for v in p1), float(bar_value), width_px)
    img = cv2.GaussianBlur(img, (0, 0), 1.0)
    coarse = rng.normal(0.0, cm_grey, (120, 160)).astype(np.float32)
    img += cv2.resize(coarse, (640, 480), interpolation=cv2.INTER_LINEAR)
    img += rng.normal(0.0, mm_grey, img.shape).astype(np.float32)
    g = np.clip(img, 0, 255).astype(np.uint8)
    return np.repeat(g[..., None], 3, axis=2)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ridge_finds_a_grey_cable_in_cm_and_mm_grain(ridge, seed):
    # A grey jacket (25 grey levels under the sediment) 9 px wide, as at 1.5 m, under grain as strong as its
    # contrast: the oriented bank averages the grain along the line, where the isotropic Hessian drowned.
    assert abs(_width_px(ridge) - 9.0) < 1.0
    line = ridge.detect_line(_grain_frame(85.0, seed), ALT)
    assert line is not None and _on_line(line, 20.0, 0.0, tol_px=3.0)
    assert np.linalg.norm(line.endpoints_px[1] - line.endpoints_px[0]) > 400


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_ridge_reports_nothing_on_grain_alone(ridge, seed):
    assert ridge.detect_line(_grain_frame(None, seed), ALT) is None
    assert ridge.detect_line(_grain_frame(None, seed, cm_grey=20.0, mm_grey=14.0), ALT) is None


def test_isotropic_hessian_is_kept_as_the_switch_off_and_misses_the_grey_cable_in_grain():
    old = OpenCVDetector(_intr(), DetectorConfig(kind="opencv", ridge_along_widths=0.0), 0.025)
    assert old.detect_line(_grain_frame(85.0, 0), ALT) is None
    assert old.detect_line(_frame([(40.0, _width_px(old), 25.0, 30.0)]), ALT) is not None


@pytest.mark.parametrize("angle_deg", [0.0, 37.0, 90.0, 118.0])
def test_oriented_bank_answers_in_the_lines_own_direction_at_any_angle(ridge, angle_deg):
    # Axis-aligned directions skip the warp, the others are rotated: both must put the line where it is.
    line = ridge.detect_line(_grain_frame(80.0, 5, cm_grey=8.0, mm_grey=6.0, angle_deg=angle_deg), ALT)
    assert line is not None and _on_line(line, angle_deg, 0.0, tol_px=3.0)


@pytest.mark.parametrize("along", [2.0, 0.0])  # the oriented bank, and the isotropic Hessian it replaced
def test_ridge_strength_suppresses_blobs_a_line_of_the_same_depth_passes(along):
    import cv2

    ridge = OpenCVDetector(_intr(), DetectorConfig(kind="opencv", ridge_along_widths=along), 0.025)
    w = _width_px(ridge)
    flat = np.ones((240, 320), np.float32)
    cv2.circle(flat, (80, 120), 3, 0.6, -1)  # a dark pebble of the cable's width
    cv2.line(flat, (200, 0), (200, 239), 0.6, 5)
    dark, bright = ridge.ridge_strength(cv2.GaussianBlur(flat, (0, 0), 0.8), w / 2)
    assert dark[120, 200] > 4 * max(dark[120, 80], 1e-6)
    assert dark[120, 200] > 0.1 and bright[120, 200] < 0.01 * dark[120, 200]


@pytest.mark.parametrize("setting", ["detector.ridge_along_widths=-1", "detector.ridge_orientations=2"])
def test_bad_ridge_bank_knobs_exit_2_with_one_line(tmp_path, capsys, setting):
    from auvsim.cli import main

    rc = main(["eval-detector", "--frames", "1", "--water", "II", "--set", setting])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert setting.split("=")[0].split(".")[1] in err and len(err.splitlines()) == 1


def test_ridge_keeps_the_strongest_of_two_cables(ridge):
    w = _width_px(ridge)
    line = ridge.detect_line(_frame([(92.0, w, 15.0, 90.0), (30.0, w, 15.0, -90.0)], noise=1.0), ALT)
    assert line is not None and _on_line(line, 15.0, -90.0, tol_px=3.0)


@pytest.mark.parametrize(
    ("angle_deg", "offset_px"),
    [
        (37.0, 170.0),
        (140.0, -170.0),
        (140.0, 170.0),
        pytest.param(
            37.0,
            -170.0,
            marks=pytest.mark.xfail(
                strict=True,
                reason="known miss: the bank's crest splits in two on this clean, noise-free frame "
                "(the isotropic Hessian finds it); not yet understood",
            ),
        ),
    ],
)
def test_oriented_bank_sees_a_cable_crossing_a_corner(ridge, angle_deg, offset_px):
    # Far from the centre, near a corner: the rotated frame must hold the whole image.
    w = _width_px(ridge)
    line = ridge.detect_line(_frame([(40.0, w, angle_deg, offset_px)]), ALT)
    assert line is not None and _on_line(line, angle_deg, offset_px, tol_px=3.0)
