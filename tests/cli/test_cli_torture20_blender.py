"""What the torture run 20 (the second rerun of issue 18) found on the batch's Blender path."""

from __future__ import annotations

import os
from pathlib import Path

from tests.scratch import user_resources

os.environ["BLENDER_USER_RESOURCES"] = user_resources()

import pytest  # noqa: E402

bpy = pytest.importorskip("bpy")

import numpy as np  # noqa: E402

from mocap_clean.blender import compat  # noqa: E402

SAMPLES = Path(__file__).resolve().parents[2] / "sample_bvh"
TAKE = SAMPLES / "131_01.bvh"
HIP_Y = ('pose.bones["Hips"].location', 1)


def _hip_keys(path: Path) -> list[tuple[bool, np.ndarray]]:
    """(locked, keys (K, 2)) of each hip location curve of the take saved as ``path``."""
    bpy.ops.wm.open_mainfile(filepath=str(path))
    obj = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    out = []
    for i in range(3):
        fc = compat.fcurve_container(obj).fcurves.find(HIP_Y[0], index=i)
        co = np.empty(2 * len(fc.keyframe_points))
        fc.keyframe_points.foreach_get("co", co)
        out.append((fc.lock, co.reshape(-1, 2)))
    return out


def test_reduce_keys_leaves_a_locked_hip_curve_of_a_blend_as_it_is(registered, tmp_path):
    # the batch left the locked axis out of the clean ("location Y (locked curve) left as it
    # was") and then --reduce-keys reduced it, 994 keys to a few dozen
    src = tmp_path / "take.blend"
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_anim.bvh(filepath=str(TAKE), update_scene_fps=True)
    obj = bpy.context.active_object
    compat.fcurve_container(obj).fcurves.find(HIP_Y[0], index=1).lock = True
    bpy.ops.wm.save_as_mainfile(filepath=str(src))
    before = _hip_keys(src)
    out = tmp_path / "out"
    code = registered([str(src), "--out", str(out), "--format", "blend", "--reduce-keys",
                       "--jobs", "1"])  # fmt: skip
    assert code == 0
    after = _hip_keys(out / "take.blend")
    assert after[1][0] and np.array_equal(after[1][1], before[1][1])  # bit for bit (as float64)
    assert len(after[0][1]) < 200 and len(after[2][1]) < 200  # the free axes reduced


def _rotation_keys(path: Path) -> dict[tuple[str, int], np.ndarray]:
    """{(path, index): keys (K, 2)} of the rotation curves of every bone but the hip."""
    bpy.ops.wm.open_mainfile(filepath=str(path))
    obj = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    out = {}
    for c in compat.fcurve_container(obj).fcurves:
        if "rotation" in c.data_path and '"Hips"' not in c.data_path:
            co = np.empty(2 * len(c.keyframe_points))
            c.keyframe_points.foreach_get("co", co)
            out[c.data_path, c.array_index] = co.reshape(-1, 2)
    return out


def test_bones_all_on_a_blend_with_every_hip_axis_locked_cleans_the_rotations(
    registered, tmp_path, capsys
):
    # the take failed ("every location axis of Hips is locked or muted") though the rotations
    # could be cleaned; the panel's Clean Bones cleans them and warns (torture 20)
    src = tmp_path / "take.blend"
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_anim.bvh(filepath=str(TAKE), update_scene_fps=True)
    obj = bpy.context.active_object
    for i in range(3):
        compat.fcurve_container(obj).fcurves.find(HIP_Y[0], index=i).lock = True
    bpy.ops.wm.save_as_mainfile(filepath=str(src))
    before, rot_before = _hip_keys(src), _rotation_keys(src)
    out = tmp_path / "out"
    code = registered([str(src), "--out", str(out), "--format", "blend", "--bones", "all",
                       "--jobs", "1"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 0, err
    assert "locations left as they were" in err and "Hips is locked" in err, err
    after = _hip_keys(out / "take.blend")
    for (lock_a, keys_a), (_, keys_b) in zip(after, before, strict=True):
        assert lock_a and np.array_equal(keys_a, keys_b)  # the hip as it was, bit for bit
    rot_after = _rotation_keys(out / "take.blend")
    assert rot_after.keys() == rot_before.keys()
    moved = [k for k in rot_before if not np.array_equal(rot_after[k], rot_before[k])]
    assert len(moved) > len(rot_before) // 2  # the rotations cleaned
