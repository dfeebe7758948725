"""Ground-truth labels from the segmentation render: cable mask, class map, centreline in pixels, buried fraction."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import mujoco
import numpy as np

from auvsim.camera.segmentation import SegIndex
from auvsim.metrics import points_in_quad
from auvsim.routes import Route
from auvsim.scene.classes import CLASS_ID, CLASS_NAMES, N_CLASSES, SEG_CLASSES, SegClass

__all__ = [
    "CLASS_ID",
    "CLASS_NAMES",
    "N_CLASSES",
    "SEG_CLASSES",
    "FrameLabels",
    "SegClass",
    "buried_fraction_in_footprint",
    "cable_mask",
    "centreline_px",
    "class_map",
    "indexed_labels",
    "make_labels",
    "visible_cable",
]

ExposureFn = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class FrameLabels:
    """Per-frame labels: visible-cable mask, its centreline (K, 2) (u, v) and the buried share under the footprint."""

    mask: np.ndarray  # (H, W) bool
    centreline_px: np.ndarray  # (K, 2)
    visible_px: int
    buried_fraction: float | None  # None when no cable lies under the footprint
    cable_in_footprint_m: float
    classes: np.ndarray | None = None  # (H, W) uint8 SEG_CLASSES ids, when the scene's geom_class was given

    @property
    def cable_visible(self) -> bool:
        return self.visible_px > 0


def cable_mask(segmentation: np.ndarray, cable_geom_ids: np.ndarray | list[int]) -> np.ndarray:
    """(H, W) True where a cable geom is the first surface hit."""
    ids = np.asarray(list(cable_geom_ids), np.int64)
    is_geom = segmentation[:, :, 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
    if not len(ids):
        return np.zeros(segmentation.shape[:2], bool)
    # One table lookup per pixel (np.isin sorts the whole frame: ~5x slower at 640x480).
    table = np.zeros(int(ids.max()) + 2, bool)
    table[ids[ids >= 0]] = True
    obj = np.clip(segmentation[:, :, 0], -1, len(table) - 1)  # -1 (background) reads the last, False, entry
    return is_geom & table[obj]


def class_map(segmentation: np.ndarray, geom_class: np.ndarray) -> np.ndarray:
    """(H, W) uint8 class id (`SEG_CLASSES`) of the first surface hit; 0 (seabed) where nothing was hit.

    `geom_class` is the scene's (ngeom,) table (`Scene.geom_class`): one lookup per pixel.
    """
    ids = segmentation[:, :, 0]
    is_geom = (segmentation[:, :, 1] == int(mujoco.mjtObj.mjOBJ_GEOM)) & (ids >= 0) & (ids < len(geom_class))
    table = np.asarray(geom_class, np.uint8)
    return np.where(is_geom, table[np.where(is_geom, ids, 0)], np.uint8(0)).astype(np.uint8)


def _lookup(index: np.ndarray, table: np.ndarray) -> np.ndarray:
    """table[index] for a uint8 (H, W) index and a (>= 256,) uint8 table, by cv2.LUT (~10x numpy's gather)."""
    if index.dtype == np.uint8:
        return cv2.LUT(index, np.ascontiguousarray(table[:256]))
    return table[index]


def indexed_labels(
    seg: SegIndex, cable_geom_ids: np.ndarray | list[int], geom_class: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray | None]:
    """(cable mask (H, W) bool, class map (H, W) uint8 or None) of an undecoded segmentation render.

    The same labels as `cable_mask` and `class_map` of `seg.decode()`, decided once per segment id (the
    rows of `seg.lut`) and then looked up per pixel.
    """
    objid, objtype = seg.lut[:, 0], seg.lut[:, 1]
    is_geom = objtype == int(mujoco.mjtObj.mjOBJ_GEOM)
    ids = np.asarray(list(cable_geom_ids), np.int64)
    cable_row = is_geom & np.isin(objid, ids[ids >= 0])
    mask = _lookup(seg.index, cable_row.astype(np.uint8)).view(bool)
    if geom_class is None:
        return mask, None
    table = np.asarray(geom_class, np.uint8)
    known = is_geom & (objid >= 0) & (objid < len(table))
    class_row = np.where(known, table[np.where(known, objid, 0)], np.uint8(0)).astype(np.uint8)
    return mask, _lookup(seg.index, class_row)


def centreline_px(mask: np.ndarray, step_px: float = 4.0, min_pixels: int = 10) -> np.ndarray:
    """(K, 2) (u, v) centre of the mask in bins along its principal axis; empty when too few pixels."""
    vs, us = np.nonzero(mask)
    if len(us) < min_pixels:
        return np.zeros((0, 2))
    pts = np.column_stack([us, vs]).astype(float)
    mean = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - mean, full_matrices=False)
    axis = vt[0]
    along = (pts - mean) @ axis
    bins = np.floor((along - along.min()) / step_px).astype(int)
    counts = np.bincount(bins)
    keep = counts > 0
    cu = np.bincount(bins, weights=pts[:, 0])[keep] / counts[keep]
    cv = np.bincount(bins, weights=pts[:, 1])[keep] / counts[keep]
    return np.column_stack([cu, cv])


def visible_cable(route: Route, exposure: ExposureFn | None = None, threshold: float = 0.5) -> np.ndarray:
    """(N,) bool per route sample: exposed enough to be seen (scene exposure >= threshold, else not buried)."""
    arc = route.arc_m
    if exposure is not None:
        return np.asarray(exposure(arc), float) >= threshold
    return ~route.is_buried(arc)


def buried_fraction_in_footprint(
    route: Route, quad_xy: np.ndarray, exposure: ExposureFn | None = None
) -> tuple[float | None, float]:
    """(buried share of the cable length inside the footprint or None, that length in metres)."""
    inside = points_in_quad(route.points_enu_m[:, :2], quad_xy)
    if not inside.any():
        return None, 0.0
    spacing = route.spacing_m
    vis = visible_cable(route, exposure)
    n = int(inside.sum())
    return float(np.sum(inside & ~vis) / n), n * spacing


def make_labels(
    segmentation: np.ndarray | SegIndex,
    cable_geom_ids: np.ndarray | list[int],
    route: Route | None = None,
    quad_xy: np.ndarray | None = None,
    exposure: ExposureFn | None = None,
    geom_class: np.ndarray | None = None,
) -> FrameLabels:
    """All labels of one frame (the buried fraction needs the route and the TRUE footprint; classes geom_class).

    `segmentation` is the decoded (H, W, 2) render or its `SegIndex` (same labels, fewer full-frame passes).
    """
    if isinstance(segmentation, SegIndex):
        mask, classes = indexed_labels(segmentation, cable_geom_ids, geom_class)
    else:
        mask = cable_mask(segmentation, cable_geom_ids)
        classes = class_map(segmentation, geom_class) if geom_class is not None else None
    frac, length = (None, 0.0)
    if route is not None and quad_xy is not None:
        frac, length = buried_fraction_in_footprint(route, quad_xy, exposure)
    return FrameLabels(mask, centreline_px(mask), int(mask.sum()), frac, length, classes)
