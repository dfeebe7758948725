"""Clutter draped on the terrain: rope, chain, disused cable, pipe (hard negatives), trawl scars, rippled sand."""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING

import numpy as np

from auvsim.scene.cable import ring_faces, tube_rings
from auvsim.scene.classes import CLASS_ID
from auvsim.scene.clutter_mesh import PIECE_LENGTH_M, _candidates, _mesh
from auvsim.scene.terrain import SURFACE_EPS_M, ripple_field, ripple_texcoords

if TYPE_CHECKING:
    from auvsim.scene.clutter import _Builder

# name: (probability anywhere, probability across/beside the route, diameter m, length m, heading noise
# rad/sqrt(m), sample spacing m, ring segments). Sizes are typical of the items (mooring and net rope,
# 1-5 cm chain, out-of-service telecom / power cable, small-bore pipe); they are assumptions, not survey values.
DEBRIS_KINDS = {
    "rope": (0.40, 0.45, (0.010, 0.030), (3.0, 20.0), 0.60, 0.05, 6),
    "chain": (0.20, 0.20, (0.020, 0.050), (3.0, 15.0), 0.30, 0.01, 6),
    "old_cable": (0.25, 0.35, (0.020, 0.060), (10.0, 40.0), 0.10, 0.10, 8),
    "pipe": (0.15, 0.00, (0.080, 0.250), (3.0, 12.0), 0.00, 0.25, 12),
}
_DEBRIS_RGB = {
    "rope": np.array(
        [[0.80, 0.40, 0.10], [0.15, 0.30, 0.60], [0.20, 0.45, 0.25], [0.35, 0.28, 0.20], [0.80, 0.70, 0.20]]
    ),
    "chain": np.array([[0.35, 0.20, 0.12], [0.28, 0.22, 0.18], [0.42, 0.26, 0.14]]),
    "old_cable": np.array([[0.08, 0.08, 0.09], [0.15, 0.15, 0.15], [0.70, 0.60, 0.15], [0.10, 0.12, 0.10]]),
    "pipe": np.array([[0.45, 0.45, 0.43], [0.40, 0.25, 0.15], [0.55, 0.52, 0.46]]),
}


def _pieces(n: int, ds_m: float) -> list[tuple[int, int]]:
    """Inclusive index ranges of <= PIECE_LENGTH_M pieces that share their end samples."""

    step = max(1, int(PIECE_LENGTH_M / ds_m))
    edges = list(range(0, n - 1, step)) + [n - 1]
    return [(a, b) for a, b in itertools.pairwise(edges) if b > a]


def _inside(b: _Builder, xy: np.ndarray) -> np.ndarray:
    """Points on the terrain and within the cell's window (an item reaches no farther than that beyond its cell)."""
    t = b.terrain
    an = t.frame.to_cable(xy)
    la, ln = t.extent_m
    lo, hi = max(t.a0_m, b.window[0]), min(t.a0_m + la, b.window[1])
    return (an[:, 0] > lo) & (an[:, 0] < hi) & (an[:, 1] > t.n0_m) & (an[:, 1] < t.n0_m + ln)


def _longest_run(mask: np.ndarray) -> slice:
    best, start, best_len = slice(0, 0), None, 0
    for i, m in enumerate(np.append(mask, False)):
        if m and start is None:
            start = i
        elif not m and start is not None:
            if i - start > best_len:
                best, best_len = slice(start, i), i - start
            start = None
    return best


def _walk(
    rng: np.random.Generator, ref_xy: np.ndarray, heading: float, length: float, noise: float, ds: float, frac: float
):
    """(N, 2) polyline of `length` with a heading random walk; the point at `frac` of it sits at `ref_xy`."""
    n = max(3, int(length / ds) + 1)
    h = heading + np.concatenate([[0.0], np.cumsum(rng.normal(0.0, noise * np.sqrt(ds), n - 1))])
    step = ds * np.column_stack([np.cos(h), np.sin(h)])
    p = np.vstack([[0.0, 0.0], np.cumsum(step[:-1], axis=0)])
    m = int(frac * (n - 1))
    return p - p[m] + ref_xy


def _route_samples(b: _Builder) -> np.ndarray:
    """The route samples of the cell that have 5 neighbours either side (for the tangent)."""
    n = len(b.route.points_enu_m)
    idx = b.route_idx
    return idx[(idx >= 5) & (idx < n - 5)]


def _route_point(b: _Builder, rng: np.random.Generator, samples: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """A random point of the route among `samples`: position, tangent heading and left normal."""
    pts = b.route.points_enu_m[:, :2]
    i = int(samples[int(rng.integers(0, len(samples)))])
    tan = pts[i + 5] - pts[i - 5]
    h = float(np.arctan2(tan[1], tan[0]))
    return pts[i], h, np.array([-np.sin(h), np.cos(h)])


def _lift_over_cable(b: _Builder, xy: np.ndarray, bottom_z: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Raise an item's bottom over the cable where it crosses it (it drapes over, never through it)."""
    dist, idx = b.cable_tree.query(xy)
    top = b.profile.centre_enu_m[idx, 2] + b.cable_r
    near = dist < b.cable_r + radius + 0.01
    if not near.any():
        return bottom_z
    need = np.where(near, top + 0.001, -np.inf)
    # Spread the lift along the item over ~3 diameters so it bends over the cable.
    w = max(
        1, int(np.ceil(3 * float(np.max(radius)) / max(np.median(np.linalg.norm(np.diff(xy, axis=0), axis=1)), 1e-6)))
    )
    pad = np.pad(need, w, constant_values=-np.inf)
    spread = np.max(np.lib.stride_tricks.sliding_window_view(pad, 2 * w + 1), axis=1)
    return np.maximum(bottom_z, spread)


def _tube_mesh(b: _Builder, xy: np.ndarray, radius: np.ndarray, embed: float, seg: int):
    z_ground = b.terrain.height_m(xy[:, 0], xy[:, 1])
    bottom = _lift_over_cable(b, xy, z_ground - embed * radius, radius)
    centre = np.column_stack([xy, bottom + radius])
    _, radial = tube_rings(centre, 1.0, seg)
    rings = centre[:, None, :] + radius[:, None, None] * radial
    return rings, radial, ring_faces(len(centre), seg)


def add_debris(b: _Builder) -> int:
    """Linear debris anywhere on the terrain plus items laid across or beside the route; returns the count."""

    rng = b.rng(4)
    a0, n0, la, ln = b.area
    samples = _route_samples(b)
    n_any = int(rng.poisson(b.dens.debris_per_ha * la * ln / 1e4))
    n_route = int(rng.poisson(b.dens.debris_crossings_per_100m * b.route_length_m() / 100.0)) if len(samples) else 0
    names = list(DEBRIS_KINDS)
    p_any = np.array([DEBRIS_KINDS[k][0] for k in names])
    p_route = np.array([DEBRIS_KINDS[k][1] for k in names])
    count = 0
    for item in range(n_any + n_route):
        on_route = item >= n_any
        kind = names[
            int(rng.choice(len(names), p=(p_route if on_route else p_any) / (p_route if on_route else p_any).sum()))
        ]
        _, _, (d0, d1), (l0, l1), noise, ds, seg = DEBRIS_KINDS[kind]
        d = float(rng.uniform(d0, d1))
        length = float(rng.uniform(l0, l1))
        if on_route:
            p, h, nrm = _route_point(b, rng, samples)
            if rng.random() < 0.3:  # beside the route, nearly parallel: the hardest negative
                off = float(rng.uniform(0.4, 3.0)) * (1 if rng.random() < 0.5 else -1)
                ref, heading = p + off * nrm, h + float(rng.normal(0.0, np.radians(8.0)))
            else:  # across it
                ref, heading = p, h + float(rng.uniform(np.radians(20), np.radians(160)))
            frac = float(rng.uniform(0.2, 0.8))
        else:
            ref = b.terrain.frame.to_world(np.array([[a0 + la * rng.random(), n0 + ln * rng.random()]]))[0]
            heading, frac = float(rng.uniform(0, 2 * np.pi)), 0.5
        xy = _walk(rng, ref, heading, length, noise, ds, frac)
        xy = xy[_longest_run(_inside(b, xy))]
        if len(xy) < 4:
            continue
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])
        radius = np.full(len(xy), 0.5 * d)
        if kind == "chain":  # alternate links: the section swells and narrows every link length (~3.5 d)
            radius *= 0.55 + 0.45 * np.abs(np.sin(np.pi * s / (1.75 * d)))
        radius[0] = radius[-1] = 1e-4  # taper the ends shut
        embed = 0.1 if kind == "pipe" else float(rng.uniform(0.1, 0.4))
        rings, radial, faces = _tube_mesh(b, xy, radius, embed, seg)
        rgb = _DEBRIS_RGB[kind][int(rng.integers(len(_DEBRIS_RGB[kind])))] * rng.uniform(0.8, 1.1)
        mat = f"debris_{kind}_c{b.cell:05d}_{count:03d}"
        b.materials[mat] = ((*np.clip(rgb, 0, 1).tolist(), 1.0), "")
        for i0, i1 in _pieces(len(xy), float(np.median(np.diff(s)))):
            v = rings[i0 : i1 + 1].reshape(-1, 3)
            n = radial[i0 : i1 + 1].reshape(-1, 3)
            f = faces[i0:i1].reshape(-1, 3) - i0 * seg
            idx = len(b.meshes)
            b.meshes.append(
                _mesh(f"clutter_{mat}_{i0:05d}", v, f, np.zeros((len(v), 2)), CLASS_ID["linear_debris"], mat, n)
            )
            c = v[:, :2].mean(axis=0)
            b.add_geoms([idx], np.zeros(3), [1.0, 0.0, 0.0, 0.0], c, np.max(np.linalg.norm(v[:, :2] - c, axis=1)))
        count += 1
    return count


def _strip(b: _Builder, xy: np.ndarray, offsets: np.ndarray, heights: np.ndarray):
    """(vertices, faces) of a strip draped on the terrain: `offsets` across (m, left +), `heights` above it."""
    t = np.gradient(xy, axis=0)
    t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-12)
    left = np.column_stack([-t[:, 1], t[:, 0]])
    pts = xy[:, None, :] + offsets[None, :, None] * left[:, None, :]
    z = b.terrain.height_m(pts[..., 0], pts[..., 1]) + heights
    v = np.concatenate([pts, z[..., None]], axis=-1).reshape(-1, 3)
    na, nc = pts.shape[:2]
    v00 = (np.arange(na - 1)[:, None] * nc + np.arange(nc - 1)[None, :]).ravel()
    v10, v11, v01 = v00 + nc, v00 + nc + 1, v00 + 1
    f = np.concatenate([np.column_stack([v00, v10, v11]), np.column_stack([v00, v11, v01])])
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    if np.mean(fn[:, 2]) < 0:
        f = f[:, ::-1]
    return v, f.astype(np.int32)


def add_scars(b: _Builder) -> int:
    """Trawl-door scars (straight, across the terrain) and anchor drag marks (short, curved) crossing the route."""

    rng = b.rng(5)
    samples = _route_samples(b)
    n = int(rng.poisson(b.dens.scars_per_100m * b.route_length_m() / 100.0)) if len(samples) else 0
    if n == 0:
        return 0
    ripple = ripple_field(b.route.seabed)
    tile_m = b.sc.texture_ripple_periods * ripple.wavelength_m
    # Disturbed sediment in the groove is darker (reduced, finer); the berms are spoil of the same sediment.
    b.materials["scar_groove"] = ((0.5, 0.48, 0.47, 1.0), "sediment")
    b.materials["scar_berm"] = ((0.92, 0.92, 0.9, 1.0), "sediment")
    ln = b.terrain.extent_m[1]
    la = min(b.terrain.extent_m[0], b.window[1] - b.window[0])
    for si in range(n):
        p, h, _nrm = _route_point(b, rng, samples)
        heading = h + float(rng.uniform(np.radians(25), np.radians(155)))
        if rng.random() < 0.7:  # otter-board scar: straight across the whole terrain (within the cell's window)
            xy = _walk(rng, p, heading, 2.0 * float(np.hypot(la, ln)), 0.0, 0.5, 0.5)
            w, bw, hb = rng.uniform(0.3, 1.0), rng.uniform(0.15, 0.4), rng.uniform(0.03, 0.08)
        else:  # anchor drag: shorter, curving, deeper spoil
            xy = _walk(rng, p, heading, float(rng.uniform(15.0, 60.0)), 0.02, 0.5, float(rng.uniform(0.2, 0.8)))
            w, bw, hb = rng.uniform(0.2, 0.5), rng.uniform(0.15, 0.3), rng.uniform(0.05, 0.12)
        xy = xy[_longest_run(_inside(b, xy))]
        if len(xy) < 3:
            continue
        groove_off = np.linspace(-0.5 * w, 0.5 * w, 3)
        berm_off = 0.5 * w + np.array([0.0, 0.5 * bw, bw])
        for pi, (i0, i1) in enumerate(_pieces(len(xy), 0.5)):
            seg = xy[i0 : i1 + 1]
            v, f = _strip(b, seg, groove_off, np.full(3, SURFACE_EPS_M))
            parts = [("scar_groove", v, f)]
            for side in (1.0, -1.0):
                hts = SURFACE_EPS_M + hb * np.array([0.0, 1.0, 0.0])
                vb, fb = _strip(b, seg, side * berm_off, hts)
                # Berms flatten where they meet exposed cable: they must not bury what the exposure calls visible.
                dist = b.cable_tree.query(vb[:, :2])[0]
                fade = np.clip((dist - b.cable_r - 0.05) / 0.35, 0.0, 1.0)
                ground = vb[:, 2] - np.tile(hts, len(seg))
                vb[:, 2] = ground + SURFACE_EPS_M + (np.tile(hts, len(seg)) - SURFACE_EPS_M) * fade
                parts.append(("scar_berm", vb, fb))
            for mat, pv, pf in parts:
                idx = len(b.meshes)
                tex = ripple_texcoords(pv[:, :2], ripple, tile_m)
                b.meshes.append(
                    _mesh(
                        f"clutter_scar_c{b.cell:05d}_{si:03d}_{pi:03d}_{idx}", pv, pf, tex, CLASS_ID["trawl_scar"], mat
                    )
                )
                c = pv[:, :2].mean(axis=0)
                b.add_geoms([idx], np.zeros(3), [1.0, 0.0, 0.0, 0.0], c, np.max(np.linalg.norm(pv[:, :2] - c, axis=1)))
    return n


RIPPLE_SPACING_M = 0.1  # grid of the rippled patches: 6 samples per 0.6 m wavelength (triangles: build time)


def add_ripples(b: _Builder) -> int:
    """Rippled sand patches: the seabed's own ripple field as relief, draped vertex by vertex on the terrain.

    Heights are `route.seabed.ripples_m` in world coordinates, so crests line up with the texture's
    ripple banding; the relief fades to nothing at the ragged rim, which dips a few millimetres
    under the terrain so patches meet it without a seam. Patches keep clear of the cable.
    """

    if b.dens.ripple_cover <= 0:
        return 0
    rng = b.rng(6)
    ripple = ripple_field(b.route.seabed)
    tile_m = b.sc.texture_ripple_periods * ripple.wavelength_m
    r_lo, r_hi = 1.0, 2.5
    mean_area = np.pi * (r_lo**2 + r_lo * r_hi + r_hi**2) / 3.0  # E[pi r^2], r uniform
    xy = _candidates(rng, b.terrain, b.dens.ripple_cover * b.area_m2 / mean_area, b.area, b.field_rng(6))
    radius = rng.uniform(r_lo, r_hi, len(xy))
    # Patches keep clear of the cable and of the band where the terrain itself carries the ripples (no doubling).
    clear = max(b.cable_r + 0.05, b.sc.relief_halfwidth_m if b.terrain.relief is not None else 0.0)
    keep = b.cable_tree.query(xy)[0] > radius + clear if len(xy) else np.zeros(0, bool)
    n = 0
    for (cx, cy), r in zip(xy[keep], radius[keep], strict=True):
        g = np.arange(-r, r + 1e-9, RIPPLE_SPACING_M)
        gx, gy = np.meshgrid(g, g, indexing="ij")
        nx_ = len(g)
        rr = np.hypot(gx, gy) / r
        env = np.clip((1.0 - rr) / 0.3, 0.0, 1.0)  # full relief inside, fading over the outer 30 %
        x, y = gx + cx, gy + cy
        z = (
            b.terrain.height_m(x, y)
            + env * (b.route.seabed.ripples_m(x, y) + ripple.amplitude_m)
            - SURFACE_EPS_M * (1.0 - env)
        )
        v = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
        v00 = (np.arange(nx_ - 1)[:, None] * nx_ + np.arange(nx_ - 1)[None, :]).ravel()
        inside = (rr[:-1, :-1].ravel() < 1.0) | (rr[1:, 1:].ravel() < 1.0)  # cells that touch the disc
        v00 = v00[inside]
        f = np.concatenate(
            [np.column_stack([v00, v00 + nx_, v00 + nx_ + 1]), np.column_stack([v00, v00 + nx_ + 1, v00 + 1])]
        )
        fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        if np.mean(fn[:, 2]) < 0:
            f = f[:, ::-1]
        used = np.unique(f)
        remap = np.full(len(v), -1)
        remap[used] = np.arange(len(used))
        v, f = v[used], remap[f]
        idx = len(b.meshes)
        tex = ripple_texcoords(v[:, :2], ripple, tile_m)
        b.meshes.append(_mesh(f"clutter_ripples_c{b.cell:05d}_{n:04d}", v, f, tex, CLASS_ID["seabed"], "ripple_sand"))
        b.add_geoms([idx], np.zeros(3), [1.0, 0.0, 0.0, 0.0], [cx, cy], r * np.sqrt(2.0))
        n += 1
    if n:
        b.materials["ripple_sand"] = ((1.0, 1.0, 1.0, 1.0), "sediment")
    return n
