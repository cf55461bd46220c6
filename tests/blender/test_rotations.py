"""Clean Rotations: each bone in its own rotation mode, the raw take kept, Revert exact."""

from __future__ import annotations

import math

import mathutils
import numpy as np
import pytest

from mocap_clean.blender import compat
from tests.blender.conftest import bpy, import_bvh, key_co, same_snapshots, set_keys


def rot_curves(obj, bone: str, action=None) -> list:
    pb = obj.pose.bones[bone]
    prop = "rotation_quaternion" if pb.rotation_mode == "QUATERNION" else "rotation_euler"
    n = 4 if prop == "rotation_quaternion" else 3
    cont = compat.fcurve_container(obj, action)
    path = f'pose.bones["{bone}"].{prop}'
    return [cont.fcurves.find(path, index=i) for i in range(n)]


def rot_snapshots(obj, bone: str, action=None) -> list:
    from mocap_clean.blender import fcurve_io

    return [fcurve_io.snapshot(fc) for fc in rot_curves(obj, bone, action)]


def quats(obj, bone: str, values: np.ndarray) -> list:
    mode = obj.pose.bones[bone].rotation_mode
    if mode == "QUATERNION":
        return [mathutils.Quaternion(v) for v in values]
    return [mathutils.Euler(v, mode).to_quaternion() for v in values]


def angles_deg(qa: list, qb: list) -> np.ndarray:
    return np.array(
        [math.degrees(a.rotation_difference(b).angle) for a, b in zip(qa, qb, strict=True)]
    )


def test_noisy_bone_rotation_is_cleaned_and_revert_restores_it(blank, rng):
    obj = import_bvh()
    bone = "LeftKnee"
    curves = rot_curves(obj, bone)
    co = [key_co(fc) for fc in curves]
    truth = np.stack([c[:, 1] for c in co], 1).astype(np.float64)
    noisy = truth + rng.normal(0, math.radians(1.0), truth.shape)
    noisy[400:402] += math.radians(40) * np.array([1.0, -0.5, 0.3])
    for fc, c, i in zip(curves, co, range(3), strict=True):
        c = c.copy()
        c[:, 1] = noisy[:, i]
        set_keys(fc, c)
    before = rot_snapshots(obj, bone)
    assert bpy.ops.mocap_clean.clean_rotations(scope="ALL") == {"FINISHED"}
    st = obj.mocap_clean
    assert st.raw_action is not None and len(st.rotation_reports) > 10
    assert st.rotation_reports[0].largest_correction_deg >= max(
        r.largest_correction_deg for r in st.rotation_reports
    )  # worst first
    item = next(r for r in st.rotation_reports if r.bone == bone)
    assert item.frames_repaired >= 2 and item.largest_correction_deg > 30
    cleaned = np.stack([key_co(fc)[:, 1] for fc in rot_curves(obj, bone)], 1)
    q_true, q_raw, q_clean = (quats(obj, bone, v) for v in (truth, noisy, cleaned))
    err, raw = angles_deg(q_clean, q_true), angles_deg(q_raw, q_true)
    assert np.sqrt(np.mean(err**2)) < 0.5 * np.sqrt(np.mean(raw**2))
    assert err[400:402].max() < 5.0
    # the raw copy is the take as it was; Revert puts it back bit for bit
    assert same_snapshots(rot_snapshots(obj, bone, st.raw_action), before)
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    assert same_snapshots(rot_snapshots(obj, bone), before)


def test_quaternion_take_stays_continuous_and_close(blank):
    obj = import_bvh(rotate_mode="QUATERNION")
    assert bpy.ops.mocap_clean.clean_rotations(scope="ALL") == {"FINISHED"}
    for pb in obj.pose.bones:
        curves = rot_curves(obj, pb.name)
        if curves[0] is None:
            continue
        q = np.stack([key_co(fc)[:, 1] for fc in curves], 1).astype(np.float64)
        assert np.all(np.sum(q[1:] * q[:-1], axis=1) > 0), pb.name  # no sign flips
    # a real take: large corrections only where frames were repaired (131_01's right thumb
    # flips by ~179 degrees in one frame and back: a capture glitch)
    reports = obj.mocap_clean.rotation_reports
    assert all(r.mode == "QUATERNION" for r in reports)
    assert all(r.largest_correction_deg < 20 or r.frames_repaired > 0 for r in reports)
    assert sorted(r.largest_correction_deg for r in reports)[len(reports) // 2] < 2.0


def test_selected_scope_needs_selected_bones_and_locks_are_respected(blank):
    obj = import_bvh()
    with pytest.raises(RuntimeError, match="no bone selected"):
        bpy.ops.mocap_clean.clean_rotations(scope="SELECTED")
    compat.select_bone(obj, "LeftKnee", True)
    compat.select_bone(obj, "RightKnee", True)
    obj.pose.bones["RightKnee"].lock_rotation[1] = True
    before = rot_snapshots(obj, "RightKnee")
    assert bpy.ops.mocap_clean.clean_rotations(scope="SELECTED") == {"FINISHED"}
    assert [r.bone for r in obj.mocap_clean.rotation_reports] == ["LeftKnee"]
    assert same_snapshots(rot_snapshots(obj, "RightKnee"), before)
