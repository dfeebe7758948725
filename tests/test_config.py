"""Configuration: TOML, --set overrides, validation messages."""

import pytest

from auvsim.config import Config, config_hash, load_config, to_toml
from auvsim.errors import ConfigError


def test_defaults_are_valid_and_paper_values():
    cfg = load_config()
    assert cfg.vehicle.speed_mps == 0.25 and cfg.vehicle.altitude_m == 1.5
    assert (cfg.camera.fovy_deg, cfg.camera.fovx_deg, cfg.camera.rate_hz) == (46.0, 60.0, 1.0)
    assert cfg.planner.max_search_angle_deg == 70.0


def test_toml_then_set_override(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text("[planner]\nmax_search_angle_deg = 50\n[route]\npath = 2\n")
    cfg = load_config(p, ["planner.max_search_angle_deg=60", "detector.kind=opencv"])
    assert cfg.planner.max_search_angle_deg == 60.0
    assert cfg.route.path == 2 and cfg.detector.kind == "opencv"


@pytest.mark.parametrize(
    ("override", "fragment"),
    [
        ("planner.max_search_angel_deg=60", "did you mean 'max_search_angle_deg'"),
        ("planer.kind=paper", "did you mean 'planner'"),
        ("planner.max_search_angle_deg=95", "planner.max_search_angle_deg = 95.0: accepted range is [1, 89]"),
        ("detector.kind=yolo", "detector.kind = 'yolo': expected one of oracle, opencv"),
        ("route.path=two", "route.path = 'two': expected an integer"),
        ("camera.width_px=640.5", "camera.width_px = 640.5: expected an integer"),
        ("water.marine_snow=3", "water.marine_snow = 3: expected true or false"),
        ("vehicle.current_enu_mps=[1, 2]", "vehicle.current_enu_mps"),
        ("route.burial_intervals_m=[[5, 3]]", "route.burial_intervals_m[0]"),
        ("nonsense", "expected section.key=value"),
        ("planner.min_search_angle_deg=80", "must not exceed"),
    ],
)
def test_bad_values_give_one_clear_line(override, fragment):
    with pytest.raises(ConfigError) as exc:
        load_config(None, [override])
    msg = str(exc.value)
    assert fragment in msg and "\n" not in msg


def test_bad_toml_and_missing_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[planner\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(bad)
    with pytest.raises(ConfigError, match="file not found"):
        load_config(tmp_path / "missing.toml")


def test_round_trip_through_toml(tmp_path):
    cfg = load_config(None, ["route.path=4", "vehicle.current_enu_mps=[0.1, 0.0, 0.0]"])
    p = tmp_path / "used.toml"
    p.write_text(to_toml(cfg))
    again = load_config(p)
    assert again == cfg and config_hash(again) == config_hash(cfg)
    assert config_hash(Config()) != config_hash(cfg)
