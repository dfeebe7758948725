"""The detector evaluation can fail: stub detectors score badly, the pose handed over is estimated, flags validate."""

import dataclasses
import json
import math

import numpy as np
import pytest

from auvsim.camera import CameraFrame, CameraRenderer, camera_pose_from_data, make_labels
from auvsim.cli import main
from auvsim.config import load_config
from auvsim.perception import OracleDetector, make_detector, pixel_to_seafloor
from auvsim.perception import evaluate as ev
from auvsim.routes import route_from_config
from auvsim.types import CableObservation, Detection, NavEstimate

scene_mod = pytest.importorskip("auvsim.scene")

SMALL = ["route.path=1", "camera.width_px=160", "camera.height_px=120"]
SET = [x for s in SMALL for x in ("--set", s)]


def small_cfg():
    return load_config(None, SMALL)


def spec(**kw):
    base = dict(waters=("II",), altitudes_m=(1.5,), clutters=("none",), frames=10, kind="oracle", seed=0)
    base.update(kw)
    return ev.EvalSpec(**base)


def row_of(result):
    (row,) = result["rows"]
    return row


class Never:
    def detect(self, frame, est_pose, nav):
        return None


class Always:
    """A line across the image centre, every frame (a detector that always answers)."""

    def __init__(self, intr):
        self.intr = intr

    def detect(self, frame, est_pose, nav):
        w, h = self.intr.width, self.intr.height
        uv = np.column_stack([np.linspace(0, w - 1, 8), np.full(8, h / 2)])
        pts = pixel_to_seafloor(uv, est_pose, self.intr)[:, :2]
        cov = np.repeat(np.eye(2)[None] * 1e-4, len(pts), axis=0)
        return Detection(CableObservation(0.0, pts, cov, np.eye(2), 1.0, None))


class Shifted:
    """The oracle's detection moved sideways by `offset_m` (a line beside the cable)."""

    def __init__(self, oracle, offset_m):
        self.oracle, self.offset_m = oracle, offset_m

    def detect(self, frame, est_pose, nav):
        det = self.oracle.detect(frame, est_pose, nav)
        if det is None:
            return None
        obs = det.observation
        p = obs.points_enu_m
        d = p[-1] - p[0]
        d = d / max(np.linalg.norm(d), 1e-9)
        shifted = p + self.offset_m * np.array([-d[1], d[0]])
        return dataclasses.replace(det, observation=dataclasses.replace(obs, points_enu_m=shifted))


class TrueProjection:
    """Cheats: places its (perfect) pixels on the seabed through the TRUE pose instead of the estimated one."""

    def __init__(self, oracle):
        self.oracle = oracle

    def detect(self, frame, est_pose, nav):
        return self.oracle.detect(frame, frame.true_pose, nav)


def oracle_factory(cfg, route, intr, scene):
    return OracleDetector(route, intr, cfg.detector, scene.cable_exposure)


@pytest.fixture(scope="module")
def oracle_result():
    return ev.evaluate_detector(small_cfg(), spec(frames=20), factory=oracle_factory)


def test_oracle_scores_perfectly_through_the_estimated_pose(oracle_result):
    r = row_of(oracle_result)
    counts = ev.condition_counts(20)
    # Cable-free frames are the `absent` ones and show no cable; the others mostly do.
    assert r["cable_free"] == counts["absent"] == 8
    assert 8 <= r["with_cable"] <= counts["exposed"] + counts["partly_buried"]
    assert r["precision"] == 1.0 and r["recall"] >= 0.9 and r["fpr"] == 0.0
    assert r["lateral_err_median_m"] < 0.03


def test_a_detector_that_never_answers_has_zero_recall():
    r = row_of(ev.evaluate_detector(small_cfg(), spec(), factory=lambda c, rt, i, s: Never()))
    assert r["recall"] == 0.0 and r["tp"] == 0 and r["fp"] == 0 and r["fn"] == r["with_cable"]
    assert math.isnan(r["precision"]) and r["fpr"] == 0.0


def test_a_detector_that_always_answers_has_low_precision_and_full_fpr():
    r = row_of(ev.evaluate_detector(small_cfg(), spec(), factory=lambda c, rt, i, s: Always(i)))
    assert r["fpr"] == 1.0
    assert r["precision"] < 0.5 and r["recall"] < 0.5


def test_a_line_one_metre_beside_the_cable_is_no_true_positive():
    def factory(cfg, route, intr, scene):
        return Shifted(oracle_factory(cfg, route, intr, scene), 1.0)

    r = row_of(ev.evaluate_detector(small_cfg(), spec(), factory=factory))
    assert r["tp"] == 0 and r["recall"] == 0.0 and r["fp"] >= r["with_cable"] - 1


def test_a_line_just_inside_the_tolerance_still_counts():
    def factory(cfg, route, intr, scene):
        return Shifted(oracle_factory(cfg, route, intr, scene), 0.5 * ev.MATCH_LATERAL_M)

    r = row_of(ev.evaluate_detector(small_cfg(), spec(), factory=factory))
    assert r["recall"] >= 0.8


def test_projecting_through_the_true_pose_is_punished():
    # The evaluation hands over an estimated pose; a detector ignoring it puts the cable off by the nav error.
    def factory(cfg, route, intr, scene):
        return TrueProjection(oracle_factory(cfg, route, intr, scene))

    r = row_of(ev.evaluate_detector(small_cfg(), spec(nav_distance_m=1000.0), factory=factory))
    assert r["recall"] < 0.3
    # With no navigation error the same cheat is harmless: the penalty comes from the estimate, not the code.
    cfg = small_cfg()
    cfg = dataclasses.replace(cfg, vehicle=dataclasses.replace(cfg.vehicle, start_sigma_m=0.0, nav_drift_frac=0.0))
    r0 = row_of(ev.evaluate_detector(cfg, spec(nav_distance_m=0.0), factory=factory))
    assert r0["recall"] >= 0.9


def test_the_detector_gets_an_estimated_pose_that_differs_from_truth():
    seen = []

    class Recorder(Never):
        def detect(self, frame, est_pose, nav):
            seen.append((frame.true_pose, est_pose, nav))
            return None

    ev.evaluate_detector(small_cfg(), spec(frames=12), factory=lambda c, rt, i, s: Recorder())
    assert len(seen) == 12
    dxy = np.array([np.linalg.norm(t.position_enu_m[:2] - e.position_enu_m[:2]) for t, e, _ in seen])
    dalt = np.array([abs(t.altitude_m - e.altitude_m) for t, e, _ in seen])
    drot = np.array([np.linalg.norm(t.R_world_cam - e.R_world_cam) for t, e, _ in seen])
    assert np.all(dxy > 1e-3) and np.median(dxy) > 0.3
    assert np.all(dalt > 0) and np.all(drot > 0)
    # The covariance handed over is the one the error was drawn from.
    sig = np.array([math.sqrt(n.position_cov_m2[0, 0]) for _, _, n in seen])
    assert np.all(sig >= 0.5 - 1e-9) and np.median(dxy / sig) < 3.0


def test_nav_error_statistics_follow_the_navigation_model():
    cfg = small_cfg()
    model = ev.NavErrorModel.from_config(cfg, distance_max_m=0.0)
    rng = np.random.default_rng(0)
    errs = np.array([model.draw(rng, np.zeros(3), np.zeros(3), 1.5).position_enu_m[:2] for _ in range(2000)])
    np.testing.assert_allclose(errs.std(axis=0), cfg.vehicle.start_sigma_m, rtol=0.08)
    far = ev.NavErrorModel.from_config(cfg, distance_max_m=2000.0)
    sig = [math.sqrt(far.draw(rng, np.zeros(3), np.zeros(3), 1.5).position_cov_m2[0, 0]) for _ in range(500)]
    # sigma^2 = start^2 + (drift * d)^2 with d uniform in [0, 2000 m]: the largest near 10 m.
    assert 8.0 < max(sig) <= math.hypot(0.5, 0.005 * 2000) + 1e-9


def test_cell_counting_rules():
    c = ev.Cell()
    c.add(True, False, "black", True, True, False)  # TP
    c.add(True, False, "yellow", True, False, False)  # beside the cable: FP and FN
    c.add(False, True, "black", True, False, True)  # cable-free frame, on a distractor: FP
    c.add(False, True, "grey", False, False, False)  # TN
    c.add(False, False, "grey", True, True, False)  # sliver frame, matched: ignored
    r = c.row()
    assert (r["tp"], r["fp"], r["fn"]) == (1, 2, 1)
    assert r["precision"] == pytest.approx(1 / 3) and r["recall"] == 0.5 and r["fpr"] == 0.5
    assert r["fp_on_distractor"] == 1
    assert r["recall_by_look"] == {"black": 1.0, "yellow": 0.0}


def test_condition_counts_keep_cable_free_frames():
    assert ev.condition_counts(20) == {"exposed": 9, "partly_buried": 3, "absent": 8}
    assert ev.condition_counts(7) == {"exposed": 3, "partly_buried": 1, "absent": 3}  # largest remainder
    for n in range(2, 40):
        c = ev.condition_counts(n)
        assert sum(c.values()) == n and c["absent"] >= 1


def test_is_true_detection_thresholds():
    assert ev.is_true_detection((ev.MATCH_LATERAL_M, ev.MATCH_HEADING_DEG))
    assert not ev.is_true_detection((ev.MATCH_LATERAL_M + 1e-6, 0.0))
    assert not ev.is_true_detection((0.0, ev.MATCH_HEADING_DEG + 0.1))
    assert ev.is_true_detection((0.0, float("nan")))
    assert not ev.is_true_detection(None)


def test_parse_altitudes():
    cfg = small_cfg()
    assert ev.parse_altitudes("1.5", 0.5, cfg) == (1.5,)
    assert ev.parse_altitudes("1:4", 0.5, cfg) == (1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0)
    assert ev.parse_altitudes("1:4", 1.0, cfg) == (1.0, 2.0, 3.0, 4.0)
    assert ev.parse_altitudes("1,3,3", 1.0, cfg) == (1.0, 3.0)


def test_eval_detector_cli_json(capsys):
    args = ["eval-detector", "--frames", "4", "--water", "II,9C", "--altitude", "1.5,3", "--clutter", "none"]
    assert main([*args, "--detector", "oracle", "--json", *SET]) == 0
    out = json.loads(capsys.readouterr().out)
    assert "precision" in out["definitions"] and out["match_lateral_m"] == ev.MATCH_LATERAL_M
    cells = {(r["water"], r["altitude_m"], r["clutter"]) for r in out["rows"]}
    assert cells == {("II", 1.5, "none"), ("II", 3.0, "none"), ("9C", 1.5, "none"), ("9C", 3.0, "none")}
    assert all(r["frames"] == 4 for r in out["rows"])


def test_eval_detector_resumes_from_its_results_file(tmp_path, capsys):
    out = tmp_path / "grid.json"
    args = ["eval-detector", "--frames", "3", "--water", "II", "--altitude", "1.5", "--clutter", "none"]
    args += ["--detector", "oracle", "--out", str(out), "--json", *SET]
    assert main(args) == 0
    first = json.loads(capsys.readouterr().out)
    saved = json.loads(out.read_text())
    saved["rows"][0]["tp"] = -7  # a marker: a resumed run must reuse the cell, not recompute it
    out.write_text(json.dumps(saved))
    assert main(args) == 0
    assert json.loads(capsys.readouterr().out)["rows"][0]["tp"] == -7
    assert first["rows"][0]["tp"] >= 0


GRID_ARGS = ["eval-detector", "--frames", "2", "--water", "II", "--altitude", "1.5", "--clutter", "none"]


@pytest.mark.parametrize("content", ["garbage = [[[\n", '{"rows": 3}', '{"key": "x", "rows": [{"tp": 1}]}', ""])
def test_eval_detector_refuses_to_overwrite_a_file_that_is_no_grid_of_its_own(tmp_path, capsys, content):
    out = tmp_path / "notes.json"
    out.write_text(content)
    assert main([*GRID_ARGS, "--detector", "oracle", "--out", str(out), *SET]) == 2
    err = capsys.readouterr().err.strip()
    assert "--out" in err and str(out) in err and len(err.splitlines()) == 1 and "Traceback" not in err
    assert out.read_text() == content  # the user's file is untouched


def test_eval_detector_refuses_a_grid_file_made_with_other_settings(tmp_path, capsys):
    out = tmp_path / "grid.json"
    assert main([*GRID_ARGS, "--detector", "oracle", "--out", str(out), "--json", *SET]) == 0
    before = out.read_text()
    capsys.readouterr()
    assert main([*GRID_ARGS, "--detector", "oracle", "--seed", "5", "--out", str(out), *SET]) == 2
    err = capsys.readouterr().err.strip()
    assert "other settings" in err and len(err.splitlines()) == 1
    assert out.read_text() == before  # the finished grid survives a changed flag


@pytest.mark.parametrize(
    ("flags", "field"),
    [
        (["--plot", "recall.txt"], "--plot"),
        (["--contact-sheet", "sheet.jpg"], "--contact-sheet"),
        (["--plot", "{blocker}/recall.png"], "{blocker}"),
        (["--out", "{blocker}/grid.json"], "{blocker}"),
        (["--out", "{tmp}"], "--out"),
    ],
)
def test_eval_detector_rejects_unwritable_outputs_before_rendering(tmp_path, capsys, monkeypatch, flags, field):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")  # a file where a folder is needed: no path under it can be created, even as root
    fill = {"blocker": str(blocker), "tmp": str(tmp_path)}
    monkeypatch.setattr(ev, "_run_cell", lambda *a, **k: pytest.fail("rendered before the output was checked"))
    flags = [f.format(**fill) for f in flags]
    assert main([*GRID_ARGS, "--detector", "oracle", *flags, *SET]) == 2
    err = capsys.readouterr().err.strip()
    assert field.format(**fill) in err and len(err.splitlines()) == 1 and "Traceback" not in err


@pytest.mark.parametrize(
    ("flags", "field"),
    [
        (["--altitude", "50"], "--altitude"),
        (["--altitude", "0.01"], "--altitude"),
        (["--altitude", "1:x"], "--altitude"),
        (["--altitude", "3:1"], "--altitude"),
        (["--altitude", "1:3", "--altitude-step", "0"], "--altitude-step"),
        (["--clutter", "rubble"], "--clutter"),
        (["--water", "muddy"], "--water"),
        (["--frames", "0"], "--frames"),
        (["--nav-distance", "-1"], "--nav-distance"),
        (["--paths", "9"], "--paths"),
    ],
)
def test_eval_detector_rejects_bad_flags(capsys, flags, field):
    assert main(["eval-detector", *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert field in err and len(err.splitlines()) == 1 and "Traceback" not in err


def test_contact_sheet_writes_a_captioned_4x4_png(tmp_path, capsys):
    import cv2

    from auvsim.perception import contact_sheet as cs

    path = tmp_path / "sheet.png"
    args = ["eval-detector", "--contact-sheet", str(path), "--detector", "oracle", "--json"]
    # ripple relief off: the sheet's layout, captions and verdicts are checked here, and each of its four clutter
    # presets builds a scene (~1 s less each without the relief)
    assert main([*args, *SET, "--set", "scene.relief_halfwidth_m=0"]) == 0
    rows = json.loads(capsys.readouterr().out)
    img = cv2.imread(str(path))
    tw, th = cs.TILE_PX
    assert img.shape == (cs.GRID[0] * (th + cs.CAPTION_PX), cs.GRID[1] * tw, 3)
    assert len(rows) == 16
    assert len({r["water"] for r in rows}) == 4
    assert {r["condition"] for r in rows} == {"exposed", "partly_buried", "absent"}
    assert len({r["altitude_m"] for r in rows}) >= 3
    # Captions: the strip under every tile holds dark text on white.
    for r in range(cs.GRID[0]):
        strip = img[r * (th + cs.CAPTION_PX) + th + 2 : (r + 1) * (th + cs.CAPTION_PX) - 2]
        assert (strip < 100).mean() > 0.01
    # Every oracle verdict on a frame with cable is a true positive.
    assert all(r["detection"] == "TP" for r in rows if r["cable_px"] >= ev.MIN_VISIBLE_PX)


def test_oracle_agrees_with_segmentation_on_a_reference_route():
    cfg = load_config(None, SMALL)
    route = route_from_config(cfg.route)
    scene = scene_mod.build_scene(route, cfg, cache_dir=None)
    rng = np.random.default_rng(3)
    pts, n, agree, positives = route.points_enu_m, 200, 0, 0
    with CameraRenderer(scene.model, cfg.camera, scene.camera_name, water=None, segmentation=True) as cam:
        oracle = make_detector(cfg, route, cam.intr, scene=scene)
        for _ in range(n):
            i = int(rng.integers(0, len(pts)))
            scene.place_vehicle(pts[i, :2] + rng.uniform(-1.2, 1.2, 2), rng.uniform(1.3, 1.8), rng.uniform(-3.1, 3.1))
            xyz = scene.data.camera(scene.camera_name).xpos
            alt = float(xyz[2] - scene.terrain_height_m(np.array(xyz[0]), np.array(xyz[1])))
            pose = camera_pose_from_data(scene.model, scene.data, scene.camera_name, alt)
            seen = make_labels(cam.render_segmentation(scene.data), scene.cable_geom_ids).visible_px > 0
            nav = NavEstimate(0.0, pose.position_enu_m, np.zeros(3), np.zeros(3), alt, 0.0, np.zeros((2, 2)))
            det = oracle.detect(CameraFrame(0.0, None, None, None, pose), pose, nav)
            agree += int(seen == (det is not None))
            positives += int(seen)
    assert positives > 0.2 * n
    assert agree / n >= 0.99
