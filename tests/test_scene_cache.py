"""Cable mesh cache: hit on rebuild, keyed by mesh parameters, corrupt or truncated files rebuilt with a warning."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from auvsim.config import load_config
from auvsim.routes import reference_route
from auvsim.scene import CableCacheWarning, build_scene


@pytest.fixture(scope="module")
def route():
    return reference_route(1)


# ripple relief and clutter left out (build_scene(clutter=False) keeps the cable and its fouling): the cable mesh
# cache is what these tests exercise, and a build takes ~0.27 s instead of ~1.6 s
CABLE_ONLY = ["scene.relief_halfwidth_m=0"]


def _files(d):
    return sorted(p for p in d.iterdir() if p.suffix == ".npz")


def test_second_build_hits_the_cache_with_identical_meshes(route, tmp_path):
    cfg = load_config(None, CABLE_ONLY)
    a = build_scene(route, cfg, cache_dir=tmp_path, clutter=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CableCacheWarning)
        b = build_scene(route, cfg, cache_dir=tmp_path, clutter=False)
    assert not a.cache_hit and b.cache_hit
    assert len(_files(tmp_path)) == 1
    assert np.array_equal(a.model.mesh_vert, b.model.mesh_vert)


def test_mesh_parameters_change_the_key(route, tmp_path):
    build_scene(route, load_config(None, CABLE_ONLY), cache_dir=tmp_path, clutter=False)
    s = build_scene(
        route, load_config(overrides=[*CABLE_ONLY, "scene.cable_diameter_m=0.05"]), cache_dir=tmp_path, clutter=False
    )
    assert not s.cache_hit
    assert len(_files(tmp_path)) == 2


@pytest.mark.parametrize("damage", ["truncate", "garbage", "empty", "flipped"])
def test_corrupt_cache_file_is_rebuilt_with_a_warning(route, tmp_path, damage):
    cfg = load_config(None, CABLE_ONLY)
    good = build_scene(route, cfg, cache_dir=tmp_path, clutter=False)
    (path,) = _files(tmp_path)
    raw = path.read_bytes()
    if damage == "truncate":
        path.write_bytes(raw[: len(raw) // 2])
    elif damage == "garbage":
        path.write_bytes(b"not a cache file" * 100)
    elif damage == "empty":
        path.write_bytes(b"")
    else:  # a flipped byte in the middle of the array data (zip CRC catches it)
        mid = len(raw) // 2
        path.write_bytes(raw[:mid] + bytes([raw[mid] ^ 0xFF]) + raw[mid + 1 :])
    with pytest.warns(CableCacheWarning, match="corrupt"):
        again = build_scene(route, cfg, cache_dir=tmp_path, clutter=False)
    assert not again.cache_hit
    assert np.array_equal(again.model.mesh_vert, good.model.mesh_vert)
    # The rebuilt file is good again: the next build hits it silently.
    with warnings.catch_warnings():
        warnings.simplefilter("error", CableCacheWarning)
        assert build_scene(route, cfg, cache_dir=tmp_path, clutter=False).cache_hit


def test_no_cache_dir_builds_without_writing(route, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    s = build_scene(route, load_config(), cache_dir=None)  # the whole scene: nothing of it writes a cache
    assert not s.cache_hit
    assert list(tmp_path.iterdir()) == []
