"""Dataset writers: RLE byte-identical to pycocotools, bboxes, canonical JSON, atomic writes, COCO files that load."""

import json

import numpy as np
import pytest

from auvsim.atomic import atomic_write_bytes
from auvsim.dataset.writer import (
    coco_dataset,
    depth_to_png16,
    encode_png,
    encode_rle,
    mask_bbox,
    read_png,
)

mask_util = pytest.importorskip("pycocotools.mask")


def _masks():
    rng = np.random.default_rng(3)
    yield np.zeros((7, 5), np.uint8)
    yield np.ones((4, 9), np.uint8)
    for _ in range(60):
        h, w = (int(v) for v in rng.integers(1, 70, 2))
        yield (rng.random((h, w)) < rng.random()).astype(np.uint8)
    big = np.zeros((480, 640), np.uint8)
    big[:, 300:320] = 1  # long runs exercise multi-group count encoding
    yield big


def test_rle_matches_pycocotools_and_decodes_back():
    for m in _masks():
        ours = encode_rle(m)
        ref = mask_util.encode(np.asfortranarray(m))
        assert ours["counts"] == ref["counts"].decode()
        assert ours["size"] == list(ref["size"])
        back = mask_util.decode({"size": ours["size"], "counts": ours["counts"].encode()})
        assert np.array_equal(back, m)
        if m.any():
            assert mask_bbox(m) == [int(v) for v in mask_util.toBbox(ref)]
        assert int(mask_util.area(ref)) == int(m.sum())


def test_png_round_trip_rgb_and_16_bit(tmp_path):
    rgb = np.random.default_rng(0).integers(0, 256, (12, 16, 3), dtype=np.uint8)
    atomic_write_bytes(tmp_path / "a" / "rgb.png", encode_png(rgb))
    assert np.array_equal(read_png(tmp_path / "a" / "rgb.png"), rgb)
    d = depth_to_png16(np.array([[1.2345, 70.0], [np.nan, 0.0]]))
    atomic_write_bytes(tmp_path / "d.png", encode_png(d))
    assert read_png(tmp_path / "d.png").tolist() == [[1234, 65535], [0, 0]]
    assert encode_png(rgb) == encode_png(rgb)  # deterministic bytes
    assert not list(tmp_path.rglob(".*.tmp"))


@pytest.mark.parametrize("shape", [(1, 1, 3), (5, 1, 3), (1, 7, 3), (48, 64, 3), (480, 640, 3)])
def test_photo_png_decodes_to_the_same_pixels_in_two_readers(tmp_path, shape):
    """The dataset's own camera-PNG writer: OpenCV and Pillow both read back every pixel (RGB order kept)."""
    from PIL import Image

    rng = np.random.default_rng(shape[0] * 1000 + shape[1])
    smooth = np.linspace(0, 200, shape[1])[None, :, None] + np.array([0.0, 20.0, 40.0])
    rgb = np.clip(smooth + rng.normal(0, 6, shape), 0, 255).astype(np.uint8)
    rgb[0, 0] = (255, 0, 7)  # a wrap-around in the SUB filter's byte difference
    data = encode_png(rgb, photo=True)
    (tmp_path / "p.png").write_bytes(data)
    assert np.array_equal(read_png(tmp_path / "p.png"), rgb)
    with Image.open(tmp_path / "p.png") as im:
        assert im.mode == "RGB"
        assert np.array_equal(np.asarray(im), rgb)
    assert data == encode_png(np.ascontiguousarray(rgb[::-1][::-1]), photo=True)  # bytes depend on pixels only
    from auvsim.dataset.writer import encode_png_photo

    assert data == encode_png_photo(rgb)  # camera frames take the ISA-L writer


def test_photo_png_keeps_16_bit_images_and_refuses_other_layouts(tmp_path):
    from auvsim.dataset.writer import encode_png_photo

    rgb16 = np.random.default_rng(1).integers(0, 65536, (6, 9, 3), dtype=np.uint16)
    (tmp_path / "p16.png").write_bytes(encode_png(rgb16, photo=True))
    assert np.array_equal(read_png(tmp_path / "p16.png"), rgb16)
    with pytest.raises(ValueError, match="uint8"):
        encode_png_photo(rgb16)
    with pytest.raises(ValueError, match="uint8"):
        encode_png_photo(np.zeros((4, 4), np.uint8))


def test_coco_file_loads_with_pycocotools(tmp_path):
    from pycocotools.coco import COCO

    masks = [np.zeros((20, 30), bool) for _ in range(3)]
    masks[0][5:9, 2:25] = True
    masks[2][:, 10:12] = True
    recs = []
    for i, m in enumerate(masks):
        recs.append(
            {
                "index": i,
                "frame_id": f"{i:07d}",
                "split": "train" if i < 2 else "val",
                "route": 1,
                "kind": "inspection",
                "files": {"image": f"x/{i}.png"},
                "intrinsics": {"width": 30, "height": 20},
                "label": {"area_px": int(m.sum()), "bbox_px": mask_bbox(m), "rle": encode_rle(m)},
            }
        )
    path = tmp_path / "train.json"
    path.write_text(json.dumps(coco_dataset(recs, "train", "t")))
    coco = COCO(str(path))
    assert sorted(coco.getImgIds()) == [1, 2]
    (ann,) = coco.loadAnns(coco.getAnnIds())  # the cable-free frame has no annotation
    assert np.array_equal(coco.annToMask(ann).astype(bool), masks[0])
    assert ann["area"] == 4 * 23


def test_frame_files_land_in_new_nested_folders_and_empty_masks_have_a_zero_bbox(tmp_path):
    from auvsim.dataset.writer import write_frame_file

    target = tmp_path / "train" / "images" / "deep" / "0000001.png"
    write_frame_file(target, b"abc")
    assert target.read_bytes() == b"abc" and not list(tmp_path.rglob(".*.tmp"))
    import os

    mask = os.umask(0o022)
    os.umask(mask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~mask  # readable by others as a plain open() would make it
    assert mask_bbox(np.zeros((4, 6), bool)) == [0, 0, 0, 0]
    one = np.zeros((4, 6), bool)
    one[2, 5] = True
    assert mask_bbox(one) == [5, 2, 1, 1]


@pytest.mark.parametrize("shape", [(1, 1), (3, 1), (1, 9), (120, 160)])
def test_label_png_decodes_to_the_same_values_in_two_readers(tmp_path, shape):
    from PIL import Image

    from auvsim.dataset.writer import encode_png_labels

    rng = np.random.default_rng(shape[1])
    for labels in (rng.integers(0, 9, shape).astype(np.uint8), (rng.random(shape) < 0.3).astype(np.uint8) * 255):
        data = encode_png(labels)
        (tmp_path / "m.png").write_bytes(data)
        assert np.array_equal(read_png(tmp_path / "m.png"), labels)
        with Image.open(tmp_path / "m.png") as im:
            assert im.mode == "L" and np.array_equal(np.asarray(im), labels)
        assert data == encode_png(labels.copy()) == encode_png_labels(labels)  # label maps take the ISA-L writer


def test_label_png_refuses_other_layouts():
    from auvsim.dataset.writer import encode_png_labels

    for bad in (np.zeros((4, 4), np.uint16), np.zeros((4, 4, 3), np.uint8), np.zeros(4, np.uint8)):
        with pytest.raises(ValueError, match="uint8"):
            encode_png_labels(bad)
