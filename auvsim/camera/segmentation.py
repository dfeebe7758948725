"""Segmentation renders decoded: MuJoCo's IDCOLOR pixels -> segment index -> (object id, object type)."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import mujoco
import numpy as np

__all__ = ["SegIndex", "decode_segmentation", "segmentation_index"]


@dataclass(frozen=True)
class SegIndex:
    """A segmentation render before decoding: per pixel an index into `lut`, whose rows are (object id, type).

    `index` is (H, W) uint8 when the scene has fewer than 255 geoms (the usual case once clutter is culled),
    else int32; `lut[0]` is the background (-1, -1). Per-pixel labels are a lookup of a per-row table
    (`labels.make_labels` takes this directly): cheaper than decoding to (H, W, 2) and looking up again.
    """

    index: np.ndarray
    lut: np.ndarray  # (N, 2) int32, N >= 256

    def decode(self) -> np.ndarray:
        """(H, W, 2) int32 (object id, object type); -1 where nothing was hit."""
        if self.index.dtype == np.uint8:  # cv2's two-channel table lookup: ~4x numpy's gather at 640x480
            return cv2.LUT(cv2.merge([self.index, self.index]), self.lut[:256].reshape(256, 1, 2))
        return self.lut[self.index]


def segmentation_index(rgb: np.ndarray, scene: mujoco.MjvScene) -> SegIndex:
    """The `SegIndex` of an IDCOLOR render of `scene` (top row first).

    MuJoCo writes segid + 1 as a 24-bit colour (red the low byte). Only the bytes that can be
    non-zero for this scene's geom count are widened: red alone below 255 geoms, red + green below 65535,
    all three above.
    """
    ngeom = scene.ngeom
    if ngeom < 255:
        seg = rgb[:, :, 0]  # skips widening all three channels (~7 ms a 640x480 frame here)
    elif ngeom < 65535:
        seg = np.minimum(rgb[:, :, 0].astype(np.int32) | (rgb[:, :, 1].astype(np.int32) << 8), ngeom)
    else:
        img = rgb.astype(np.int32)
        seg = np.minimum(img[:, :, 0] | (img[:, :, 1] << 8) | (img[:, :, 2] << 16), ngeom)
    lut = np.full((max(ngeom + 1, 256), 2), -1, np.int32)
    for g in scene.geoms[:ngeom]:
        if g.segid != -1:
            lut[g.segid + 1] = (g.objid, g.objtype)
    return SegIndex(np.ascontiguousarray(seg), lut)


def decode_segmentation(rgb: np.ndarray, scene: mujoco.MjvScene) -> np.ndarray:
    """(H, W, 2) int32 (object id, object type) from an IDCOLOR render of `scene`; -1 where nothing was hit."""
    return segmentation_index(rgb, scene).decode()
