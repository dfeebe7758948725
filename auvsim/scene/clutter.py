"""Seeded seabed clutter: rock, gravel and biota patches, linear debris and trawl scars resting on the terrain.

Rocks, gravel / shell hash and biota come as a small library of patch meshes (each a few hundred
to a few thousand triangles in a disc of ~1 m) instanced many times: one geom per patch, placed
at the terrain height and tilted to the terrain plane fitted over the patch, so the model holds a
few dozen meshes however dense the preset, and `Scene.cull_clutter` shows only patches near the
camera. Linear features (debris, scars) are unique meshes draped on the terrain in <= 10 m
pieces, culled the same way.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import os
import warnings
import zipfile
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from auvsim.config import SceneConfig
from auvsim.geometry.mesh import vertex_normals
from auvsim.routes import Route
from auvsim.scene.cable import CableCacheWarning, CableProfile
from auvsim.scene.classes import CLASS_ID
from auvsim.scene.clutter_mesh import ClutterMesh, _candidates, _mesh, _terrain_area
from auvsim.scene.clutter_presets import ClutterDensities, preset_densities
from auvsim.scene.terrain import TerrainGrid

PATCH_INNER_COVER = 0.3  # share of a rock / gravel patch's disc covered by its stones
N_ROCK_PATTERNS, N_GRAVEL_PATTERNS, N_BIOTA_PATTERNS = 12, 8, 6
PALETTE_COLUMNS, PALETTE_ROWS, PALETTE_COL_PX = 16, 64, 8
GRAIN_MEAN_D2_M2 = (0.05**2 - 0.01**2) / (2 * np.log(5.0))  # E[D^2] of a log-uniform grain size on [1, 5] cm


@dataclass
class Clutter:
    """All clutter of a scene: mesh assets, materials, palette textures and the geoms placing them."""

    meshes: list[ClutterMesh]
    materials: dict[str, tuple[tuple[float, float, float, float], str]]  # name -> (rgba, texture name or "")
    textures: dict[str, np.ndarray]  # name -> (H, W, 3) uint8
    geom_mesh: np.ndarray  # (G,) index into meshes
    geom_pos: np.ndarray  # (G, 3) ENU m
    geom_quat: np.ndarray  # (G, 4) w x y z
    geom_centre_xy: np.ndarray  # (G, 2) for culling
    geom_radius_m: np.ndarray  # (G,) horizontal bounding radius about the centre
    densities: ClutterDensities
    stats: dict[str, float] = field(default_factory=dict)

    @property
    def geom_class(self) -> np.ndarray:
        return np.array([self.meshes[i].class_id for i in self.geom_mesh], np.int16).reshape(-1)

    def triangles(self, geoms: np.ndarray | None = None) -> int:
        """Triangles drawn by the given geoms (default all)."""
        idx = self.geom_mesh if geoms is None else self.geom_mesh[geoms]
        return int(sum(len(self.meshes[i].faces) for i in idx))


def resolve_densities(sc: SceneConfig, shallow: bool) -> ClutterDensities:
    """The preset's densities for the site, each replaced by its clutter_* knob where that is >= 0."""
    base = preset_densities(sc.clutter, shallow)
    over = {
        "rock_cover": sc.clutter_rock_cover,
        "gravel_cover": sc.clutter_gravel_cover,
        "biota_cover": sc.clutter_biota_cover,
        "debris_per_ha": sc.clutter_debris_per_ha,
        "debris_crossings_per_100m": sc.clutter_debris_crossings_per_100m,
        "scars_per_100m": sc.clutter_scars_per_100m,
        "triangles_per_m2": sc.clutter_triangles_per_m2,
        "cable_fouling": sc.cable_fouling,
        "ripple_cover": sc.clutter_ripple_cover,
    }
    vals = {k: (v if v >= 0 else getattr(base, k)) for k, v in over.items()}
    return ClutterDensities(**vals)


# ---------------------------------------------------------------------------------------------- geometry helpers


@functools.lru_cache(maxsize=4)
def _icosphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    ico = trimesh.creation.icosphere(subdivisions=subdivisions)
    return np.asarray(ico.vertices, float), np.asarray(ico.faces, np.int32)


_OCTA_V = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
_OCTA_F = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]], np.int32)


def _yaw(v: np.ndarray, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return v @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def _stone(
    rng: np.random.Generator, d_m: float, unit_v: np.ndarray, lumpy: float, flat: tuple[float, float], angular: int
) -> np.ndarray:
    """Vertices of one stone of nominal diameter `d_m` lying on z = 0, partly sunk (embedded 10-35 %)."""
    u = rng.normal(size=(4, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    r = (
        1.0
        + lumpy
        * np.sum(
            rng.uniform(0.3, 1.0, 4) * np.sin(rng.uniform(1.5, 4.0, 4) * (unit_v @ u.T) + rng.uniform(0, 2 * np.pi, 4)),
            axis=1,
        )
        / 2.0
    )
    v = unit_v * r[:, None]
    for _ in range(angular):  # cut facets: carbonate rubble and broken rock are angular
        nrm = rng.normal(size=3)
        nrm /= np.linalg.norm(nrm)
        h = rng.uniform(0.55, 0.85)
        over = np.maximum(v @ nrm - h, 0.0)
        v = v - over[:, None] * nrm[None, :]
    # Zingg-like axes: a stone rests on its largest face, shortest axis vertical.
    b, c = rng.uniform(0.6, 1.0), rng.uniform(*flat)
    v = v * (0.5 * d_m * np.array([1.0, b, c]))
    v = _yaw(v, rng.uniform(0, 2 * np.pi))
    z0 = v[:, 2].min()
    height = v[:, 2].max() - z0
    v[:, 2] -= z0 + rng.uniform(0.10, 0.35) * height
    return v


def _palette(rng: np.random.Generator, colours: np.ndarray, spread: float) -> np.ndarray:
    """(rows, columns * px, 3) uint8 palette texture: each column a base colour, mottled along the rows."""
    base = colours[rng.integers(0, len(colours), PALETTE_COLUMNS)]
    base = base * rng.uniform(1 - spread, 1 + spread, (PALETTE_COLUMNS, 1))
    rows = np.arange(PALETTE_ROWS)
    mott = np.zeros((PALETTE_ROWS, PALETTE_COLUMNS))
    for _ in range(3):
        mott += rng.uniform(0.02, 0.08) * np.sin(
            2 * np.pi * rows[:, None] / rng.uniform(6, 30) + rng.uniform(0, 2 * np.pi, PALETTE_COLUMNS)[None, :]
        )
    img = np.clip(base[None, :, :] * (1 + mott[:, :, None]), 0, 1)
    return (np.repeat(img, PALETTE_COL_PX, axis=1) * 255).astype(np.uint8)


def _palette_uv(rng: np.random.Generator, n_vert: int) -> np.ndarray:
    """Texture coordinates of one object: one palette column (its colour), a row near one random row.

    A small jitter per vertex gives faint mottling; independent rows per vertex would smear the
    palette's bands across each face into swirls.
    """
    col = (rng.integers(0, PALETTE_COLUMNS) + 0.5) / PALETTE_COLUMNS
    row = rng.uniform(0.1, 0.9)
    return np.column_stack([np.full(n_vert, col), np.clip(row + rng.normal(0.0, 0.03, n_vert), 0.02, 0.98)])


def _soften(normals: np.ndarray, up_weight: float) -> np.ndarray:
    """Normals tilted towards +z: a grain's rim does not go black under a head-on lamp (it is mostly hidden)."""
    n = normals + np.array([0.0, 0.0, up_weight])
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return np.where(norm > 1e-9, n / np.maximum(norm, 1e-9), np.array([0.0, 0.0, 1.0]))


# Base colours (linear RGB in [0, 1]) per site; the lamps and water then act on them.
_ROCK_RGB = {
    False: np.array([[0.55, 0.53, 0.47], [0.47, 0.45, 0.40], [0.36, 0.35, 0.32], [0.62, 0.58, 0.50]]),  # carbonate
    True: np.array(
        [[0.40, 0.38, 0.35], [0.33, 0.32, 0.30], [0.50, 0.45, 0.40], [0.58, 0.42, 0.42]]
    ),  # slate, coralline
}
_GRAVEL_RGB = {
    False: np.array([[0.80, 0.78, 0.72], [0.50, 0.48, 0.43], [0.62, 0.60, 0.55], [0.35, 0.34, 0.31]]),  # clam shell
    True: np.array([[0.85, 0.82, 0.74], [0.70, 0.64, 0.55], [0.45, 0.42, 0.38], [0.60, 0.50, 0.40]]),  # shell hash
}
_BIOTA_RGB = {
    False: np.array([[0.88, 0.88, 0.84], [0.80, 0.80, 0.76], [0.85, 0.62, 0.36], [0.75, 0.75, 0.72]]),  # Beggiatoa
    True: np.array([[0.85, 0.62, 0.20], [0.65, 0.28, 0.22], [0.40, 0.33, 0.20], [0.78, 0.70, 0.40]]),  # sponges
}


def rock_diameters(rng: np.random.Generator, k: float, d_min_m: float, d_max_m: float, n: int) -> np.ndarray:
    """Rock diameters from Golombek & Rapp (1997): area density k q exp(-q D) dD, counts / (pi D^2 / 4)."""
    q = 1.79 + 0.152 / max(k, 1e-6)
    d = np.linspace(d_min_m, d_max_m, 2000)
    pdf = np.exp(-q * d) / d**2
    cdf = np.cumsum(pdf)
    cdf /= cdf[-1]
    return np.interp(rng.random(n), cdf, d)


def _merge(parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> tuple[np.ndarray, ...]:
    vs, fs, ts, off = [], [], [], 0
    for v, f, t in parts:
        vs.append(v)
        fs.append(f + off)
        ts.append(t)
        off += len(v)
    v, f, t = np.vstack(vs), np.vstack(fs), np.vstack(ts)
    return v, f, t


def rock_pattern(rng: np.random.Generator, k: float, d_min_m: float, radius_m: float) -> tuple[np.ndarray, ...]:
    """One rubble patch: Golombek-Rapp sized stones scattered in a disc until they cover PATCH_INNER_COVER of it."""
    target = PATCH_INNER_COVER * np.pi * radius_m**2
    parts, area = [], 0.0
    d_all = rock_diameters(rng, k, d_min_m, min(1.2, 1.6 * radius_m), 4000)
    for d in d_all:
        if area >= target:
            break
        sub = 0 if d < 0.08 else (1 if d < 0.25 else 2)
        uv, uf = _icosphere(sub)
        v = _stone(rng, float(d), uv, 0.2, (0.3, 0.65), int(rng.integers(1, 5)))
        rr = (radius_m - 0.5 * d) * np.sqrt(rng.random())
        th = rng.uniform(0, 2 * np.pi)
        v[:, :2] += [rr * np.cos(th), rr * np.sin(th)]
        parts.append((v, uf, _palette_uv(rng, len(v))))
        area += np.pi * d**2 / 4
    v, f, t = _merge(parts)
    return v, f, t, np.array([area])


def gravel_pattern(rng: np.random.Generator, radius_m: float, grain_share: float) -> tuple[np.ndarray, ...]:
    """One gravel / shell-hash patch: 1-5 cm grains, a third of them flat shell fragments, in a ragged disc."""
    n = max(1, int(grain_share * PATCH_INNER_COVER * radius_m**2 / (GRAIN_MEAN_D2_M2 / 4)))
    d = np.exp(rng.uniform(np.log(0.01), np.log(0.05), n))
    shell = rng.random(n) < 0.35
    flat = np.where(shell, rng.uniform(0.08, 0.2, n), rng.uniform(0.35, 0.7, n))
    b = rng.uniform(0.6, 1.0, n)
    v = _OCTA_V[None, :, :] * (1 + 0.15 * rng.standard_normal((n, 6, 1)))
    v = v * (0.5 * d[:, None, None] * np.stack([np.ones(n), b, flat], axis=1)[:, None, :])
    yaw = rng.uniform(0, 2 * np.pi, n)
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    x, y = v[..., 0] * c - v[..., 1] * s, v[..., 0] * s + v[..., 1] * c
    # Ragged outline: grain density thins towards a noisy rim.
    th = rng.uniform(0, 2 * np.pi, n)
    rim = 1 + 0.25 * np.sin(3 * th + rng.uniform(0, 6.3)) + 0.1 * np.sin(7 * th + rng.uniform(0, 6.3))
    rr = radius_m * rim / 1.35 * np.sqrt(rng.random(n))
    cx, cy = rr * np.cos(th), rr * np.sin(th)
    z = v[..., 2] - (v[..., 2].min(axis=1, keepdims=True) * 0.6)  # sunk 40 % of their lower half
    verts = np.stack([x + cx[:, None], y + cy[:, None], z], axis=-1).reshape(-1, 3)
    faces = (_OCTA_F[None, :, :] + 6 * np.arange(n)[:, None, None]).reshape(-1, 3)
    col = (rng.integers(0, PALETTE_COLUMNS, n) + 0.5) / PALETTE_COLUMNS
    tex = np.column_stack([np.repeat(col, 6), rng.uniform(0.05, 0.95, 6 * n)])
    return verts, faces.astype(np.int32), tex, np.array([n])


def _mat(rng: np.random.Generator, radius_m: float) -> tuple[np.ndarray, np.ndarray]:
    """One thin irregular dome (bacterial mat, encrusting sponge or turf) whose rim dips into the sediment."""
    n_th = 20
    th = 2 * np.pi * np.arange(n_th) / n_th
    rim = 1 + sum(rng.uniform(0.05, 0.18) * np.sin(m * th + rng.uniform(0, 2 * np.pi)) for m in (2, 3))
    h = rng.uniform(0.004, 0.015)
    rings = [(0.6, 0.9), (1.0, -0.3)]  # (radius fraction, height fraction)
    verts = [np.array([[0.0, 0.0, h]])]
    for fr, hf in rings:
        r = radius_m * fr * rim
        verts.append(np.column_stack([r * np.cos(th), r * np.sin(th), np.full(n_th, hf * h)]))
    k = np.arange(n_th)
    faces = [np.column_stack([np.zeros(n_th, int), 1 + k, 1 + (k + 1) % n_th])]
    for ring in range(len(rings) - 1):
        a = 1 + ring * n_th + k
        b = 1 + ring * n_th + (k + 1) % n_th
        faces += [np.column_stack([a, a + n_th, b]), np.column_stack([b, a + n_th, b + n_th])]
    return np.vstack(verts), np.vstack(faces).astype(np.int32)


def biota_pattern(rng: np.random.Generator, radius_m: float) -> tuple[np.ndarray, ...]:
    """One biota patch: 1-6 mats of 0.1-0.45 m radius in a disc (mats and clumps come in groups at seeps)."""
    parts, area = [], 0.0
    for _ in range(int(rng.integers(1, 7))):
        r = float(rng.uniform(0.1, min(0.45, radius_m)))
        v, f = _mat(rng, r)
        rr = (radius_m - r) * np.sqrt(rng.random())
        th = rng.uniform(0, 2 * np.pi)
        v[:, :2] += [rr * np.cos(th), rr * np.sin(th)]
        v[:, 2] += 0.001 * len(parts)  # overlapping mats do not z-fight
        parts.append((v, f, _palette_uv(rng, len(v))))
        area += np.pi * r**2
    v, f, t = _merge(parts)
    return v, f, t, np.array([area])


# ---------------------------------------------------------------------------------------------- placement


def _plane_fit(terrain: TerrainGrid, xy: np.ndarray, radius_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(z at the centre, unit normal) of the least-squares plane through terrain heights over each disc."""
    ang = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    ring = np.concatenate(
        [[[0.0, 0.0]], 0.5 * np.column_stack([np.cos(ang), np.sin(ang)]), np.column_stack([np.cos(ang), np.sin(ang)])]
    )
    off = ring[None, :, :] * radius_m[:, None, None]
    pts = xy[:, None, :] + off
    z = terrain.height_m(pts[..., 0], pts[..., 1])
    a = np.stack([off[..., 0], off[..., 1], np.ones(off.shape[:2])], axis=-1)
    ata = np.einsum("gki,gkj->gij", a, a)
    atz = np.einsum("gki,gk->gi", a, z)
    sol = np.linalg.solve(ata, atz[..., None])[..., 0]
    n = np.column_stack([-sol[:, 0], -sol[:, 1], np.ones(len(xy))])
    return sol[:, 2], n / np.linalg.norm(n, axis=1, keepdims=True)


def _tilt_yaw_quat(normal: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """w x y z quaternions: yaw about z, then the tilt taking +z onto `normal`."""
    qy = np.column_stack([np.cos(yaw / 2), np.zeros_like(yaw), np.zeros_like(yaw), np.sin(yaw / 2)])
    axis = np.column_stack([-normal[:, 1], normal[:, 0], np.zeros(len(normal))])  # z x n
    s = np.linalg.norm(axis, axis=1)
    ang = np.arctan2(s, normal[:, 2])
    axis = axis / np.maximum(s, 1e-12)[:, None]
    qt = np.column_stack([np.cos(ang / 2), axis * np.sin(ang / 2)[:, None]])
    w1, v1 = qt[:, 0], qt[:, 1:]
    w2, v2 = qy[:, 0], qy[:, 1:]
    w = w1 * w2 - np.sum(v1 * v2, axis=1)
    v = w1[:, None] * v2 + w2[:, None] * v1 + np.cross(v1, v2)
    return np.column_stack([w, v])


CLUTTER_CELL_M = 50.0  # clutter is drawn cell by cell, this long along the truth frame, each cell from its own seed
# An item drawn in a cell reaches at most this far beyond the cell along (linear features are clipped to it; patches
# are a few metres across): a render model covering [lo, hi] draws the cells within this of it and keeps what reaches in.
CLUTTER_REACH_M = 50.0
CELL_CACHE = 16  # cells kept once drawn (a render tile of ~200 m with its reach needs ~7)


@dataclass
class _Pattern:
    """One kind's patch library: meshes [first, first + n) of the library, bounds and what each covers."""

    first: int
    radii: np.ndarray  # (n,) horizontal bound of each pattern
    covered: np.ndarray  # (n,) m2 of seabed each pattern covers
    tris: np.ndarray  # (n,) triangles of each pattern
    z_abs_m: np.ndarray  # (n,) largest |z| of each pattern's vertices (a tilt swings it out horizontally)
    cover: float  # area fraction asked for
    stream: int


@dataclass
class _Builder:
    """What one clutter cell draws into; `area` (a0, n0, la, ln) is the cell, `window` the along range items may span."""

    terrain: TerrainGrid
    route: Route
    profile: CableProfile
    sc: SceneConfig
    shallow: bool
    dens: ClutterDensities
    cable_tree: cKDTree
    cell: int = -1  # -1: the library (patterns, no placement)
    area: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    window: tuple[float, float] = (-np.inf, np.inf)
    route_idx: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # route samples in the cell
    meshes: list[ClutterMesh] = field(default_factory=list)
    materials: dict = field(default_factory=dict)
    textures: dict = field(default_factory=dict)
    g_mesh: list = field(default_factory=list)
    g_pos: list = field(default_factory=list)
    g_quat: list = field(default_factory=list)
    g_centre: list = field(default_factory=list)
    g_radius: list = field(default_factory=list)
    placed_m2: dict = field(default_factory=dict)  # kind -> seabed area covered by what was placed
    placed_tris: float = 0.0  # patch triangles placed (rocks, gravel, biota)

    def __post_init__(self) -> None:
        self.cable_r = 0.5 * self.sc.cable_diameter_m

    def rng(self, stream: int) -> np.random.Generator:
        """The library's generator of `stream`, or this cell's own (its draws depend on no other cell)."""
        if self.cell < 0:
            return np.random.default_rng([self.sc.seed, 0xC1A77E, stream])
        return np.random.default_rng([self.sc.seed, 0xC1A77E, stream, 0xCE11, self.cell])

    def field_rng(self, stream: int) -> np.random.Generator:
        """The patchiness field's generator: the same for every cell (one smooth field along the route)."""
        return np.random.default_rng([self.sc.seed, 0xC1A77E, stream, 0xF1E1D])

    @property
    def area_m2(self) -> float:
        return self.area[2] * self.area[3]

    def route_length_m(self) -> float:
        """Route length inside the cell (its samples times the sample spacing)."""
        return len(self.route_idx) * self.route.spacing_m

    def add_geoms(self, mesh_idx, pos, quat, centre, radius) -> None:
        self.g_mesh.append(np.asarray(mesh_idx, int).reshape(-1))
        self.g_pos.append(np.asarray(pos, float).reshape(-1, 3))
        self.g_quat.append(np.asarray(quat, float).reshape(-1, 4))
        self.g_centre.append(np.asarray(centre, float).reshape(-1, 2))
        self.g_radius.append(np.asarray(radius, float).reshape(-1))

    def library(
        self,
        kind: str,
        cover: float,
        make,
        n_patterns: int,
        palette_rgb: np.ndarray,
        stream: int,
        radius_m: tuple[float, float] = (0.5, 1.3),
        up_weight: float = 0.0,
    ) -> _Pattern | None:
        """The kind's patch patterns (meshes, palette texture and material), drawn once for the whole scene."""
        if cover <= 0:
            return None
        rng = self.rng(stream)
        tex = f"{kind}_palette"
        self.textures[tex] = _palette(rng, palette_rgb, 0.12)
        self.materials[tex] = ((1.0, 1.0, 1.0, 1.0), tex)
        first = len(self.meshes)
        radii, covered, tris, z_abs = [], [], [], []
        for p in range(n_patterns):
            radius = float(rng.uniform(*radius_m))
            v, f, t, info = make(rng, radius)
            covered.append(float(info[0]) if kind in ("rock", "biota") else np.pi * radius**2)
            nrm = _soften(vertex_normals(v, f), up_weight)
            self.meshes.append(_mesh(f"clutter_{kind}_{p:02d}", v, f, t, CLASS_ID[_CLASS_OF[kind]], tex, nrm))
            radii.append(float(np.max(np.linalg.norm(v[:, :2], axis=1))))
            tris.append(len(f))
            z_abs.append(float(np.max(np.abs(v[:, 2]))))
        return _Pattern(
            first, np.asarray(radii), np.asarray(covered), np.asarray(tris, float), np.asarray(z_abs), cover, stream
        )

    def place(self, kind: str, pat: _Pattern | None) -> None:
        """This cell's placements of the kind's patterns: Poisson over the cell, thinned by the patchiness field."""
        if pat is None:
            return
        rng = self.rng(pat.stream)
        n_mean = pat.cover * self.area_m2 / float(np.mean(pat.covered))
        xy = _candidates(rng, self.terrain, n_mean, self.area, self.field_rng(pat.stream))
        which = rng.integers(0, len(pat.radii), len(xy))
        bound = pat.radii[which]
        # Patches keep clear of the cable: what hides the cable is sediment, which the exposure accounts for.
        keep = self.cable_tree.query(xy)[0] > bound + self.cable_r + 0.02 if len(xy) else np.zeros(0, bool)
        xy, which, bound = xy[keep], which[keep], bound[keep]
        if len(xy):
            z, nrm = _plane_fit(self.terrain, xy, bound)
            quat = _tilt_yaw_quat(nrm, rng.uniform(0, 2 * np.pi, len(xy)))
            # Tilted by angle t onto the terrain, a vertex at height z moves up to |z| sin t horizontally.
            reach = bound + pat.z_abs_m[which] * np.hypot(nrm[:, 0], nrm[:, 1])
            self.add_geoms(pat.first + which, np.column_stack([xy, z]), quat, xy, reach)
        self.placed_m2[kind] = float(np.sum(pat.covered[which]))
        self.placed_tris += float(np.sum(pat.tris[which]))


_CLASS_OF = {"rock": "rock", "gravel": "gravel_shell", "biota": "biota"}
_PATCH_KINDS = ("rock", "biota", "gravel")


@dataclass
class _Cell:
    """One cell's clutter: geoms (mesh indices >= the library's size name the cell's own meshes) and tallies."""

    meshes: list[ClutterMesh]  # the cell's own meshes (linear features, rippled patches), one geom each
    materials: dict
    geom_mesh: np.ndarray
    geom_pos: np.ndarray
    geom_quat: np.ndarray
    geom_centre_xy: np.ndarray
    geom_radius_m: np.ndarray
    along_m: np.ndarray  # (G, 2) along range (truth frame) each geom's cull circle spans
    placed_m2: dict
    placed_tris: float
    counts: dict  # debris_items, scars, ripple_patches


class ClutterSource:
    """The clutter of a route, drawn cell by cell on demand (`CLUTTER_CELL_M` along), each cell from its own seed.

    A cell's content is a pure function of the seed, the cell index, the terrain, the route and the config, so
    it is the same whichever cells were drawn before and in whatever order: `gather(lo, hi)` (a render tile) and
    `whole()` (the whole scene) hold the same geoms wherever they overlap, in the same order. Only the patch
    library (a few dozen meshes) is drawn up front; memory follows the cells in use, not the route.
    """

    def __init__(self, route: Route, terrain: TerrainGrid, profile: CableProfile, sc: SceneConfig, shallow: bool):
        self.route, self.terrain, self.profile, self.sc, self.shallow = route, terrain, profile, sc, shallow
        self.densities = dens = resolve_densities(sc, shallow)
        self._tree = cKDTree(route.points_enu_m[:, :2])
        lib = _Builder(terrain, route, profile, sc, shallow, dens, self._tree)
        k = dens.rock_cover
        q = 1.79 + 0.152 / max(k, 1e-6)
        # Only rocks >= clutter_rock_min_m are meshes: their share of the area is k exp(-q D_min).
        rock_area = k * np.exp(-q * sc.clutter_rock_min_m)
        rock = lib.library(
            "rock",
            rock_area,
            lambda r, rad: rock_pattern(r, k, sc.clutter_rock_min_m, rad),
            N_ROCK_PATTERNS,
            _ROCK_RGB[shallow],
            1,
            (0.8, 2.0),
            0.3,
        )
        # Mats and encrusting patches are flat: their shading should not show the fan triangulation.
        biota = lib.library(
            "biota", dens.biota_cover, biota_pattern, N_BIOTA_PATTERNS, _BIOTA_RGB[shallow], 3, (0.6, 1.5), 20.0
        )

        def tri_m2(p: _Pattern | None) -> float:  # expected triangles per m2 of a kind's placements
            return 0.0 if p is None else p.cover * float(np.mean(p.tris)) / float(np.mean(p.covered))

        # Gravel grains are the bulk of the triangles: thin them to what is left of the budget.
        gravel_tri_full = dens.gravel_cover * len(_OCTA_F) * PATCH_INNER_COVER / (np.pi * GRAIN_MEAN_D2_M2 / 4)
        left = max(0.0, dens.triangles_per_m2 - tri_m2(rock) - tri_m2(biota))
        share = 1.0 if gravel_tri_full <= left else max(0.05, left / max(gravel_tri_full, 1e-9))
        gravel = lib.library(
            "gravel",
            dens.gravel_cover,
            lambda r, rad: gravel_pattern(r, rad, share),
            N_GRAVEL_PATTERNS,
            _GRAVEL_RGB[shallow],
            2,
            (0.4, 1.2),
            1.0,
        )
        self.gravel_grain_share = share
        self._patterns = {"rock": rock, "biota": biota, "gravel": gravel}
        self.library_meshes, self.library_materials, self.textures = lib.meshes, lib.materials, lib.textures
        a0, _n0, la, _ln = _terrain_area(terrain)
        self.n_cells = max(1, int(np.ceil(la / CLUTTER_CELL_M - 1e-9)))
        # Route samples by cell (debris across the route and scars start from a route sample in the cell).
        ra = terrain.frame.to_cable(route.points_enu_m[:, :2])[:, 0]
        cell_of = np.clip(np.floor((ra - a0) / CLUTTER_CELL_M).astype(np.int64), 0, self.n_cells - 1)
        self._route_order = np.argsort(cell_of, kind="stable")
        self._route_start = np.searchsorted(cell_of[self._route_order], np.arange(self.n_cells + 1))
        self._cells: OrderedDict[int, _Cell] = OrderedDict()
        self.cells_drawn = 0  # cells drawn so far (redraws after eviction included)

    def cell_range_m(self, c: int) -> tuple[float, float]:
        """Along range [lo, hi) (truth frame) of cell c."""
        a0, _n0, la, _ln = _terrain_area(self.terrain)
        return a0 + c * CLUTTER_CELL_M, min(a0 + (c + 1) * CLUTTER_CELL_M, a0 + la)

    def cells_reaching(self, lo: float, hi: float) -> range:
        """Cells whose items can reach into the along range [lo, hi]."""
        a0 = self.terrain.a0_m
        c0 = int(np.floor((lo - CLUTTER_REACH_M - a0) / CLUTTER_CELL_M)) if np.isfinite(lo) else 0
        c1 = int(np.floor((hi + CLUTTER_REACH_M - a0) / CLUTTER_CELL_M)) if np.isfinite(hi) else self.n_cells - 1
        return range(max(c0, 0), min(c1, self.n_cells - 1) + 1)

    def _builder(self, c: int) -> _Builder:
        lo, hi = self.cell_range_m(c)
        _a0, n0, _la, ln = _terrain_area(self.terrain)
        b = _Builder(self.terrain, self.route, self.profile, self.sc, self.shallow, self.densities, self._tree, c)
        b.area = (lo, n0, hi - lo, ln)
        b.window = (lo - CLUTTER_REACH_M, hi + CLUTTER_REACH_M)
        b.route_idx = np.sort(self._route_order[self._route_start[c] : self._route_start[c + 1]])
        b.meshes = list(self.library_meshes)
        return b

    def draw_cell(self, c: int, kinds: tuple[str, ...] | None = None) -> _Cell:
        """Draw cell c from scratch (no cache): every kind, or only `kinds` (each kind has its own stream)."""
        from auvsim.scene.linear import add_debris, add_ripples, add_scars

        want = (lambda k: True) if kinds is None else (lambda k: k in kinds)
        b = self._builder(c)
        for kind in _PATCH_KINDS:
            if want(kind):
                b.place(kind, self._patterns[kind])
        counts = {
            "ripple_patches": add_ripples(b) if want("ripples") else 0,
            "debris_items": add_debris(b) if want("debris") else 0,
            "scars": add_scars(b) if want("scars") else 0,
        }
        n_lib = len(self.library_meshes)
        g_mesh = np.concatenate(b.g_mesh) if b.g_mesh else np.zeros(0, int)
        centre = np.concatenate(b.g_centre) if b.g_centre else np.zeros((0, 2))
        radius = np.concatenate(b.g_radius) if b.g_radius else np.zeros(0)
        own = g_mesh[g_mesh >= n_lib]
        if not np.array_equal(own, np.arange(n_lib, len(b.meshes))):
            raise AssertionError("each of a cell's own clutter meshes is placed by exactly one geom, in order")
        along = self.terrain.frame.to_cable(centre)[:, 0] if len(centre) else np.zeros(0)
        return _Cell(
            meshes=b.meshes[n_lib:],
            materials={k: v for k, v in b.materials.items()},
            geom_mesh=g_mesh,
            geom_pos=np.concatenate(b.g_pos) if b.g_pos else np.zeros((0, 3)),
            geom_quat=np.concatenate(b.g_quat) if b.g_quat else np.zeros((0, 4)),
            geom_centre_xy=centre,
            geom_radius_m=radius,
            along_m=np.column_stack([along - radius, along + radius]),
            placed_m2=dict(b.placed_m2),
            placed_tris=b.placed_tris,
            counts=counts,
        )

    def cell(self, c: int) -> _Cell:
        """Cell c, drawn on first use and cached (least recently used out beyond CELL_CACHE cells)."""
        hit = self._cells.get(c)
        if hit is not None:
            self._cells.move_to_end(c)
            return hit
        got = self.draw_cell(c)
        self.cells_drawn += 1
        self._cells[c] = got
        while len(self._cells) > CELL_CACHE:
            self._cells.popitem(last=False)
        return got

    def gather(self, lo: float = -np.inf, hi: float = np.inf, kinds: tuple[str, ...] | None = None) -> Clutter:
        """A `Clutter` of the geoms whose cull circle reaches the along range [lo, hi], in the whole scene's order.

        With `kinds` the cells are drawn uncached and hold only those kinds (e.g. ('debris',) for the metal the
        cable tracker senses along the whole route, without meshing the rest).
        """
        n_lib = len(self.library_meshes)
        meshes = list(self.library_meshes)
        materials = dict(self.library_materials)
        parts: list[tuple] = []
        area = 0.0
        placed_m2 = dict.fromkeys(_PATCH_KINDS, 0.0)
        placed_tris = 0.0
        counts = {"ripple_patches": 0, "debris_items": 0, "scars": 0}
        for c in self.cells_reaching(lo, hi):
            cc = self.cell(c) if kinds is None else self.draw_cell(c, kinds)
            c_lo, c_hi = self.cell_range_m(c)
            area += (c_hi - c_lo) * self.terrain.extent_m[1]
            for k, v in cc.placed_m2.items():
                placed_m2[k] += v
            placed_tris += cc.placed_tris
            for k, v in cc.counts.items():
                counts[k] += v
            keep = (cc.along_m[:, 1] >= lo) & (cc.along_m[:, 0] <= hi)
            if not keep.any():
                continue
            gm = cc.geom_mesh.copy()
            own = keep & (gm >= n_lib)
            gm[own] = len(meshes) + np.arange(int(own.sum()))
            meshes += [cc.meshes[int(m) - n_lib] for m in cc.geom_mesh[own]]
            materials.update(cc.materials)
            parts.append(
                (gm[keep], cc.geom_pos[keep], cc.geom_quat[keep], cc.geom_centre_xy[keep], cc.geom_radius_m[keep])
            )
        cols = (
            list(zip(*parts, strict=True))
            if parts
            else [[np.zeros(0, int)], [np.zeros((0, 3))], [np.zeros((0, 4))], [np.zeros((0, 2))], [np.zeros(0)]]
        )
        area = max(area, 1e-9)
        return Clutter(
            meshes=meshes,
            materials=materials,
            textures=self.textures,
            geom_mesh=np.concatenate(cols[0]).astype(int),
            geom_pos=np.concatenate(cols[1]),
            geom_quat=np.concatenate(cols[2]),
            geom_centre_xy=np.concatenate(cols[3]),
            geom_radius_m=np.concatenate(cols[4]),
            densities=self.densities,
            stats={
                "triangles_per_m2": placed_tris / area,
                "gravel_grain_share": self.gravel_grain_share,
                **counts,
                **{f"{k}_area_fraction": v / area for k, v in placed_m2.items() if self._patterns[k] is not None},
            },
        )

    def whole(self) -> Clutter:
        """Every cell's clutter: the whole scene's (cells drawn uncached, so a long route holds one copy)."""
        return self.gather(kinds=_ALL_KINDS)


_ALL_KINDS = (*_PATCH_KINDS, "ripples", "debris", "scars")


def build_clutter(route: Route, terrain: TerrainGrid, profile: CableProfile, sc: SceneConfig, shallow: bool) -> Clutter:
    """All clutter of the scene, seeded from `sc.seed` (independent streams per kind and per cell)."""
    return ClutterSource(route, terrain, profile, sc, shallow).whole()


# ---------------------------------------------------------------------------------------------- cache

CLUTTER_VERSION = 3  # bump when the clutter code or its cache layout changes: old cache files then miss


def clutter_cache_key(route: Route, terrain: TerrainGrid, profile: CableProfile, sc: SceneConfig, shallow: bool) -> str:
    """Hash of everything the clutter depends on: version, seed, clutter knobs, route, terrain, cable axis."""

    h = hashlib.sha256()
    knobs = {
        f.name: getattr(sc, f.name)
        for f in dataclasses.fields(sc)
        if f.name.startswith(("clutter", "texture_ripple", "cable_diameter", "cable_fouling", "seed"))
    }
    h.update(json.dumps({"version": CLUTTER_VERSION, "shallow": shallow, **knobs}, sort_keys=True).encode())
    # Clutter drapes on the relief. Its fine cells are computed lazily, as a pure function of the terrain, the route
    # and these knobs: hash those, the refined cells and (for a change in the relief code) the first and last one.
    rel = terrain.relief
    relief: list[np.ndarray] = [np.zeros(0)]
    if rel is not None:
        rk = {
            f.name: getattr(sc, f.name)
            for f in dataclasses.fields(sc)
            if f.name.startswith(("relief", "scour", "transition"))
        }
        h.update(json.dumps({"relief_k": rel.k, **rk}, sort_keys=True).encode())
        ends = np.unique([0, len(rel.cells_ij) - 1]) if len(rel.cells_ij) else np.zeros(0, int)
        relief = [rel.cells_ij, np.asarray(route.buried_intervals_m, float), rel.fine(ends).z_m]
    for arr in (route.points_enu_m, terrain.z_m, profile.centre_enu_m, *relief):
        h.update(np.ascontiguousarray(arr, dtype=np.float64).tobytes())
    h.update(np.array([terrain.a0_m, terrain.n0_m, terrain.da_m, terrain.dn_m, *terrain.frame.origin_xy_m]).tobytes())
    h.update(np.array([terrain.frame.bearing_rad, route.seabed.ripple_wavelength_m, route.seabed.seed]).tobytes())
    return h.hexdigest()[:20]


# (cache member, ClutterMesh attribute, columns, dtype) of the packed mesh arrays.
_MESH_FIELDS = (
    ("mesh_v", "vertices", 3, np.float32),
    ("mesh_n", "normals", 3, np.float32),
    ("mesh_t", "texcoords", 2, np.float32),
    ("mesh_f", "faces", 3, np.int32),
)


def save_clutter(path: Path, key: str, c: Clutter) -> None:
    """Write `c` to an .npz atomically (a concurrent reader never sees half a file)."""

    arrays: dict[str, np.ndarray] = {
        "key": np.array(key),
        "meta": np.array(
            json.dumps(
                {
                    "meshes": [(m.name, m.class_id, m.material) for m in c.meshes],
                    "materials": {k: [list(v[0]), v[1]] for k, v in c.materials.items()},
                    "textures": list(c.textures),
                    "densities": vars(c.densities),
                    "stats": c.stats,
                }
            )
        ),
        "geom_mesh": c.geom_mesh,
        "geom_pos": c.geom_pos,
        "geom_quat": c.geom_quat,
        "geom_centre_xy": c.geom_centre_xy,
        "geom_radius_m": c.geom_radius_m,
    }
    # All meshes in four concatenated arrays (+ counts): one zip member each instead of four per mesh
    # (reading ~1300 members cost a third of a warm scene build).
    ms = c.meshes
    arrays["mesh_nv"] = np.array([len(m.vertices) for m in ms], np.int64)
    arrays["mesh_nf"] = np.array([len(m.faces) for m in ms], np.int64)
    for tag, attr, width, dtype in _MESH_FIELDS:
        parts = [np.asarray(getattr(m, attr), dtype).reshape(-1, width) for m in ms]
        arrays[tag] = np.concatenate(parts) if parts else np.zeros((0, width), dtype)
    for i, name in enumerate(c.textures):
        arrays[f"tex{i}"] = c.textures[name]
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_suffix(f".tmp{os.getpid()}.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, p)


def load_clutter(path: Path, key: str) -> Clutter:
    """Read a cache file; raises ValueError if it is unreadable, truncated or inconsistent."""

    try:
        with np.load(path, allow_pickle=False) as z:
            if str(z["key"]) != key:
                raise ValueError("key mismatch")
            meta = json.loads(str(z["meta"]))
            meshes = []
            nv, nf = np.asarray(z["mesh_nv"], np.int64), np.asarray(z["mesh_nf"], np.int64)
            packed = {tag: z[tag] for tag, *_ in _MESH_FIELDS}
            if not (len(nv) == len(nf) == len(meta["meshes"])):
                raise ValueError("mesh counts disagree with the mesh list")
            if len(packed["mesh_v"]) != nv.sum() or len(packed["mesh_f"]) != nf.sum():
                raise ValueError("packed mesh arrays are truncated")
            v_at, f_at = np.concatenate([[0], np.cumsum(nv)]), np.concatenate([[0], np.cumsum(nf)])
            for i, (name, cid, mat) in enumerate(meta["meshes"]):
                vs, fs = slice(v_at[i], v_at[i + 1]), slice(f_at[i], f_at[i + 1])
                v, n, t = packed["mesh_v"][vs], packed["mesh_n"][vs], packed["mesh_t"][vs]
                f = packed["mesh_f"][fs]
                ok = (
                    v.ndim == 2
                    and v.shape[1] == 3
                    and n.shape == v.shape
                    and t.shape == (len(v), 2)
                    and f.ndim == 2
                    and f.shape[1] == 3
                    and len(f) > 0
                    and f.min() >= 0
                    and f.max() < len(v)
                    and np.isfinite(v).all()
                )
                if not ok:
                    raise ValueError(f"mesh {i} is malformed")
                meshes.append(ClutterMesh(name, v, n, t, f, int(cid), mat))
            g_mesh = np.asarray(z["geom_mesh"], int)
            if len(g_mesh) and (g_mesh.min() < 0 or g_mesh.max() >= len(meshes)):
                raise ValueError("geom refers to a missing mesh")
            c = Clutter(
                meshes=meshes,
                materials={k: (tuple(v[0]), v[1]) for k, v in meta["materials"].items()},
                textures={name: z[f"tex{i}"] for i, name in enumerate(meta["textures"])},
                geom_mesh=g_mesh,
                geom_pos=z["geom_pos"],
                geom_quat=z["geom_quat"],
                geom_centre_xy=z["geom_centre_xy"],
                geom_radius_m=z["geom_radius_m"],
                densities=ClutterDensities(**meta["densities"]),
                stats=meta["stats"],
            )
            if not (
                len(c.geom_pos) == len(c.geom_quat) == len(c.geom_centre_xy) == len(c.geom_radius_m) == len(g_mesh)
            ):
                raise ValueError("geom arrays disagree in length")
    except (OSError, EOFError, KeyError, TypeError, json.JSONDecodeError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{type(exc).__name__}: {exc}") from None
    return c


def cached_clutter(
    route: Route, terrain: TerrainGrid, profile: CableProfile, sc: SceneConfig, shallow: bool, cache_dir: Path | None
) -> tuple[Clutter, bool]:
    """Clutter from `cache_dir` (keyed by `clutter_cache_key`) or built and stored; (clutter, hit)."""

    if cache_dir is None:
        return build_clutter(route, terrain, profile, sc, shallow), False
    key = clutter_cache_key(route, terrain, profile, sc, shallow)
    path = Path(cache_dir) / f"{route.name}-{key}.npz"
    if path.exists():
        try:
            return load_clutter(path, key), True
        except ValueError as exc:
            warnings.warn(f"clutter cache {path} is corrupt ({exc}); rebuilding it", CableCacheWarning, stacklevel=2)
    c = build_clutter(route, terrain, profile, sc, shallow)
    try:
        save_clutter(path, key, c)
    except OSError as exc:
        warnings.warn(
            f"clutter cache {path} not writable ({exc}); continuing without it", CableCacheWarning, stacklevel=2
        )
    return c, False


__all__ = ["Clutter", "ClutterMesh", "ClutterSource", "build_clutter", "cached_clutter", "resolve_densities"]
