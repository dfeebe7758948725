"""Fine seabed geometry near the route: sand ripples as relief and scour pits beside burial transitions."""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from auvsim.config import SceneConfig
from auvsim.errors import ConfigError
from auvsim.routes import Route
from auvsim.scene.burial import burial_distance_m

AXIS_SAMPLE_M = 0.02  # cable axis resampled this finely to find the cells near a scour pit
CELLS_PER_BATCH = 32  # refined cells computed together (a 170 x 170 cell is ~1 MB of results, ~10x in temporaries)
# A height query touching more uncached cells than this (clutter or mounds draped along the route) computes the
# fine vertices it needs, uncached, instead of whole cells. The per-frame queries touch one or two; the
# navigation filter's 16 m terrain tiles touch tens, and caching theirs lets the per-frame queries reuse them
# (8 here cost an oracle mission +50 % CPU in k-d queries; 64 brings it within ~5 % of the bed without relief).
CELLS_PER_QUERY = 64


@dataclass(frozen=True)
class FineCells:
    """Fine vertex data of some refined cells, in the order asked for."""

    z_m: np.ndarray  # (C, k+1, k+1) fine vertex heights, ENU z
    pit_m: np.ndarray  # (C, k+1, k+1) scour depth below the coarse bed at each fine vertex (>= 0)
    normals_enu: np.ndarray  # (C, k+1, k+1, 3) unit vertex normals


class _CellCache:
    """Fine cells computed on first use and kept, least recently used first out beyond `cap_cells`.

    Safe to cache and to evict: a cell's floats are a pure function of the terrain, the route and the
    config (no random draw, no state), the same whichever batch computes it, so a recomputed cell equals
    the evicted one bit for bit.
    """

    def __init__(self, compute, compute_vertices, cap_cells: int) -> None:
        self._compute = compute  # (rows) -> FineCells
        self.vertices = compute_vertices  # (cells (M, 2), p, q) -> (M,) fine heights, uncached
        self._cap = max(1, int(cap_cells))
        self._cells: OrderedDict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = OrderedDict()
        self.computed = 0  # cells computed so far (recomputations after eviction included)

    def __len__(self) -> int:
        return len(self._cells)

    def __contains__(self, row: int) -> bool:
        return row in self._cells

    def z(self, row: int) -> np.ndarray:
        hit = self._cells.get(row)
        if hit is None:
            return self.get(np.array([row]))[0][0]
        self._cells.move_to_end(row)
        return hit[0]

    def get(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        rows = np.asarray(rows, np.int64).reshape(-1)
        missing = np.unique(rows[[r not in self._cells for r in rows.tolist()]]) if len(rows) else rows
        fresh = {}
        for lo in range(0, len(missing), CELLS_PER_BATCH):  # batches bound the temporaries' memory
            part = missing[lo : lo + CELLS_PER_BATCH]
            f = self._compute(part)
            self.computed += len(part)
            fresh.update({int(r): (f.z_m[i], f.pit_m[i], f.normals_enu[i]) for i, r in enumerate(part.tolist())})
        got = [fresh.get(r) or self._cells[r] for r in rows.tolist()]
        for r in rows.tolist():
            if r in fresh:
                self._cells[r] = fresh[r]
            self._cells.move_to_end(r)
        while len(self._cells) > self._cap:
            self._cells.popitem(last=False)
        return tuple(np.stack([g[m] for g in got]) for m in range(3))  # type: ignore[return-value]


@dataclass(frozen=True)
class Relief:
    """Refined cells of a `TerrainGrid`: each listed coarse cell is split into k x k fine cells.

    Fine vertex (p, q) of coarse cell (i, j) sits at along = a0 + (i + p/k) da, normal = n0 + (j + q/k) dn,
    and fine cells are split like the coarse ones, (00, 10, 11) and (00, 11, 01). Because both directions
    are divided by the same k, fine diagonals lie on the coarse diagonal: without ripples or pits the fine
    surface is the coarse one exactly, and cell borders shared with unrefined cells carry no relief.

    Only which cells are refined is decided up front (cheap: one query per coarse cell); a cell's fine
    heights, pit depths and normals are computed on first use (`fine`, `fine_z`) and cached, so a long
    route costs memory only where something looked.
    """

    k: int
    cell_index: np.ndarray  # (na-1, nn-1) int32: row of each refined coarse cell, -1 where coarse
    cells_ij: np.ndarray  # (C, 2) coarse cell (i, j) of each refined cell
    cache: _CellCache = field(repr=False, compare=False)

    @property
    def triangles(self) -> int:
        """Fine triangles of every refined cell along the whole route (a render model holds a share)."""
        return 2 * len(self.cells_ij) * self.k**2

    @property
    def cached_cells(self) -> int:
        return len(self.cache)

    def fine(self, rows: np.ndarray) -> FineCells:
        """Fine vertex data of refined cells `rows` (rows of `cells_ij`), computed now if not cached."""
        z, pit, nrm = self.cache.get(rows)
        return FineCells(z, pit, nrm)

    def fine_z(self, row: int) -> np.ndarray:
        """(k+1, k+1) fine heights of one refined cell (the per-frame height query's fast path)."""
        return self.cache.z(row)

    def fine_z_at(self, rows: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Heights of fine vertices (p, q) of refined cells `rows`, the same floats as `fine(rows).z_m[:, p, q]`.

        Few uncached cells: they are computed whole and cached. Many (a bulk query along the route): only the
        asked vertices are computed, and nothing is cached, so time and memory follow the query, not the route.
        """
        rows, p, q = (np.asarray(x, np.int64).reshape(-1) for x in (rows, p, q))
        uniq, inv = np.unique(rows, return_inverse=True)
        cached = np.array([r in self.cache for r in uniq.tolist()], bool)
        if (~cached).sum() <= CELLS_PER_QUERY:
            return self.fine(uniq).z_m[inv, p, q]
        out = np.empty(len(rows))
        hit = cached[inv]
        if hit.any():
            h_uniq, h_inv = np.unique(rows[hit], return_inverse=True)
            out[hit] = self.fine(h_uniq).z_m[h_inv, p[hit], q[hit]]
        miss = ~hit
        cells = self.cells_ij[rows[miss]]
        out[miss] = self.cache.vertices(cells, p[miss], q[miss])
        return out


def _smoothstep(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(s, ds/dx) of the cubic smoothstep on [0, 1], clamped outside."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x), 6.0 * x * (1.0 - x)


def scour_along(u_m: np.ndarray, transition_m: float, length_m: float) -> np.ndarray:
    """Scour depth share (0..1) along the cable from the signed burial distance u (m, positive inside burial).

    The pit spans the `length_m` of fully exposed cable before each transition zone (u in
    [-t/2 - L, -t/2]): sin^2 in between, zero at both ends, so it never reaches cable that the
    burial profile calls partly buried and the cable rests on the flat bed at either end of its span.
    """
    if length_m <= 0:
        return np.zeros(np.shape(u_m))
    s = (np.asarray(u_m, float) + 0.5 * transition_m + length_m) / length_m
    inside = (s > 0.0) & (s < 1.0)
    return np.where(inside, np.sin(np.pi * np.clip(s, 0.0, 1.0)) ** 2, 0.0)


def _axis_samples(route: Route) -> tuple[np.ndarray, np.ndarray]:
    """(xy, arc) of the cable axis resampled every AXIS_SAMPLE_M."""
    arc = route.arc_m
    s = np.linspace(0.0, float(arc[-1]), max(2, int(np.ceil(arc[-1] / AXIS_SAMPLE_M)) + 1))
    xy = route.points_enu_m[:, :2]
    return np.column_stack([np.interp(s, arc, xy[:, 0]), np.interp(s, arc, xy[:, 1])]), s


def nearest_on_axis(
    tree: cKDTree, axis_xy: np.ndarray, axis_arc: np.ndarray, xy: np.ndarray, reach_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(distance, arc, foot) of each point's nearest point on the axis polyline; distance inf beyond `reach_m`.

    The nearest vertex from the tree, then the foot of the perpendicular on its two segments (exact for a
    polyline whose segments are short against its bend radius, as the 0.1 m route samples are).
    """
    d0, i = tree.query(xy, distance_upper_bound=reach_m)
    i = np.minimum(i, len(axis_xy) - 1)
    best_d = np.full(len(xy), np.inf)
    best_arc = axis_arc[i].astype(float)
    best_foot = axis_xy[i].astype(float)
    for lo in (np.maximum(i - 1, 0), np.minimum(i, len(axis_xy) - 2)):
        a, b = axis_xy[lo], axis_xy[lo + 1]
        ab = b - a
        t = np.clip(np.einsum("ij,ij->i", xy - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18), 0.0, 1.0)
        foot = a + t[:, None] * ab
        d = np.linalg.norm(xy - foot, axis=1)
        better = d < best_d
        best_d = np.where(better, d, best_d)
        best_arc = np.where(better, axis_arc[lo] + t * (axis_arc[lo + 1] - axis_arc[lo]), best_arc)
        best_foot = np.where(better[:, None], foot, best_foot)
    best_d[~np.isfinite(d0)] = np.inf
    return best_d, best_arc, best_foot


def build_relief(terrain, route: Route, sc: SceneConfig) -> Relief | None:
    """Refine the coarse cells that carry ripple relief (within `relief_halfwidth_m` of the cable) or a scour pit.

    Ripple heights are `route.seabed.ripples_m` (the seabed's own ripple field, so crests line up with
    the texture banding), unchanged up to and under the cable (which lies at the mean, coarse bed: crests
    cover part of it, troughs pass under it; no flattened strip marks its line) and faded to zero at the
    band's edge. Scour pits lower the bed by `scour_depth_diameters` x D under and beside the exposed
    cable before each burial transition (`scour_along`), over a cosine cross-section `scour_width_m` wide,
    and plane the ripples inside them in proportion. None when neither applies.
    """
    amp = float(route.seabed.ripple_amplitude_m)
    ripples = sc.relief_halfwidth_m > 0 and amp > 0
    pits = sc.scour_depth_diameters > 0 and sc.scour_length_m > 0 and len(np.asarray(route.buried_intervals_m)) > 0
    if not (ripples or pits):
        return None
    na, nn = terrain.shape
    da, dn = terrain.da_m, terrain.dn_m
    k = max(1, int(np.ceil(max(da, dn) / sc.relief_spacing_m - 1e-9)))
    axis_xy, axis_arc = _axis_samples(route)
    along_share = scour_along(burial_distance_m(route, axis_arc), sc.transition_length_m, sc.scour_length_m)
    route_xy, route_arc = route.points_enu_m[:, :2], route.arc_m
    tree = cKDTree(route_xy)  # the route's own samples: fewer near-ties than the fine resampling, ~5x faster

    ii, jj = np.meshgrid(np.arange(na - 1), np.arange(nn - 1), indexing="ij")
    centres = terrain.frame.to_world(
        np.column_stack([terrain.a0_m + (ii.ravel() + 0.5) * da, terrain.n0_m + (jj.ravel() + 0.5) * dn])
    )
    half_diag = 0.5 * float(np.hypot(da, dn))
    half_w = 0.5 * sc.scour_width_m
    # Nearest-neighbour queries far from the axis are slow (seconds for 1e5 points): bound them; beyond is inf.
    reach = max(sc.relief_halfwidth_m if ripples else 0.0, half_w) + 2 * half_diag
    mark = np.zeros(ii.size, bool)
    if ripples:
        mark |= tree.query(centres, distance_upper_bound=reach)[0] < sc.relief_halfwidth_m + half_diag
    if pits and np.any(along_share > 0):
        pit_tree = cKDTree(axis_xy[along_share > 0])
        mark |= pit_tree.query(centres, distance_upper_bound=reach)[0] < half_w + half_diag
    cells = np.column_stack([ii.ravel()[mark], jj.ravel()[mark]]).astype(np.int32)
    index = np.full((na - 1, nn - 1), -1, np.int32)
    index[cells[:, 0], cells[:, 1]] = np.arange(len(cells), dtype=np.int32)
    inputs = _CellInputs(
        terrain, route, sc, k, tree, route_xy, route_arc, reach, ripples, pits, half_w, terrain.normals_enu()
    )
    # Two render models' worth of fine cells at the full triangle budget: a tile's build never evicts its own.
    cap = 2 * max(1, sc.relief_max_triangles // (2 * k * k))
    t = np.arange(k + 1) / k  # u = t[p], as `_fine_cells` forms it: the same floats

    def vertices(ij: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        return _fine_vertices(inputs, ij[:, 0], ij[:, 1], t[p], t[q], normals=False)[0]

    return Relief(k, index, cells, _CellCache(lambda rows: _fine_cells(inputs, cells[rows]), vertices, cap))


@dataclass(frozen=True)
class _CellInputs:
    """What `_fine_cells` needs besides the cells: fixed at build time."""

    terrain: object  # TerrainGrid without its relief
    route: Route
    sc: SceneConfig
    k: int
    tree: cKDTree
    route_xy: np.ndarray
    route_arc: np.ndarray
    reach_m: float
    ripples: bool
    pits: bool
    half_w: float
    normals_coarse: np.ndarray  # (na * nn, 3) the coarse terrain's vertex normals


def _fine_cells(inp: _CellInputs, cells: np.ndarray) -> FineCells:
    """Fine heights, pit depths and normals of coarse cells `cells` ((C, 2) i, j), every fine vertex."""
    t = np.arange(inp.k + 1) / inp.k
    uu, vv = np.meshgrid(t, t, indexing="ij")  # (k+1, k+1)
    z, pit, nrm = _fine_vertices(inp, cells[:, 0, None, None], cells[:, 1, None, None], uu, vv)
    return FineCells(z, pit, nrm)


def _fine_vertices(
    inp: _CellInputs, ci: np.ndarray, cj: np.ndarray, uu: np.ndarray, vv: np.ndarray, normals: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(z, pit, normals) of fine vertices at (u, v) = (p/k, q/k) in coarse cells (ci, cj), all broadcast together.

    Every operation is elementwise over the vertices (or per point, for the nearest-axis query), so a
    vertex's floats do not depend on which other vertices or cells share the batch: a whole cell and a
    few of its vertices asked for alone give the same numbers.
    """
    terrain, route, sc = inp.terrain, inp.route, inp.sc
    na, nn = terrain.shape
    da, dn = terrain.da_m, terrain.dn_m
    half_w = inp.half_w
    # Heights of the coarse triangles in local cell coordinates.
    z = terrain.z_m
    z00, z10, z11, z01 = z[ci, cj], z[ci + 1, cj], z[ci + 1, cj + 1], z[ci, cj + 1]
    base = np.where(uu >= vv, (1 - uu) * z00 + (uu - vv) * z10 + vv * z11, (1 - vv) * z00 + (vv - uu) * z01 + uu * z11)
    a = terrain.a0_m + (ci + uu) * da
    n = terrain.n0_m + (cj + vv) * dn
    xy = terrain.frame.to_world(np.stack(np.broadcast_arrays(a, n), axis=-1).reshape(-1, 2))
    d, arc, foot = nearest_on_axis(inp.tree, inp.route_xy, inp.route_arc, xy, inp.reach_m)
    away = np.where(np.isfinite(d)[:, None], (xy - foot) / np.maximum(d, 1e-9)[:, None], 0.0)  # grad of d
    relief = np.zeros(len(xy))
    grad = np.zeros((len(xy), 2))
    # Scour pit: depth share `pit_s` (0..1) of the pit's own cross-section at each vertex.
    pit_s, dpit_s = np.zeros(len(xy)), np.zeros(len(xy))
    depth_m = sc.scour_depth_diameters * sc.cable_diameter_m
    if inp.pits and half_w > 0:
        share = scour_along(burial_distance_m(route, arc), sc.transition_length_m, sc.scour_length_m)
        x = np.clip(d / half_w, 0.0, 1.0)
        pit_s = share * 0.5 * (1.0 + np.cos(np.pi * x))
        dpit_s = share * -0.5 * np.pi / half_w * np.sin(np.pi * x) * (d < half_w)  # d(pit_s)/dd
    if inp.ripples:
        sb = route.seabed
        lam = float(sb.ripple_wavelength_m)
        # Ripples run on to and under the cable: it lies at the mean bed, so crests partly cover its underside
        # and troughs pass beneath it (a small cable on a mobile rippled bed self-buries in the crests; Sumer &
        # Fredsoe 2002, ch. 3). They fade out only at the band's edge, and inside a scour pit, whose flow under the
        # free-spanning cable planes its floor (the pit's share, 1 where it is deepest, 0 at its rim).
        e_out, de_out = _smoothstep((sc.relief_halfwidth_m - d) / (0.5 * lam))
        env = e_out * (1.0 - pit_s)
        denv = -de_out / (0.5 * lam) * (1.0 - pit_s) - e_out * dpit_s
        rip = sb.ripples_m(xy[:, 0], xy[:, 1])
        h = 1e-4
        grip = np.column_stack(
            [
                sb.ripples_m(xy[:, 0] + h, xy[:, 1]) - sb.ripples_m(xy[:, 0] - h, xy[:, 1]),
                sb.ripples_m(xy[:, 0], xy[:, 1] + h) - sb.ripples_m(xy[:, 0], xy[:, 1] - h),
            ]
        ) / (2 * h)
        relief += env * rip
        grad += env[:, None] * grip + (rip * denv)[:, None] * away
    pit = depth_m * pit_s
    grad -= (depth_m * dpit_s)[:, None] * away
    relief -= pit
    shape = base.shape
    z_fine = base + relief.reshape(shape)
    if not normals:
        return z_fine, pit.reshape(shape), None

    # Normals: the coarse terrain's smooth vertex normals, interpolated (so they meet the coarse mesh without a
    # shading seam at the band's edge), tilted by the relief's own gradient.
    nrm_c = inp.normals_coarse.reshape(na, nn, 3)
    w00, w10 = (1 - uu) * (1 - vv), uu * (1 - vv)
    w01, w11 = (1 - uu) * vv, uu * vv
    nb = (
        w00[..., None] * nrm_c[ci, cj]
        + w10[..., None] * nrm_c[ci + 1, cj]
        + w01[..., None] * nrm_c[ci, cj + 1]
        + w11[..., None] * nrm_c[ci + 1, cj + 1]
    ).reshape(-1, 3)
    g = -nb[:, :2] / nb[:, 2:3] + grad
    nf = np.column_stack([-g, np.ones(len(g))])
    nf /= np.linalg.norm(nf, axis=1, keepdims=True)
    return z_fine, pit.reshape(shape), nf.reshape(*shape, 3)


def eager_fine_cells(relief: Relief) -> FineCells:
    """Every refined cell's fine data in one batch, bypassing the cache (the reference the lazy path must equal)."""
    return relief.cache._compute(np.arange(len(relief.cells_ij)))


def check_relief_budget(triangles: int, sc: SceneConfig, where: str) -> None:
    """One-line ConfigError when one render model's relief exceeds `scene.relief_max_triangles`."""
    if triangles > sc.relief_max_triangles:
        raise ConfigError(
            f"scene.relief_max_triangles = {sc.relief_max_triangles}: the relief needs {triangles} triangles "
            f"{where} (relief_spacing_m = {sc.relief_spacing_m}, relief_halfwidth_m = {sc.relief_halfwidth_m}); "
            "raise the budget, coarsen the spacing, narrow the band or shorten scene.tile_length_m"
        )


@dataclass(frozen=True)
class ReliefTile:
    """Refined cells drawn as one geom: relief faces, scour-pit faces and the coarse faces they replace."""

    vertices: np.ndarray  # (V, 3) ENU
    normals: np.ndarray  # (V, 3)
    faces: np.ndarray  # (F, 3) ripple / plain relief
    scour_faces: np.ndarray  # (Fs, 3) faces with any vertex in a scour pit
    coarse_faces: np.ndarray  # (Fc,) indices into TerrainGrid.faces() of the coarse cells this tile replaces
    centre_xy: np.ndarray  # (2,)
    radius_m: float


def relief_block_cells(terrain, tile_m: float) -> int:
    """Coarse cells per side of a relief block (`relief_tiles` groups cells (i, j) by (i // b, j // b))."""
    return max(1, int(round(tile_m / max(terrain.da_m, terrain.dn_m))))


def relief_tiles(
    terrain, tile_m: float, along_range_m: tuple[float, float] | None = None, sc: SceneConfig | None = None
) -> list[ReliefTile]:
    """Group the refined cells into square blocks of about `tile_m` (culled one by one) and mesh each.

    `along_range_m` (lo, hi) in the truth cable frame: only the blocks that reach into it (a render tile's
    reach; None: all of them). Blocks are the same whatever the range, so a block meshes to the same
    vertices in every render model that holds it. With `sc`, the selected blocks' triangles must fit
    `sc.relief_max_triangles` (one render model's budget).
    """
    rel = terrain.relief
    if rel is None or not len(rel.cells_ij):
        return []
    k = rel.k
    na, nn = terrain.shape
    b = relief_block_cells(terrain, tile_m)
    keys = (rel.cells_ij[:, 0] // b) * (nn // b + 1) + rel.cells_ij[:, 1] // b
    blocks, inverse = np.unique(keys, return_inverse=True)
    if along_range_m is not None:
        lo, hi = along_range_m
        i_lo = np.full(len(blocks), np.iinfo(np.int64).max)
        i_hi = np.full(len(blocks), -1)
        np.minimum.at(i_lo, inverse, rel.cells_ij[:, 0])
        np.maximum.at(i_hi, inverse, rel.cells_ij[:, 0])
        near = (terrain.a0_m + (i_hi + 1) * terrain.da_m >= lo) & (terrain.a0_m + i_lo * terrain.da_m <= hi)
        blocks = blocks[near]
    if sc is not None:
        n_cells = int(np.isin(keys, blocks).sum())
        where = "in the whole scene" if along_range_m is None else "within one render tile's reach"
        check_relief_budget(2 * n_cells * k * k, sc, where)
    p, q = np.meshgrid(np.arange(k), np.arange(k), indexing="ij")
    l00 = (p * (k + 1) + q).ravel()  # local vertex ids of fine cell corners
    l10, l11, l01 = l00 + (k + 1), l00 + (k + 1) + 1, l00 + 1
    n_cells_coarse = (na - 1) * (nn - 1)
    out = []
    for key in blocks:
        sel = np.flatnonzero(keys == key)
        ij = rel.cells_ij[sel]
        fine = rel.fine(sel)
        # Global fine vertex index: shared borders of neighbouring cells are one vertex.
        gi = ij[:, 0, None, None] * k + np.arange(k + 1)[None, :, None]
        gj = ij[:, 1, None, None] * k + np.arange(k + 1)[None, None, :]
        gkey = (gi * (nn * k + 1) + gj).ravel()
        _, first, inv = np.unique(gkey, return_index=True, return_inverse=True)
        inv = inv.reshape(len(sel), -1)
        t = np.arange(k + 1) / k  # the same expressions as _fine_cells: the same floats
        a = terrain.a0_m + (ij[:, 0, None, None] + t[None, :, None]) * terrain.da_m
        n = terrain.n0_m + (ij[:, 1, None, None] + t[None, None, :]) * terrain.dn_m
        a_all = np.broadcast_to(a, (len(sel), k + 1, k + 1)).reshape(-1)
        n_all = np.broadcast_to(n, (len(sel), k + 1, k + 1)).reshape(-1)
        xy = terrain.frame.to_world(np.column_stack([a_all[first], n_all[first]]))
        v = np.column_stack([xy, fine.z_m.reshape(-1)[first]])
        nrm = fine.normals_enu.reshape(-1, 3)[first]
        pit = fine.pit_m.reshape(-1)[first]
        f = np.concatenate(
            [
                np.stack([inv[:, l00], inv[:, l10], inv[:, l11]], -1).reshape(-1, 3),
                np.stack([inv[:, l00], inv[:, l11], inv[:, l01]], -1).reshape(-1, 3),
            ]
        ).astype(np.int32)
        in_pit = (pit[f] > 1e-6).any(axis=1)
        cell_flat = ij[:, 0] * (nn - 1) + ij[:, 1]
        centre = xy.mean(axis=0)
        out.append(
            ReliefTile(
                vertices=v,
                normals=nrm,
                faces=f[~in_pit],
                scour_faces=f[in_pit],
                coarse_faces=np.concatenate([cell_flat, cell_flat + n_cells_coarse]),
                centre_xy=centre,
                radius_m=float(np.max(np.linalg.norm(xy - centre, axis=1))),
            )
        )
    return out
