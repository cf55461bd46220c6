"""The batch command's Blender path, called as Blender calls a registered command."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

# a fresh Blender user folder for every test session: no state leaks between runs
os.environ["BLENDER_USER_RESOURCES"] = tempfile.mkdtemp(prefix="mocap_clean_bur_")

import pytest  # noqa: E402

bpy = pytest.importorskip("bpy")

import mocap_clean  # noqa: E402
from mocap_clean import cli  # noqa: E402

SAMPLES = Path(__file__).resolve().parents[2] / "sample_bvh"


@pytest.fixture(scope="module")
def registered():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if not hasattr(bpy.types.Scene, "mocap_clean"):
        mocap_clean.register()
    from mocap_clean import blender

    assert blender._cli_handle is not None  # register_cli_command("mocap_clean", ...)
    yield cli.blender_command


def test_fbx_and_bvh_to_blend_and_a_mesh_only_fbx(registered, tmp_path):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_cube_add()
    mesh_fbx = tmp_path / "mesh_only.fbx"
    bpy.ops.export_scene.fbx(filepath=str(mesh_fbx))
    out, report = tmp_path / "out", tmp_path / "r.json"
    code = registered(
        [
            str(SAMPLES / "07_01_cmu.fbx"),
            str(mesh_fbx),
            "--out",
            str(out),
            "--report",
            str(report),
            "--jobs",
            "1",
        ]
    )
    assert code == 1
    takes = {Path(t["input"]).name: t for t in json.loads(report.read_text())["takes"]}
    assert takes["07_01_cmu.fbx"]["status"] == "ok"
    assert takes["07_01_cmu.fbx"]["unit"].startswith("auto: CMU")
    assert takes["mesh_only.fbx"]["status"] == "failed"
    assert "no armature" in takes["mesh_only.fbx"]["error"]
    assert (out / "07_01_cmu.fbx").stat().st_size > 10000
    code = registered(
        [str(SAMPLES / "131_01.bvh"), "--out", str(out), "--format", "blend", "--jobs", "1"]
    )
    assert code == 0
    bpy.ops.wm.open_mainfile(filepath=str(out / "131_01.blend"))
    if not hasattr(bpy.types.Object, "mocap_clean"):
        mocap_clean.register()
    obj = bpy.data.objects["131_01"]
    assert obj.mocap_clean.raw_action is not None and obj.mocap_clean.reports[0].bone == "Hips"


def test_help_and_usage_codes(registered, capsys):
    assert registered(["--help"]) == 0
    assert "blender --background --command mocap_clean" in capsys.readouterr().out
    assert registered(["x.bvh"]) == 2  # --out missing
