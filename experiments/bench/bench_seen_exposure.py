"""Cost of the rippled-bed exposure (`surface_exposure`) on a 10 km route, against the rest of the truth build."""

from __future__ import annotations

import argparse
import time

import numpy as np

from auvsim.config import load_config
from auvsim.routes import Route, resample_polyline
from auvsim.scene.cable import cable_profile, surface_exposure
from auvsim.scene.terrain import build_terrain
from auvsim.seabed import Seabed


def main() -> None:
    argparse.ArgumentParser(description=__doc__).parse_args()
    s = np.linspace(0.0, 10_000.0, 201)
    pts = resample_polyline(np.column_stack([s, 30.0 * np.sin(s / 800.0), np.zeros_like(s)]), 0.1)
    route = Route("meander_10km", pts, np.array([[2000.0, 2600.0], [7000.0, 7100.0]]), 775.0, 3.0, seabed=Seabed(1))
    sc = load_config().scene
    t0 = time.process_time()
    terrain = build_terrain(route, sc)
    t1 = time.process_time()
    prof = cable_profile(route, terrain, sc, sc.seed)  # includes surface_exposure
    t2 = time.process_time()
    xy = route.points_enu_m[:, :2]
    top = prof.centre_enu_m[:, 2] + 0.5 * sc.cable_diameter_m - prof.surface_z_m - prof.mound_m
    surface_exposure(top, terrain, xy, prof.exposure, sc.cable_diameter_m)
    t3 = time.process_time()
    print(
        f"route samples {len(xy)}; CPU s: terrain {t1 - t0:.2f}, cable_profile {t2 - t1:.2f}, "
        f"surface_exposure alone {t3 - t2:.2f} ({(t3 - t2) / (t2 - t0):.2f} x terrain + profile); "
        f"relief cells cached after: {terrain.relief.cached_cells}"
    )


if __name__ == "__main__":
    main()
