"""Shared truth: one route/terrain per route and scene config in a process, same results warm or cold."""

import json
from dataclasses import FrozenInstanceError

import numpy as np
import pytest

from auvsim.config import load_config
from auvsim.mission import Mission
from auvsim.scene import shared
from auvsim.scene.shared import build_truth, clear_shared_truth, shared_truth, truth_key
from auvsim.vehicle.navigation import TerrainCache, TileStore


def _cfg(route_file, *extra):
    sets = [
        f"route.file={json.dumps(str(route_file))}",
        "route.burial_intervals_m=[[16.0, 22.0]]",
        "route.depth_m=15",
        "route.initial_uncertainty_m=1.5",
        "detector.kind=oracle",
        "run.time_limit_s=120",
    ]
    return load_config(None, sets + list(extra))


def _strip(results):
    return {k: v for k, v in results.items() if k not in ("wall_time_s", "real_time_factor")}


def test_runs_of_one_route_share_it_and_other_sections_do_not_split_it(short_route_csv):
    a = shared_truth(_cfg(short_route_csv))
    # Displacement, run seed, planner and detector settings change the mission, not the route or terrain.
    b = shared_truth(_cfg(short_route_csv, "displacement.level=high", "displacement.trial=3", "run.seed=9"))
    assert b is a and b.terrain is a.terrain and b.nav_tiles is a.nav_tiles


@pytest.mark.parametrize(
    "change", ["scene.seed=8", "scene.relief_halfwidth_m=0.5", "route.depth_m=30", "route.burial_intervals_m=[]"]
)
def test_a_route_or_scene_change_gets_its_own_entry(short_route_csv, change):
    a = shared_truth(_cfg(short_route_csv))
    b = shared_truth(_cfg(short_route_csv, change))
    assert b is not a and b.key != a.key


def test_a_rewritten_route_file_is_a_new_route(tmp_path):
    p = tmp_path / "r.csv"
    p.write_text("x,y\n0,0\n20,0\n40,0\n")
    a = shared_truth(_cfg(p))
    p.write_text("x,y\n0,0\n20,1\n40,0\n")  # same path, same config: other bytes
    b = shared_truth(_cfg(p))
    assert b is not a and not np.array_equal(a.route.points_enu_m, b.route.points_enu_m)


def test_only_the_last_routes_are_kept(short_route_csv):
    entries = [shared_truth(_cfg(short_route_csv, f"scene.seed={s}")) for s in range(shared.MAX_ROUTES + 1)]
    # The oldest went; the newest are still shared.
    assert shared_truth(_cfg(short_route_csv, f"scene.seed={shared.MAX_ROUTES}")) is entries[-1]
    assert shared_truth(_cfg(short_route_csv, "scene.seed=0")) is not entries[0]
    clear_shared_truth()
    assert shared_truth(_cfg(short_route_csv, f"scene.seed={shared.MAX_ROUTES}")) is not entries[-1]


def test_shared_arrays_are_read_only(short_route_csv):
    t = shared_truth(_cfg(short_route_csv))
    for arr in (t.route.points_enu_m, t.route.arc_m, t.terrain.z_m, t.profile.centre_enu_m, t.profile.exposure):
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 0.0


def test_key_follows_the_config_not_the_object(short_route_csv):
    assert truth_key(_cfg(short_route_csv)) == truth_key(_cfg(short_route_csv))
    assert truth_key(_cfg(short_route_csv)) != truth_key(_cfg(short_route_csv, "scene.seed=8"))
    built = build_truth(_cfg(short_route_csv))  # built alone, it carries its config's key
    assert built.key == truth_key(_cfg(short_route_csv)) and built is not shared_truth(_cfg(short_route_csv))


def test_an_entry_cannot_be_repointed(short_route_csv):
    t = shared_truth(_cfg(short_route_csv))
    with pytest.raises(FrozenInstanceError):
        t.route = None


def test_a_mission_on_a_warm_entry_equals_one_on_a_fresh_entry(short_route_csv):
    # The second mission reuses the first one's relief cells and navigation tiles; its results must be
    # those of the same mission in a process that never ran anything.
    first = _cfg(short_route_csv, "displacement.level=high")
    second = _cfg(short_route_csv, "displacement.level=medium", "displacement.trial=1")
    Mission(first).run()
    entry = shared_truth(second)
    assert entry.terrain.relief is not None and entry.terrain.relief.cached_cells > 0 and len(entry.nav_tiles) > 0
    warm = Mission(second)
    assert warm.truth is entry
    hits = entry.nav_tiles.hits
    warm_res = warm.run()
    assert entry.nav_tiles.hits > hits  # it did reuse tiles
    clear_shared_truth()
    cold = Mission(second)
    assert cold.truth is not entry and cold.truth.nav_tiles.hits == 0
    assert _strip(cold.run()) == _strip(warm_res)


def test_tile_store_gives_back_the_tile_it_was_given_and_forgets_the_oldest():
    store = TileStore(cap=2)
    tiles = [np.full((3, 3), float(i)) for i in range(3)]
    for i, t in enumerate(tiles):
        store.put((16.0, 0.1, i, 0), t)
    assert store.get((16.0, 0.1, 0, 0)) is None and len(store) == 2
    assert store.get((16.0, 0.1, 2, 0)) is tiles[2] and not tiles[2].flags.writeable
    assert store.get((16.0, 0.1, 2, 1)) is None and (store.hits, store.misses) == (1, 2)


def test_terrain_caches_sharing_a_store_return_the_same_heights():
    from auvsim.seabed import Seabed

    seabed = Seabed(3)
    calls = []

    def height(x, y):
        calls.append(np.size(x))
        return seabed.height_m(x, y)

    store = TileStore()
    a, b, alone = TerrainCache(height, store=store), TerrainCache(height, store=store), TerrainCache(seabed.height_m)
    pts = np.random.default_rng(0).uniform(-30, 30, (50, 2))
    ha = [a(x, y) for x, y in pts]
    n_tiles = len(calls)
    hb = [b(x, y) for x, y in pts]
    assert len(calls) == n_tiles  # the second cache computed no tile
    assert ha == hb == [alone(x, y) for x, y in pts]
    # ... and they are the terrain's heights (bilinear on 0.1 m tiles of a smooth bed: within a centimetre).
    assert ha == pytest.approx([float(seabed.height_m(x, y)) for x, y in pts], abs=0.01)
    # The compiled lookup's slots come from the store too.
    b.load_slot(0, 0)
    assert len(calls) == n_tiles or len(calls) == n_tiles + 1
    assert np.array_equal(b.slot_tiles[b._next_slot - 1], alone._tile_values(0, 0))
    # A tile in a slot serves only its own square: tile (1, 0) asked next to a slotted (0, 0) is its own.
    c = TerrainCache(height, store=store)
    c.load_slot(0, 0)
    assert c(20.0, 3.0) == alone(20.0, 3.0) == pytest.approx(float(seabed.height_m(20.0, 3.0)), abs=0.01)
    # A store kept by another resolution never hands over a tile of the wrong grid.
    coarse = TerrainCache(height, res_m=0.5, store=store)
    assert coarse(1.0, 1.0) == TerrainCache(seabed.height_m, res_m=0.5)(1.0, 1.0)
