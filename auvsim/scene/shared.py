"""Truth scene parts shared by the missions of one process: route, terrain, cable profile and nav tiles."""

from __future__ import annotations

import hashlib
import json
import threading
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from auvsim.config import Config
from auvsim.routes import Route, route_from_config
from auvsim.scene.cable import CableProfile, cable_profile
from auvsim.scene.terrain import TerrainGrid, build_terrain
from auvsim.vehicle.navigation import TileStore

# Routes kept per thread. A sweep worker runs the grid in order, so the runs of one route follow each other;
# two let a worker that alternates between two routes keep both.
MAX_ROUTES = 2


@dataclass(frozen=True)
class SharedTruth:
    """What a route's missions share: built from the route and scene sections alone, never changed by a mission.

    Lazy parts fill in as missions ask (the terrain's relief cells, the navigation filter's terrain tiles);
    each is a pure function of the route and the scene config, so a mission gets the same floats from a
    warm entry as from a fresh one. Arrays are read-only: a mission writing into shared truth fails loudly.
    """

    key: str
    route: Route
    terrain: TerrainGrid
    profile: CableProfile
    nav_tiles: TileStore


def truth_key(cfg: Config) -> str:
    """Digest of everything the route, terrain and cable profile depend on: the route and scene sections
    and, for a route file, its resolved path and bytes."""
    d = cfg.to_dict()
    parts: dict[str, object] = {"route": d["route"], "scene": d["scene"]}
    if cfg.route.file:
        path = Path(cfg.route.file)
        parts["file"] = str(path.resolve())
        parts["file_sha256"] = hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else None
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()


_local = threading.local()  # one cache per thread: the lazy caches inside an entry are not thread safe


def _entries() -> OrderedDict[str, SharedTruth]:
    cache = getattr(_local, "entries", None)
    if cache is None:
        cache = _local.entries = OrderedDict()
    return cache


def _freeze(*arrays: np.ndarray | None) -> None:
    for a in arrays:
        if isinstance(a, np.ndarray):
            a.flags.writeable = False


def build_truth(cfg: Config, key: str | None = None) -> SharedTruth:
    """Route, terrain and cable profile of `cfg`, built now (what `shared_truth` caches)."""
    route = route_from_config(cfg.route)
    terrain = build_terrain(route, cfg.scene)
    profile = cable_profile(route, terrain, cfg.scene, cfg.scene.seed)
    _freeze(route.points_enu_m, route.buried_intervals_m, route.arc_m, terrain.z_m)
    _freeze(profile.arc_m, profile.centre_enu_m, profile.surface_z_m, profile.exposure, profile.mound_m, profile.berm_m)
    _freeze(profile.seen_exposure)
    return SharedTruth(truth_key(cfg) if key is None else key, route, terrain, profile, TileStore())


def shared_truth(cfg: Config) -> SharedTruth:
    """The entry of `cfg`'s route and scene, from this thread's cache (the last MAX_ROUTES routes) or built."""
    key = truth_key(cfg)
    cache = _entries()
    hit = cache.get(key)
    if hit is None:
        hit = build_truth(cfg, key)
        cache[key] = hit
    cache.move_to_end(key)
    while len(cache) > MAX_ROUTES:
        cache.popitem(last=False)
    return hit


def clear_shared_truth() -> None:
    """Forget this thread's entries (tests; a caller that wants the memory back)."""
    _entries().clear()
