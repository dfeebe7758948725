"""Assemble the seafloor scene with MjSpec: terrain, cable chunks, the attached vehicle, lights and camera."""

from __future__ import annotations

import itertools
import struct
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from auvsim.atomic import atomic_write_bytes, atomic_write_text
from auvsim.config import Config, SceneConfig
from auvsim.errors import ConfigError, UserError
from auvsim.routes import Route, make_prior
from auvsim.scene.cable import (
    CableProfile,
    cable_profile,
    cable_texcoords,
    cached_cable_meshes,
    mound_meshes,
)
from auvsim.scene.classes import CLASS_ID
from auvsim.scene.clutter import Clutter, ClutterSource, cached_clutter, resolve_densities
from auvsim.scene.names import VEHICLE_PREFIX
from auvsim.scene.relief import relief_block_cells, relief_tiles
from auvsim.scene.terrain import (
    TerrainGrid,
    _periodic_noise,
    build_terrain,
    ripple_field,
    ripple_texcoords,
    sediment_texture,
)

SCENE_VERSION = "seafloor-v2"
HIDDEN_GROUP = 5  # mjvOption shows groups 0-2 by default; Scene.cull moves far chunks here
CABLE_GROUP = 0
TERRAIN_GROUP = 0
CLUTTER_GROUP = 1  # drawn by default; rays that ask for group 0 (terrain + cable) pass through it
CABLE_TEXTURE_TILE_M = 2.0
REPO_ROOT = Path(__file__).resolve().parents[2]


@dataclass
class Scene:
    """A compiled seafloor scene and the ground truth needed to label and score it."""

    spec: mujoco.MjSpec
    model: mujoco.MjModel  # everything: what the renderer draws
    data: mujoco.MjData
    route: Route
    terrain: TerrainGrid
    profile: CableProfile
    cable_geom_ids: np.ndarray  # (n_chunks,) geom ids, chunk order
    chunk_arc_m: np.ndarray  # (n_chunks, 2) arc-length range of each chunk
    texture_rgb: np.ndarray  # (H, W, 3) uint8 sediment tile (export writes it as PNG)
    cache_hit: bool
    geom_class: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int16))  # (ngeom,) SEG_CLASSES id
    clutter: Clutter | None = None
    clutter_geom_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))  # (G,) clutter geoms
    mound_geom_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))  # mound geoms
    mound_chunk: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))  # cable chunk of each mound geom
    relief: ReliefGeoms | None = None  # fine ripple / scour tiles near the cable and the coarse patches they replace
    clutter_margin_m: float = 1.0
    clutter_index: np.ndarray | None = None  # (G,) index into `clutter`'s geom arrays of each clutter geom; None: all
    clutter_cache_hit: bool = False
    vehicle_body: str = VEHICLE_PREFIX + "auv"
    camera_name: str = VEHICLE_PREFIX + "camera"
    terrain_block_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))  # coarse terrain blocks
    version: str = SCENE_VERSION
    # The vehicle alone, what physics steps: the seabed geoms never touch it (contype 0, and the vehicle has no
    # contact with the seabed in this simulator), but MuJoCo still places every world geom in each mj_step
    # (path 3 with clutter: 3630 geoms, ~40 us a step against ~2.5 us for the vehicle alone). Stepping this
    # model keeps mj_step flat in route length; `sync` copies its state into `data` before a render.
    physics_model: mujoco.MjModel | None = None
    physics_data: mujoco.MjData | None = None
    _chunk_centres_xy: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._chunk_centres_xy = np.array(
            [
                self.profile.centre_enu_m[np.searchsorted(self.profile.arc_m, 0.5 * (a + b)), :2]
                for a, b in self.chunk_arc_m
            ]
        ).reshape(-1, 2)

    def sync(self) -> None:
        """Copy the physics state into the render model's data and place its bodies, cameras and lights."""
        pd = self.physics_data
        if pd is None or pd is self.data:
            return
        d = self.data
        d.qpos[:] = pd.qpos
        d.qvel[:] = pd.qvel
        d.time = pd.time
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_comPos(self.model, d)
        mujoco.mj_camlight(self.model, d)

    def leaves_tile(self) -> bool:
        """Whether the next `sync` compiles a new render model (never: a whole scene is one model)."""
        return False

    def reset_data(self) -> None:
        """Reset the render data and the physics data to qpos0."""
        mujoco.mj_resetData(self.model, self.data)
        if self.physics_data is not None and self.physics_data is not self.data:
            mujoco.mj_resetData(self.physics_model, self.physics_data)

    @property
    def terrain_geom_ids(self) -> np.ndarray:
        """Every geom of the seabed surface: the terrain, its relief tiles and the coarse patches they swap with."""
        ids = [self.terrain_block_ids]
        if self.relief is not None:
            ids += [self.relief.fine_ids, self.relief.coarse_ids]
        return np.concatenate(ids)

    def terrain_height_m(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """z of the terrain surface as rendered (ENU metres); outside the terrain the nearest edge."""
        return self.terrain.height_m(x, y)

    def cable_exposure(self, arc_m: np.ndarray) -> np.ndarray:
        """Visible fraction of the cable section at each arc length: 1 exposed, 0 fully buried."""
        return np.interp(np.asarray(arc_m, float), self.profile.arc_m, self.profile.exposure)

    def place_vehicle(self, xy_enu_m: np.ndarray, altitude_m: float, heading_rad: float) -> None:
        """Put the vehicle's DVL `altitude_m` above the rendered terrain, level, heading ENU yaw; zero velocity."""
        x, y = float(xy_enu_m[0]), float(xy_enu_m[1])
        z = float(self.terrain_height_m(x, y)) + altitude_m - float(self.model.site(VEHICLE_PREFIX + "dvl").pos[2])
        jnt = self.model.joint(VEHICLE_PREFIX + "root")
        q = self.data.qpos[jnt.qposadr[0] : jnt.qposadr[0] + 7]
        q[:] = [x, y, z, np.cos(heading_rad / 2), 0.0, 0.0, np.sin(heading_rad / 2)]
        self.data.qvel[jnt.dofadr[0] : jnt.dofadr[0] + 6] = 0.0
        self.cull_clutter(np.array([x, y]), self.clutter_radius_m(altitude_m))
        mujoco.mj_forward(self.model, self.data)
        if self.physics_data is not None and self.physics_data is not self.data:
            self.physics_data.qpos[:] = self.data.qpos
            self.physics_data.qvel[:] = 0.0
            mujoco.mj_forward(self.physics_model, self.physics_data)

    def cull(self, camera_xy_enu_m: np.ndarray, radius_m: float, clutter_radius_m: float | None = None) -> int:
        """Hide cable chunks whose centre is farther than `radius_m` (plus half a chunk); returns how many show.

        Renders only; physics never sees the cable (contype 0). Call before rendering when the
        camera moved far; the default (never called) shows every chunk. Clutter is culled too, to
        `clutter_radius_m` (default `radius_m`), see `cull_clutter`.
        """
        self.cull_clutter(camera_xy_enu_m, radius_m if clutter_radius_m is None else clutter_radius_m)
        half = 0.5 * float(np.max(self.chunk_arc_m[:, 1] - self.chunk_arc_m[:, 0]))
        dist = np.linalg.norm(self._chunk_centres_xy - np.asarray(camera_xy_enu_m, float)[:2], axis=1)
        near = dist <= radius_m + half
        self.model.geom_group[self.cable_geom_ids] = np.where(near, CABLE_GROUP, HIDDEN_GROUP)
        # A mound shows exactly when its cable chunk does: the cable must never look unburied.
        self.model.geom_group[self.mound_geom_ids] = np.where(near[self.mound_chunk], CLUTTER_GROUP, HIDDEN_GROUP)
        return int(near.sum())

    def cull_clutter(self, camera_xy_enu_m: np.ndarray, radius_m: float) -> int:
        """Show only clutter geoms that reach within `radius_m` of the camera; returns how many show.

        Clutter covers the whole terrain (tens of thousands of triangles per 100 m2): drawing all of
        it would cost most of the frame. `place_vehicle` calls this with 1.5 x altitude + margin; a
        mission calls it every frame; `radius_m` = inf shows everything. The relief tiles (ripples, scour
        pits) within `radius_m` show too, each in place of its coarse patch (`ReliefGeoms.cull`).
        """
        if self.relief is not None:
            self.relief.cull(self.model, camera_xy_enu_m, radius_m)
        if self.clutter is None or not len(self.clutter_geom_ids):
            return 0
        sel = slice(None) if self.clutter_index is None else self.clutter_index
        dist = np.linalg.norm(self.clutter.geom_centre_xy[sel] - np.asarray(camera_xy_enu_m, float)[:2], axis=1)
        near = dist <= radius_m + self.clutter.geom_radius_m[sel]
        self.model.geom_group[self.clutter_geom_ids] = np.where(near, CLUTTER_GROUP, HIDDEN_GROUP)
        return int(near.sum())

    def clutter_radius_m(self, altitude_m: float) -> float:
        """Cull radius that covers the camera footprint at `altitude_m` (60 x 46 deg: half-diagonal 0.7 x altitude)."""
        return 1.5 * float(altitude_m) + self.clutter_margin_m

    def export(self, out_dir: Path) -> Path:
        """Write scene.xml plus its assets (texture PNGs, binary .msh meshes); loadable by MjModel.from_xml_path."""
        import cv2

        out = Path(out_dir)
        (out / "assets").mkdir(parents=True, exist_ok=True)
        spec = self.spec.copy()
        spec.modelfiledir = str(out) + "/"
        for tex in spec.textures:
            if not len(tex.data):
                continue
            # Every buffer texture (sediment, cable jacket, clutter palettes) becomes a PNG beside the MJCF.
            img = np.frombuffer(bytes(tex.data), np.uint8).reshape(tex.height, tex.width, tex.nchannel)
            rel = f"assets/{tex.name}.png"
            cv2.imwrite(str(out / rel), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
            tex.data = b""
            tex.width = tex.height = 0
            tex.file = rel
        for mesh in spec.meshes:
            if not len(mesh.uservert):
                continue
            rel = f"assets/{mesh.name.replace('/', '_')}.msh"
            _write_msh(out / rel, mesh)
            mesh.uservert = []
            mesh.usernormal = []
            mesh.usertexcoord = []
            mesh.userface = []
            mesh.file = rel
        xml = out / "scene.xml"
        atomic_write_text(xml, spec.to_xml())
        return xml


@dataclass
class ReliefGeoms:
    """Geom ids of the relief tiles: each tile's fine geoms show near the camera, its coarse patch elsewhere.

    Swapping (rather than drawing the fine tiles over the full coarse terrain) keeps one surface at every
    point, the one `TerrainGrid.height_m` returns wherever the camera can see; far from the camera the
    coarse patch stands in (the mean bed, without ripples or pits), so the terrain never has holes.
    """

    fine_ids: np.ndarray  # (G,) relief and scour geoms
    fine_tile: np.ndarray  # (G,) tile of each
    coarse_ids: np.ndarray  # (T,) coarse patch of each tile
    centre_xy: np.ndarray  # (T, 2)
    radius_m: np.ndarray  # (T,)

    def cull(self, model: mujoco.MjModel, camera_xy_enu_m: np.ndarray, radius_m: float) -> int:
        dist = np.linalg.norm(self.centre_xy - np.asarray(camera_xy_enu_m, float)[:2], axis=1)
        near = dist <= radius_m + self.radius_m
        model.geom_group[self.fine_ids] = np.where(near[self.fine_tile], TERRAIN_GROUP, HIDDEN_GROUP)
        model.geom_group[self.coarse_ids] = np.where(near, HIDDEN_GROUP, TERRAIN_GROUP)
        return int(near.sum())


def _write_msh(path: Path, mesh: mujoco.MjsMesh) -> None:
    """MuJoCo's binary .msh: int32 counts (vertex, normal, texcoord, face) then float32 / int32 data."""
    v = np.asarray(mesh.uservert, np.float32)
    n = np.asarray(mesh.usernormal, np.float32)
    t = np.asarray(mesh.usertexcoord, np.float32)
    f = np.asarray(mesh.userface, np.int32)
    parts = [struct.pack("<4i", len(v) // 3, len(n) // 3, len(t) // 2, len(f) // 3)]
    parts += [arr.astype(arr.dtype.newbyteorder("<")).tobytes() for arr in (v, n, t, f)]
    atomic_write_bytes(path, b"".join(parts))


def _rgb(name: str, value: list, n: int) -> list[float]:
    ok = len(value) == n and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in value)
    if not ok or not all(0.0 <= c <= 1.0 for c in value):
        raise ConfigError(f"{name} = {value!r}: expected {n} numbers in [0, 1]")
    return [float(c) for c in value]


def vehicle_mjcf(cfg: Config) -> Path:
    """The vehicle MJCF beside `vehicle.model` (relative paths: working directory, then the repository)."""
    p = Path(cfg.vehicle.model).with_suffix(".xml")
    for cand in (p, REPO_ROOT / p) if not p.is_absolute() else (p,):
        if cand.is_file():
            return cand
    raise UserError(f"vehicle.model = {cfg.vehicle.model!r}: vehicle MJCF {str(p)!r} not found beside it")


def _add_visual_mesh(spec: mujoco.MjSpec, name: str, vertices, normals, texcoords, faces) -> None:
    """A mesh asset of an open, visual-only surface (shell inertia: it has no volume)."""
    mesh = spec.add_mesh(name=name)
    # Python lists: MjSpec's setters copy a list ~2x faster than a numpy array (measured, MuJoCo 3.3).
    mesh.uservert = np.asarray(vertices, np.float32).ravel().tolist()
    mesh.usernormal = np.asarray(normals, np.float32).ravel().tolist()
    mesh.usertexcoord = np.asarray(texcoords, np.float32).ravel().tolist()
    mesh.userface = np.asarray(faces).ravel().tolist()
    mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL


def _add_visual_geom(spec: mujoco.MjSpec, name: str, meshname: str, material: str, group: int, **pose) -> None:
    """A mesh geom with contype/conaffinity 0: no collision hull is built and physics never touches it."""
    spec.worldbody.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_MESH,
        meshname=meshname,
        material=material,
        contype=0,
        conaffinity=0,
        group=group,
        **pose,
    )


def terrain_texture(route: Route, sc: SceneConfig) -> np.ndarray:
    """The scene's sediment texture tile (seeded by scene.seed: every tile of a route draws the same one)."""
    ripple = ripple_field(route.seabed)
    rng = np.random.default_rng([sc.seed, 0x5ED1])
    return sediment_texture(
        ripple,
        sc.texture_ripple_periods,
        sc.texture_size_px,
        rng,
        tuple(_rgb("scene.terrain_rgb", sc.terrain_rgb, 3)),
        grain=sc.texture_grain,
    )


def terrain_blocks(terrain: TerrainGrid, sc: SceneConfig, block_m: float) -> list[tuple[int, int]]:
    """Vertex rows [i0, i1] (neighbours share their end row) of the coarse terrain's ~`block_m` blocks, in along order.

    Each block is a whole number of relief blocks long (`relief_block_cells`), so every relief tile lies in one
    terrain block: a block's mesh (its cells less those its relief tiles refine) is the same in every render
    model that holds it, and a model holds a block's relief tiles exactly when it holds the block.
    """
    na = terrain.shape[0]
    b = relief_block_cells(terrain, sc.relief_tile_m)
    rows = b * max(1, int(round(block_m / (b * terrain.da_m))))
    edges = [*range(0, na - 1, rows), na - 1]
    return [(a, c) for a, c in itertools.pairwise(edges) if c > a]


def _add_terrain(
    spec: mujoco.MjSpec,
    terrain: TerrainGrid,
    route: Route,
    sc: SceneConfig,
    img: np.ndarray | None = None,
    along_m: tuple[float, float] | None = None,
    block_m: float = 15.0,
) -> tuple[np.ndarray, list[str], list[tuple[list[str], str, np.ndarray, float]]]:
    """Sediment texture and terrain meshes: (texture, block geoms, per relief tile (fine geoms, coarse patch, ...)).

    `along_m`: the along range (truth cable frame) whose terrain blocks (`terrain_blocks` of ~`block_m`) and
    their relief tiles to mesh; None: all of them.
    """
    ripple = ripple_field(route.seabed)
    tile_m = sc.texture_ripple_periods * ripple.wavelength_m
    img = terrain_texture(route, sc) if img is None else img
    tex = spec.add_texture(
        name="sediment", type=mujoco.mjtTexture.mjTEXTURE_2D, width=img.shape[1], height=img.shape[0], nchannel=3
    )
    tex.data = img.tobytes()
    mat = spec.add_material(name="sediment", specular=0.05, shininess=0.05, reflectance=0.0, texuniform=False)
    mat.texrepeat = [1.0, 1.0]
    mat.textures[int(mujoco.mjtTextureRole.mjTEXROLE_RGB)] = "sediment"
    blocks = terrain_blocks(terrain, sc, block_m)
    a0, da = terrain.a0_m, terrain.da_m
    if along_m is None:
        held, relief_along = blocks, None
    else:
        lo, hi = along_m
        held = [(i0, i1) for i0, i1 in blocks if a0 + i1 * da >= lo and a0 + i0 * da <= hi]
        # Strictly inside the held rows by half a cell: exactly the relief tiles of the held blocks.
        relief_along = (a0 + (held[0][0] + 0.5) * da, a0 + (held[-1][1] - 0.5) * da) if held else (np.inf, -np.inf)
    tiles = relief_tiles(terrain, sc.relief_tile_m, relief_along, sc)
    nn = terrain.shape[1]
    n_cells = (terrain.shape[0] - 1) * (nn - 1)
    refined = np.zeros(n_cells, bool)
    for t in tiles:
        refined[t.coarse_faces % n_cells] = True
    block_names = []
    for i0, i1 in held:
        verts = terrain.vertices_enu_m((i0, i1))
        faces = terrain.faces((i0, i1))
        cells = refined[i0 * (nn - 1) : i1 * (nn - 1)]
        name = f"terrain_{i0:06d}"
        tc = ripple_texcoords(verts[:, :2], ripple, tile_m)
        _add_visual_mesh(spec, name, verts, terrain.normals_enu((i0, i1)), tc, faces[~np.tile(cells, 2)])
        _add_visual_geom(spec, name, name, "sediment", TERRAIN_GROUP)
        block_names.append(name)
    names = []
    for ti, t in enumerate(tiles):
        fine = []
        tc = ripple_texcoords(t.vertices[:, :2], ripple, tile_m)
        for kind, f in (("relief", t.faces), ("scour", t.scour_faces)):
            if len(f):
                name = f"{kind}_{ti:04d}"
                _add_visual_mesh(spec, name, t.vertices, t.normals, tc, f)
                _add_visual_geom(spec, name, name, "sediment", TERRAIN_GROUP)
                fine.append(name)
        coarse = f"terrain_base_{ti:04d}"
        # The spec (and an exported MJCF) holds the fine tiles; a compiled scene swaps them by distance.
        _add_visual_mesh(spec, coarse, *_coarse_patch(terrain, t.coarse_faces, ripple, tile_m))
        _add_visual_geom(spec, coarse, coarse, "sediment", HIDDEN_GROUP)
        names.append((fine, coarse, t.centre_xy, t.radius_m))
    return img, block_names, names


def _coarse_patch(terrain: TerrainGrid, coarse_faces: np.ndarray, ripple, tile_m: float) -> tuple[np.ndarray, ...]:
    """(vertices, normals, texcoords, faces) of the coarse cells under a relief tile (`TerrainGrid.faces` ids)."""
    nn = terrain.shape[1]
    n_cells = (terrain.shape[0] - 1) * (nn - 1)
    cell_i = (coarse_faces % n_cells) // (nn - 1)
    i0, i1 = int(cell_i.min()), int(cell_i.max()) + 1
    # The tile's rows only: the same floats as the whole grid's (each row's vertices and normals are).
    local = coarse_faces % n_cells - i0 * (nn - 1) + (coarse_faces // n_cells) * (i1 - i0) * (nn - 1)
    faces = terrain.faces((i0, i1))[local]
    verts, normals = terrain.vertices_enu_m((i0, i1)), terrain.normals_enu((i0, i1))
    used = np.unique(faces)
    remap = np.full(len(verts), -1, np.int64)
    remap[used] = np.arange(len(used))
    tc = ripple_texcoords(verts[used, :2], ripple, tile_m)
    return verts[used], normals[used], tc, remap[faces]


def cable_texture(sc: SceneConfig, fouling: float, rng: np.random.Generator) -> np.ndarray:
    """(32, 256, 3) uint8 jacket texture, one CABLE_TEXTURE_TILE_M along: mottled jacket plus fouling patches.

    `fouling` is the share of texels under fouling (patches from thresholded smooth noise, so 1 is
    fully fouled and 0 a clean jacket); the jacket colour is `cable_rgba`.
    """
    jacket = np.asarray(_rgb("scene.cable_rgba", sc.cable_rgba, 4)[:3])
    foul_rgb = np.asarray(_rgb("scene.cable_fouling_rgb", sc.cable_fouling_rgb, 3))
    import cv2

    size = 256

    def around(noise: np.ndarray) -> np.ndarray:
        # 256 texels span the 2 m tile along; 8 of them match the ~4 cm half circumference (v is mirrored),
        # stretched to 32 rows, so patches come out roughly round on the cable rather than as rings.
        return cv2.resize(noise[:8].astype(np.float32), (size, 32), interpolation=cv2.INTER_LINEAR)

    mott = around(_periodic_noise(rng, size, 24.0))
    patch = around(_periodic_noise(rng, size, 50.0))
    grain = around(_periodic_noise(rng, size, 120.0))
    img = jacket[None, None, :] * (1.0 + sc.cable_colour_variation * mott[..., None])
    if fouling > 0:
        fouled = patch >= np.quantile(patch, 1.0 - fouling) if fouling < 1 else np.ones_like(patch, bool)
        img = np.where(fouled[..., None], foul_rgb[None, None, :] * (1.0 + 0.15 * grain[..., None]), img)
    return (np.clip(img, 0.0, 1.0) * 255).astype(np.uint8)


def _add_cable(spec: mujoco.MjSpec, chunks, sc: SceneConfig, fouling: float) -> list[str]:
    """Cable chunk meshes `chunks` = iterable of (chunk index, vertices, normals, texcoords, faces)."""
    img = cable_texture(sc, fouling, np.random.default_rng([sc.seed, 0xF0C1]))
    tex = spec.add_texture(
        name="cable", type=mujoco.mjtTexture.mjTEXTURE_2D, width=img.shape[1], height=img.shape[0], nchannel=3
    )
    tex.data = img.tobytes()
    alpha = _rgb("scene.cable_rgba", sc.cable_rgba, 4)[3]
    # Fouling is matte: it takes the jacket's gloss away in proportion to its cover.
    mat = spec.add_material(
        name="cable",
        rgba=[1.0, 1.0, 1.0, alpha],
        specular=sc.cable_specular * (1.0 - fouling),
        shininess=sc.cable_shininess,
        texuniform=False,
    )
    mat.textures[int(mujoco.mjtTextureRole.mjTEXROLE_RGB)] = "cable"
    names = []
    for i, v, n, tc, f in chunks:
        name = f"cable_{i:03d}"
        _add_visual_mesh(spec, name, v, n, tc, f)
        _add_visual_geom(spec, name, name, "cable", CABLE_GROUP)
        names.append(name)
    return names


def scene_mound_meshes(profile: CableProfile, terrain: TerrainGrid, route: Route, sc: SceneConfig) -> list:
    """`mound_meshes` with the sediment texture's coordinates: (chunk index, vertices, normals, texcoords, faces)."""
    ripple = ripple_field(route.seabed)
    tile_m = sc.texture_ripple_periods * ripple.wavelength_m
    return mound_meshes(profile, terrain, sc, lambda xy: ripple_texcoords(xy, ripple, tile_m))


def _add_mounds(spec: mujoco.MjSpec, mounds: list) -> tuple[list[str], list[int]]:
    names, chunks = [], []
    for ci, v, n, t, f in mounds:
        name = f"mound_{ci:03d}"
        _add_visual_mesh(spec, name, v, n, t, f)
        _add_visual_geom(spec, name, name, "sediment", CLUTTER_GROUP)
        names.append(name)
        chunks.append(ci)
    return names, chunks


def _add_clutter(spec: mujoco.MjSpec, clutter: Clutter, geoms: np.ndarray | None = None) -> list[str]:
    """The clutter's textures and materials, and its geoms `geoms` (default all) with the meshes they place."""
    for name, img in clutter.textures.items():
        tex = spec.add_texture(
            name=name, type=mujoco.mjtTexture.mjTEXTURE_2D, width=img.shape[1], height=img.shape[0], nchannel=3
        )
        tex.data = np.ascontiguousarray(img).tobytes()
    for name, (rgba, texname) in clutter.materials.items():
        mat = spec.add_material(name=name, rgba=list(rgba), specular=0.05, shininess=0.1, texuniform=False)
        if texname:
            mat.textures[int(mujoco.mjtTextureRole.mjTEXROLE_RGB)] = texname
    sel = np.arange(len(clutter.geom_mesh)) if geoms is None else np.sort(np.asarray(geoms, int))
    used = np.zeros(len(clutter.meshes), bool)
    used[clutter.geom_mesh[sel]] = True
    for mi in np.flatnonzero(used) if geoms is not None else range(len(clutter.meshes)):
        m = clutter.meshes[int(mi)]
        _add_visual_mesh(spec, m.name, m.vertices, m.normals, m.texcoords, m.faces)
    names = []
    for g in sel:
        mi, pos, quat = clutter.geom_mesh[g], clutter.geom_pos[g], clutter.geom_quat[g]
        m = clutter.meshes[int(mi)]
        name = f"clutter_{g:05d}"
        _add_visual_geom(spec, name, m.name, m.material, CLUTTER_GROUP, pos=pos.tolist(), quat=quat.tolist())
        names.append(name)
    return names


def _add_lights(spec: mujoco.MjSpec, route: Route, sc: SceneConfig) -> None:
    """Daylight from the surface on shallow routes; the vehicle's lamps come with its MJCF.

    The camera's image formation re-levels these lights each frame and applies the water's attenuation
    (daylight by K_d with depth); the levels here are what a plain `mujoco.Renderer` shows.
    """
    hl = spec.visual.headlight
    hl.active = 0
    hl.ambient = hl.diffuse = hl.specular = [0.0, 0.0, 0.0]
    if route.depth_m < sc.shallow_depth_m:
        amb = _rgb("scene.ambient_rgb", sc.ambient_rgb, 3)
        # Diffuse downwelling daylight, filtered blue-green; shadows off (its shading is near uniform anyway).
        spec.worldbody.add_light(
            name="downwelling",
            type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
            pos=[0.0, 0.0, 50.0],
            dir=[0.0, 0.0, -1.0],
            castshadow=False,
            diffuse=[2.0 * c for c in amb],
            specular=[0.0, 0.0, 0.0],
            ambient=[0.0, 0.0, 0.0],
        )


def _start_pose(route: Route, cfg: Config) -> tuple[np.ndarray, float]:
    """Above the prior map's first point, heading along it (where a mission would begin its search)."""
    prior = make_prior(route, cfg.displacement, seed=cfg.run.seed)
    p = prior.points_enu_m
    ahead = p[min(len(p) - 1, 5)] - p[0]
    return p[0], float(np.arctan2(ahead[1], ahead[0]))


def _attach_vehicle(spec: mujoco.MjSpec, cfg: Config, terrain: TerrainGrid, start_xy: np.ndarray, heading: float):
    """Attach the vehicle MJCF under a frame at the start pose, so qpos0 (and the exported MJCF) already hold it."""
    vehicle = mujoco.MjSpec.from_file(str(vehicle_mjcf(cfg)))
    body_z = float(vehicle.body("auv").pos[2])
    start_z = (
        float(terrain.height_m(start_xy[0], start_xy[1])) + cfg.vehicle.altitude_m - float(vehicle.site("dvl").pos[2])
    )
    frame = spec.worldbody.add_frame(
        pos=[float(start_xy[0]), float(start_xy[1]), start_z - body_z],
        quat=[np.cos(heading / 2), 0.0, 0.0, np.sin(heading / 2)],
    )
    frame.attach_body(vehicle.body("auv"), VEHICLE_PREFIX, "")
    cam = spec.camera(VEHICLE_PREFIX + "camera")
    cam.fovy = cfg.camera.fovy_deg
    cam.resolution = [cfg.camera.width_px, cfg.camera.height_px]


def _new_spec(name: str, cfg: Config) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.modelname = name
    spec.compiler.degree = False
    spec.option.timestep = cfg.run.physics_dt_s
    spec.option.density = 0.0  # hydrodynamics are computed outside MuJoCo (its fluid model has no buoyancy)
    spec.option.viscosity = 0.0
    return spec


def physics_spec(
    route: Route, cfg: Config, terrain: TerrainGrid, start_xy: np.ndarray, heading: float
) -> mujoco.MjSpec:
    """The vehicle alone at its start pose: what the mission steps (nothing else can touch the vehicle)."""
    spec = _new_spec(f"auvsim_{route.name}_physics", cfg)
    _attach_vehicle(spec, cfg, terrain, start_xy, heading)
    return spec


@dataclass
class SceneSource:
    """What every render model of a route is assembled from: truth geometry, clutter and the physics model.

    Built once per route; holds no mesh of the cable and no compiled render model (those are O(route
    length): `build_scene` assembles them whole, `auvsim.scene.tiles` per tile near the vehicle).
    """

    route: Route
    cfg: Config
    terrain: TerrainGrid
    profile: CableProfile
    clutter: Clutter | None
    clutter_hit: bool
    fouling: float
    start_xy: np.ndarray
    heading_rad: float
    physics_model: mujoco.MjModel
    physics_data: mujoco.MjData
    clutter_source: ClutterSource | None = None  # lazy clutter, drawn cell by cell (`clutter` is then None)


def scene_source(
    route: Route,
    cfg: Config,
    *,
    clutter: bool = True,
    cache_dir: Path | None = None,
    terrain: TerrainGrid | None = None,
    profile: CableProfile | None = None,
    lazy_clutter: bool = False,
) -> SceneSource:
    """Terrain, cable profile, clutter (when `clutter`) and the vehicle-only physics model of `route`.

    `lazy_clutter`: no clutter is drawn now; `clutter_source` draws it cell by cell where a render tile asks.
    """
    sc = cfg.scene
    terrain = build_terrain(route, sc) if terrain is None else terrain
    profile = cable_profile(route, terrain, sc, sc.seed) if profile is None else profile
    shallow = route.depth_m < sc.shallow_depth_m
    clutter_dir = None if cache_dir is None else Path(cache_dir) / "clutter"
    source = None
    if clutter and lazy_clutter:
        source = ClutterSource(route, terrain, profile, sc, shallow)
        clut, clutter_hit = None, False
    elif clutter:
        clut, clutter_hit = cached_clutter(route, terrain, profile, sc, shallow, clutter_dir)
    else:
        clut, clutter_hit = None, False
    fouling = resolve_densities(sc, shallow).cable_fouling
    start_xy, heading = _start_pose(route, cfg)
    physics_model = physics_spec(route, cfg, terrain, start_xy, heading).compile()
    physics_data = mujoco.MjData(physics_model)
    mujoco.mj_forward(physics_model, physics_data)
    return SceneSource(
        route, cfg, terrain, profile, clut, clutter_hit, fouling, start_xy, heading, physics_model, physics_data, source
    )


def render_scene(
    src: SceneSource,
    cable_chunks: list,
    chunk_arc_m: np.ndarray,
    mounds: list,
    *,
    clutter_geoms: np.ndarray | None = None,
    texture_rgb: np.ndarray | None = None,
    cache_hit: bool = False,
    along_m: tuple[float, float] | None = None,
) -> Scene:
    """Compile the render model of `src` holding the given cable chunks, mounds, terrain rows and clutter geoms.

    `cable_chunks`: (chunk index, vertices, normals, texcoords, faces) per chunk, `chunk_arc_m` their arc ranges;
    `mounds`: `scene_mound_meshes` entries of those chunks; `clutter_geoms` None: all of `src.clutter`. The
    terrain's blocks (`terrain_blocks`) and their relief tiles are those reaching into `along_m` (truth cable
    frame along range; None: all of them; relief within `scene.relief_max_triangles`). Clip planes and extent
    are the whole terrain's whatever the subset, so a subset draws the same pixels.
    """
    route, cfg, terrain, sc = src.route, src.cfg, src.terrain, src.cfg.scene
    spec = _new_spec(f"auvsim_{route.name}", cfg)
    # Blocks half the far clip long: a render tile holds little terrain beyond its reach, in few geoms.
    block_m = 0.5 * cfg.camera.zfar_m
    img, block_names, relief_names = _add_terrain(spec, terrain, route, sc, texture_rgb, along_m, block_m)
    cable_names = _add_cable(spec, cable_chunks, sc, src.fouling)
    mound_names, mound_chunks = _add_mounds(spec, mounds)
    clut = src.clutter
    clutter_names = _add_clutter(spec, clut, clutter_geoms) if clut is not None else []
    _add_lights(spec, route, sc)
    _attach_vehicle(spec, cfg, terrain, src.start_xy, src.heading_rad)

    la, ln = terrain.extent_m
    # Fixing the extent makes the clip planes absolute: MuJoCo scales znear/zfar by it.
    extent = 0.5 * float(np.hypot(la, ln))
    spec.stat.extent = extent
    spec.stat.center = [*terrain.frame.to_world(np.array([[terrain.a0_m + 0.5 * la, terrain.n0_m + 0.5 * ln]]))[0], 0.0]
    spec.visual.map.znear = cfg.camera.znear_m / extent
    spec.visual.map.zfar = cfg.camera.zfar_m / extent
    spec.visual.global_.offwidth = cfg.camera.width_px
    spec.visual.global_.offheight = cfg.camera.height_px
    spec.visual.global_.fovy = cfg.camera.fovy_deg
    spec.visual.quality.offsamples = 0  # MSAA halves llvmpipe fps; labels want hard edges anyway

    model = spec.compile()
    data = mujoco.MjData(model)
    if src.physics_model.nq != model.nq or src.physics_model.nv != model.nv:
        raise AssertionError("the physics model must hold exactly the render model's degrees of freedom")
    ids = _geom_ids(model, cable_names)
    mound_ids = _geom_ids(model, mound_names)
    clutter_ids = _geom_ids(model, clutter_names)
    geom_class = np.zeros(model.ngeom, np.int16)
    geom_class[model.geom_bodyid != 0] = CLASS_ID["vehicle"]
    geom_class[ids] = CLASS_ID["cable"]
    geom_class[mound_ids] = CLASS_ID["sediment_mound"]
    relief = _relief_geoms(model, relief_names)
    scour = [model.geom(n).id for fine, *_ in relief_names for n in fine if n.startswith("scour_")]
    geom_class[np.asarray(scour, np.int32)] = CLASS_ID["sediment_mound"]
    if clut is not None and len(clutter_ids):
        cls = clut.geom_class
        geom_class[clutter_ids] = cls if clutter_geoms is None else cls[np.sort(np.asarray(clutter_geoms, int))]
    scene = Scene(
        spec=spec,
        model=model,
        data=data,
        route=route,
        terrain=terrain,
        profile=src.profile,
        cable_geom_ids=ids,
        chunk_arc_m=np.asarray(chunk_arc_m, float).reshape(-1, 2),
        texture_rgb=img,
        cache_hit=cache_hit,
        geom_class=geom_class,
        clutter=clut,
        clutter_geom_ids=clutter_ids,
        mound_geom_ids=mound_ids,
        # Mounds name their chunk by route index; `cull` wants its position among this model's chunks.
        mound_chunk=np.searchsorted([c[0] for c in cable_chunks], mound_chunks).astype(np.int32),
        clutter_margin_m=sc.clutter_cull_margin_m,
        clutter_cache_hit=src.clutter_hit,
        physics_model=src.physics_model,
        physics_data=src.physics_data,
        clutter_index=None if clutter_geoms is None else np.sort(np.asarray(clutter_geoms, int)),
        relief=relief,
        terrain_block_ids=_geom_ids(model, block_names),
    )
    # Start with the clutter near the start pose only (drawing all of it is the slow path).
    scene.cull_clutter(src.start_xy, scene.clutter_radius_m(cfg.vehicle.altitude_m))
    mujoco.mj_forward(model, data)
    return scene


def build_scene(
    route: Route,
    cfg: Config,
    *,
    cache_dir: Path | None = Path("cable_meshes"),
    clutter: bool = True,
    terrain: TerrainGrid | None = None,
) -> Scene:
    """Build and compile the whole scene for `route`; cable meshes come from `cache_dir` when cached (None: no cache).

    `clutter=False` leaves the clutter out (for runs that never render, e.g. oracle missions: it only costs
    build time then); the cable's fouling still follows the clutter preset, so the cable looks the same.
    Its memory grows with the route (~180 MB/km compiled); `auvsim.scene.tiles.TiledScene` keeps it flat.
    `terrain`: already built for this route and scene config (auvsim.scene.shared).
    """
    sc = cfg.scene
    terrain = build_terrain(route, sc) if terrain is None else terrain
    meshes, profile, hit = cached_cable_meshes(route, terrain, sc, sc.seed, cache_dir)
    src = scene_source(route, cfg, clutter=clutter, cache_dir=cache_dir, terrain=terrain, profile=profile)
    tcs = cable_texcoords(profile, sc, CABLE_TEXTURE_TILE_M)
    chunks = [
        (i, v, n, tcs[i], f)
        for i, (v, n, f) in enumerate(zip(meshes.vertices, meshes.normals, meshes.faces, strict=True))
    ]
    mounds = scene_mound_meshes(profile, terrain, route, sc)
    return render_scene(src, chunks, meshes.chunk_arc_m, mounds, cache_hit=hit)


def _relief_geoms(model: mujoco.MjModel, names: list[tuple[list[str], str, np.ndarray, float]]) -> ReliefGeoms | None:
    if not names:
        return None
    fine = [(model.geom(n).id, ti) for ti, (fs, *_) in enumerate(names) for n in fs]
    return ReliefGeoms(
        fine_ids=np.array([g for g, _ in fine], np.int32),
        fine_tile=np.array([t for _, t in fine], np.int32),
        coarse_ids=np.array([model.geom(c).id for _, c, *_ in names], np.int32),
        centre_xy=np.array([c for *_, c, _ in names]).reshape(-1, 2),
        radius_m=np.array([r for *_, r in names], float),
    )


def _geom_ids(model: mujoco.MjModel, names: list[str]) -> np.ndarray:
    """Ids of named geoms; world geoms compile in the order they were added, checked at both ends."""
    if not names:
        return np.zeros(0, np.int32)
    first = model.geom(names[0]).id
    ids = np.arange(first, first + len(names), dtype=np.int32)
    if model.geom(names[-1]).id != ids[-1]:
        ids = np.array([model.geom(n).id for n in names], np.int32)
    return ids
