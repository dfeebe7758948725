"""Dataset files: atomic PNG/NPY writes, COCO RLE (pycocotools), COCO annotation files and the dataset card."""

from __future__ import annotations

import hashlib
import io
import json
import struct
import zlib
from collections import Counter
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

# PNG zlib level 1 for 16-bit depth (smooth: the row filters and the match search pay).
PNG_COMPRESSION = 1
# Camera images are noisy, where zlib's match search is wasted. They are written as PNG with the SUB row
# filter and deflated by ISA-L (Intel's deflate, `isal` package) at level 1: 2.7 ms a 640x480 frame against
# 7.7 ms for OpenCV's fastest setting (Huffman-only, SUB) and 20 ms for zlib level 1; 4 % larger than the
# former on dataset frames (535 vs 514 kB, typical clutter, 12 frames) and ~10 % smaller than the latter.
# Masks and class maps take the same writer without a row filter (`encode_png_labels`).
ISAL_DEFLATE_LEVEL = 1
# 16-bit camera images (camera.bit_depth 16) go through OpenCV: Huffman-only with the SUB filter.
PNG_PHOTO_PARAMS = [
    cv2.IMWRITE_PNG_COMPRESSION,
    1,
    cv2.IMWRITE_PNG_STRATEGY,
    cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY,
    cv2.IMWRITE_PNG_FILTER,
    cv2.IMWRITE_PNG_FILTER_SUB,
]
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
COCO_CATEGORY = {"id": 1, "name": "cable", "supercategory": "infrastructure"}


def coco_categories() -> list[dict[str, Any]]:
    """The cable plus every labelled scene class (distractors first among them), ids = segmentation class ids.

    From the scene's class table (`auvsim.scene.classes`); seabed (0, the background) and the vehicle are left out.
    """
    from auvsim.camera.labels import SEG_CLASSES

    cats = [dict(COCO_CATEGORY)]
    for c in SEG_CLASSES:
        if c.name in ("seabed", "cable", "vehicle"):
            continue
        cats.append({"id": c.id, "name": c.name, "supercategory": "distractor" if c.distractor else "seabed"})
    return cats


def _png_chunk(kind: bytes, payload: bytes) -> bytes:
    return struct.pack(">I", len(payload)) + kind + payload + struct.pack(">I", zlib.crc32(kind + payload))


def encode_png_photo(rgb: np.ndarray) -> bytes:
    """PNG bytes (8-bit RGB, SUB row filter, ISA-L deflate) of an (H, W, 3) uint8 image; any PNG reader decodes it.

    PNG stores RGB as it is, so no channel swap is needed; the bytes depend on the pixels only.
    """
    img = np.ascontiguousarray(rgb)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"encode_png_photo: expected (H, W, 3) uint8, got shape {img.shape} and dtype {img.dtype}")
    h, w = img.shape[:2]
    rows = img.reshape(h, 3 * w)
    # Each row: filter type 1 (SUB), then every byte minus the same channel's byte one pixel left (mod 256).
    filt = np.empty((h, 1 + 3 * w), np.uint8)
    filt[:, 0] = 1
    filt[:, 1:4] = rows[:, :3]
    np.subtract(rows[:, 3:], rows[:, :-3], out=filt[:, 4:])
    return _png_from_rows(filt, w, h, colour_type=2)


def encode_png_labels(label_map: np.ndarray) -> bytes:
    """PNG bytes (8-bit grey, no row filter, ISA-L deflate) of an (H, W) uint8 mask or class map.

    Label maps are long runs of one value: 0.06 ms a 640x480 map here against 0.7 ms for OpenCV's fastest
    setting (zlib RLE strategy, no filter); mask + class map 3.1 kB a dataset frame against 2.4 kB.
    """
    img = np.asarray(label_map)
    if img.dtype != np.uint8 or img.ndim != 2:
        raise ValueError(f"encode_png_labels: expected (H, W) uint8, got shape {img.shape} and dtype {img.dtype}")
    h, w = img.shape
    filt = np.zeros((h, 1 + w), np.uint8)  # filter type 0 (none) in the first byte of each row
    filt[:, 1:] = img
    return _png_from_rows(filt, w, h, colour_type=0)


def _png_from_rows(filtered: np.ndarray, w: int, h: int, colour_type: int) -> bytes:
    """A PNG of 8-bit rows already prefixed with their filter byte: IHDR, one ISA-L deflated IDAT, IEND."""
    from isal import isal_zlib

    ihdr = struct.pack(">IIBBBBB", w, h, 8, colour_type, 0, 0, 0)  # deflate, adaptive filters, no interlace
    idat = isal_zlib.compress(filtered.data, ISAL_DEFLATE_LEVEL)
    return _PNG_SIGNATURE + _png_chunk(b"IHDR", ihdr) + _png_chunk(b"IDAT", idat) + _png_chunk(b"IEND", b"")


def encode_png(img: np.ndarray, photo: bool = False) -> bytes:
    """PNG bytes of an (H, W) or (H, W, 3) image; RGB input is stored as RGB (OpenCV wants BGR).

    8-bit camera images (`photo=True`) and 8-bit label maps take the ISA-L writers (`encode_png_photo`,
    `encode_png_labels`); the rest (16-bit images and depth, 8-bit RGB without `photo`) OpenCV.
    """
    if photo and img.dtype == np.uint8 and img.ndim == 3:
        return encode_png_photo(img)
    if img.dtype == np.uint8 and img.ndim == 2:
        return encode_png_labels(img)
    arr = img[..., ::-1] if img.ndim == 3 else img
    if photo:
        params = PNG_PHOTO_PARAMS
    else:  # 16-bit depth: smooth, where the row filters pay
        params = [cv2.IMWRITE_PNG_COMPRESSION, PNG_COMPRESSION]
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(arr), params)
    if not ok:
        raise RuntimeError(f"PNG encoding failed for an image of shape {img.shape} and dtype {img.dtype}")
    return buf.tobytes()


def read_png(path: Path) -> np.ndarray:
    """Read a PNG written by `encode_png` (RGB stays RGB, 16-bit stays 16-bit)."""
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise FileNotFoundError(path)
    return img[..., ::-1].copy() if img.ndim == 3 else img


def encode_npy(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=False)
    return buf.getvalue()


def depth_to_png16(depth_m: np.ndarray) -> np.ndarray:
    """Depth in metres -> uint16 millimetres (0 = no return, saturates at 65.535 m)."""
    d = np.nan_to_num(np.asarray(depth_m, np.float64), nan=0.0, posinf=0.0)
    return np.clip(np.rint(d * 1000.0), 0, 65535).astype(np.uint16)


def write_frame_file(path: Path, data: bytes) -> None:
    """A frame's file, atomically (temp file + rename) but without fsync.

    A frame counts only once its metadata line, written after its files, holds their sha256 and resume
    re-hashes every file: a file the OS lost in a crash fails that check and the frame is rendered again.
    fsync per file cost ~1-9 ms here (3 files a frame), as much as labelling the frame.
    """
    import os
    import tempfile

    from auvsim.atomic import _umask

    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # the mode open() would give, not mkstemp's 0600 (as atomic_write_bytes)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        if exc.filename is None:  # a failed write() names no file: name the frame's
            raise OSError(exc.errno, exc.strerror, str(path)) from exc
        raise
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def encode_rle(mask: np.ndarray) -> dict[str, Any]:
    """COCO RLE {'size': [h, w], 'counts': str} of a binary mask, by pycocotools (the reference COCO API)."""
    from pycocotools import mask as mask_util

    rle = mask_util.encode(np.asfortranarray(np.asarray(mask).astype(np.uint8, copy=False)))
    return {"size": [int(v) for v in rle["size"]], "counts": rle["counts"].decode("ascii")}


def decode_rle(rle: dict[str, Any]) -> np.ndarray:
    """(H, W) bool mask of a COCO RLE written by `encode_rle`."""
    from pycocotools import mask as mask_util

    return mask_util.decode({"size": rle["size"], "counts": rle["counts"].encode("ascii")}).astype(bool)


def mask_bbox(mask: np.ndarray) -> list[int]:
    """COCO bbox [x, y, width, height] in pixels of the mask's set pixels ([0, 0, 0, 0] when empty)."""
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    if rows.size == 0:
        return [0, 0, 0, 0]
    return [int(cols[0]), int(rows[0]), int(cols[-1] - cols[0] + 1), int(rows[-1] - rows[0] + 1)]


def coco_dataset(records: Iterable[dict[str, Any]], split: str, description: str) -> dict[str, Any]:
    """COCO instances dict for one split from frame metadata records (one `cable` instance per frame with cable)."""
    images: list[dict[str, Any]] = []
    anns: list[dict[str, Any]] = []
    for rec in sorted(records, key=lambda r: r["index"]):
        if rec["split"] != split:
            continue
        image_id = int(rec["index"]) + 1  # COCO ids start at 1 by convention
        images.append(
            {
                "id": image_id,
                "file_name": rec["files"]["image"],
                "width": rec["intrinsics"]["width"],
                "height": rec["intrinsics"]["height"],
                "frame_id": rec["frame_id"],
                "route": rec["route"],
                "kind": rec["kind"],
            }
        )
        lab = rec["label"]
        if lab["area_px"] > 0:
            anns.append(
                {
                    "id": len(anns) + 1,
                    "image_id": image_id,
                    "category_id": COCO_CATEGORY["id"],
                    "segmentation": lab["rle"],
                    "area": lab["area_px"],
                    "bbox": lab["bbox_px"],
                    "iscrowd": 0,
                }
            )
        # Scene classes are "stuff": one region per class and frame, marked iscrowd (not separable instances).
        for c in sorted(lab.get("classes", {}).values(), key=lambda c: c["id"]):
            anns.append(
                {
                    "id": len(anns) + 1,
                    "image_id": image_id,
                    "category_id": c["id"],
                    "segmentation": c["rle"],
                    "area": c["area_px"],
                    "bbox": c["bbox_px"],
                    "iscrowd": 1,
                }
            )
    return {
        "info": {"description": description, "version": "2.0"},
        "licenses": [],
        "categories": coco_categories(),
        "images": images,
        "annotations": anns,
    }


def json_bytes(obj: Any) -> bytes:
    """Canonical JSON (sorted keys) so the same dataset gives byte-identical files."""
    return (json.dumps(obj, sort_keys=True, separators=(",", ":")) + "\n").encode()


def dataset_statistics(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Counts and label statistics per split, route and kind (what the dataset card reports)."""
    stats: dict[str, Any] = {"frames": len(records), "splits": {}}
    for split in sorted({r["split"] for r in records}):
        rs = [r for r in records if r["split"] == split]
        with_cable = [r for r in rs if r["label"]["area_px"] > 0]
        alt = np.array([r["altitude_m"] for r in rs])
        stats["splits"][split] = {
            "frames": len(rs),
            "frames_with_cable": len(with_cable),
            "routes": sorted({r["route"] for r in rs}),
            "kinds": dict(sorted(Counter(r["kind"] for r in rs).items())),
            "water_types": dict(sorted(Counter(r["water"]["jerlov"] for r in rs).items())),
            "altitude_m": [round(float(alt.min()), 3), round(float(alt.mean()), 3), round(float(alt.max()), 3)],
            "mean_cable_area_frac": round(
                float(
                    np.mean(
                        [
                            r["label"]["area_px"] / (r["intrinsics"]["width"] * r["intrinsics"]["height"])
                            for r in with_cable
                        ]
                    )
                )
                if with_cable
                else 0.0,
                5,
            ),
            "mean_visible_fraction": _mean_of(r["label"]["visible_fraction"] for r in rs),
            "mean_buried_fraction": _mean_of(r["label"]["buried_fraction"] for r in rs),
        }
    return stats


def _mean_of(values: Iterable[float | None]) -> float | None:
    """Mean of the values that are defined (None where a frame had no cable in view), or None."""
    v = [float(x) for x in values if x is not None]
    return round(float(np.mean(v)), 4) if v else None


def dataset_card(manifest: dict[str, Any], stats: dict[str, Any]) -> str:
    """README.md of the output folder: what was generated, how, the file layout and statistics."""
    lines = [
        f"# auvsim synthetic cable dataset ({manifest['dataset_version']})",
        "",
        "Downward-looking AUV camera frames over procedurally generated, partly buried subsea cables,",
        "rendered with MuJoCo and an underwater image-formation model, with pixel-exact cable masks",
        "taken from the segmentation render. Generated by `auvsim dataset`.",
        "",
        "## Generation",
        "",
        "```",
        " ".join(manifest["command"]),
        "```",
        "",
        "| setting | value |",
        "|---|---|",
    ]
    for key in ("seed", "frames", "routes", "split", "width_px", "height_px", "depth", "shard_size", "config_hash"):
        lines.append(f"| {key} | `{json.dumps(manifest[key], sort_keys=True)}` |")
    lines += [
        "",
        "Domain randomisation ranges (per frame unless noted):",
        "",
        "```json",
        json.dumps(manifest["randomization"], indent=2, sort_keys=True),
        "```",
        "",
        "## Layout",
        "",
        "- `<split>/images/<frame_id>.png`: RGB camera image (8-bit).",
        "- `<split>/masks/<frame_id>.png`: visible cable mask (8-bit, 255 = cable), from the segmentation render.",
        "- `<split>/depth/<frame_id>.png|npy`: optional depth along the optical axis (16-bit millimetres or float32 metres).",
        "- `metadata.jsonl`: one JSON object per frame (intrinsics, true and estimated pose, altitude, water,",
        "  lamps, cable polyline in pixels, visible and buried fractions, COCO RLE, file hashes).",
        "- `<split>/classes/<frame_id>.png`: class map (8-bit segmentation class ids, see the COCO categories).",
        "- `annotations/instances_<split>.json`: COCO (category `cable` one instance per frame; the scene classes",
        "  such as rocks, linear debris and trawl scars one iscrowd region per frame; RLE segmentation, bbox);",
        "  `file_name` is relative to this folder.",
        "- `shards/`: per-shard metadata used to resume an interrupted run; `manifest.json`: the settings.",
    ]
    if "yolo" in manifest.get("formats", ()):
        lines += [
            "- `<split>/labels/<frame_id>.txt`: YOLO segmentation labels (ultralytics): one line per connected",
            "  region, `class x1 y1 x2 y2 ...` normalised to [0, 1]; `data.yaml` lists the splits and class names",
            "  (train with e.g. `yolo segment train data=data.yaml`).",
        ]
    lines += [
        "",
        "Splits are by route: no route appears in two splits. Every route's frames hold every frame kind",
        "(inspection, crossing, buried, cable-free), so every split does.",
        "",
        "## Statistics",
        "",
        "| split | frames | with cable | routes | kinds | water types | altitude min/mean/max (m) | mean visible frac | mean buried frac |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for split, s in stats["splits"].items():
        lines.append(
            f"| {split} | {s['frames']} | {s['frames_with_cable']} | {s['routes']} | {s['kinds']} | {s['water_types']} "
            f"| {s['altitude_m']} | {s['mean_visible_fraction']} | {s['mean_buried_fraction']} |"
        )
    lines.append("")
    return "\n".join(lines)
