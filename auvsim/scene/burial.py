"""Where the cable is buried: signed arc-length distance into the route's buried intervals."""

from __future__ import annotations

import numpy as np

from auvsim.routes import Route


def burial_distance_m(route: Route, arc_m: np.ndarray) -> np.ndarray:
    """Signed distance (m) into the nearest buried interval at each arc: positive inside, negative outside."""
    u = np.full(np.shape(arc_m), -np.inf)
    for a, b in route.buried_intervals_m:
        u = np.maximum(u, np.minimum(arc_m - a, b - arc_m))
    return u
