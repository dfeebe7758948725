"""Scene exposure: the share of the cable section above the bed as drawn, as the profile reports it."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from auvsim.config import load_config
from auvsim.routes import Route, resample_polyline
from auvsim.scene.cable import cable_profile
from auvsim.scene.exposure import surface_exposure
from auvsim.scene.terrain import build_terrain
from auvsim.seabed import Seabed

D_M = 0.025
SMALL = ["scene.clutter=none", "scene.terrain_margin_m=2", "scene.terrain_halfwidth_uncertainties=1"]


def _bed(relief_m: np.ndarray):
    """A flat coarse bed at z 0 whose drawn surface is moved by `relief_m` at the queried samples."""
    return SimpleNamespace(
        relief=object(),
        height_m=lambda x, y: np.asarray(relief_m, float),
        base_height_m=lambda x, y: np.zeros(np.shape(x)),
    )


def test_a_crest_over_the_top_hides_exposed_cable_and_a_trough_shows_buried_cable():
    xy = np.zeros((4, 2))
    # Bookkeeping: exposed, exposed, buried with its top 5 mm under the mound, deeply buried (top 5 cm under).
    exposure = np.array([1.0, 1.0, 0.0, 0.0])
    top_above_m = np.array([D_M, D_M, -0.005, -0.05])
    relief_m = np.array([D_M + 0.002, 0.01, -0.015, -0.015])  # crest over the top, crest half way, two troughs
    got = surface_exposure(top_above_m, _bed(relief_m), xy, exposure, D_M)
    np.testing.assert_allclose(got, [0.0, 0.6, 0.4, 0.0])
    # Where the relief leaves the bed alone the bookkeeping exposure is kept exactly.
    untouched = surface_exposure(top_above_m, _bed(np.array([0.0, 0.01, 0.0, 0.0])), xy, exposure, D_M)
    assert untouched[0] == 1.0 and untouched[2] == 0.0 and untouched[1] == pytest.approx(0.6)
    assert surface_exposure(top_above_m, _bed(np.zeros(4)), xy, exposure, D_M) is None


def _route() -> Route:
    d = np.array([np.cos(0.6), np.sin(0.6), 0.0])
    pts = resample_polyline(np.array([[0.0, 0.0, 0.0], 18.0 * d]), 0.1)
    return Route("tiny_relief", pts, np.array([[9.0, 12.0]]), 775.0, 3.0, seabed=Seabed(seed=3))


def test_the_profile_reports_the_share_above_the_rippled_bed_and_no_ripples_give_the_bookkeeping():
    route = _route()
    sc = load_config(overrides=SMALL).scene
    terrain = build_terrain(route, sc)
    prof = cable_profile(route, terrain, sc, sc.seed)
    xy = route.points_enu_m[:, :2]
    top = prof.centre_enu_m[:, 2] + 0.5 * sc.cable_diameter_m
    drawn = terrain.height_m(xy[:, 0], xy[:, 1]) + prof.mound_m  # the mound is draped on the rippled bed
    want = np.clip((top - drawn) / sc.cable_diameter_m, 0.0, 1.0)
    np.testing.assert_allclose(prof.visible_exposure, want, atol=1e-9)
    # The ripples change what is seen on both sides: crests hide exposed cable, troughs bare covered cable.
    assert np.any(prof.visible_exposure < prof.exposure - 0.2) and np.any(prof.visible_exposure > prof.exposure + 0.1)
    flat = load_config(overrides=[*SMALL, "scene.relief_halfwidth_m=0"]).scene
    plain = cable_profile(route, build_terrain(route, flat), flat, flat.seed)
    np.testing.assert_array_equal(plain.visible_exposure, plain.exposure)
    np.testing.assert_array_equal(plain.exposure, prof.exposure)
