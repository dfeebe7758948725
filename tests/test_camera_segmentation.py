"""Segmentation renders decoded: IDCOLOR bytes -> segment index -> (object id, type), for every geom count."""

from types import SimpleNamespace

import numpy as np
import pytest

from auvsim.camera.segmentation import decode_segmentation, segmentation_index


def _scene(ngeom: int, skip: int = 3):
    """A stand-in MjvScene: geom k has segid k (every `skip`-th has none), object id 2k + 1, type k % 5."""
    geoms = [SimpleNamespace(segid=-1 if k % skip == 0 else k, objid=2 * k + 1, objtype=k % 5) for k in range(ngeom)]
    return SimpleNamespace(ngeom=ngeom, geoms=geoms)


def _idcolor(segid_plus_one: np.ndarray) -> np.ndarray:
    """MuJoCo's IDCOLOR: segid + 1 as a 24-bit colour, red the low byte (0: nothing hit)."""
    v = segid_plus_one.astype(np.int64)
    return np.stack([v & 255, (v >> 8) & 255, (v >> 16) & 255], axis=-1).astype(np.uint8)


@pytest.mark.parametrize("ngeom", [12, 254, 300, 70000])
def test_every_geom_count_decodes_to_its_object_and_type(ngeom):
    scene = _scene(ngeom)
    rng = np.random.default_rng(ngeom)
    segid = rng.integers(-1, ngeom, (9, 13))
    segid[0, 0], segid[0, 1] = -1, ngeom - 1  # background and the last geom
    seg = decode_segmentation(_idcolor(segid + 1), scene)
    want = np.full(segid.shape + (2,), -1, np.int32)
    for (i, j), s in np.ndenumerate(segid):
        if s >= 0 and s % 3 != 0:  # geoms without a segment id stay background
            want[i, j] = (2 * s + 1, s % 5)
    assert seg.dtype == np.int32 and np.array_equal(seg, want)
    index = segmentation_index(_idcolor(segid + 1), scene)
    assert index.index.dtype == (np.uint8 if ngeom < 255 else np.int32)
    assert len(index.lut) >= 256 and tuple(index.lut[0]) == (-1, -1)


def test_colours_beyond_the_geom_count_read_as_the_last_row_not_out_of_range():
    scene = _scene(300)
    rgb = _idcolor(np.array([[5000, 301]]))  # not a segment of this scene (stray bytes)
    seg = decode_segmentation(rgb, scene)
    assert seg.shape == (1, 2, 2)
    assert np.array_equal(seg[0, 0], seg[0, 1])  # both clipped to row ngeom (the last geom's segment)
