"""`auvsim scene --path N --out DIR` exports a loadable MJCF; bad arguments are one-line errors."""

from __future__ import annotations

import json

import mujoco

from auvsim.cli import main


def test_scene_command_exports_a_loadable_mjcf(tmp_path, capsys):
    rc = main(["scene", "--path", "5", "--out", str(tmp_path / "out"), "--cache", str(tmp_path / "c"), "--json"])
    assert rc == 0
    row = json.loads(capsys.readouterr().out)
    assert row["route"] == "path5" and row["cache"] == "built"
    m = mujoco.MjModel.from_xml_path(row["mjcf"])
    assert m.body("auv/auv").id > 0 and m.camera("auv/camera").id >= 0


def test_scene_command_rejects_an_unknown_path(tmp_path, capsys):
    rc = main(["scene", "--path", "9", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert "--path 9" in err and "1, 2, 3, 4, 5" in err and len(err.splitlines()) == 1
