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


def test_blender_s_own_lines_are_held_back(registered, tmp_path, capfd):
    # its importers' chatter ("zero length node found"), "Info: Saved copy as" with the
    # temporary name, its log lines: printed from C too, so held at the file descriptors
    out = tmp_path / "out"
    for fmt in ("fbx", "bvh", "blend"):
        code = registered([str(SAMPLES / "131_01.bvh"), "--out", str(out), "--format", fmt,
                           "--jobs", "1"])  # fmt: skip
        assert code == 0
    code = registered([str(out / "131_01.blend"), "--out", str(out / "again"), "--jobs", "1"])
    assert code == 0
    printed = capfd.readouterr()
    text = printed.out + printed.err
    assert ".partial" not in text and "zero length" not in text and "Info:" not in text, text
    assert "export starting" not in text and "Read blend" not in text, text
    assert [ln for ln in printed.err.splitlines() if ln.startswith("ok  ")], text


def test_bvh_files_blender_s_importer_cannot_take_are_refused_or_mended(
    registered, tmp_path, capfd
):
    # each was read for BVH outputs and failed in Blender's importer with its exception
    # (KeyError: (2, 0, None), IndexError, "This is not a BVH file") and its log lines
    text = (SAMPLES / "131_01.bvh").read_bytes()
    rot = b"CHANNELS 3 Zrotation Yrotation Xrotation"
    files = {
        "bom.bvh": b"\xef\xbb\xbf" + text,
        "misspelt.bvh": text.replace(rot, b"CHANNELS 3 Zrotation Yrotaton Xrotation", 1),
        "twice.bvh": text.replace(rot, b"CHANNELS 3 Zrotation Zrotation Xrotation", 1),
        "frames.bvh": text.replace(b"Frames: 994", b"Frames: 1.5"),
        "lastrow.bvh": text[: text.rindex(b"\n", 0, len(text) - 1) + 40],
        "noname.bvh": text.replace(b"JOINT LeftKnee", b"JOINT", 1),
    }
    for name, raw in files.items():
        (tmp_path / name).write_bytes(raw)
    for fmt in ("fbx", "blend"):
        out = tmp_path / fmt
        report = tmp_path / f"{fmt}.json"
        code = registered([str(tmp_path / n) for n in files]
                          + ["--out", str(out), "--format", fmt, "--jobs", "1",
                             "--report", str(report)])  # fmt: skip
        printed = capfd.readouterr()
        err = printed.err
        assert code == 1, err
        for name, said in (
            ("misspelt.bvh", "line 9: joint LHipJoint: 'Yrotaton' is not a BVH channel: "
             "expected Xposition, Yposition, Zposition, Xrotation, Yrotation or Zrotation"),
            ("twice.bvh", "line 9: joint LHipJoint names Zrotation twice: expected each "
             "channel at most once"),
            ("noname.bvh", "line 14: JOINT without a name: expected 'JOINT <name>'"),
        ):  # fmt: skip
            assert f"FAILED  {tmp_path / name}: {said}" in err, err
        for bad in ("Error", "ERROR", "Exception", "KeyError", "IndexError", "Traceback",
                    "bpy.rna", ".partial", "zero length"):  # fmt: skip
            assert bad not in printed.out + err, printed.out + err
        takes = {os.path.basename(t["input"]): t for t in json.loads(report.read_text())["takes"]}
        assert {n for n, t in takes.items() if t["status"] == "ok"} == {
            "bom.bvh",
            "frames.bvh",
            "lastrow.bvh",
        }
        assert any(
            "'Frames: 1.5' is not a whole number" in w for w in takes["frames.bvh"]["warnings"]
        )
        assert any("cut short" in w for w in takes["lastrow.bvh"]["warnings"])
        assert takes["lastrow.bvh"]["frames"] == 993


def test_frames_on_an_fbx_take_leave_the_keys_outside_as_they_were(registered, tmp_path):
    # issue 17 §8: --frames in Blender frame numbers on an FBX take; the .blend output keeps
    # the raw take, so every curve can be compared with it key for key
    import numpy as np

    from mocap_clean.blender import compat, fcurve_io

    out, report = tmp_path / "out", tmp_path / "r.json"
    args = [str(SAMPLES / "07_01_cmu.fbx"), "--out", str(out), "--format", "blend"]
    code = registered(
        [*args, "--bones", "all", "--frames", "51-150", "--report", str(report), "--jobs", "1"]
    )
    assert code == 0
    entry = json.loads(report.read_text())["takes"][0]
    assert entry["part"]["frames"] == "frames 51-150"
    bpy.ops.wm.open_mainfile(filepath=str(out / "07_01_cmu.blend"))
    if not hasattr(bpy.types.Object, "mocap_clean"):
        mocap_clean.register()
    obj = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    raw = compat.fcurve_container(obj, obj.mocap_clean.raw_action)
    changed = 0
    for fc in compat.fcurve_container(obj).fcurves:
        old = raw.fcurves.find(fc.data_path, index=fc.array_index)
        a, b = fcurve_io.snapshot(old), fcurve_io.snapshot(fc)
        fa, fb = a.arrays["co"][0::2], b.arrays["co"][0::2]
        oa = (fa < 51) | (fa > 150)
        # every key outside the range as it was (a curve with keys far apart, bpy 4.2's
        # import of a constant channel, also gets the frames up to the range baked from its
        # own values, so none of them moves)
        ob = np.isin(fb, fa[oa])
        for name, arr in a.arrays.items():
            width = 2 if name in ("co", "handle_left", "handle_right") else 1
            assert np.array_equal(
                arr.reshape(-1, width)[oa], b.arrays[name].reshape(-1, width)[ob]
            ), (fc.data_path, name)
        outside = [f for f in range(int(fa[0]), int(fa[-1]) + 1) if not 51 <= f <= 150]
        was = np.array([old.evaluate(f) for f in outside])
        now = np.array([fc.evaluate(f) for f in outside])
        np.testing.assert_allclose(now, was, rtol=0, atol=1e-6 * max(1.0, np.abs(was).max()))
        changed += not np.array_equal(a.arrays["co"], b.arrays["co"])
    assert changed > 30
    # a range off the take fails that take, with the take's frames named
    code = registered([*args, "--frames", "5000-5100", "--report", str(report), "--overwrite"])
    assert code == 1
    error = json.loads(report.read_text())["takes"][0]["error"]
    assert "frames 5000-5100 reach outside the take" in error


def test_a_clean_over_hand_edits_says_so(registered, tmp_path, capsys):
    # the panel warns; the batch replaced the edit on the cleaned hip without a word
    first = tmp_path / "first"
    code = registered([str(SAMPLES / "131_01.bvh"), "--out", str(first), "--format", "blend",
                       "--jobs", "1"])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    bpy.ops.wm.open_mainfile(filepath=str(first / "131_01.blend"))
    arm = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    from mocap_clean.blender import compat

    curves = compat.fcurve_container(arm, arm.animation_data.action).fcurves
    fc = curves.find('pose.bones["Hips"].location', index=0)
    fc.keyframe_points[60].co.y += 5.0  # a hand edit of the cleaned hip
    fc.update()
    edited = tmp_path / "edited.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(edited))
    for fmt, tail in (("blend", "(Revert brings them back)"),
                      ("fbx", "(the input keeps them: a FBX output has no Revert)")):  # fmt: skip
        report = tmp_path / f"{fmt}.json"
        capsys.readouterr()
        code = registered([str(edited), "--out", str(tmp_path / fmt), "--format", fmt,
                           "--jobs", "1", "--report", str(report)])  # fmt: skip
        err = capsys.readouterr().err
        assert code == 0, err
        said = "this clean replaced hand edits made since the last clean on Hips location X"
        assert f"warning: 131_01: {said} {tail}" in err, err
        warnings = json.loads(report.read_text())["takes"][0]["warnings"]
        assert f"131_01: {said} {tail}" in warnings
