"""Headless Blender fixtures (bpy module from PyPI).

BLENDER_USER_RESOURCES points to a temporary folder before bpy is imported, so no test
writes the user's Blender configuration.
"""

from __future__ import annotations

import os
from pathlib import Path

from tests.scratch import user_resources

# a fresh Blender user folder for every test session: no state leaks between runs
os.environ["BLENDER_USER_RESOURCES"] = user_resources()

import numpy as np  # noqa: E402
import pytest  # noqa: E402

bpy = pytest.importorskip("bpy")

import mocap_clean  # noqa: E402
from mocap_clean.blender import compat, fcurve_io, rig  # noqa: E402

SAMPLES = Path(__file__).resolve().parents[2] / "sample_bvh"
CMU = 0.0254 / 0.45


def ensure_registered() -> None:
    if not hasattr(bpy.types.Scene, "mocap_clean"):
        mocap_clean.register()


@pytest.fixture
def blank():
    """An empty scene with the add-on registered."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    ensure_registered()
    yield bpy.context.scene


def import_bvh(name: str = "131_01.bvh", **kw):
    kw.setdefault("update_scene_fps", True)
    bpy.ops.import_anim.bvh(filepath=str(SAMPLES / name), **kw)
    return bpy.context.active_object


def hip_curves(obj, bone: str = "Hips", action=None) -> list:
    cont = compat.fcurve_container(obj, action)
    return [cont.fcurves.find(rig.location_path(bone), index=i) for i in range(3)]


def snapshots(obj, bone: str = "Hips", action=None) -> list:
    return [fcurve_io.snapshot(fc) if fc else None for fc in hip_curves(obj, bone, action)]


def same_snapshots(a, b) -> bool:
    for x, y in zip(a, b, strict=True):
        if (x is None) != (y is None):
            return False
        if x is None:
            continue
        if x.count != y.count:
            return False
        for k in x.arrays:
            if not np.array_equal(x.arrays[k], y.arrays[k]):
                return False
    return True


def world_track(obj, bone: str, frames) -> np.ndarray:
    """World positions of the bone's head at ``frames`` from Blender's own pose evaluation."""
    scene = bpy.context.scene
    out = np.empty((len(frames), 3))
    pb = obj.pose.bones[bone]
    for i, f in enumerate(frames):
        whole = int(np.floor(f))
        scene.frame_set(whole, subframe=float(f - whole))
        out[i] = np.array(obj.matrix_world @ pb.head)
    return out


def key_frames(fc) -> np.ndarray:
    return fcurve_io.key_frames_values(fc)[0]


def key_co(fc) -> np.ndarray:
    """The curve's keys as a (K, 2) float32 array of (frame, value)."""
    co = np.empty(2 * len(fc.keyframe_points), np.float32)
    fc.keyframe_points.foreach_get("co", co)
    return co.reshape(-1, 2)


def set_keys(fc, co: np.ndarray) -> None:
    """Replace the curve's keys by LINEAR keys at ``co`` (K, 2), in bulk."""
    kp = fc.keyframe_points
    kp.clear()
    kp.add(len(co))
    kp.foreach_set("co", np.ascontiguousarray(co, np.float32).ravel())
    kp.foreach_set("interpolation", np.full(len(co), compat.LINEAR, np.int32))
    fc.update()
