"""`auvsim dataset`: a 20-frame dataset whose masks match the segmentation render, COCO that loads, reproducible and resumable."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from auvsim.cli import main
from auvsim.config import load_config
from auvsim.dataset.shards import DatasetSettings, generate_dataset, parse_split
from auvsim.dataset.writer import read_png

SMALL = ["camera.width_px=160", "camera.height_px=120"]
ROUTES = (1, 2, 4)


def _settings(out: Path, seed: int = 0, depth: str = "png") -> DatasetSettings:
    cfg = load_config(None, SMALL)
    return DatasetSettings(
        out_dir=str(out),
        frames=20,
        routes=ROUTES,
        split=parse_split("train=1;val=2;test=4", ROUTES),
        seed=seed,
        config=cfg.to_dict(),
        depth=depth,
        shard_size=4,
        formats=("coco", "yolo"),
    )


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _records(root: Path) -> list[dict]:
    return [json.loads(line) for line in (root / "metadata.jsonl").read_text().splitlines()]


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("ds") / "a"
    res = generate_dataset(_settings(out), progress=False)
    assert res["complete"] and res["rendered"] == 20
    return out


def test_twenty_frames_split_by_route(dataset):
    recs = _records(dataset)
    assert [r["index"] for r in recs] == list(range(20))
    for r in recs:
        for rel in r["files"].values():
            assert (dataset / rel).is_file()
        assert read_png(dataset / r["files"]["image"]).shape == (120, 160, 3)
        assert read_png(dataset / r["files"]["depth"]).dtype == np.uint16
    routes_by_split = {}
    for r in recs:
        routes_by_split.setdefault(r["split"], set()).add(r["route"])
    assert routes_by_split == {"train": {1}, "val": {2}, "test": {4}}
    assert any(r["label"]["area_px"] > 0 for r in recs)
    card = (dataset / "README.md").read_text()
    assert "Statistics" in card and "train" in card and "seed" in card


def test_every_split_holds_every_frame_kind(dataset):
    from auvsim.dataset.trajectories import KINDS

    recs = _records(dataset)
    kinds = {}
    for r in recs:
        kinds.setdefault(r["split"], set()).add(r["kind"])
    assert kinds == {s: set(KINDS) for s in ("train", "val", "test")}  # 6-7 frames a route, 4 kinds
    stats = json.loads((dataset / "stats.json").read_text())
    assert all(set(v["kinds"]) == set(KINDS) for v in stats["splits"].values())


def test_yolo_labels_redraw_the_masks_and_data_yaml_lists_the_splits(dataset):
    import cv2

    yaml = pytest.importorskip("yaml")
    from auvsim.dataset.yolo import label_path, yolo_names

    data = yaml.safe_load((dataset / "data.yaml").read_text())
    assert "path" not in data  # ultralytics then takes the yaml's folder as the root: the dataset moves freely
    assert {k: data[k] for k in ("train", "val", "test")} == {s: f"{s}/images" for s in ("train", "val", "test")}
    assert data["names"][0] == "cable" and list(data["names"].values()) == yolo_names()
    ious = []
    for r in _records(dataset):
        img = dataset / r["files"]["image"]
        lab = label_path(dataset, r)
        # ultralytics' img2label_paths: the last /images/ -> /labels/, the suffix -> .txt
        want = Path("/labels/".join(str(img).rsplit("/images/", 1))).with_suffix(".txt")
        assert lab == want and lab.is_file()
        h, w = r["intrinsics"]["height"], r["intrinsics"]["width"]
        redrawn = np.zeros((h, w), np.uint8)
        for line in lab.read_text().splitlines():
            cls, *xy = line.split()
            assert cls.isdigit() and int(cls) < len(data["names"]) and len(xy) >= 6 and len(xy) % 2 == 0
            pts = np.array(xy, float).reshape(-1, 2)
            assert pts.min() >= 0.0 and pts.max() <= 1.0
            if cls == "0":
                cv2.fillPoly(redrawn, [np.round(pts * [w, h]).astype(np.int32)], 1)
        mask = read_png(dataset / r["files"]["mask"]) > 0
        if mask.sum() > 50:
            ious.append((mask & (redrawn > 0)).sum() / (mask | (redrawn > 0)).sum())
        elif not mask.any():
            assert not redrawn.any()
    # Half-pixel polygons of cables 2-5 px wide at 160x120: slivers 1-2 px wide redraw worst.
    assert len(ious) >= 5 and np.mean(ious) > 0.9 and min(ious) > 0.75, ious


def test_torch_dataset_returns_image_mask_and_metadata(dataset):
    from auvsim.dataset.torch_dataset import CableSegmentationDataset

    recs = [r for r in _records(dataset) if r["split"] == "val"]
    ds = CableSegmentationDataset(dataset, "val", classes=True)
    assert len(ds) == len(recs) > 0
    last = ds[-1]
    assert last["meta"]["frame_id"] == recs[-1]["frame_id"]
    s = ds[0]
    image, mask = np.asarray(s["image"]), np.asarray(s["mask"])
    assert image.shape == (3, 120, 160) and image.dtype == np.uint8
    assert np.array_equal(image.transpose(1, 2, 0), read_png(dataset / recs[0]["files"]["image"]))
    assert set(np.unique(mask)) <= {0, 1} and int(mask.sum()) == recs[0]["label"]["area_px"]
    assert np.asarray(s["classes"]).shape == (120, 160)
    assert s["meta"]["route"] == 2 and s["meta"]["split"] == "val" and s["meta"]["kind"] == recs[0]["kind"]
    with pytest.raises(IndexError):
        ds[len(ds)]
    only = CableSegmentationDataset(dataset, "val", kinds=("cable_free",))
    assert 0 < len(only) < len(ds) and all(not only[i]["meta"]["has_cable"] for i in range(len(only)))
    with pytest.raises(ValueError, match="split 'nope' is not in"):
        CableSegmentationDataset(dataset, "nope")


def test_torch_dataloader_batches_the_dataset(dataset):
    torch = pytest.importorskip("torch")
    from torch.utils.data import DataLoader

    from auvsim.dataset.torch_dataset import CableSegmentationDataset

    ds = CableSegmentationDataset(dataset, "train")
    assert isinstance(ds, torch.utils.data.Dataset)
    batch = next(iter(DataLoader(ds, batch_size=3, shuffle=False)))
    assert batch["image"].shape == (3, 3, 120, 160) and batch["image"].dtype == torch.uint8
    assert batch["mask"].shape == (3, 120, 160)
    recs = [r for r in _records(dataset) if r["split"] == "train"][:3]
    assert batch["meta"]["frame_id"] == [r["frame_id"] for r in recs]
    assert batch["meta"]["altitude_m"].dtype == torch.float64 and batch["meta"]["has_cable"].dtype == torch.bool
    assert [int(m.sum()) for m in batch["mask"]] == [r["label"]["area_px"] for r in recs]


def test_masks_agree_with_a_fresh_segmentation_render(dataset):
    """Rebuild each frame's scene from its metadata, render segmentation (no culling) and compare masks."""
    import mujoco

    from auvsim.camera.labels import cable_mask, class_map
    from auvsim.camera.render import CameraRenderer
    from auvsim.routes import reference_route
    from auvsim.scene import build_scene

    recs = _records(dataset)
    checked = 0
    for (route_id, diam, clutter), group in _group(recs).items():
        cfg = load_config(None, [*SMALL, f"scene.cable_diameter_m={diam}", f"scene.clutter={clutter}"])
        scene = build_scene(reference_route(route_id, cfg.route.seed), cfg)
        adr = int(scene.model.joint("auv/root").qposadr[0])
        with CameraRenderer(scene.model, cfg.camera, scene.camera_name, water=None) as cam:
            for r in group:
                tp = r["true_pose"]
                scene.data.qpos[adr : adr + 7] = [*tp["vehicle_position_enu_m"], *tp["vehicle_quat_wxyz"]]
                mujoco.mj_forward(scene.model, scene.data)
                scene.cull_clutter(np.array(tp["camera_position_enu_m"][:2]), np.inf)  # all clutter drawn
                seg = cam.render_segmentation(scene.data)
                expected = cable_mask(seg, scene.cable_geom_ids)
                saved = read_png(dataset / r["files"]["mask"]) > 0
                assert np.array_equal(saved, expected), r["frame_id"]
                classes = read_png(dataset / r["files"]["classes"])
                fresh = class_map(seg, scene.geom_class)
                # Exact but for a few pixels where a mound's foot meets the terrain tangentially (z-fighting of
                # two coincident surfaces, resolved by draw order, which culling changes).
                diff = classes != fresh
                assert diff.mean() < 1e-3, r["frame_id"]
                assert set(np.unique(classes[diff])) | set(np.unique(fresh[diff])) <= {0, 6}, r["frame_id"]
                assert r["label"]["area_px"] == int(saved.sum())
                checked += 1
    assert checked == 20


def _group(recs):
    out = {}
    for r in recs:
        out.setdefault((r["route"], r["cable_diameter_m"], r["clutter"]), []).append(r)
    return out


def test_coco_loads_and_areas_match_masks(dataset):
    from pycocotools.coco import COCO

    from auvsim.camera.labels import SEG_CLASSES

    n_images, n_distractor_anns = 0, 0
    for split in ("train", "val", "test"):
        coco = COCO(str(dataset / "annotations" / f"instances_{split}.json"))
        cats = {c["name"]: c for c in coco.loadCats(coco.getCatIds())}
        # The cable plus the clutter class table's distractors (and mounds), ids as in the class maps.
        assert cats["cable"]["id"] == 1
        for c in SEG_CLASSES:
            if c.distractor:
                assert cats[c.name]["id"] == c.id and cats[c.name]["supercategory"] == "distractor"
        assert "seabed" not in cats and "vehicle" not in cats
        for img in coco.loadImgs(coco.getImgIds()):
            n_images += 1
            mask = read_png(dataset / img["file_name"].replace("/images/", "/masks/")) > 0
            classes = read_png(dataset / img["file_name"].replace("/images/", "/classes/"))
            for ann in coco.loadAnns(
                coco.getAnnIds(imgIds=img["id"], catIds=[c["id"] for c in cats.values() if c["id"] != 1])
            ):
                region = classes == ann["category_id"]
                assert ann["iscrowd"] == 1 and ann["area"] == int(region.sum())
                assert np.array_equal(coco.annToMask(ann).astype(bool), region)
                n_distractor_anns += 1
            anns = coco.loadAnns(coco.getAnnIds(imgIds=img["id"], catIds=[1]))
            assert len(anns) == (1 if mask.any() else 0)
            for ann in anns:
                assert ann["area"] == int(mask.sum())
                assert np.array_equal(coco.annToMask(ann).astype(bool), mask)
                x, y, w, h = ann["bbox"]
                rows, cols = np.nonzero(mask)
                assert (x, y, w, h) == (
                    cols.min(),
                    rows.min(),
                    cols.max() - cols.min() + 1,
                    rows.max() - rows.min() + 1,
                )
    assert n_images == 20
    assert n_distractor_anns > 0


def test_shards_randomise_clutter_presets_and_cable_looks(dataset):
    recs = _records(dataset)
    presets = {r["clutter"] for r in recs}
    assert presets <= {"none", "light", "typical", "heavy"} and len(presets) >= 2
    # Jacket colours and fouling shares vary per frame, fully fouled included in the ranges.
    looks = {(tuple(r["randomization"]["cable_rgb"]), r["randomization"]["fouling"]) for r in recs}
    assert len(looks) == len(recs)
    assert any(r["randomization"]["fouling"] > 0 for r in recs)
    assert any(r["randomization"]["fouling"] == 0 for r in recs)


@pytest.mark.slow  # ~20 s; the default suite checks 2-worker identity in test_dataset_shards (forked workers) and frame-context independence here
def test_same_seed_identical_files_with_two_workers(dataset, tmp_path):
    out = tmp_path / "b"
    res = generate_dataset(_settings(out), workers=2, progress=False)
    assert res["complete"]
    assert _files(out) == _files(dataset)


# The two-worker resume costs two worker start-ups and scene builds (~+40 s on the loaded 2-core machine against
# the one-process resume): -m slow. Its workers are spawned here (this process has opened GL).
@pytest.mark.parametrize("workers", [1, pytest.param(2, marks=pytest.mark.slow)])
def test_interrupted_run_resumes_to_the_same_result(dataset, tmp_path, workers):
    out = tmp_path / "c"
    s = _settings(out)
    # Route 1 has 7 frames (shards 0 and 1); the limit stops 3 frames into route 2's first shard.
    first = generate_dataset(s, progress=False, limit=10)
    assert first == {"rendered": 10, "complete": False, "out": str(out)}
    partial = out / "shards" / "shard_00002.partial.jsonl"
    lines = partial.read_bytes().splitlines(keepends=True)
    assert len(lines) == 3
    # A kill while writing the third line, and a second frame whose image vanished: only the first frame is kept.
    partial.write_bytes(lines[0] + lines[1] + lines[2][: len(lines[2]) // 2])
    rec1 = json.loads(lines[1])
    (out / rec1["files"]["image"]).unlink()
    (out / "train" / "images" / ".0000099.png.tmp").write_bytes(b"junk")
    # workers=2: the damaged partial shard and the fresh ones go to worker processes that rendered nothing before.
    second = generate_dataset(s, workers=workers, progress=False)
    assert second["complete"] and second["rendered"] == 20 - 8
    got, want = _files(out), _files(dataset)
    assert sorted(k for k in set(got) | set(want) if got.get(k) != want.get(k)) == []


def test_a_frame_is_the_same_whatever_its_context_rendered_before(dataset):
    # A worker keeps its scene between shards and renders any subset of a shard (a resume): frames must not
    # depend on what the context drew before (lazy relief / clutter cells, culling, textures, lamps, noise).
    from auvsim.dataset.generate import build_context, frame_randomization, render_frame, route_poses
    from auvsim.dataset.shards import plan_shards

    s = _settings(dataset)
    jobs = {j.shard: j for j in plan_shards(s)}
    job, other = jobs[2], jobs[3]  # route 2: shard 3's frames first, then shard 2's backwards
    assert (job.route, job.cable_diameter_m, job.clutter) == (other.route, other.cable_diameter_m, other.clutter)
    ctx = build_context(s.config, job.route, job.cable_diameter_m, s.seed, job.clutter or None)
    try:
        poses = route_poses(ctx.cfg, ctx.route, job.route_frames, s.seed)
        order = [(other, other.start + other.count - 1)] + [
            (job, i) for i in range(job.start + job.count - 1, job.start, -1)
        ]
        for j, index in order:
            fr = frame_randomization(s.seed, index, s.ranges, len(ctx.base_lamps))
            pose = poses[j.route_offset + index - j.start]
            res = render_frame(ctx, pose, fr, index=index, split=j.split, shard=j.shard, depth=s.depth)
            bad = [rel for rel, data in res.files.items() if (dataset / rel).read_bytes() != data]
            assert bad == [], (index, bad)
    finally:
        ctx.close()


def test_other_seed_differs_and_resume_refuses_other_settings(dataset, tmp_path):
    out = tmp_path / "d"
    s = _settings(out, seed=1, depth="none")
    generate_dataset(s, progress=False, limit=1)
    assert (
        read_png(out / "train" / "images" / "0000000.png").tobytes()
        != read_png(dataset / "train" / "images" / "0000000.png").tobytes()
    )
    with pytest.raises(Exception, match="different settings"):
        generate_dataset(_settings(out, seed=2, depth="none"), progress=False)


def test_cli_writes_a_dataset_and_rejects_bad_arguments(tmp_path, capsys):
    out = tmp_path / "cli"
    argv = [
        "dataset",
        "--out",
        str(out),
        "--frames",
        "3",
        "--routes",
        "4",
        "--no-progress",
        "--format",
        "yolo",
        *[a for s in SMALL for a in ("--set", s)],
    ]
    assert main(argv) == 0
    assert len(_records(out)) == 3
    assert (out / "data.yaml").is_file() and len(list((out / "train" / "labels").glob("*.txt"))) == 3
    assert not (out / "annotations").exists()  # COCO only when asked for
    # A resume may add a format: the frames are kept, the annotations written from metadata.jsonl.
    assert main([*argv[:-6], "--format", "coco,yolo", *argv[-4:], "--resume"]) == 0
    assert (out / "annotations" / "instances_train.json").is_file()
    assert main(["dataset", "--out", str(tmp_path / "x"), "--format", "voc"]) == 2
    assert "--format 'voc': expected one or more of coco, yolo" in capsys.readouterr().err
    assert main(["dataset", "--out", str(tmp_path / "x"), "--routes", "1,9"]) == 2
    assert main(["dataset", "--out", str(tmp_path / "x"), "--routes", "1,2", "--split", "train=1,2;test=2"]) == 2
    err = capsys.readouterr().err
    assert "--routes '1,9'" in err and "no route may appear in two splits" in err
    shutil.rmtree(out)


@pytest.mark.slow
def test_dask_scheduler_gives_the_same_files(dataset, tmp_path):
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        out = tmp_path / "dask"
        res = generate_dataset(_settings(out), scheduler=cluster.scheduler_address, progress=False)
    assert res["complete"]
    assert _files(out) == _files(dataset)


def test_class_regions_have_the_bbox_and_rle_of_their_pixels():
    """Distractor regions (area, COCO bbox, RLE) equal those of each class's own mask, on a non-square map."""
    from auvsim.camera.labels import CLASS_ID, SEG_CLASSES
    from auvsim.dataset.generate import class_instances
    from auvsim.dataset.writer import decode_rle, encode_rle, mask_bbox

    rng = np.random.default_rng(4)
    ids = [c.id for c in SEG_CLASSES]
    cmap = rng.choice(np.array(ids[:4], np.uint8), size=(37, 53)).astype(np.uint8)
    cmap[5:9, 40:47] = CLASS_ID["biota"]  # a small block of one more class, away from the corner
    out = class_instances(cmap)
    skipped = {"seabed", "cable", "vehicle"}
    want = {c.name for c in SEG_CLASSES if c.name not in skipped and (cmap == c.id).any()}
    assert set(out) == want and "biota" in out and "rock" in out
    for name, region in out.items():
        m = cmap == region["id"]
        assert region["area_px"] == int(m.sum())
        assert region["bbox_px"] == mask_bbox(m), name
        assert region["rle"] == encode_rle(m), name
        assert np.array_equal(decode_rle(region["rle"]), m)
