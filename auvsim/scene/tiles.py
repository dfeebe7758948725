"""Render models built per tile along the route, so scene memory and per-frame cost stay flat in route length."""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import mujoco
import numpy as np

from auvsim.config import Config, SceneConfig
from auvsim.routes import Route
from auvsim.scene.build import (
    CABLE_TEXTURE_TILE_M,
    Scene,
    render_scene,
    scene_mound_meshes,
    scene_source,
    terrain_texture,
)
from auvsim.scene.cable import CableProfile, chunk_bounds, close_route_ends, ring_faces, tube_rings
from auvsim.scene.clutter import ClutterSource
from auvsim.scene.names import VEHICLE_PREFIX
from auvsim.scene.terrain import TerrainGrid

# Beyond the far clip plane a tile also holds this much: the lamps sit up to ~1 m from the camera, so a shadow
# caster between a lamp and a visible point lies within zfar + 1 m of the camera.
LAMP_REACH_M = 1.0


def cable_chunk_meshes(profile: CableProfile, cfg: SceneConfig, chunk_ids) -> list[tuple]:
    """(chunk index, vertices, normals, texcoords, faces) of the given chunks, as `build_cable_meshes` makes them.

    The tube's ring frames come from central differences, so each chunk is swept with one neighbouring
    sample either side and trimmed: the vertices equal those of the whole-route sweep bit for bit.
    """
    seg = cfg.cable_ring_segments
    radius = 0.5 * cfg.cable_diameter_m
    centre = profile.centre_enu_m
    arc = profile.arc_m
    n = len(centre)
    bounds = chunk_bounds(arc, cfg.chunk_length_m)
    k = np.arange(seg)
    v_around = 2.0 * np.minimum(k, seg - k) / seg
    out = []
    for idx in chunk_ids:
        i0, i1 = bounds[idx]
        s0, s1 = max(i0 - 1, 0), min(i1 + 1, n - 1)
        rings, radial = tube_rings(centre[s0 : s1 + 1], radius, seg)
        v = rings[i0 - s0 : i1 - s0 + 1].reshape(-1, 3)
        nrm = radial[i0 - s0 : i1 - s0 + 1].reshape(-1, 3)
        f = ring_faces(i1 - i0 + 1, seg).reshape(-1, 3)
        u = np.repeat(arc[i0 : i1 + 1] / CABLE_TEXTURE_TILE_M, seg)
        tc = [np.column_stack([u, np.tile(v_around, i1 - i0 + 1)])]
        if idx == 0:
            tc.append(np.array([[arc[0] / CABLE_TEXTURE_TILE_M, 0.0]]))
        if idx == len(bounds) - 1:
            tc.append(np.array([[arc[-1] / CABLE_TEXTURE_TILE_M, 0.0]]))
        v, nrm, f = close_route_ends(centre, v, nrm, f, int(idx), len(bounds), i1 - i0, seg)
        out.append(
            (
                int(idx),
                v.astype(np.float32),
                nrm.astype(np.float32),
                np.vstack(tc).astype(np.float32),
                f.astype(np.int32),
            )
        )
    return out


class TiledScene:
    """The scene a mission uses: whole truth, and a render model of only the tile the camera is in.

    Truth (terrain grid, cable profile, clutter, the vehicle-only physics model) is built once and kept
    whole: compact arrays, O(route length) with a small constant. No cable mesh and no render model exist
    until something renders or reads `model` / `data`: an oracle mission never builds one. The render model
    of tile k holds every cable chunk, mound, clutter geom and relief tile (ripples, scour pits) that reaches
    within `reach_m` (zfar + lamp reach + hysteresis) of the tile's core [a_k, a_k + tile_length_m) along the
    truth cable frame, and the whole coarse terrain (bounded by its triangle budget); each piece is the same
    mesh as the whole scene's, so MuJoCo gives it the same frame and float32 vertices. The relief's fine
    cells are computed when a tile first meshes them, and `scene.relief_max_triangles` bounds one tile's. Distance along that axis never exceeds the distance in space, and the far clip plane hides
    everything beyond zfar, so while the camera is in the core (+- the hysteresis) a frame draws exactly
    what the whole scene draws; the model is rebuilt when the camera leaves it (`rebuilds`, `rebuild_s`).
    """

    def __init__(
        self,
        route: Route,
        cfg: Config,
        *,
        clutter: bool = True,
        tile_length_m: float | None = None,
        terrain: TerrainGrid | None = None,
        profile: CableProfile | None = None,
    ) -> None:
        sc = cfg.scene
        self.cfg = cfg
        # `terrain` / `profile`: already built for this route and scene config (auvsim.scene.shared).
        self.src = scene_source(route, cfg, clutter=clutter, terrain=terrain, profile=profile, lazy_clutter=True)
        self.route, self.terrain, self.profile = route, self.src.terrain, self.src.profile
        # Lazy: drawn cell by cell where a tile asks (None without clutter). The cable tracker reads its debris.
        self.clutter: ClutterSource | None = self.src.clutter_source
        self.physics_model, self.physics_data = self.src.physics_model, self.src.physics_data
        self.camera_name = VEHICLE_PREFIX + "camera"
        self.vehicle_body = VEHICLE_PREFIX + "auv"
        self.clutter_margin_m = sc.clutter_cull_margin_m
        self.cache_hit = False
        self.clutter_cache_hit = False
        self.tile_length_m = float(sc.tile_length_m if tile_length_m is None else tile_length_m)
        self.hysteresis_m = 0.25 * self.tile_length_m
        self.reach_m = cfg.camera.zfar_m + LAMP_REACH_M + self.hysteresis_m
        frame = self.terrain.frame
        self._bounds = chunk_bounds(self.profile.arc_m, sc.chunk_length_m)
        starts = np.array([b[0] for b in self._bounds])
        ends = np.array([b[1] for b in self._bounds])
        along = frame.to_cable(self.profile.centre_enu_m[:, :2])[:, 0]
        # Mounds and berms spread a mound width either side of the axis: a chunk reaches that far.
        pad = sc.mound_width_m + sc.cable_diameter_m
        self._chunk_along = np.column_stack(
            [np.minimum.reduceat(along, starts), np.maximum.reduceat(along, starts)]
        ) + np.array([-pad, pad])
        # reduceat stops each chunk at the next one's start; a chunk also holds its shared end sample.
        self._chunk_along[:, 0] = np.minimum(self._chunk_along[:, 0], along[ends] - pad)
        self._chunk_along[:, 1] = np.maximum(self._chunk_along[:, 1], along[ends] + pad)
        self._chunk_arc = np.column_stack([self.profile.arc_m[starts], self.profile.arc_m[ends]])
        del along
        self._texture: np.ndarray | None = None
        self._tile: Scene | None = None
        self._tile_index: int | None = None
        self.rebuilds = 0
        self.rebuild_s: list[float] = []  # wall time of each tile build
        self.rebuild_cpu_s: list[float] = []  # its CPU time (this process)

    # Truth queries: the same as Scene's, with no render model.
    def terrain_height_m(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """z of the terrain surface as rendered (ENU metres); outside the terrain the nearest edge."""
        return self.terrain.height_m(x, y)

    def cable_exposure(self, arc_m: np.ndarray) -> np.ndarray:
        """Visible fraction of the cable section at each arc length: 1 exposed, 0 fully buried."""
        return np.interp(np.asarray(arc_m, float), self.profile.arc_m, self.profile.exposure)

    def clutter_radius_m(self, altitude_m: float) -> float:
        """Cull radius that covers the camera footprint at `altitude_m` (see `Scene.clutter_radius_m`)."""
        return 1.5 * float(altitude_m) + self.clutter_margin_m

    @property
    def has_render_model(self) -> bool:
        return self._tile is not None

    def tile_index(self, xy_enu_m: np.ndarray) -> int:
        """The tile whose core holds `xy_enu_m` (its along coordinate in the truth frame)."""
        a = float(self.terrain.frame.to_cable(np.asarray(xy_enu_m, float)[:2].reshape(1, 2))[0, 0])
        if self.tile_length_m <= 0:
            return 0
        return int(np.floor((a - self.terrain.a0_m) / self.tile_length_m))

    def tile_range_m(self, k: int) -> tuple[float, float]:
        """Along range [lo, hi] (truth frame, m) of what tile k's render model holds."""
        if self.tile_length_m <= 0:
            return -np.inf, np.inf
        a = self.terrain.a0_m + k * self.tile_length_m
        return a - self.reach_m, a + self.tile_length_m + self.reach_m

    def _camera_xy(self) -> np.ndarray:
        return np.array(self.physics_data.camera(self.camera_name).xpos[:2])

    def _in_core(self, xy: np.ndarray) -> bool:
        if self._tile_index is None:
            return False
        if self.tile_length_m <= 0:
            return True
        a = float(self.terrain.frame.to_cable(xy.reshape(1, 2))[0, 0])
        lo = self.terrain.a0_m + self._tile_index * self.tile_length_m
        return lo - self.hysteresis_m <= a < lo + self.tile_length_m + self.hysteresis_m

    def build_tile(self, k: int) -> Scene:
        """Compile tile k's render model (the previous one is dropped first)."""
        t0, c0 = time.perf_counter(), time.process_time()
        self._tile, self._tile_index = None, None
        lo, hi = self.tile_range_m(k)
        ca = self._chunk_along
        chunks = np.flatnonzero((ca[:, 1] >= lo) & (ca[:, 0] <= hi))
        if self._texture is None:
            self._texture = terrain_texture(self.route, self.cfg.scene)
        cable = cable_chunk_meshes(self.profile, self.cfg.scene, chunks)
        mounds = self._mounds(chunks)
        whole = self.tile_length_m <= 0
        src = self.src
        if self.clutter is not None:
            # The tile's clutter: the geoms of the cells near it whose cull circle reaches its range.
            src = dataclasses.replace(src, clutter=self.clutter.whole() if whole else self.clutter.gather(lo, hi))
        self._tile = render_scene(
            src,
            cable,
            self._chunk_arc[chunks],
            mounds,
            texture_rgb=self._texture,
            along_m=None if whole else (lo, hi),
        )
        self._tile_index = k
        self.rebuilds += 1
        self._tile.sync()
        self.rebuild_s.append(time.perf_counter() - t0)
        self.rebuild_cpu_s.append(time.process_time() - c0)
        return self._tile

    def _mounds(self, chunks: np.ndarray) -> list:
        """`scene_mound_meshes` of the given chunks only: the profile's mound and berm zeroed elsewhere."""
        p = self.profile
        if p.mound_m is None or not len(chunks):
            return []
        keep = np.zeros(len(p.arc_m), bool)
        for c in chunks:
            i0, i1 = self._bounds[int(c)]
            keep[i0 : i1 + 1] = True
        berm = p.berm_m if p.berm_m is not None else np.zeros_like(p.mound_m)
        masked = dataclasses.replace(p, mound_m=np.where(keep, p.mound_m, 0.0), berm_m=np.where(keep, berm, 0.0))
        wanted = set(chunks.tolist())
        return [m for m in scene_mound_meshes(masked, self.terrain, self.route, self.cfg.scene) if m[0] in wanted]

    def leaves_tile(self) -> bool:
        """Whether the next `sync` compiles a new render model: one exists and the camera left its core."""
        return self._tile is not None and not self._in_core(self._camera_xy())

    def ensure_tile(self, xy_enu_m: np.ndarray | None = None) -> Scene:
        """The render model for the camera at `xy_enu_m` (default: where physics has it), rebuilt if it left the tile."""
        xy = self._camera_xy() if xy_enu_m is None else np.asarray(xy_enu_m, float)[:2]
        if self._tile is None or not self._in_core(xy):
            self.build_tile(self.tile_index(xy))
        assert self._tile is not None
        return self._tile

    @property
    def tile(self) -> Scene:
        """The current tile's Scene (built at the camera's position on first use)."""
        return self._tile if self._tile is not None else self.ensure_tile()

    @property
    def model(self) -> mujoco.MjModel:
        return self.tile.model

    @property
    def data(self) -> mujoco.MjData:
        return self.tile.data

    def sync(self) -> None:
        """Move to the camera's tile if it left the current one, then copy the physics state into the render data.

        Without a render model (nothing rendered yet) this does nothing: the model syncs when it is built.
        """
        if self._tile is None:
            return
        self.ensure_tile().sync()

    def reset_data(self) -> None:
        """Reset the physics data (and the render data, when a render model exists) to the model's qpos0."""
        mujoco.mj_resetData(self.physics_model, self.physics_data)
        if self._tile is not None:
            mujoco.mj_resetData(self._tile.model, self._tile.data)

    def __getattr__(self, name: str) -> Any:
        # Render-model attributes (cable_geom_ids, chunk_arc_m, cull, geom_class, ...) are the current tile's.
        if name.startswith("__") or name in ("_tile", "src"):
            raise AttributeError(name)
        return getattr(self.tile, name)
