"""Clutter mesh assets and placement candidates: what patches (clutter.py) and linear features (linear.py) share."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from auvsim.geometry.mesh import vertex_normals
from auvsim.scene.terrain import TerrainGrid

PIECE_LENGTH_M = 10.0  # linear features are cut into pieces this long (culling granularity)


@dataclass
class ClutterMesh:
    """One mesh asset: vertices (local frame for patches, world ENU for linear pieces)."""

    name: str
    vertices: np.ndarray  # (V, 3) float32
    normals: np.ndarray  # (V, 3) float32
    texcoords: np.ndarray  # (V, 2) float32
    faces: np.ndarray  # (F, 3) int32
    class_id: int
    material: str  # a key of Clutter.materials


def _mesh(name: str, v, f, t, class_id: int, material: str, normals: np.ndarray | None = None) -> ClutterMesh:
    n = vertex_normals(v, f) if normals is None else normals
    return ClutterMesh(
        name, v.astype(np.float32), n.astype(np.float32), t.astype(np.float32), f.astype(np.int32), class_id, material
    )


def _patchiness(rng: np.random.Generator, xy: np.ndarray) -> np.ndarray:
    """Smooth field in [0, 1] (mean ~0.5): clutter gathers in some areas and leaves others bare."""
    f = np.zeros(len(xy))
    for _ in range(6):
        k = 2 * np.pi / rng.uniform(8.0, 60.0)
        th = rng.uniform(0, np.pi)
        f += np.sin(k * (xy[:, 0] * np.cos(th) + xy[:, 1] * np.sin(th)) + rng.uniform(0, 2 * np.pi))
    return np.clip(0.5 + f / 6.0 * 1.2, 0.0, 1.0)


def _terrain_area(terrain: TerrainGrid) -> tuple[float, float, float, float]:
    la, ln = terrain.extent_m
    return terrain.a0_m, terrain.n0_m, la, ln


def _candidates(
    rng: np.random.Generator,
    terrain: TerrainGrid,
    n_mean: float,
    area: tuple[float, float, float, float] | None = None,
    field_rng: np.random.Generator | None = None,
) -> np.ndarray:
    """(N, 2) ENU points: Poisson with mean ~`n_mean` over `area` (a0, n0, la, ln in the truth frame; default the
    terrain), thinned by the patchiness field drawn from `field_rng` (default: from `rng`).

    A field generator seeded apart from the cell (the same field for every cell) makes the patchiness one smooth
    field over the whole route however the area is cut into cells.
    """
    a0, n0, la, ln = _terrain_area(terrain) if area is None else area
    n_cand = int(rng.poisson(2.0 * n_mean)) if n_mean > 0 else 0
    an = np.column_stack([a0 + la * rng.random(n_cand), n0 + ln * rng.random(n_cand)])
    xy = terrain.frame.to_world(an).reshape(-1, 2)
    if field_rng is None:
        field_rng = np.random.default_rng(rng.integers(2**32))
    return xy[rng.random(n_cand) < _patchiness(field_rng, xy)]
