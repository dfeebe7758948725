"""Cable tube meshes resting on (or sunk into) the rendered terrain, split into chunks, with an on-disk cache."""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from auvsim.config import SceneConfig
from auvsim.geometry.mesh import vertex_normals
from auvsim.routes import Route
from auvsim.scene.burial import burial_distance_m
from auvsim.scene.terrain import SURFACE_EPS_M, TerrainGrid

MESH_VERSION = 2  # bump when the geometry code changes: old cache files then miss


class CableCacheWarning(UserWarning):
    """A cached cable mesh file was unreadable or inconsistent and has been rebuilt."""


@dataclass(frozen=True)
class CableProfile:
    """Per-sample cable geometry along the route (samples of `route.points_enu_m`)."""

    arc_m: np.ndarray  # (N,)
    centre_enu_m: np.ndarray  # (N, 3) tube axis
    surface_z_m: np.ndarray  # (N,) coarse bed z under the axis (the rendered bed, except over a scour pit)
    exposure: np.ndarray  # (N,) visible fraction of the section height: 1 exposed, 0 under the sediment
    mound_m: np.ndarray | None = None  # (N,) sediment mound height over the flat terrain on the axis
    berm_m: np.ndarray | None = None  # (N,) scour berm height beside the axis (exposed side of transitions)


@dataclass(frozen=True)
class CableMeshes:
    """One tube mesh per chunk (world ENU vertices, float32) and the chunk arc ranges."""

    vertices: list[np.ndarray]  # each (V, 3) float32
    normals: list[np.ndarray]  # each (V, 3) float32
    faces: list[np.ndarray]  # each (F, 3) int32
    chunk_arc_m: np.ndarray  # (n_chunks, 2)


def _smooth_noise(rng: np.random.Generator, arc_m: np.ndarray, corr_m: float) -> np.ndarray:
    """Smooth noise in [-1, 1] along the arc (random sinusoids of ~corr_m wavelength)."""
    lam = rng.uniform(corr_m, 3 * corr_m, 4)
    ph = rng.uniform(0, 2 * np.pi, 4)
    s = np.sum(np.sin(2 * np.pi * arc_m[:, None] / lam[None, :] + ph[None, :]), axis=1)
    return s / 4.0


def mound_profile(route: Route, cfg: SceneConfig, arc_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(mound, scour berm) heights in m at each arc, from the burial geometry alone (no randomness).

    The mound rises across each transition zone, as the ramp of the buried share does, to
    `mound_height_diameters` cable diameters where the cable is fully under, and flattens over one
    transition length further in (sediment heaped where the cable enters the seabed, then settled).
    Scour berms flank the exposed cable for `scour_length_m` before each transition, highest next to it
    (the scour pit between them is terrain relief: scene/relief.py).
    """
    u = burial_distance_m(route, arc_m)
    t = cfg.transition_length_m
    d = cfg.cable_diameter_m
    ramp = np.clip(0.5 + u / t, 0.0, 1.0) if t > 0 else (u > 0).astype(float)
    settle = np.exp(-np.maximum(0.0, u - 0.5 * t) / max(t, 0.5))
    mound = cfg.mound_height_diameters * d * ramp * settle
    if cfg.scour_length_m > 0:
        before = np.clip(1.0 - (-0.5 * t - u) / cfg.scour_length_m, 0.0, 1.0) * (u < -0.5 * t)
    else:
        before = np.zeros_like(u)
    berm = cfg.scour_berm_diameters * d * before
    return mound, berm


def burial_profile(
    route: Route, cfg: SceneConfig, rng: np.random.Generator, arc_m: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Exposure (0..1) and sink depth of the cable bottom below the surface (m) at each arc.

    Each buried interval [a, b) gets a transition zone of `transition_length_m` centred on a and on
    b, where the visible fraction ramps 1 -> 0 with intermittent ups and downs; past the zone the
    cable keeps sinking until `burial_cover_diameters` of sediment lie over its top.
    """
    s = route.arc_m if arc_m is None else np.asarray(arc_m, float)
    d = cfg.cable_diameter_m
    t = cfg.transition_length_m
    u = burial_distance_m(route, s)  # signed distance into the nearest buried interval (positive inside)
    if t > 0:
        base = np.clip(0.5 - u / t, 0.0, 1.0)
    else:
        base = (u <= 0).astype(float)
    wig = cfg.transition_wiggle * np.sin(np.pi * base) * _smooth_noise(rng, s, max(0.1, 0.3 * t))
    exposure = np.clip(base + wig, 0.0, 1.0)
    exposure = np.where((base <= 0.0) | (base >= 1.0), base, exposure)
    sink = (1.0 - exposure) * d
    deep_len = max(0.25 * t, 0.05)
    extra = np.clip((u - 0.5 * t) / deep_len, 0.0, 1.0) * cfg.burial_cover_diameters * d
    return exposure, sink + extra


def cable_profile(route: Route, terrain: TerrainGrid, cfg: SceneConfig, seed: int) -> CableProfile:
    """The tube axis: bottom on the rendered terrain where exposed, sunk below it where buried.

    Where a sediment mound covers the cable the cable sinks into the flat terrain by that much less,
    so the share of the section above the local surface (terrain plus mound) is still `exposure`:
    what the render shows and what the oracle reads agree.
    """
    rng = np.random.default_rng([seed, 0xCAB7E])
    xy = route.points_enu_m[:, :2]
    arc = route.arc_m
    # The coarse bed, not the relief: the cable lies at the rippled bed's mean level (crests partly bury it,
    # troughs pass under it), and over a scour pit it free-spans.
    surf = terrain.base_height_m(xy[:, 0], xy[:, 1])
    exposure, sink = burial_profile(route, cfg, rng, arc)
    mound, berm = mound_profile(route, cfg, arc)
    r = 0.5 * cfg.cable_diameter_m
    centre = np.column_stack([xy, surf + r - sink + mound])
    return CableProfile(arc_m=arc, centre_enu_m=centre, surface_z_m=surf, exposure=exposure, mound_m=mound, berm_m=berm)


def _ring_frames(centre: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Side and up unit vectors at each axis point (side horizontal, so ring vertex 0 is the bottom)."""
    tan = np.gradient(centre, axis=0)
    tan /= np.maximum(np.linalg.norm(tan, axis=1, keepdims=True), 1e-12)
    side = np.cross(np.array([0.0, 0.0, 1.0]), tan)
    side /= np.maximum(np.linalg.norm(side, axis=1, keepdims=True), 1e-12)
    up = np.cross(tan, side)
    return side, up


def chunk_bounds(arc_m: np.ndarray, chunk_length_m: float) -> list[tuple[int, int]]:
    """Index ranges [i0, i1] (inclusive, neighbours share the end sample) of ~chunk_length_m chunks."""
    total = float(arc_m[-1])
    n_chunks = max(1, int(round(total / chunk_length_m)))
    edges = np.searchsorted(arc_m, np.linspace(0.0, total, n_chunks + 1))
    edges[0], edges[-1] = 0, len(arc_m) - 1
    out = []
    for i0, i1 in itertools.pairwise(edges):
        if i1 > i0:
            out.append((int(i0), int(i1)))
    return out


def tube_rings(centre: np.ndarray, radius_m: float, segments: int) -> tuple[np.ndarray, np.ndarray]:
    """(N, segments, 3) ring vertices and outward normals of a circular tube swept along `centre`."""
    side, up = _ring_frames(centre)
    phi = -0.5 * np.pi + 2 * np.pi * np.arange(segments) / segments  # k = 0 points straight down
    radial = np.cos(phi)[None, :, None] * side[:, None, :] + np.sin(phi)[None, :, None] * up[:, None, :]
    return centre[:, None, :] + radius_m * radial, radial


def ring_faces(n_rings: int, segments: int) -> np.ndarray:
    """Outward-facing triangles joining consecutive rings, (n_rings - 1, segments, 2, 3) indices."""
    i = np.arange(n_rings - 1)[:, None] * segments
    k = np.arange(segments)[None, :]
    a, b = i + k, i + (k + 1) % segments
    c, d = a + segments, b + segments
    return np.stack([np.stack([a, b, c], -1), np.stack([b, d, c], -1)], axis=2)


def _cap(centre: np.ndarray, at: int, ring_first: int, segments: int, outward: np.ndarray, centre_index: int):
    fan = np.column_stack([np.full(segments, centre_index), ring_first + np.arange(segments)])
    fan = np.column_stack([fan, np.roll(fan[:, 1], -1)])
    # Winding so the fan faces along `outward` (the ring runs counter-clockwise about the tangent).
    return (
        fan
        if float(np.dot(outward, centre[min(at + 1, len(centre) - 1)] - centre[max(at - 1, 0)])) > 0
        else fan[:, ::-1]
    )


def close_route_ends(
    centre: np.ndarray,
    v: np.ndarray,
    n: np.ndarray,
    f: np.ndarray,
    chunk: int,
    n_chunks: int,
    last_ring: int,
    segments: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Chunk `chunk`'s (vertices, normals, faces) with a fan cap over the route's first / last ring if it holds one.

    A real cable end is sealed; joints between chunks stay open and shared. `last_ring` is the chunk's last ring
    (its ring count - 1); each cap adds its centre vertex (normal along the outward tangent) after `v`.
    """
    ends = []
    if chunk == 0:
        ends.append((0, 0, -1.0))
    if chunk == n_chunks - 1:
        ends.append((len(centre) - 1, last_ring * segments, 1.0))
    caps_v, caps_n, caps_f = [], [], []
    for at, ring_first, sign in ends:
        tan = centre[min(at + 1, len(centre) - 1)] - centre[max(at - 1, 0)]
        out = sign * tan / max(np.linalg.norm(tan), 1e-12)
        caps_f.append(_cap(centre, at, ring_first, segments, out, len(v) + len(caps_v)))
        caps_v.append(centre[at])
        caps_n.append(out)
    if not caps_v:
        return v, n, f
    return np.vstack([v, np.asarray(caps_v)]), np.vstack([n, np.asarray(caps_n)]), np.vstack([f, *caps_f])


def build_cable_meshes(profile: CableProfile, cfg: SceneConfig) -> CableMeshes:
    """Sweep one continuous tube, then cut it into chunks that share their end rings (no gaps)."""
    seg = cfg.cable_ring_segments
    centre = profile.centre_enu_m
    rings, radial = tube_rings(centre, 0.5 * cfg.cable_diameter_m, seg)
    faces_all = ring_faces(len(centre), seg)
    bounds = chunk_bounds(profile.arc_m, cfg.chunk_length_m)
    vs, ns, fs, arcs = [], [], [], []
    for idx, (i0, i1) in enumerate(bounds):
        v = rings[i0 : i1 + 1].reshape(-1, 3)
        n = radial[i0 : i1 + 1].reshape(-1, 3)
        f = faces_all[i0:i1].reshape(-1, 3) - i0 * seg
        v, n, f = close_route_ends(centre, v, n, f, idx, len(bounds), i1 - i0, seg)
        vs.append(v.astype(np.float32))
        ns.append(n.astype(np.float32))
        fs.append(f.astype(np.int32))
        arcs.append((profile.arc_m[i0], profile.arc_m[i1]))
    return CableMeshes(vertices=vs, normals=ns, faces=fs, chunk_arc_m=np.asarray(arcs, float).reshape(-1, 2))


def mound_meshes(
    profile: CableProfile, terrain: TerrainGrid, cfg: SceneConfig, texcoords
) -> list[tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """(chunk index, vertices, normals, texcoords, faces) of the mound and scour berms over each cable chunk.

    Strips draped on the terrain along the cable axis. The mound's cross-section is a Gaussian
    (sigma = mound_width_m / 4) whose crest is the profile's `mound_m` exactly on the axis; its
    edges dip a few millimetres under the terrain so that they meet it without a seam. Berms
    stand either side of the exposed cable, never over it.
    """

    if profile.mound_m is None:
        return []
    w = cfg.mound_width_m
    sig = 0.25 * w
    x_m = np.linspace(-0.5 * w, 0.5 * w, 9)
    g_m = np.exp(-0.5 * (x_m / sig) ** 2)
    r = 0.5 * cfg.cable_diameter_m
    bw = 0.5 * w
    # Berms are the pit's spoil: they stand outside its rim (the pit itself is terrain relief, scene/relief.py).
    pit_half = 0.5 * cfg.scour_width_m if cfg.scour_depth_diameters > 0 else 0.0
    x_b = max(r + 0.01, pit_half) + np.array([0.0, 0.5 * bw, bw])
    g_b = np.array([0.0, 1.0, 0.0])
    xy = profile.centre_enu_m[:, :2]
    tan = np.gradient(xy, axis=0)
    tan /= np.maximum(np.linalg.norm(tan, axis=1, keepdims=True), 1e-12)
    left = np.column_stack([-tan[:, 1], tan[:, 0]])
    out = []
    for ci, (i0, i1) in enumerate(chunk_bounds(profile.arc_m, cfg.chunk_length_m)):
        parts = []
        for height, offs, g in (
            (profile.mound_m, x_m, g_m),
            (profile.berm_m, x_b, g_b),
            (profile.berm_m, -x_b[::-1], g_b[::-1]),
        ):
            h = height[i0 : i1 + 1]
            on = np.flatnonzero(h > 1e-4)
            if len(on) < 2:
                continue
            a, b = max(on[0] - 1, 0), min(on[-1] + 1, len(h) - 1)  # one zero-height sample either end
            sl = slice(i0 + a, i0 + b + 1)
            pts = xy[sl, None, :] + offs[None, :, None] * left[sl, None, :]
            z = terrain.height_m(pts[..., 0], pts[..., 1]) + h[a : b + 1, None] * g[None, :]
            z = z - SURFACE_EPS_M * (1.0 - g[None, :])
            parts.append(np.concatenate([pts, z[..., None]], axis=-1))
        if not parts:
            continue
        vs, fs, off = [], [], 0
        for grid in parts:
            na, nc = grid.shape[:2]
            v00 = (np.arange(na - 1)[:, None] * nc + np.arange(nc - 1)[None, :]).ravel()
            f = np.concatenate(
                [np.column_stack([v00, v00 + nc, v00 + nc + 1]), np.column_stack([v00, v00 + nc + 1, v00 + 1])]
            )
            v = grid.reshape(-1, 3)
            fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
            if np.mean(fn[:, 2]) < 0:
                f = f[:, ::-1]
            vs.append(v)
            fs.append(f + off)
            off += len(v)
        v, f = np.vstack(vs), np.vstack(fs).astype(np.int32)
        out.append((ci, v.astype(np.float32), vertex_normals(v, f).astype(np.float32), texcoords(v[:, :2]), f))
    return out


def cable_texcoords(profile: CableProfile, cfg: SceneConfig, tile_m: float) -> list[np.ndarray]:
    """(V, 2) texture coordinates of each chunk's vertices: u along the arc / tile_m, v around (mirrored, no seam)."""
    seg = cfg.cable_ring_segments
    k = np.arange(seg)
    v_around = 2.0 * np.minimum(k, seg - k) / seg
    bounds = chunk_bounds(profile.arc_m, cfg.chunk_length_m)
    out = []
    for idx, (i0, i1) in enumerate(bounds):
        u = np.repeat(profile.arc_m[i0 : i1 + 1] / tile_m, seg)
        t = np.column_stack([u, np.tile(v_around, i1 - i0 + 1)])
        caps = []
        if idx == 0:
            caps.append([profile.arc_m[0] / tile_m, 0.0])
        if idx == len(bounds) - 1:
            caps.append([profile.arc_m[-1] / tile_m, 0.0])
        out.append(np.vstack([t, *([np.asarray(caps)] if caps else [])]).astype(np.float32))
    return out


def cache_key(route: Route, terrain: TerrainGrid, cfg: SceneConfig, seed: int) -> str:
    """Hash of everything the cable geometry depends on: route, terrain surface and mesh parameters."""
    h = hashlib.sha256()
    h.update(json.dumps({"version": MESH_VERSION, "seed": seed}).encode())
    params = {
        k: getattr(cfg, k)
        for k in (
            "cable_diameter_m",
            "chunk_length_m",
            "transition_length_m",
            "cable_ring_segments",
            "burial_cover_diameters",
            "transition_wiggle",
            "mound_height_diameters",
        )
    }
    h.update(json.dumps(params, sort_keys=True).encode())
    for arr in (route.points_enu_m, route.buried_intervals_m, terrain.z_m):
        h.update(np.ascontiguousarray(arr, dtype=np.float64).tobytes())
    h.update(np.array([terrain.a0_m, terrain.n0_m, terrain.da_m, terrain.dn_m], float).tobytes())
    h.update(
        np.array([terrain.frame.origin_xy_m[0], terrain.frame.origin_xy_m[1], terrain.frame.bearing_rad]).tobytes()
    )
    return h.hexdigest()[:20]


def _save(path: Path, key: str, meshes: CableMeshes) -> None:
    arrays: dict[str, np.ndarray] = {"key": np.array(key), "chunk_arc_m": meshes.chunk_arc_m}
    for i, (v, n, f) in enumerate(zip(meshes.vertices, meshes.normals, meshes.faces, strict=True)):
        arrays[f"v{i}"], arrays[f"n{i}"], arrays[f"f{i}"] = v, n, f
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".tmp{os.getpid()}.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)  # atomic: a concurrent reader never sees half a file


def _load(path: Path, key: str, arc_range_m: tuple[float, float] | None = None) -> CableMeshes:
    """Read a cache file; raises ValueError if it is unreadable, truncated or inconsistent.

    Everything is checked before use (a right key says nothing about the arrays): chunk arcs finite,
    ordered and inside the route's arc range, vertices and normals finite, faces indexing their vertices.
    """
    try:
        with np.load(path, allow_pickle=False) as z:
            if str(z["key"]) != key:
                raise ValueError("key mismatch")
            arcs = np.asarray(z["chunk_arc_m"], float)
            if arcs.ndim != 2 or arcs.shape[1] != 2 or len(arcs) == 0:
                raise ValueError(f"chunk_arc_m has shape {arcs.shape}, expected (chunks, 2)")
            if not np.isfinite(arcs).all() or np.any(arcs[:, 1] < arcs[:, 0]):
                raise ValueError("chunk_arc_m holds non-finite or reversed ranges")
            if arc_range_m is not None and (arcs.min() < arc_range_m[0] - 1e-6 or arcs.max() > arc_range_m[1] + 1e-6):
                raise ValueError("chunk_arc_m lies outside the route")
            vs, ns, fs = [], [], []
            for i in range(len(arcs)):
                v, n, f = z[f"v{i}"], z[f"n{i}"], z[f"f{i}"]
                ok = (
                    v.ndim == 2
                    and v.shape[1] == 3
                    and n.shape == v.shape
                    and f.ndim == 2
                    and f.shape[1] == 3
                    and len(f) > 0
                    and np.issubdtype(f.dtype, np.integer)
                    and f.min() >= 0
                    and f.max() < len(v)
                    and np.isfinite(v).all()
                    and np.isfinite(n).all()
                )
                if not ok:
                    raise ValueError(f"chunk {i} is malformed (shapes, face indices or non-finite values)")
                vs.append(v.astype(np.float32))
                ns.append(n.astype(np.float32))
                fs.append(f.astype(np.int32))
    except (OSError, EOFError, KeyError, IndexError, TypeError, zipfile.BadZipFile, zipfile.LargeZipFile) as exc:
        raise ValueError(f"{type(exc).__name__}: {exc}") from None
    return CableMeshes(vertices=vs, normals=ns, faces=fs, chunk_arc_m=arcs)


def cached_cable_meshes(
    route: Route, terrain: TerrainGrid, cfg: SceneConfig, seed: int, cache_dir: Path | None
) -> tuple[CableMeshes, CableProfile, bool]:
    """Cable meshes from `cache_dir` (keyed by `cache_key`) or built and stored; (meshes, profile, hit)."""
    profile = cable_profile(route, terrain, cfg, seed)
    if cache_dir is None:
        return build_cable_meshes(profile, cfg), profile, False
    key = cache_key(route, terrain, cfg, seed)
    path = Path(cache_dir) / f"{route.name}-{key}.npz"
    if path.exists():
        try:
            arc_range = (float(profile.arc_m.min()), float(profile.arc_m.max()))
            return _load(path, key, arc_range), profile, True
        except ValueError as exc:
            reason = " ".join(str(exc).split())
            warnings.warn(
                f"{path}: cable mesh cache is corrupt ({reason}); rebuilding it", CableCacheWarning, stacklevel=2
            )
    meshes = build_cable_meshes(profile, cfg)
    try:
        _save(path, key, meshes)
    except OSError as exc:
        warnings.warn(
            f"{path}: cable mesh cache not writable ({exc.strerror or exc}); continuing without it",
            CableCacheWarning,
            stacklevel=2,
        )
    return meshes, profile, False
