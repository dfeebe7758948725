"""The share of the cable section above the seabed as drawn (rippled bed plus mound) at each route sample."""

from __future__ import annotations

import numpy as np

from auvsim.scene.terrain import TerrainGrid


def surface_exposure(
    top_above_m: np.ndarray, terrain: TerrainGrid, xy_enu_m: np.ndarray, exposure: np.ndarray, diameter_m: float
) -> np.ndarray | None:
    """(N,) share of the cable section above the rendered bed at each sample, or None where nothing differs.

    `top_above_m` is the cable top's height over the coarse bed plus mound (what `exposure` counts from); the
    relief (ripples, scour pits) moves the bed under the axis by `height_m - base_height_m`, and the mound is
    draped on that rippled bed (`mound_meshes`): a crest over the top hides the cable, a trough under a
    bookkeeping-buried sample shows it. One vectorised height query per route sample, at build time.
    """
    if terrain.relief is None:
        return None
    x, y = xy_enu_m[:, 0], xy_enu_m[:, 1]
    relief_m = terrain.height_m(x, y) - terrain.base_height_m(x, y)
    # Fine and coarse interpolation of the same plane differ by ~1e-16 m; a micrometre is far below the float32
    # resolution of the drawn vertices at these depths (~6e-5 m at 775 m), so the render cannot show less.
    moved = np.abs(relief_m) > 1e-6
    if not moved.any():
        return None
    # Samples the relief leaves alone keep their bookkeeping exposure bit for bit.
    return np.where(moved, np.clip((top_above_m - relief_m) / diameter_m, 0.0, 1.0), exposure)
