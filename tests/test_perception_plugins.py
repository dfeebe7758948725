"""Plug-in detectors: loading by module:Class and by entry point, the interface adapter, errors, missions using one."""

import json
import sys

import numpy as np
import pytest

from auvsim.camera.intrinsics import Intrinsics
from auvsim.camera.render import CameraFrame, CameraPose
from auvsim.config import DetectorConfig, load_config
from auvsim.errors import ConfigError
from auvsim.perception import make_detector, pixel_to_seafloor
from auvsim.perception.plugins import PluginDetector, line_detection, line_from_mask, load_plugin_class
from auvsim.types import NavEstimate

INTR = Intrinsics(80.0, 80.0, 39.5, 29.5, 80, 60)
# Nadir camera 2 m above a seabed at z = 0: image right = east, image up = north (camera z backward = up).
POSE = CameraPose(np.array([10.0, 20.0, 2.0]), np.eye(3), 2.0)

PLUGIN_SRC = '''
import numpy as np
from auvsim.perception.plugins import line_detection

CALLS = []

class CentreColumn:
    """Reports the cable along the image's centre column, every frame (a test double with the real interface)."""

    def __init__(self, cfg):
        self.cfg = cfg

    def detect(self, image_rgb, est_pose, intrinsics):
        CALLS.append((image_rgb.shape, est_pose.altitude_m))
        u = intrinsics.cx
        ends = np.array([[u, 0.0], [u, intrinsics.height - 1.0]])
        return line_detection(ends, est_pose, intrinsics, self.cfg, 0.9, {"note": "centre"})

class Silent:
    def __init__(self, cfg):
        pass

    def detect(self, image_rgb, est_pose, intrinsics):
        return None

class NoDetect:
    def __init__(self, cfg):
        pass
'''


@pytest.fixture
def plugin_module(tmp_path, monkeypatch):
    (tmp_path / "myplug.py").write_text(PLUGIN_SRC)
    monkeypatch.syspath_prepend(str(tmp_path))
    sys.modules.pop("myplug", None)
    yield tmp_path
    sys.modules.pop("myplug", None)


def _nav(t_s=3.0, sigma_m=0.7):
    return NavEstimate(t_s, np.array([10.0, 20.0, -13.0]), np.zeros(3), np.zeros(3), 2.0, 15.0, np.eye(2) * sigma_m**2)


def test_line_from_mask_fits_a_diagonal_band():
    mask = np.zeros((60, 80), bool)
    for v in range(5, 55):
        u = int(round(10 + 0.8 * v))
        mask[v, u - 1 : u + 2] = True
    ends, width = line_from_mask(mask)
    d = ends[1] - ends[0]
    assert abs(d[0] / d[1] - 0.8) < 0.02  # slope of the band
    assert sorted(np.round(ends[:, 1])) == [5.0, 54.0]
    assert 2.0 < width < 4.5
    assert line_from_mask(np.zeros((60, 80), bool)) is None
    few = np.zeros((60, 80), bool)
    few[3, 3:10] = True
    assert line_from_mask(few, min_pixels=20) is None


def test_line_detection_projects_through_the_given_pose():
    ends = np.array([[59.5, 0.0], [59.5, 59.0]])  # 20 px right of the centre column
    det = line_detection(ends, POSE, INTR, DetectorConfig(observation_spacing_m=0.25))
    east = det.observation.points_enu_m[:, 0]
    assert np.allclose(east, 10.0 + 20.0 / 80.0 * 2.0)  # 0.5 m east of the camera at 2 m altitude
    assert abs(abs(det.observation.direction_enu[1]) - 1.0) < 1e-9  # runs north-south
    ends_w = pixel_to_seafloor(ends, POSE, INTR)[:, :2]
    assert np.allclose(det.observation.points_enu_m[[0, -1]], ends_w)
    assert len(east) == int(np.ceil(np.linalg.norm(ends_w[1] - ends_w[0]) / 0.25)) + 1
    assert det.confidence == 1.0 and det.observation.confidence == 1.0  # the default: a certain line
    moved = CameraPose(POSE.position_enu_m + [1.0, 0.0, 0.0], np.eye(3), 2.0)
    det2 = line_detection(ends, moved, INTR, DetectorConfig())
    assert np.allclose(det2.observation.points_enu_m[:, 0], east[0] + 1.0)


def test_adapter_fills_time_and_navigation_covariance_and_applies_min_confidence(plugin_module):
    cls = load_plugin_class("myplug:CentreColumn")
    cfg = DetectorConfig(kind="myplug:CentreColumn")
    det_wrap = PluginDetector(cls(cfg), INTR, cfg, cfg.kind)
    frame = CameraFrame(3.0, np.zeros((60, 80, 3), np.uint8), None, None, POSE)
    det = det_wrap.detect(frame, POSE, _nav(3.0, 0.7))
    assert det.observation.t_s == 3.0
    assert np.allclose(det.observation.nav_cov_m2, np.eye(2) * 0.49)
    assert det.info["kind"] == "myplug:CentreColumn" and det.info["note"] == "centre"
    strict = DetectorConfig(kind="myplug:CentreColumn", min_confidence=0.95)
    assert PluginDetector(cls(strict), INTR, strict, strict.kind).detect(frame, POSE, _nav()) is None
    with pytest.raises(ValueError, match="needs a rendered frame"):
        det_wrap.detect(CameraFrame(3.0, None, None, None, POSE), POSE, _nav())


@pytest.mark.parametrize(
    ("kind", "fragment"),
    [
        ("nosuchmodule_xyz:Det", "cannot import module 'nosuchmodule_xyz'"),
        ("myplug:Missing", "module 'myplug' has no attribute 'Missing'"),
        ("myplug:NoDetect", "is not a class with a detect(image_rgb, est_pose, intrinsics) method"),
        ("notregistered", "not a detector"),
    ],
)
def test_bad_plugins_are_one_line_config_errors(plugin_module, kind, fragment):
    with pytest.raises(ConfigError) as exc:
        load_plugin_class(kind)
    assert fragment in str(exc.value) and f"detector.kind = {kind!r}" in str(exc.value)
    assert "\n" not in str(exc.value)


def test_entry_point_group_finds_an_installed_plugin(plugin_module, monkeypatch):
    # A distribution's metadata on sys.path, as `pip install` writes it, registering the class under a name.
    dist = plugin_module / "myplug-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: myplug\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[auvsim.detectors]\ncentre = myplug:CentreColumn\n")
    cls = load_plugin_class("centre")
    assert cls.__name__ == "CentreColumn"
    cfg = load_config(None, ["detector.kind=centre"])  # the config accepts the registered name
    assert cfg.detector.kind == "centre"
    with pytest.raises(ConfigError, match="expected oracle, opencv, centre"):
        load_config(None, ["detector.kind=centr"])


def test_make_detector_builds_the_plugin(plugin_module):
    cfg = load_config(None, ["detector.kind=myplug:Silent"])
    det = make_detector(cfg, None, INTR)
    assert isinstance(det, PluginDetector) and det.plugin.__class__.__name__ == "Silent"


@pytest.mark.parametrize("cmd", ["run", "eval-detector"])
def test_bad_plugin_path_on_the_command_line_is_exit_2_one_line(auvsim_cli, tmp_path, cmd):
    args = [cmd]
    if cmd == "run":
        args += ["--set", "detector.kind=nosuchmodule_xyz:Det", "--out", str(tmp_path / "run")]
    else:
        args += ["--detector", "nosuchmodule_xyz:Det", "--frames", "1", "--water", "II", "--altitude", "1.5"]
    rc, err = auvsim_cli(args)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) == 1, err
    assert "cannot import module 'nosuchmodule_xyz'" in lines[0]


def test_eval_detector_flag_rejects_a_malformed_plugin(capsys):
    from auvsim.cli import main

    assert main(["eval-detector", "--detector", "a b:c"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--detector = 'a b:c'" in err and len(err.splitlines()) == 1


def test_mission_runs_with_a_plugin_detector(plugin_module, tmp_path):
    from auvsim.mission import run_mission

    x = np.linspace(0.0, 30.0, 61)
    route = tmp_path / "r.csv"
    route.write_text("x,y\n" + "\n".join(f"{a:.3f},0.0" for a in x) + "\n")
    cfg = load_config(
        None,
        [
            f"route.file={json.dumps(str(route))}",
            "route.depth_m=15",
            "route.initial_uncertainty_m=1.5",
            "detector.kind=myplug:CentreColumn",
            "camera.width_px=64",
            "camera.height_px=48",
            "run.time_limit_s=20",
        ],
    )
    out = tmp_path / "run"
    res = run_mission(cfg, out)
    import myplug

    assert res["detector"] == "myplug:CentreColumn"
    assert len(myplug.CALLS) >= 15 and myplug.CALLS[0][0] == (48, 64, 3)  # one call per rendered 1 Hz frame
    obs = (out / "observations.csv").read_text().splitlines()
    assert len(obs) > 15  # every detection reached the mapper as observations
