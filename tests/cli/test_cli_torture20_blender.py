"""What the torture run 20 (the second rerun of issue 18) found on the batch's Blender path."""

from __future__ import annotations

import os
from pathlib import Path

from tests.scratch import user_resources

os.environ["BLENDER_USER_RESOURCES"] = user_resources()

import pytest  # noqa: E402

bpy = pytest.importorskip("bpy")

import numpy as np  # noqa: E402

import mocap_clean  # noqa: E402
from mocap_clean import cli  # noqa: E402
from mocap_clean.blender import compat  # noqa: E402

SAMPLES = Path(__file__).resolve().parents[2] / "sample_bvh"
TAKE = SAMPLES / "131_01.bvh"
HIP_Y = ('pose.bones["Hips"].location', 1)


@pytest.fixture(scope="module")
def registered():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if not hasattr(bpy.types.Scene, "mocap_clean"):
        mocap_clean.register()
    yield cli.blender_command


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
