"""Seafloor terrain: a regular triangle-mesh grid of the seabed relief, refined near the cable, and a sediment texture."""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from auvsim.cable_frame import CableFrame
from auvsim.config import SceneConfig
from auvsim.routes import Route
from auvsim.scene.relief import Relief, build_relief
from auvsim.seabed import Seabed

SURFACE_EPS_M = 0.005  # draped strips (clutter, cable ends) float this far above the faceted terrain (no z-fighting)


@dataclass(frozen=True)
class TerrainGrid:
    """Height grid laid out in the route's truth cable frame (along, normal), metres.

    Vertex (i, j) sits at along = a0 + i * da, normal = n0 + j * dn; each cell is split into
    triangles (00, 10, 11) and (00, 11, 01). `height_m` interpolates exactly these triangles,
    so it returns the surface the renderer draws, not the analytic seabed; where `relief` refines
    a cell (ripples, scour pits near the cable) it interpolates the fine triangles instead.
    `base_height_m` is the coarse bed alone: what the cable rests on and its burial is measured from.
    """

    frame: CableFrame
    a0_m: float
    n0_m: float
    da_m: float
    dn_m: float
    z_m: np.ndarray  # (na, nn) heights, ENU z
    relief: Relief | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return self.z_m.shape  # type: ignore[return-value]

    @property
    def extent_m(self) -> tuple[float, float]:
        na, nn = self.shape
        return (na - 1) * self.da_m, (nn - 1) * self.dn_m

    def _rows(self, rows: tuple[int, int] | None) -> tuple[int, int]:
        return (0, self.shape[0] - 1) if rows is None else (int(rows[0]), int(rows[1]))

    def vertices_enu_m(self, rows: tuple[int, int] | None = None) -> np.ndarray:
        """(V, 3) ENU vertices of vertex rows [i0, i1] (default all), row-major: the same floats whatever the rows."""
        i0, i1 = self._rows(rows)
        nn = self.shape[1]
        a = self.a0_m + self.da_m * np.arange(i0, i1 + 1)
        n = self.n0_m + self.dn_m * np.arange(nn)
        aa, nn_ = np.meshgrid(a, n, indexing="ij")
        xy = self.frame.to_world(np.column_stack([aa.ravel(), nn_.ravel()]))
        return np.column_stack([xy, self.z_m[i0 : i1 + 1].ravel()])

    def faces(self, rows: tuple[int, int] | None = None) -> np.ndarray:
        """Triangles of the cells between vertex rows [i0, i1] (default all), indexing `vertices_enu_m(rows)`.

        Lower triangles (00, 10, 11) of every cell first, then the upper ones (00, 11, 01), cells row-major.
        """
        i0, i1 = self._rows(rows)
        na, nn = i1 - i0 + 1, self.shape[1]
        v00 = (np.arange(na - 1)[:, None] * nn + np.arange(nn - 1)[None, :]).ravel()
        v10, v11, v01 = v00 + nn, v00 + nn + 1, v00 + 1
        return np.concatenate([np.column_stack([v00, v10, v11]), np.column_stack([v00, v11, v01])]).astype(np.int32)

    def normals_enu(self, rows: tuple[int, int] | None = None) -> np.ndarray:
        """Smooth per-vertex normals from the grid slopes (rotated from the cable frame to ENU), rows [i0, i1].

        The slopes are central differences (one-sided at the grid's edges): a block of rows is differenced with
        one neighbouring row either side and trimmed, so its normals equal the whole grid's bit for bit.
        """
        i0, i1 = self._rows(rows)
        s0, s1 = max(i0 - 1, 0), min(i1 + 1, self.shape[0] - 1)
        dz_da, dz_dn = np.gradient(self.z_m[s0 : s1 + 1], self.da_m, self.dn_m)
        dz_da, dz_dn = dz_da[i0 - s0 : i1 - s0 + 1], dz_dn[i0 - s0 : i1 - s0 + 1]
        ax, nx = self.frame.along_axis, self.frame.normal_axis
        grad_xy = dz_da.ravel()[:, None] * ax[None, :] + dz_dn.ravel()[:, None] * nx[None, :]
        nrm = np.column_stack([-grad_xy, np.ones(len(grad_xy))])
        return nrm / np.linalg.norm(nrm, axis=1, keepdims=True)

    @cached_property
    def _scalar_consts(self) -> tuple[float, ...]:
        # cos/sin as numpy computes them, so the scalar path below gives the array path's numbers exactly.
        b = self.frame.bearing_rad
        return (*self.frame.origin_xy_m, float(np.cos(b)), float(np.sin(b)))

    def _height_scalar(self, x: float, y: float, fine: bool = True) -> float:
        ox, oy, c, s = self._scalar_consts
        px, py = x - ox, y - oy
        a, n = px * c + py * s, -px * s + py * c
        na, nn = self.z_m.shape
        fa = min(max((a - self.a0_m) / self.da_m, 0.0), na - 1.0)
        fn = min(max((n - self.n0_m) / self.dn_m, 0.0), nn - 1.0)
        i, j = min(int(fa), na - 2), min(int(fn), nn - 2)
        u, v = fa - i, fn - j
        z = self.z_m
        rel = self.relief
        if fine and rel is not None and rel.cell_index[i, j] >= 0:
            k = rel.k
            fu, fv = u * k, v * k
            p, q = min(int(fu), k - 1), min(int(fv), k - 1)
            u, v = fu - p, fv - q
            z = rel.fine_z(int(rel.cell_index[i, j]))
            i, j = p, q
        z00, z11 = float(z[i, j]), float(z[i + 1, j + 1])
        if u >= v:
            return (1 - u) * z00 + (u - v) * float(z[i + 1, j]) + v * z11
        return (1 - v) * z00 + (v - u) * float(z[i, j + 1]) + u * z11

    def base_height_m(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """z of the coarse bed at ENU (x, y), without the relief's ripples and scour pits."""
        return self.height_m(x, y, fine=False)

    def height_m(self, x: np.ndarray, y: np.ndarray, fine: bool = True) -> np.ndarray:
        """z of the rendered surface at ENU (x, y); outside the grid the nearest edge value."""
        if np.ndim(x) == 0 and np.ndim(y) == 0:
            # One point (the mission asks every frame): plain floats, ~20x faster than the array path.
            return np.asarray(self._height_scalar(float(x), float(y), fine))
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        an = self.frame.to_cable(np.column_stack([x.ravel(), y.ravel()]))
        na, nn = self.shape
        fa = np.clip((an[:, 0] - self.a0_m) / self.da_m, 0.0, na - 1.0)
        fn = np.clip((an[:, 1] - self.n0_m) / self.dn_m, 0.0, nn - 1.0)
        i = np.minimum(fa.astype(int), na - 2)
        j = np.minimum(fn.astype(int), nn - 2)
        u, v = fa - i, fn - j
        z = self.z_m
        z00, z10, z11, z01 = z[i, j], z[i + 1, j], z[i + 1, j + 1], z[i, j + 1]
        rel = self.relief
        if fine and rel is not None:
            c = rel.cell_index[i, j]
            m = c >= 0
            if m.any():
                k = rel.k
                fu, fv = u[m] * k, v[m] * k
                p, q = np.minimum(fu.astype(int), k - 1), np.minimum(fv.astype(int), k - 1)
                u, v = u.copy(), v.copy()
                u[m], v[m] = fu - p, fv - q
                # The four corners of each point's fine cell at once (computes what is not cached yet).
                cm = np.tile(c[m], 4)
                pp = np.concatenate([p, p + 1, p + 1, p])
                qq = np.concatenate([q, q, q + 1, q + 1])
                zf = rel.fine_z_at(cm, pp, qq).reshape(4, -1)
                for arr, zc in zip((z00, z10, z11, z01), zf, strict=True):
                    arr[m] = zc
        lower = u >= v  # triangle (00, 10, 11) below the cell diagonal
        out = np.where(
            lower,
            (1 - u) * z00 + (u - v) * z10 + v * z11,
            (1 - v) * z00 + (v - u) * z01 + u * z11,
        )
        return out.reshape(x.shape)


def terrain_bounds_cable_m(route: Route, cfg: SceneConfig) -> tuple[float, float, float, float]:
    """(a_min, a_max, n_min, n_max) of the terrain in the truth cable frame.

    Along: the route plus the margin. Across: `terrain_halfwidth_uncertainties` x the initial
    uncertainty plus the margin either side of the route (1 covers the issue's 2U-wide search
    band; 2 also covers a prior displaced by up to 90 % of U with its own +/-U search band).
    """
    an = route.truth_frame.to_cable(route.points_enu_m[:, :2])
    m = cfg.terrain_margin_m
    half = cfg.terrain_halfwidth_uncertainties * route.initial_uncertainty_m + m
    return an[:, 0].min() - m, an[:, 0].max() + m, an[:, 1].min() - half, an[:, 1].max() + half


def build_terrain(route: Route, cfg: SceneConfig) -> TerrainGrid:
    """Grid the seabed relief over the search area, as fine as the triangle budget allows."""
    a_min, a_max, n_min, n_max = terrain_bounds_cable_m(route, cfg)
    la, ln = a_max - a_min, n_max - n_min
    # Two triangles per cell: spacing so that `terrain_budget_length_m` of the grid stays within the budget. A longer
    # route keeps that spacing (a render tile holds only the rows near the camera), so the seabed's resolution
    # does not degrade with route length; a shorter one spends the whole budget on what it has.
    budget_la = min(la, cfg.terrain_budget_length_m)
    spacing = max(cfg.terrain_min_spacing_m, float(np.sqrt(2.0 * budget_la * ln / cfg.terrain_max_triangles)))
    na = max(2, int(np.ceil(la / spacing)) + 1)
    nn = max(2, int(np.ceil(ln / spacing)) + 1)
    da, dn = la / (na - 1), ln / (nn - 1)
    frame = route.truth_frame
    a = a_min + da * np.arange(na)
    n = n_min + dn * np.arange(nn)
    aa, nn_ = np.meshgrid(a, n, indexing="ij")
    xy = frame.to_world(np.column_stack([aa.ravel(), nn_.ravel()]))
    # Ripples (centimetres, 0.6 m wavelength) as geometry over the whole grid would cost ~10x fps: the texture
    # carries them everywhere, the relief refines only the cells near the cable (scene/relief.py).
    z = route.seabed.relief_m(xy[:, 0], xy[:, 1]).reshape(na, nn)
    grid = TerrainGrid(frame=frame, a0_m=float(a_min), n0_m=float(n_min), da_m=da, dn_m=dn, z_m=z)
    return replace(grid, relief=build_relief(grid, route, cfg))


@dataclass(frozen=True)
class RippleField:
    """The seabed's ripple wave: unit direction, wavelength, phase and amplitude (recovered by sampling)."""

    direction_xy: np.ndarray
    wavelength_m: float
    phase_rad: float
    amplitude_m: float


def ripple_field(seabed: Seabed) -> RippleField:
    """Recover the single ripple sinusoid of `seabed.ripples_m` from samples (public API only)."""
    lam = seabed.ripple_wavelength_m
    k = 2 * np.pi / lam
    # The gradient of a sinusoid points along its wave vector wherever it is non-zero.
    probe = np.linspace(0.0, lam, 7)[:, None] * np.array([0.37, 0.61])
    h = 1e-4
    gx = (seabed.ripples_m(probe[:, 0] + h, probe[:, 1]) - seabed.ripples_m(probe[:, 0] - h, probe[:, 1])) / (2 * h)
    gy = (seabed.ripples_m(probe[:, 0], probe[:, 1] + h) - seabed.ripples_m(probe[:, 0], probe[:, 1] - h)) / (2 * h)
    best = int(np.argmax(np.hypot(gx, gy)))
    if np.hypot(gx[best], gy[best]) < 1e-9:
        return RippleField(np.array([1.0, 0.0]), lam, 0.0, 0.0)
    d = np.array([gx[best], gy[best]]) / np.hypot(gx[best], gy[best])
    w = np.linspace(0.0, lam, 16, endpoint=False)
    r = seabed.ripples_m(w * d[0], w * d[1])
    basis = np.column_stack([np.sin(k * w), np.cos(k * w)])
    (alpha, beta), *_ = np.linalg.lstsq(basis, r, rcond=None)
    return RippleField(d, lam, float(np.arctan2(beta, alpha)), float(np.hypot(alpha, beta)))


def ripple_texcoords(xy_enu_m: np.ndarray, ripple: RippleField, tile_m: float) -> np.ndarray:
    """Texture coordinates that align the texture's u axis with the ripple wave vector, in phase."""
    d = ripple.direction_xy
    w = xy_enu_m[:, 0] * d[0] + xy_enu_m[:, 1] * d[1]
    v = -xy_enu_m[:, 0] * d[1] + xy_enu_m[:, 1] * d[0]
    k = 2 * np.pi / ripple.wavelength_m
    return np.column_stack([(w + ripple.phase_rad / k) / tile_m, v / tile_m])


def _periodic_noise(rng: np.random.Generator, size: int, cutoff_px: float) -> np.ndarray:
    """Tileable smooth noise (FFT-filtered white noise is periodic on the tile), zero mean, unit std."""
    spec = np.fft.fft2(rng.standard_normal((size, size)))
    f = np.fft.fftfreq(size) * size
    fr = np.hypot(f[:, None], f[None, :])
    smooth = np.real(np.fft.ifft2(spec * np.exp(-((fr / cutoff_px) ** 2))))
    return (smooth - smooth.mean()) / max(smooth.std(), 1e-12)


def sediment_texture(
    ripple: RippleField,
    periods: int,
    size_px: int,
    rng: np.random.Generator,
    base_rgb: tuple[float, float, float],
    grain: float = 1.0,
) -> np.ndarray:
    """(size, size, 3) uint8 tileable sediment: ripple banding along u, mottling, sparse shell grit, cm/mm grain.

    `grain` scales the contrast of the centimetre and millimetre grain (0: none).
    """
    u = np.arange(size_px) / size_px
    phase = 2 * np.pi * periods * u
    k = 2 * np.pi / ripple.wavelength_m
    slope = ripple.amplitude_m * k * np.cos(phase)  # lit flank vs shadowed flank under the lamps
    crest = np.sin(phase)  # troughs gather darker detritus
    band = 1.0 + 1.5 * slope + 0.08 * crest
    shade = band[None, :] * (1.0 + 0.10 * _periodic_noise(rng, size_px, 6.0) + 0.05 * _periodic_noise(rng, size_px, 40))
    grit = rng.random((size_px, size_px)) < 0.004
    shade = np.where(grit, shade * 1.5, shade)
    # Centimetre and millimetre grain (sand, shell fragments, burrow openings): without it the bed is smooth
    # blobs that look out of focus beside the sharp cable at 1-2 m. Drawn after the rest, so the coarser
    # patterns keep their seeds. Scales in cycles per tile, from the tile's length (periods x wavelength);
    # amplitudes by eye against seabed photographs, not measured values.
    tile_m = periods * ripple.wavelength_m
    nyquist = size_px / 2
    for feature_m, amp in ((0.02, 0.06), (0.005, 0.08)):
        shade = shade * (1.0 + grain * amp * _periodic_noise(rng, size_px, min(tile_m / feature_m, nyquist)))
    rgb = np.clip(shade[..., None] * np.asarray(base_rgb)[None, None, :], 0.0, 1.0)
    # Image rows run along v; columns along u (ripple wave vector).
    return (rgb * 255).astype(np.uint8)
