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

import mocap_clean  # noqa: E402
from mocap_clean import cli  # noqa: E402
from mocap_clean.blender import compat  # noqa: E402
from mocap_clean.take.bvh import read_bvh  # noqa: E402

SAMPLES = Path(__file__).resolve().parents[2] / "sample_bvh"
TAKE = SAMPLES / "131_01.bvh"


@pytest.fixture(scope="module")
def registered():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if not hasattr(bpy.types.Scene, "mocap_clean"):
        mocap_clean.register()
    yield cli.blender_command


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
