"""Integration with the seafloor scene: oracle vs segmentation on a reference route, eval-detector CLI."""

import json

import numpy as np
import pytest

from auvsim.camera import CameraFrame, CameraRenderer, camera_pose_from_data, make_labels
from auvsim.cli import main
from auvsim.config import load_config
from auvsim.perception import make_detector
from auvsim.routes import route_from_config
from auvsim.types import NavEstimate

scene_mod = pytest.importorskip("auvsim.scene")


def test_oracle_agrees_with_segmentation_on_a_reference_route():
    cfg = load_config(None, ["route.path=1", "camera.width_px=160", "camera.height_px=120"])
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


def test_eval_detector_cli_json(capsys):
    assert main(["eval-detector", "--frames", "3", "--water", "II", "--paths", "1", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert {r["condition"] for r in rows} == {"exposed", "partly_buried", "absent"}
    exposed = next(r for r in rows if r["condition"] == "exposed")
    assert exposed["recall"] > 0.5 and exposed["ms_per_frame"] > 0


def test_eval_detector_rejects_unknown_water(capsys):
    assert main(["eval-detector", "--water", "muddy"]) == 2
    assert "muddy" in capsys.readouterr().err
