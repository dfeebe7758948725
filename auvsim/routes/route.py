"""Route and prior-map data: the ground-truth cable polyline and the uncertain prior map the mission starts from."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from auvsim.cable_frame import CableFrame
from auvsim.geometry.intervals import complement_intervals, union_intervals
from auvsim.geometry.polyline import arc_length, curvature_per_m
from auvsim.seabed import Seabed

if TYPE_CHECKING:
    from auvsim.geodesy import GeoReference


@dataclass(frozen=True)
class Route:
    """Ground-truth cable: seabed-contact polyline (ENU metres) and buried arc-length intervals."""

    name: str
    points_enu_m: np.ndarray  # (N, 3); z is the seabed surface under the cable
    buried_intervals_m: np.ndarray  # (K, 2) arc-length [start, end) from the first point
    depth_m: float
    initial_uncertainty_m: float  # 3-sigma half-width of the prior
    seabed: Seabed = field(default_factory=Seabed)
    path_id: int | None = None
    geo: GeoReference | None = None  # where the local frame lies on the Earth (route files in a CRS)

    @cached_property
    def arc_m(self) -> np.ndarray:
        """Cumulative arc length of the polyline (cached: the route is immutable)."""
        return arc_length(self.points_enu_m[:, :2])

    @cached_property
    def spacing_m(self) -> float:
        """Median sample spacing of the polyline."""
        return float(np.median(np.diff(self.arc_m)))

    @property
    def length_m(self) -> float:
        return float(self.arc_m[-1])

    @cached_property
    def truth_frame(self) -> CableFrame:
        return CableFrame.from_points(self.points_enu_m[:, :2])

    @property
    def along_length_m(self) -> float:
        """Extent of the route along its own regression axis (Table I's 'along length')."""
        a = self.truth_frame.to_cable(self.points_enu_m[:, :2])[:, 0]
        return float(a.max() - a.min())

    @property
    def buried_fraction(self) -> float:
        return float(np.sum(self.buried_intervals_m[:, 1] - self.buried_intervals_m[:, 0]) / self.length_m)

    @property
    def exposed_intervals_m(self) -> np.ndarray:
        return complement_intervals(self.buried_intervals_m, 0.0, self.length_m)

    def is_buried(self, arc_m: np.ndarray) -> np.ndarray:
        s = np.asarray(arc_m, float)
        # A search over the merged intervals, not a pass per interval: O(N log K) (100 km: K ~ 4000).
        iv = union_intervals(self.buried_intervals_m)
        if not len(iv):
            return np.zeros(s.shape, bool)
        i = np.searchsorted(iv[:, 0], s, side="right") - 1
        return (i >= 0) & (s < iv[np.maximum(i, 0), 1])

    @property
    def min_bend_radius_m(self) -> float:
        k = curvature_per_m(self.points_enu_m[:, :2])
        return float(1.0 / k.max()) if k.max() > 0 else float("inf")


@dataclass(frozen=True)
class PriorMap:
    """The uncertain prior map: points (ENU metres), per-node 1-sigma, and its cable frame."""

    points_enu_m: np.ndarray  # (M, 2)
    sigma_m: np.ndarray  # (M,) lateral 1-sigma per node
    frame: CableFrame
    level: str
    displacement_m: float  # signed mean lateral offset applied (truth frame normal)
    initial_uncertainty_m: float
    # The prior model's statement of its own error (auvsim/routes/prior.py), for a mapper that should believe it:
    # the 1-sigma of the offset shared by the whole route, the per-node 1-sigma of the rest, and the
    # along-route e-folding correlation length of that rest. None: not stated (the mapper's config decides).
    offset_sigma_m: float | None = None
    local_sigma_m: np.ndarray | None = None  # (M,)
    correlation_m: float | None = None
    # The same statement for a mapper that models the prior's rotation as a variable (mapper.prior_registration
    # rigid): the rotation's 1-sigma [rad] about the prior's centre, and the local error less the rotation
    # (1-sigma per node, e-folding length). None: not stated.
    rotation_sigma_rad: float | None = None
    shape_sigma_m: float | None = None
    shape_correlation_m: float | None = None
