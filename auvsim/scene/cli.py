"""`auvsim scene`: build a route's seafloor scene and export it as MJCF plus assets."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from auvsim.cli import command, print_table
from auvsim.config import Config
from auvsim.errors import UserError


def _args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--path", type=int, metavar="N", help="reference path 1-5 (default: route.path)")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for scene.xml and assets/")
    p.add_argument("--cache", default="cable_meshes", metavar="DIR", help="cable mesh cache folder")


@command("scene", "build a route's seafloor scene and export it as MJCF + assets", _args)
def _scene(args: argparse.Namespace, cfg: Config) -> int:
    import time

    from auvsim.routes import route_from_config
    from auvsim.scene import build_scene

    if args.path is not None:
        if not 1 <= args.path <= 5:
            raise UserError(f"--path {args.path}: expected one of 1, 2, 3, 4, 5")
        cfg.route.path = args.path
        cfg.route.file = ""
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {str(out)!r}: exists and is not a folder")
    t0 = time.perf_counter()
    scene = build_scene(route_from_config(cfg.route), cfg, cache_dir=Path(args.cache))
    build_s = time.perf_counter() - t0
    xml = scene.export(out)
    la, ln = scene.terrain.extent_m
    row = {
        "route": scene.route.name,
        "mjcf": str(xml),
        "terrain_m": f"{la:.0f} x {ln:.0f}",
        "terrain_spacing_m": round(max(scene.terrain.da_m, scene.terrain.dn_m), 3),
        "cable_chunks": len(scene.cable_geom_ids),
        "relief_triangles": scene.terrain.relief.triangles if scene.terrain.relief is not None else 0,
        "cache": "hit" if scene.cache_hit else "built",
        "build_s": round(build_s, 3),
    }
    if args.json:
        print(json.dumps(row, indent=2))
    else:
        print_table([row])
    return 0
