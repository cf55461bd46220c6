"""The batch command's Blender path, called as Blender calls a registered command."""

from __future__ import annotations

import json
import os
from pathlib import Path

from tests.scratch import user_resources

# a fresh Blender user folder for every test session: no state leaks between runs
os.environ["BLENDER_USER_RESOURCES"] = user_resources()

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


def test_whole_body_to_blend_with_reduced_keys(registered, tmp_path, capsys):
    out, report = tmp_path / "out", tmp_path / "r.json"
    args = [str(SAMPLES / "07_01_cmu.fbx"), "--out", str(out), "--report", str(report)]
    # reduced keys only survive in .blend: an FBX output is refused before anything is done
    assert registered([*args, "--bones", "all", "--reduce-keys", "--jobs", "1"]) == 2
    assert "keeps no reduced keys" in capsys.readouterr().err and not out.exists()
    code = registered(
        [*args, "--bones", "all", "--reduce-keys", "--format", "blend", "--jobs", "1"]
        + ["--key-location-mm", "0.5", "--key-rotation-deg", "0.5"]
    )
    assert code == 0, capsys.readouterr().err
    take = json.loads(report.read_text())["takes"][0]
    assert take["status"] == "ok" and len(take["rotations"]) > 10
    worst = [r["largest_correction_deg"] for r in take["rotations"].values()]
    assert worst == sorted(worst, reverse=True)
    keys = take["keys"]
    assert keys["keys_before"] >= 5 * keys["keys_after"] > 0
    assert keys["worst_mm"] <= 0.5 and keys["worst_deg"] <= 0.5
    # the .blend holds the reduced Bezier keys
    bpy.ops.wm.open_mainfile(filepath=str(out / "07_01_cmu.blend"))
    arm = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    from mocap_clean.blender import compat

    cont = compat.fcurve_container(arm)
    cleaned = [
        fc for fc in cont.fcurves if fc.data_path.endswith(("location", "euler", "quaternion"))
    ]
    n_keys = sum(len(fc.keyframe_points) for fc in cleaned)  # (+ a few curves not baked)
    assert keys["keys_after"] <= n_keys < keys["keys_before"] / 4
    assert arm.mocap_clean.raw_action is not None  # the raw take travels with the file


def test_fbx_and_bvh_outputs_carry_the_cleaned_take_whole_and_only_it(registered, tmp_path):
    from mocap_clean.take.bvh import read_bvh

    # a .blend whose scene shows frames 100-200 of a 994-frame take
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_anim.bvh(filepath=str(SAMPLES / "131_01.bvh"), update_scene_fps=True)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 100, 200
    src = tmp_path / "short_range.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(src))
    out, report = tmp_path / "out", tmp_path / "r.json"
    code = registered([str(src), "--out", str(out), "--format", "bvh", "--jobs", "1",
                       "--report", str(report)])  # fmt: skip
    assert code == 0
    entry = json.loads(report.read_text())["takes"][0]
    assert entry["frames"] == 994
    assert len(read_bvh(out / "short_range.bvh").rows) == 994  # was 101
    # FBX: the raw copy the clean keeps (for Revert, in .blend outputs) is no second take
    code = registered([str(SAMPLES / "131_01.bvh"), "--out", str(out), "--format", "fbx",
                       "--jobs", "1"])  # fmt: skip
    assert code == 0
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.fbx(filepath=str(out / "131_01.fbx"))
    names = [a.name for a in bpy.data.actions]
    assert len(names) == 1 and not names[0].endswith(".raw"), names


def test_files_blender_cannot_read_are_named_and_latin1_names_are_read(
    registered, tmp_path, capsys
):
    fbx = (SAMPLES / "07_01_cmu.fbx").read_bytes()
    (tmp_path / "cut.fbx").write_bytes(fbx[: len(fbx) // 2])
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_anim.bvh(filepath=str(SAMPLES / "131_01.bvh"))
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "whole.blend"))
    blend = (tmp_path / "whole.blend").read_bytes()
    (tmp_path / "cut.blend").write_bytes(blend[: len(blend) // 3])
    text = (SAMPLES / "131_01.bvh").read_text().replace("JOINT LHipJoint", "JOINT Cuisse_\xe9", 1)
    (tmp_path / "latin1.bvh").write_bytes(text.encode("latin-1"))
    out = tmp_path / "out"
    capsys.readouterr()
    code = registered([str(tmp_path / n) for n in ("cut.fbx", "cut.blend")]
                      + ["--out", str(out), "--jobs", "1"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 1
    assert f"FAILED  {tmp_path / 'cut.fbx'}: Blender cannot read this FBX file (cut short" in err
    assert f"FAILED  {tmp_path / 'cut.blend'}: Blender cannot read this .blend file (cut" in err
    assert "RuntimeError" not in err and "Traceback" not in err, err
    # Blender's BVH importer reads UTF-8 only: a Latin-1 take is read as what it says
    code = registered([str(tmp_path / "latin1.bvh"), "--out", str(out), "--format", "fbx",
                       "--jobs", "1"])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.fbx(filepath=str(out / "latin1.fbx"))
    arm = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    assert "Cuisse_\xe9" in arm.data.bones


def test_blender_errors_are_said_without_traceback_or_temporary_name(registered):
    from mocap_clean.blender.batch import _blender_reason

    exc = RuntimeError(
        "Error: Python: Traceback (most recent call last):\n"
        '  File "export_fbx_bin.py", line 3000, in save\n'
        "OSError: [Errno 28] No space left on device: '/data/o/sub/.take_01.partial4242.fbx'\n"
        "Location: /blender/scripts/modules/bpy/ops.py:109\n"
    )
    # the reason alone, without the class and errno (the torture run found them unclear)
    assert _blender_reason(exc) == "No space left on device: '/data/o/sub/take_01.fbx'"


def test_blender_exporters_print_the_outputs_name_not_the_temporary_one(
    registered, tmp_path, capfd
):
    out = tmp_path / "out"
    for fmt in ("fbx", "bvh"):
        code = registered([str(SAMPLES / "131_01.bvh"), "--out", str(out), "--format", fmt,
                           "--jobs", "1"])  # fmt: skip
        assert code == 0
    printed = capfd.readouterr()
    assert ".partial" not in printed.out + printed.err
    assert str(out / "131_01.fbx") in printed.out
