"""Cable mesh cache entries with the right key but bad arrays inside: one warning line naming the file, then a rebuild."""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest

from auvsim.config import load_config
from auvsim.routes import reference_route
from auvsim.scene import CableCacheWarning, build_scene

# ripple relief and clutter left out (build_scene(clutter=False) keeps the cable and its fouling): the cable mesh
# cache is what these tests exercise, and a build takes ~0.26 s instead of ~2.4 s
SMALL = ["scene.terrain_max_triangles=2000", "scene.texture_size_px=16", "scene.relief_halfwidth_m=0"]


@pytest.fixture(scope="module")
def route():
    return reference_route(1)


@pytest.fixture(scope="module")
def good_entry(route, tmp_path_factory):
    """One good cache entry (its file name and bytes) and the mesh vertices of the scene built with it."""
    d = tmp_path_factory.mktemp("good_cache")
    good = build_scene(route, load_config(None, SMALL), cache_dir=d, clutter=False)
    p = _entry(d)
    return p.name, p.read_bytes(), good.model.mesh_vert.copy()


def _entry(d):
    (p,) = sorted(p for p in d.iterdir() if p.suffix == ".npz")
    return p


def _rewrite(path, **changes):
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    for k, fn in changes.items():
        arrays[k] = fn(arrays[k])
    np.savez(path, **arrays)


def _nan_at(i):
    def f(a):
        a = a.astype(float if a.dtype.kind != "f" else a.dtype).copy()
        a.flat[i] = np.nan
        return a

    return f


DAMAGE = {
    "nan in chunk arcs": {"chunk_arc_m": _nan_at(1)},
    "nan in vertices": {"v0": _nan_at(4)},
    "nan in normals": {"n0": _nan_at(7)},
    "face index past the vertices": {"f0": lambda f: f + 10**6},
    "float faces": {"f0": lambda f: f.astype(float)},
    "arcs of the wrong shape": {"chunk_arc_m": lambda a: a.ravel()},
    "reversed arcs": {"chunk_arc_m": lambda a: a[:, ::-1]},
    "arcs past the route": {"chunk_arc_m": lambda a: a + 1e4},
    "more chunks than arrays": {"chunk_arc_m": lambda a: np.vstack([a, a[-1:]])},
}


@pytest.mark.parametrize("damage", list(DAMAGE))
def test_bad_entry_with_the_right_key_is_rebuilt(route, good_entry, tmp_path, damage):
    cfg = load_config(None, SMALL)
    name, raw, good_vert = good_entry
    (tmp_path / name).write_bytes(raw)  # each case damages its own copy of the module's good entry
    path = _entry(tmp_path)
    _rewrite(path, **DAMAGE[damage])
    with pytest.warns(CableCacheWarning) as got:
        again = build_scene(route, cfg, cache_dir=tmp_path, clutter=False)
    (w,) = got
    msg = str(w.message)
    assert msg.startswith(f"{path}: cable mesh cache is corrupt") and "rebuilding" in msg and "\n" not in msg
    assert not again.cache_hit
    assert np.array_equal(again.model.mesh_vert, good_vert)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CableCacheWarning)
        assert build_scene(route, cfg, cache_dir=tmp_path, clutter=False).cache_hit


def test_cli_prints_the_cache_warning_on_one_line(route, tmp_path):
    """Through the CLI, a Python warning is one `auvsim: warning:` line naming the file (no source line)."""
    code = (
        "import sys, warnings\n"
        "from auvsim.cli import install_one_line_warnings\n"
        "install_one_line_warnings()\n"
        "from auvsim.scene import CableCacheWarning\n"
        f"warnings.warn({str(tmp_path / 'x.npz')!r} + ': cable mesh cache is corrupt (ValueError: bad\\n  thing); "
        "rebuilding it', CableCacheWarning)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    lines = proc.stderr.strip().splitlines()
    assert lines == [
        f"auvsim: warning: {tmp_path / 'x.npz'}: cable mesh cache is corrupt (ValueError: bad thing); rebuilding it"
    ]
