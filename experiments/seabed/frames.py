"""Render a few full-size frames of the seabed near the cable (exposed, burial transition, relief band edge) to look at."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import cv2
import numpy as np

from auvsim.camera.render import camera_mount
from auvsim.config import load_config
from auvsim.perception.evaluate import (
    EvalSpec,
    FramePlan,
    NavErrorModel,
    _candidates,
    _heading,
    _routes,
    open_renderer,
    render_one,
)
from auvsim.scene import build_scene


def _plans(scene, altitude_m: float, band_m: float) -> dict[str, FramePlan]:
    """Camera straight over exposed cable, over a burial transition, and beside the cable at the band's edge."""
    out = {}
    for name, cond, offset in (
        ("exposed", "exposed", 0.0),
        ("transition", "partly_buried", 0.0),
        ("band_edge", "exposed", band_m),
    ):
        cand, pts = _candidates(scene, cond)
        i = int(cand[len(cand) // 2])
        d = _heading(pts, i)
        xy = pts[i, :2] + offset * np.array([-d[1], d[0]])
        yaw = math.atan2(d[1], d[0]) + math.radians(20.0)
        out[name] = FramePlan(cond, xy, altitude_m, np.array([0.0, 0.0, yaw]), "black")
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--out", default="runs/seabed_frames")
    p.add_argument("--water", default="II,5C")
    p.add_argument("--altitude", default="1.5,3")
    p.add_argument("--clutter", default="typical")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE")
    args = p.parse_args()
    cfg = load_config(overrides=[f"scene.clutter={args.clutter}", *args.set])
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    spec = EvalSpec(waters=("II",), altitudes_m=(1.5,), clutters=(args.clutter,), frames=1, kind="opencv", seed=0)
    route = _routes(cfg, spec)[0]
    scene = build_scene(route, cfg)
    t = scene.terrain
    info = {"coarse_spacing_m": [t.da_m, t.dn_m], "relief_k": t.relief.k if t.relief else None}
    print(json.dumps(info))
    mount = camera_mount(scene.model, scene.camera_name)
    nav = NavErrorModel.from_config(cfg, 0.0)
    for water in args.water.split(","):
        for alt in (float(a) for a in args.altitude.split(",")):
            for name, plan in _plans(scene, alt, cfg.scene.relief_halfwidth_m).items():
                with open_renderer(cfg, scene, water, 0) as cam:
                    got = render_one(scene, cam, plan, mount, nav, np.random.default_rng(0))
                    rgb = got["frame"].rgb
                    stem = f"{water}_{alt:g}m_{name}"
                    cv2.imwrite(str(out / f"{stem}.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
                    if water == args.water.split(",")[0]:
                        gl, _depth = cam.render_raw(scene.data)
                        cv2.imwrite(str(out / f"gl_{alt:g}m_{name}.png"), cv2.cvtColor(gl, cv2.COLOR_RGB2BGR))
                print(stem, "cable px", got["labels"].visible_px)


if __name__ == "__main__":
    main()
