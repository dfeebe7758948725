"""Uncertainty growth: the friction catenary of a named cable, the heading term, the model switch and its CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from auvsim.cable_frame import CableFrame
from auvsim.config import MapperConfig
from auvsim.mapping import CableMapper
from auvsim.mapping.catenary import (
    CABLE_TYPES,
    catenary_envelope,
    envelope_from_config,
    growth_params,
)
from auvsim.mapping.growth_table import dominance_table, main
from auvsim.routes import PriorMap
from auvsim.types import CableObservation, NavEstimate

G = 9.80665
D = np.array([0.0, 1.0, 10.0, 25.0, 50.0, 200.0])


def test_cable_presets_come_from_their_data_sheets():
    sa = CABLE_TYPES["sa27"]
    assert sa.submerged_weight_npm == pytest.approx(0.9 * G)  # 0.9 kg/m in seawater
    assert (sa.diameter_m, sa.rated_permanent_tension_n) == (0.027, 41e3)
    assert CABLE_TYPES["light20"].rated_permanent_tension_n == 2650.0
    # The residual bottom tension is this work's assumption, the same for both presets (module docstring).
    assert {c.bottom_tension_n for c in CABLE_TYPES.values()} == {2000.0}
    light = CABLE_TYPES["light20"]
    # 650 kg/km in air, OD 20.3 mm: Archimedes in 1025 kg/m^3 seawater.
    assert light.submerged_weight_npm == pytest.approx((0.650 - 1025 * math.pi / 4 * 0.0203**2) * G)
    assert 0 < light.submerged_weight_npm < sa.submerged_weight_npm


def test_catenary_model_is_the_closed_form_at_known_points():
    cfg = MapperConfig(growth_model="catenary")
    w, mu, t = 0.9 * G, 0.6, 2000.0
    a = t / (mu * w)  # 377.7 m
    got = envelope_from_config(D, cfg)
    assert got == pytest.approx(a * (np.cosh(D / a) - 1.0), rel=1e-12)
    # The module docstring quotes 0.13 / 0.83 / 3.3 m at 10 / 25 / 50 m.
    assert got[2:5] == pytest.approx([0.132, 0.828, 3.315], abs=2e-3)
    assert got[4] == pytest.approx(50.0**2 / (2 * a), rel=3e-3)  # small-sag limit, d^4 / 24 a^3 off


def test_heading_and_sum_models_are_their_closed_forms():
    head = envelope_from_config(D, MapperConfig(growth_model="heading"))
    assert head == pytest.approx(D * math.tan(math.radians(15.0)), rel=1e-12)
    cat = envelope_from_config(D, MapperConfig(growth_model="catenary"))
    both = envelope_from_config(D, MapperConfig(growth_model="catenary+heading"))
    assert both == pytest.approx(cat + head, rel=1e-12)
    assert np.all(cat[1:] < both[1:]) and np.all(head[1:] < both[1:])


@pytest.mark.parametrize("model", ["catenary", "heading", "catenary+heading"])
def test_envelope_is_monotone_zero_at_the_observation_and_saturates_at_the_prior(model):
    d = np.linspace(-400.0, 400.0, 1601)
    e = envelope_from_config(d, MapperConfig(growth_model=model), saturation_m=77.5)
    assert e[800] == 0.0
    right = e[800:]
    assert np.all(np.diff(right) >= 0)
    assert e == pytest.approx(e[::-1])  # symmetric in the sign of d
    assert right.max() == pytest.approx(77.5) and np.all(e <= 77.5)


def test_overrides_and_physics_directions():
    base = MapperConfig(growth_model="catenary")
    e0 = float(envelope_from_config(50.0, base))
    heavier = float(envelope_from_config(50.0, MapperConfig(growth_model="catenary", submerged_weight_npm=20.0)))
    tighter = float(envelope_from_config(50.0, MapperConfig(growth_model="catenary", lay_tension_n=8000.0)))
    clay = float(envelope_from_config(50.0, MapperConfig(growth_model="catenary", friction_coeff=0.2)))
    light = float(envelope_from_config(50.0, MapperConfig(growth_model="catenary", cable_type="light20")))
    assert heavier > e0 > tighter  # friction holds tighter curves of a heavier cable; tension straightens it
    assert clay == pytest.approx(e0 / 3.0, rel=3e-3)  # a three times larger: ~d^2 / 2a
    assert light < e0
    # No residual tension (a slack lay): friction bounds nothing, the envelope is the prior at once.
    slack = envelope_from_config(D, MapperConfig(growth_model="catenary", lay_tension_n=0.0), saturation_m=9.0)
    assert slack[0] == 0.0 and np.all(slack[1:] == 9.0)
    g = growth_params(MapperConfig(lay_tension_n=0.0, submerged_weight_npm=3.0))
    assert (g.bottom_tension_n, g.submerged_weight_npm) == (0.0, 3.0)


def test_tension_bracket_of_the_docstring():
    sa = CABLE_TYPES["sa27"]
    at_rating = MapperConfig(growth_model="catenary", lay_tension_n=sa.rated_permanent_tension_n)
    assert growth_params(at_rating).catenary_parameter_m == pytest.approx(7742.0, rel=1e-3)
    assert float(envelope_from_config(50.0, at_rating)) == pytest.approx(0.161, abs=1e-3)
    light_w = float(envelope_from_config(50.0, MapperConfig(growth_model="catenary", submerged_weight_npm=0.5)))
    assert light_w == pytest.approx(50.0**2 * 0.6 * 0.5 / (2 * 2000.0), rel=1e-3)  # an override below 1 N/m counts


def test_function_defaults_are_the_config_defaults():
    d = np.array([5.0, 40.0])
    both = MapperConfig(growth_model="catenary+heading")  # the function's default model (its legacy meaning)
    assert catenary_envelope(d) == pytest.approx(envelope_from_config(d, both), rel=1e-12)


def test_legacy_positional_call_still_means_catenary_plus_heading():
    a = 2000.0 / (0.6 * 8.0)
    got = catenary_envelope(100.0, 8.0, 0.6, 2000.0, 15.0)
    assert got == pytest.approx(a * (np.cosh(100.0 / a) - 1.0) + 100.0 * math.tan(math.radians(15.0)))
    with pytest.raises(ValueError, match="model"):
        catenary_envelope(1.0, model="cone")


def test_paper_default_is_the_catenary_and_the_improved_planner_adds_the_heading_term():
    from auvsim.config import load_config

    assert MapperConfig().growth_model == "catenary"
    assert load_config(None, ["planner.kind=improved"]).mapper.growth_model == "catenary+heading"


def test_dominance_table_heading_dominates_deep_routes_and_the_prior_caps_shallow_ones():
    rows = dominance_table(MapperConfig(growth_model="catenary+heading"))
    assert {r["path"] for r in rows} == {1, 2, 3, 4, 5}
    for r in rows:
        assert r["dominant"] == "heading"
        assert r["envelope_m"] == pytest.approx(min(r["u_m"], r["catenary_m"] + r["heading_m"]))
        assert r["saturated"] == (r["path"] >= 4)  # U = 1.5 m is reached before 10 m
    # With the catenary alone the shallow routes saturate only past d = sqrt(2 a U) ~ 34 m.
    cat = {(r["path"], r["d_m"]): r for r in dominance_table(MapperConfig(growth_model="catenary"))}
    assert not cat[(4, 25.0)]["saturated"] and cat[(4, 50.0)]["saturated"]


def _mapper_sigma(model: str) -> np.ndarray:
    x = np.arange(0.0, 101.0, 1.0)
    pts = np.column_stack([x, np.zeros_like(x)])
    prior = PriorMap(pts, np.full(len(x), 5.0), CableFrame.from_points(pts), "high", 0.0, 15.0)
    m = CableMapper(prior, MapperConfig(growth_model=model, shared_offset_frac=0.0))
    nav = NavEstimate(
        t_s=0.0,
        position_enu_m=np.array([50.0, 1.0, -100.0]),
        rpy_rad=np.zeros(3),
        velocity_body_mps=np.zeros(3),
        altitude_m=2.0,
        depth_m=98.0,
        position_cov_m2=0.05**2 * np.eye(2),
        distance_travelled_m=0.0,
    )
    obs = CableObservation(0.0, np.array([[50.0, 1.0]]), (0.05**2 * np.eye(2))[None], nav.position_cov_m2)
    m.add_observation(obs, nav)
    return m.update(nav).normal_sigma_m


def test_mapper_growth_follows_the_selected_model():
    cat, both = _mapper_sigma("catenary"), _mapper_sigma("catenary+heading")
    j = 50
    # 25 m from the observation: the catenary alone grows by ~0.8 m / 3, the heading cone by ~6.7 m / 3.
    assert cat[j + 25] < 0.5 < 2.0 < both[j + 25]
    assert cat[j + 25] == pytest.approx(np.sqrt(cat[j] ** 2 + (0.828 / 3) ** 2), rel=0.05)


def test_main_prints_a_table_and_json(capsys):
    assert main([]) == 0
    assert "dominant" in capsys.readouterr().out
    assert main(["--json", "--set", "mapper.cable_type=light20"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["params"]["submerged_weight_npm"] == pytest.approx(CABLE_TYPES["light20"].submerged_weight_npm)


def test_main_refuses_settings_outside_the_mapper_section(capsys):
    assert main(["--set", "route.path=3"]) == 2  # it would be ignored: the table covers every route
    err = capsys.readouterr().err.strip()
    assert "'route.path=3'" in err and "mapper." in err and len(err.splitlines()) == 1


@pytest.mark.parametrize(
    ("setting", "field"),
    [
        ("mapper.growth_model=cone", "mapper.growth_model"),
        ("mapper.cable_type=lw", "mapper.cable_type"),
        ("mapper.lay_tension_n=-2", "mapper.lay_tension_n"),
        ("mapper.submerged_weight_npm=-1", "mapper.submerged_weight_npm"),
        ("mapper.friction_coeff=0", "mapper.friction_coeff"),
    ],
)
def test_bad_growth_knobs_are_one_line_errors(auvsim_cli, setting, field):
    rc, err = auvsim_cli(["routes", "--set", setting])
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("auvsim: error:") and field in lines[0]


def test_cable_table_values_agree_with_their_data_sheets_and_buoyancy():
    import dataclasses
    import re

    from auvsim.mapping.catenary import _G_MPS2, _SEAWATER_KGPM3, CABLE_TYPES

    for cable in CABLE_TYPES.values():
        od_mm = float(re.search(r"OD (\d+(?:\.\d+)?) mm", cable.source).group(1))
        assert cable.diameter_m == pytest.approx(od_mm / 1000.0), cable.name
        air = re.search(r"(\d+) kg/km in air", cable.source)
        if air:  # weight in water = weight in air - buoyancy of the cable's own cross-section
            buoyancy_kgpm = _SEAWATER_KGPM3 * math.pi * cable.diameter_m**2 / 4.0
            want = (float(air.group(1)) / 1000.0 - buoyancy_kgpm) * _G_MPS2
            assert cable.submerged_weight_npm == pytest.approx(want, rel=1e-9), cable.name
        # the shared table cannot be changed by a caller (every later mapper would see it)
        with pytest.raises(dataclasses.FrozenInstanceError):
            cable.bottom_tension_n = 0.0


def test_growth_params_are_immutable_and_usable_as_keys():
    import dataclasses

    from auvsim.mapping.catenary import growth_params

    p, q = growth_params(MapperConfig()), growth_params(MapperConfig())
    assert p == q and hash(p) == hash(q) and len({p, q}) == 1
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.friction_coeff = 0.0
