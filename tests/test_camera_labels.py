"""Labels from a segmentation image: class map through the scene's class table, cable mask, centreline."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from auvsim.camera.labels import CLASS_ID, cable_mask, centreline_px, class_map, make_labels

GEOM = int(mujoco.mjtObj.mjOBJ_GEOM)


def _seg(ids: np.ndarray, objtype: int = GEOM) -> np.ndarray:
    seg = np.stack([ids, np.full(ids.shape, objtype)], axis=-1).astype(np.int32)
    seg[ids < 0] = -1
    return seg


def test_class_map_looks_each_pixel_up_in_the_geom_class_table():
    geom_class = np.array([0, 1, 2, 3, 7], np.int16)  # terrain, cable, rock, debris, biota
    ids = np.array([[0, 1, 2], [3, 4, -1]])
    cls = class_map(_seg(ids), geom_class)
    assert cls.dtype == np.uint8
    assert cls.tolist() == [[0, 1, 2], [3, 7, 0]]  # nothing hit -> 0 (seabed/background)


def test_class_map_ignores_objects_that_are_not_geoms_and_ids_outside_the_table():
    geom_class = np.array([2, 2], np.int16)
    assert class_map(_seg(np.array([[0, 1]]), int(mujoco.mjtObj.mjOBJ_SITE)), geom_class).tolist() == [[0, 0]]
    assert class_map(_seg(np.array([[1, 5]])), geom_class).tolist() == [[2, 0]]


def test_cable_mask_and_classes_agree_and_make_labels_fills_both():
    geom_class = np.array([0, 1, 1, 2], np.int16)
    ids = np.zeros((20, 40), int)
    ids[8:11, 2:38] = 1  # cable chunk 1
    ids[8:11, 20:25] = 2  # cable chunk 2
    ids[0:3, 0:3] = 3  # a rock
    seg = _seg(ids)
    lab = make_labels(seg, [1, 2], geom_class=geom_class)
    assert np.array_equal(lab.mask, cable_mask(seg, [1, 2]))
    assert np.array_equal(lab.classes == CLASS_ID["cable"], lab.mask)
    assert lab.visible_px == 3 * 36 and lab.cable_visible
    assert int(np.sum(lab.classes == CLASS_ID["rock"])) == 9
    assert make_labels(seg, [1, 2]).classes is None


def test_centreline_follows_the_middle_of_a_bar_in_even_steps():
    mask = np.zeros((30, 60), bool)
    mask[10:13, 5:51] = True
    c = centreline_px(mask, step_px=4.0)
    assert np.allclose(c[:, 1], 11.0)
    assert c[:, 0].min() < 8 and c[:, 0].max() > 48
    assert np.allclose(np.diff(np.sort(c[:, 0]))[:-1], 4.0)  # the last bin holds the remainder
    small = np.zeros((30, 60), bool)
    small[0, :5] = True
    assert centreline_px(small).shape == (0, 2)


def test_cable_mask_takes_geom_id_zero_and_skips_background_and_other_objects():
    geom = int(mujoco.mjtObj.mjOBJ_GEOM)
    seg = np.array([[[0, geom], [3, geom], [5, geom], [-1, -1], [3, geom + 1], [7, geom]]], np.int32)
    np.testing.assert_array_equal(cable_mask(seg, [0, 3]), [[True, True, False, False, False, False]])
    np.testing.assert_array_equal(cable_mask(seg, [7]), [[False, False, False, False, False, True]])
    assert not cable_mask(seg, []).any()


@pytest.mark.parametrize("dtype", [np.uint8, np.int32])
def test_labels_of_an_undecoded_render_equal_those_of_the_decoded_one(dtype):
    """The dataset's fast path (one lookup per pixel in per-segment tables) gives exactly the decoded labels."""
    from auvsim.camera.segmentation import SegIndex

    geom, site = int(mujoco.mjtObj.mjOBJ_GEOM), int(mujoco.mjtObj.mjOBJ_SITE)
    n = 256 if dtype == np.uint8 else 300
    lut = np.full((n, 2), -1, np.int32)
    # background row 0; geoms 0..5 (geom_class covers 0..3 only), a site with the id of a cable geom
    rows = [(0, geom), (1, geom), (2, geom), (3, geom), (4, geom), (5, geom), (1, site)]
    for k, r in enumerate(rows, start=1):
        lut[k] = r
    lut[n - 1] = (2, geom)  # a row only the wide (int32) index can reach when n > 256
    rng = np.random.default_rng(5)
    index = rng.integers(0, len(rows) + 2, (24, 31)).astype(dtype)
    if dtype == np.int32:
        index[0, :5] = n - 1
    seg = SegIndex(index, lut)
    geom_class = np.array([0, 1, 2, 6], np.int16)
    lab = make_labels(seg, [1, 5], geom_class=geom_class)
    mask, classes = lab.mask, lab.classes
    decoded = seg.decode()
    assert np.array_equal(mask, cable_mask(decoded, [1, 5]))
    assert np.array_equal(classes, class_map(decoded, geom_class))
    assert mask.dtype == bool and classes.dtype == np.uint8
    assert mask.any() and (classes == 6).any()
    assert not mask[index == 7].any()  # the site that shares a cable geom's id is not cable
    assert make_labels(seg, []).mask.sum() == 0 and make_labels(seg, [1]).classes is None


def test_buried_share_under_the_footprint_counts_route_samples_and_follows_the_exposure():
    from auvsim.camera.labels import buried_fraction_in_footprint, visible_cable
    from auvsim.metrics import points_in_quad
    from auvsim.routes import reference_route

    route = reference_route(1, seed=0)
    a, b = route.buried_intervals_m[0]
    mid = route.points_enu_m[np.searchsorted(route.arc_m, 0.5 * (a + b)), :2]
    half = 0.5 * (b - a)  # a square footprint twice the buried stretch wide, centred on it
    quad = mid[None, :] + half * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float)
    inside = points_in_quad(route.points_enu_m[:, :2], quad)
    frac, length = buried_fraction_in_footprint(route, quad)
    assert 0.0 < frac < 1.0
    assert frac == pytest.approx(float(np.mean(route.is_buried(route.arc_m[inside]))))
    assert length == pytest.approx(int(inside.sum()) * route.spacing_m)
    # With an exposure profile: visible where exposure >= threshold (here everything is half exposed).
    assert visible_cable(route, lambda s: np.full(len(s), 0.5)).all()
    assert not visible_cable(route, lambda s: np.full(len(s), 0.49)).any()
    frac_all, _ = buried_fraction_in_footprint(route, quad, lambda s: np.zeros(len(s)))
    assert frac_all == 1.0
    assert buried_fraction_in_footprint(route, quad + 1e5) == (None, 0.0)
    assert make_labels(np.full((4, 4, 2), -1, np.int32), [1], route, quad + 1e5).cable_in_footprint_m == 0.0


def test_label_edge_cases_users_hit():
    """Ids above every cable id are not cable; no route or no footprint: no buried share; 10 pixels: a centreline."""
    seg = _seg(np.array([[3, 9, -1, 4]]))
    np.testing.assert_array_equal(cable_mask(seg, [3]), [[True, False, False, False]])
    lab = make_labels(seg, [3])
    assert lab.buried_fraction is None and lab.cable_in_footprint_m == 0.0
    from auvsim.routes import reference_route

    only_route = make_labels(seg, [3], route=reference_route(1, seed=0))  # a route but no footprint
    assert only_route.buried_fraction is None and only_route.cable_in_footprint_m == 0.0
    mask = np.zeros((12, 12), bool)
    mask[5, :10] = True  # exactly the 10 pixels a centreline needs
    assert len(centreline_px(mask)) > 0
    mask[5, 9] = False
    assert len(centreline_px(mask)) == 0
