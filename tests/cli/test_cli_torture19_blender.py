"""What the torture run 19 (the rerun of issue 18) found on the batch's Blender path: a
.blend take keyed before frame 0 or on half frames written to BVH, joint names Blender
cannot keep (two the same, longer than 63 bytes)."""

from __future__ import annotations

import json
import os
from pathlib import Path

from tests.scratch import user_resources

os.environ["BLENDER_USER_RESOURCES"] = user_resources()

import pytest  # noqa: E402

bpy = pytest.importorskip("bpy")

from mocap_clean.blender import compat  # noqa: E402
from mocap_clean.take.bvh import read_bvh  # noqa: E402

SAMPLES = Path(__file__).resolve().parents[2] / "sample_bvh"
TAKE = SAMPLES / "131_01.bvh"


def _shifted_blend(path: Path, shift: float) -> None:
    """131_01 (994 frames) with every key moved by ``shift`` frames, saved as ``path``."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_anim.bvh(filepath=str(TAKE), update_scene_fps=True)
    obj = bpy.context.active_object
    for fc in compat.fcurve_container(obj).fcurves:
        for k in fc.keyframe_points:
            k.co.x += shift
            k.handle_left.x += shift
            k.handle_right.x += shift
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 0, 100  # what Blender lets a scene start on
    bpy.ops.wm.save_as_mainfile(filepath=str(path))


@pytest.mark.parametrize("shift", [-60, 0.5])
def test_a_blend_take_keyed_before_frame_0_or_on_half_frames_is_written_whole_to_bvh(
    registered, tmp_path, shift
):
    # keys on -59..934 came out from frame 0 (59 frames lost while the summary said 994);
    # keys on 1.5..994.5 as 995 frames
    src = tmp_path / "take.blend"
    _shifted_blend(src, shift)
    out, report = tmp_path / "out", tmp_path / "r.json"
    code = registered([str(src), "--out", str(out), "--format", "bvh", "--jobs", "1",
                       "--report", str(report)])  # fmt: skip
    assert code == 0
    assert json.loads(report.read_text())["takes"][0]["frames"] == 994
    assert len(read_bvh(out / "take.bvh").rows) == 994


def test_sighup_twice_to_the_group_during_an_fbx_export_leaves_what_it_says(tmp_path):
    # a second SIGHUP (a closed terminal sends it again) while the run stopped its workers cut
    # that short: "0 of 4 takes were written (none)", then the workers, whose Blender work
    # holds signals, published two FBX files after it
    import shutil
    import signal
    import subprocess
    import sys
    import time

    for i in range(4):
        shutil.copy(TAKE, tmp_path / f"t{i}.bvh")
    out, report = tmp_path / "out", tmp_path / "r.json"
    env = dict(os.environ, PYTHONPATH=str(SAMPLES.parent), MOCAP_CLEAN_BLENDER_LOG="1")
    takes = [str(tmp_path / f"t{i}.bvh") for i in range(4)]
    cmd = [sys.executable, "-m", "mocap_clean", *takes, "--out", str(out), "--format", "fbx",
           "--jobs", "2", "--report", str(report)]  # fmt: skip
    p = subprocess.Popen(cmd, env=env, stderr=subprocess.STDOUT, stdout=subprocess.PIPE,
                         text=True, bufsize=1, start_new_session=True)  # fmt: skip
    lines = []
    for line in p.stdout:
        lines.append(line)
        if "FBX export starting" in line:
            os.killpg(p.pid, signal.SIGHUP)
            time.sleep(0.3)
            os.killpg(p.pid, signal.SIGHUP)
            break
    lines += p.stdout.readlines()
    p.wait(timeout=120)
    text = "".join(lines)
    assert p.returncode == 128 + signal.SIGHUP, text[-2000:]
    time.sleep(15)  # a worker left behind would publish its take by now
    written = sorted(str(f) for f in out.iterdir()) if out.exists() else []
    assert not [f for f in written if ".partial" in f], written
    stop = json.loads(report.read_text())["interrupted"]
    assert sorted(stop["takes_written"]) == written, text[-2000:]
    assert f"interrupted: {len(written)} of 4 takes were written" in text


@pytest.mark.parametrize("fmt", ["fbx", "blend"])
def test_joints_blender_would_rename_are_refused_or_told(registered, tmp_path, capsys, fmt):
    # two joints named LeftHip: refused for BVH output, cleaned one of them silently through
    # Blender (the other became LeftHip.001); names over 63 bytes were cut without a word
    text = TAKE.read_text()
    twice = tmp_path / "twice.bvh"
    twice.write_text(text.replace("JOINT LeftKnee", "JOINT LeftHip", 1))
    long = "L" * 70
    cut = tmp_path / "cut.bvh"
    cut.write_text(text.replace("JOINT LeftHip", f"JOINT {long}1", 1))
    both = tmp_path / "both.bvh"
    both.write_text(text.replace("JOINT LeftHip", f"JOINT {long}1", 1)
                    .replace("JOINT RightHip", f"JOINT {long}2", 1))  # fmt: skip
    out, report = tmp_path / "out", tmp_path / "r.json"
    code = registered([str(twice), str(cut), str(both), "--out", str(out), "--format", fmt,
                       "--bones", "all", "--jobs", "1", "--report", str(report)])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 1
    assert f"FAILED  {twice}: 2 joints are named LeftHip (lines " in err, err
    assert "Blender's importer would rename one (LeftHip.001); rename all but one" in err
    assert f"FAILED  {both}: joints {long}1 (line " in err, err
    assert f"are both {long[:63]} in Blender, which keeps 63 bytes of a bone name" in err
    takes = {os.path.basename(t["input"]): t for t in json.loads(report.read_text())["takes"]}
    assert takes["cut.bvh"]["status"] == "ok"
    assert any(f"joint {long}1 (line " in w and f"written as {long[:63]}" in w
               for w in takes["cut.bvh"]["warnings"]), takes["cut.bvh"]["warnings"]  # fmt: skip
    assert sorted(os.listdir(out)) == [f"cut.{fmt}"]


def test_a_blend_whose_take_is_only_in_an_nla_strip_says_so(registered, tmp_path, capsys):
    # "no armature with animation in the file", while the take was there, pushed down into
    # an NLA strip with no action assigned
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_anim.bvh(filepath=str(TAKE), update_scene_fps=True)
    obj = bpy.context.active_object
    name = obj.name  # (the command reads the file anew: obj is gone after it)
    adt = obj.animation_data
    adt.nla_tracks.new().strips.new("take", 1, adt.action)
    adt.action = None
    src = tmp_path / "nla.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(src))
    before = src.read_bytes()
    code = registered([str(src), "--out", str(tmp_path / "out"), "--jobs", "1"])
    err = capsys.readouterr().err
    assert code == 1
    assert f"the armature {name} has its take only in NLA strips" in err, err
    assert "assign the take as its action" in err
    assert src.read_bytes() == before
