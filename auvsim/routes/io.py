"""Custom route import: CSV (x,y[,z] local or projected metres, lon,lat[,depth] degrees) and GeoJSON LineString, any EPSG CRS."""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

import numpy as np

from auvsim.config import RouteConfig
from auvsim.errors import RouteError
from auvsim.geodesy import WGS84, GeoReference, parse_crs, to_local_enu
from auvsim.geometry.polyline import arc_length, resample_polyline
from auvsim.routes.reference import reference_route
from auvsim.routes.route import Route
from auvsim.seabed import Seabed

# Sanity bounds of a route file (beyond them the file is wrong, not the cable):
# - local x, y beyond 10 000 km from the origin are not metres on one seabed (Earth's radius is 6371 km);
# - depths and z beyond 11 000 m are below the deepest ocean (Challenger Deep, ~10 935 m);
# - shorter than 5 m there is no search to plan (the camera footprint at the default 1.5 m altitude is
#   ~1.7 m wide and a zig-zag leg several metres long);
# - longer than 120 km the mission no longer fits this simulator: the mapper's graph grows with the stretch
#   observed (the unobserved rest is one factor), snapshots and logs with the route (mission/log.py), but the
#   scene is built whole; 120 km leaves room for a 100 km survey line whose meander adds ~1 %. Split a
#   longer cable into sections.
MAX_COORD_M = 1.0e7
MAX_DEPTH_M = 11000.0
MIN_ROUTE_LENGTH_M = 5.0
MAX_ROUTE_LENGTH_M = 120000.0


def _read_csv(path: Path) -> tuple[np.ndarray, str]:
    # utf-8-sig drops the byte-order mark spreadsheets write; splitlines() takes CRLF, LF and CR endings.
    text = path.read_text(encoding="utf-8-sig", errors="replace")
    rows = [r for r in csv.reader(line for line in text.splitlines() if line.strip() and not line.startswith("#"))]
    if not rows:
        raise RouteError(f"{path}: empty route file; expected a header x,y[,z] or lon,lat[,depth] and >= 2 rows")
    header = [h.strip().lower() for h in rows[0]]
    kinds = {("x", "y"): "local", ("x", "y", "z"): "local", ("lon", "lat"): "geo", ("lon", "lat", "depth"): "geo"}
    kind = kinds.get(tuple(header))
    if kind is None:
        raise RouteError(
            f"{path}: columns {','.join(header)!s} not understood; expected x,y[,z] (local metres) "
            "or lon,lat[,depth] (WGS84 degrees)"
        )
    data = []
    for i, r in enumerate(rows[1:], start=2):
        if len(r) != len(header):
            raise RouteError(f"{path}: line {i} has {len(r)} values, expected {len(header)} ({','.join(header)})")
        try:
            data.append([float(v) for v in r])
        except ValueError:
            raise RouteError(f"{path}: line {i} = {','.join(r)!r}: not numbers") from None
    return np.array(data, float).reshape(-1, len(header)), kind


def _read_geojson(path: Path) -> tuple[np.ndarray, str, str | None]:
    try:
        doc = json.loads(path.read_text(encoding="utf-8-sig"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise RouteError(f"{path}: not valid JSON ({exc.__class__.__name__})") from None
    crs = (doc.get("crs") or {}).get("properties", {}).get("name") if isinstance(doc, dict) else None
    if crs is not None and not isinstance(crs, str):
        raise RouteError(f"{path}: crs name {crs!r} is not a string; expected e.g. urn:ogc:def:crs:EPSG::32630")
    geom = doc
    if isinstance(doc, dict) and doc.get("type") == "FeatureCollection":
        feats = doc.get("features") or []
        if len(feats) != 1:
            raise RouteError(f"{path}: FeatureCollection with {len(feats)} features; expected exactly one LineString")
        geom = feats[0]
    if isinstance(geom, dict) and geom.get("type") == "Feature":
        geom = geom.get("geometry")
    if not isinstance(geom, dict) or geom.get("type") != "LineString":
        kind = geom.get("type") if isinstance(geom, dict) else type(geom).__name__
        raise RouteError(f"{path}: geometry type {kind!r}; expected a LineString")
    coords = geom.get("coordinates") or []
    try:
        arr = np.array([[float(v) for v in c[:3]] + [0.0] * (3 - len(c[:3])) for c in coords], float).reshape(-1, 3)
    except (TypeError, ValueError):
        raise RouteError(f"{path}: coordinates must be [lon, lat(, elevation)] numbers") from None
    # GeoJSON's third coordinate is elevation (up); a depth is its negative.
    arr[:, 2] = -arr[:, 2]
    return arr, "geo", crs


def _check_polyline(path: Path, xy: np.ndarray) -> None:
    if len(xy) < 2:
        raise RouteError(f"{path}: {len(xy)} point(s); a route needs at least 2")
    if not np.all(np.isfinite(xy)):
        row = int(np.argwhere(~np.isfinite(xy))[0, 0])
        raise RouteError(f"{path}: point {row} is not finite (NaN or inf)")
    far = np.abs(xy).max(axis=1)
    if far.max() > MAX_COORD_M:
        row = int(np.argmax(far))
        raise RouteError(
            f"{path}: point {row} lies {far[row]:.3g} m from the origin, beyond {MAX_COORD_M:.0e} m; "
            "x,y columns are local metres (use a lon,lat header for degrees)"
        )
    step = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    if np.any(step < 1e-6):
        i = int(np.argmax(step < 1e-6))
        raise RouteError(f"{path}: points {i} and {i + 1} are duplicates; remove repeated points")
    length = float(step.sum())
    if length < MIN_ROUTE_LENGTH_M:
        raise RouteError(
            f"{path}: the route is {length:.3g} m long; a route must be at least {MIN_ROUTE_LENGTH_M:g} m "
            "(are the coordinates in metres?)"
        )
    if length > MAX_ROUTE_LENGTH_M:
        raise RouteError(
            f"{path}: the route is {length / 1000:.1f} km long; this simulator takes routes up to "
            f"{MAX_ROUTE_LENGTH_M / 1000:g} km: split it into sections"
        )
    # A route that loops back on itself breaks along-axis correspondence (paper II-A).
    crossing = _first_crossing(xy)
    if crossing is not None:
        raise RouteError(
            f"{path}: the route crosses itself (segment {crossing[0]} meets segment {crossing[1]}); "
            "split it into sections that do not loop back"
        )
    from auvsim.cable_frame import CableFrame

    along = CableFrame.from_points(xy).to_cable(xy)[:, 0]
    back = np.maximum.accumulate(along) - along
    if back.max() > max(2.0, 0.02 * (along.max() - along.min())):
        raise RouteError(
            f"{path}: the route turns back along its main axis by {back.max():.1f} m; "
            "along-axis correspondence needs a route that does not loop back: split it into sections"
        )


def _first_crossing(xy: np.ndarray) -> tuple[int, int] | None:
    """The first pair (i, k), k > i + 1, of segments that properly cross, or None; O(N log N).

    Two crossing segments have midpoints closer than the longer segment, so only the midpoint pairs a
    k-d tree finds within the longest segment length are tested (not all N^2 pairs). Segments longer
    than the median are first cut into pieces no longer than it: one long segment among short ones
    would otherwise make every point a neighbour of hundreds (a 40 m segment in a 1e6-point file at
    0.1 m asked for ~10^8 pairs).
    """
    from scipy.spatial import cKDTree

    a, b = xy[:-1], xy[1:]
    if len(a) < 3:
        return None
    seg_len = np.linalg.norm(b - a, axis=1)
    # Pieces no shorter than 1e-6 of the route (at most ~1e6 of them), else the median segment.
    piece = max(float(np.median(seg_len)), float(seg_len.sum()) * 1e-6)
    n_pieces = np.maximum(np.ceil(seg_len / piece).astype(np.int64), 1)
    owner = np.repeat(np.arange(len(a)), n_pieces)
    first = np.concatenate([[0], np.cumsum(n_pieces)[:-1]])
    k = np.arange(len(owner)) - first[owner]
    t0, t1 = k / n_pieces[owner], (k + 1) / n_pieces[owner]
    d = (b - a)[owner]
    pa, pb = a[owner] + t0[:, None] * d, a[owner] + t1[:, None] * d
    mid = 0.5 * (pa + pb)
    reach = float((seg_len / n_pieces).max())
    pairs = cKDTree(mid).query_pairs(reach * (1 + 1e-9), output_type="ndarray")
    if len(pairs) == 0:
        return None
    pairs = pairs[np.abs(owner[pairs[:, 0]] - owner[pairs[:, 1]]) > 1]
    if len(pairs) == 0:
        return None
    hit = _segments_cross(pa[pairs[:, 0]], pb[pairs[:, 0]], pa[pairs[:, 1]], pb[pairs[:, 1]])
    if not hit.any():
        return None
    seg = np.sort(owner[pairs[hit]], axis=1)
    first_pair = seg[np.lexsort((seg[:, 1], seg[:, 0]))[0]]
    return int(first_pair[0]), int(first_pair[1])


def _segments_cross(p1: np.ndarray, p2: np.ndarray, q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    def orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
        return (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0])

    d1, d2 = orient(q1, q2, p1), orient(q1, q2, p2)
    d3, d4 = orient(p1, p2, q1), orient(p1, p2, q2)
    return (d1 * d2 < 0) & (d3 * d4 < 0)


def load_route_file(
    file: str | Path,
    *,
    burial_intervals_m: list | None = None,
    depth_m: float = 775.0,
    initial_uncertainty_m: float = 77.5,
    spacing_m: float = 0.1,
    seed: int = 0,
    crs: str = "",
) -> Route:
    """Load a user route; z from the file is ignored in favour of the seabed model when absent.

    `crs` (route.crs) names the coordinates' CRS for a file that does not: lon,lat columns default to
    WGS84, GeoJSON to its `crs` member or else CRS84, x,y columns are local metres unless `crs` is given
    (then easting, northing or lon, lat of that CRS). The route keeps its `GeoReference` to export results.
    """
    path = Path(file)
    if not path.is_file():
        raise RouteError(f"route.file = {str(path)!r}: file not found")
    suffix = path.suffix.lower()
    user_crs = parse_crs(crs) if crs.strip() else None
    if suffix in (".geojson", ".json"):
        raw, kind, file_crs = _read_geojson(path)
        third_is_depth = True  # the reader negated GeoJSON's elevation
        if file_crs is not None:
            named = parse_crs(file_crs, field=f"{path}: crs")
            if user_crs is not None and not user_crs.equals(named):
                raise RouteError(
                    f"route.crs = {crs!r} disagrees with the crs {file_crs!r} of {path}; leave route.crs empty "
                    "or make them the same"
                )
            user_crs = named
        user_crs = user_crs or parse_crs(WGS84)
    elif suffix in (".csv", ".txt"):
        raw, kind = _read_csv(path)
        third_is_depth = kind == "geo"  # lon,lat,depth; x,y,z has z up
        if kind == "geo":
            user_crs = user_crs or parse_crs(WGS84)
            if not user_crs.is_geographic:
                raise RouteError(
                    f"route.crs = {crs!r} is projected but {path} has lon,lat columns; name the columns x,y "
                    "for easting, northing or give a geographic CRS"
                )
        elif user_crs is not None:
            kind = "geo"
    else:
        raise RouteError(f"route.file = {str(path)!r}: unknown format {suffix!r}; expected .csv or .geojson")
    if not np.all(np.isfinite(raw)):
        row = int(np.argwhere(~np.isfinite(raw))[0, 0])
        raise RouteError(f"{path}: point {row} is not finite (NaN or inf)")
    if raw.shape[1] > 2 and len(raw) and np.abs(raw[:, 2]).max() > MAX_DEPTH_M:
        row = int(np.argmax(np.abs(raw[:, 2])))
        raise RouteError(
            f"{path}: point {row} has depth/z {raw[row, 2]:.3g} m, beyond the deepest ocean ({MAX_DEPTH_M:g} m)"
        )
    geo: GeoReference | None = None
    if kind == "geo" and len(raw):
        if user_crs.is_geographic and (np.abs(raw[:, 1]).max() > 90 or np.abs(raw[:, 0]).max() > 180):
            raise RouteError(
                f"{path}: longitude/latitude out of range; expected degrees (lon in [-180, 180], lat in [-90, 90])"
            )
        xy_enu, geo = to_local_enu(raw[:, 0], raw[:, 1], user_crs, str(path))
        z = np.zeros(len(raw))
        if raw.shape[1] > 2:
            z = -raw[:, 2] if third_is_depth else raw[:, 2]
        xyz = np.column_stack([xy_enu, z])
    else:
        xyz = raw
    xy = xyz[:, :2]
    _check_polyline(path, xy)
    centre = xy.mean(axis=0)
    xy = xy - centre  # local frame centred on the route keeps numbers small
    if geo is not None:
        geo = dataclasses.replace(geo, offset_enu_m=(float(centre[0]), float(centre[1])))
    has_z = raw.shape[1] > 2 and np.ptp(xyz[:, 2]) > 0
    seabed = Seabed(seed=seed, relief_amplitude_m=0.0 if has_z else 0.4)
    fine = resample_polyline(np.column_stack([xy, xyz[:, 2] - xyz[:, 2].mean()]) if has_z else xy, spacing_m * 0.999)
    z = fine[:, 2] if has_z else seabed.height_m(fine[:, 0], fine[:, 1])
    pts = np.column_stack([fine[:, :2], z])
    length = float(arc_length(pts[:, :2])[-1])
    buried = np.array(burial_intervals_m or [], float).reshape(-1, 2)
    if len(buried) and buried.max() > length + 1e-6:
        raise RouteError(
            f"route.burial_intervals_m: interval ends at {buried.max():.1f} m, past the route length {length:.1f} m"
        )
    order = np.argsort(buried[:, 0])
    buried = buried[order]
    if len(buried) > 1 and np.any(buried[1:, 0] < buried[:-1, 1]):
        raise RouteError("route.burial_intervals_m: intervals overlap; give disjoint [start, end] ranges")
    return Route(
        name=path.stem,
        points_enu_m=pts,
        buried_intervals_m=buried,
        depth_m=float(depth_m),
        initial_uncertainty_m=float(initial_uncertainty_m),
        seabed=seabed,
        geo=geo,
    )


# RouteConfig knobs that only a route file reads.
CUSTOM_ROUTE_KNOBS = ("crs", "burial_intervals_m", "depth_m", "initial_uncertainty_m")


def check_reference_route_knobs(cfg: RouteConfig) -> None:
    """Refuse custom-route knobs set without route.file: a reference path ignores them.

    A value left set would silently change nothing: a user who forgot route.file would run the default
    reference path believing it to be their own route.
    """
    if cfg.file:
        return
    default = RouteConfig()
    for name in CUSTOM_ROUTE_KNOBS:
        value = getattr(cfg, name)
        if value != getattr(default, name):
            raise RouteError(
                f"route.{name} = {value!r}: applies to a custom route only, and route.file is empty; "
                f"set route.file too, or leave route.{name} at {getattr(default, name)!r} for reference path {cfg.path}"
            )


def route_from_config(cfg: RouteConfig) -> Route:
    """The reference route `cfg.path`, or the user's route file when `cfg.file` is set."""
    if cfg.file:
        return load_route_file(
            cfg.file,
            burial_intervals_m=cfg.burial_intervals_m,
            depth_m=cfg.depth_m,
            initial_uncertainty_m=cfg.initial_uncertainty_m or 0.1 * cfg.depth_m,
            spacing_m=cfg.sample_spacing_m,
            seed=cfg.seed,
            crs=cfg.crs,
        )
    check_reference_route_knobs(cfg)
    return reference_route(cfg.path, cfg.seed, cfg.bend_radius_m, cfg.sample_spacing_m)
