"""Which square cells of a plane hold any of a fixed point set: a cheap "certainly none here" test per box."""

from __future__ import annotations

import math

import numpy as np


class OccupiedCells:
    """The cells of side `cell_m` that contain at least one of `points_xy_m` (memory O(occupied cells)).

    `may_hold(lo, hi)` is False only when no point lies in the closed box [lo, hi]: a mission frame asks it
    before a k-d tree query, which costs ~20 us even when it finds nothing (most frames see no cable).
    """

    def __init__(self, points_xy_m: np.ndarray, cell_m: float = 2.0) -> None:
        if not cell_m > 0:
            raise ValueError(f"OccupiedCells: cell_m = {cell_m!r} must be > 0")
        self.cell_m = float(cell_m)
        xy = np.asarray(points_xy_m, float).reshape(-1, 2)
        keys = np.floor(xy / self.cell_m).astype(np.int64)
        self._cells = {(int(i), int(j)) for i, j in np.unique(keys, axis=0)} if len(keys) else set()

    def __len__(self) -> int:
        return len(self._cells)

    def may_hold(self, lo_x: float, lo_y: float, hi_x: float, hi_y: float) -> bool:
        """False when no point lies in [lo_x, hi_x] x [lo_y, hi_y]; True when one may (the cells overlap)."""
        c = self.cell_m
        i0, i1 = math.floor(lo_x / c), math.floor(hi_x / c)
        j0, j1 = math.floor(lo_y / c), math.floor(hi_y / c)
        if (i1 - i0 + 1) * (j1 - j0 + 1) > 4 * len(self._cells) + 64:
            return True  # a box larger than the point set's cells: not worth the scan
        cells = self._cells
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                if (i, j) in cells:
                    return True
        return False
