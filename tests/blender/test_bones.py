"""Clean Bones: each bone's rotation in its own rotation mode (axis-angle too), locations of
the bones that have them, the raw take kept, Revert exact."""

from __future__ import annotations

import math
import re

import mathutils
import numpy as np
import pytest

from mocap_clean.blender import compat
from tests.blender.conftest import (
    bpy,
    hip_curves,
    import_bvh,
    key_co,
    same_snapshots,
    set_keys,
    snapshots,
)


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


def noisy_knee(obj, rng, noise_deg: float, bone: str = "LeftKnee"):
    """(truth, noisy) Euler keys (N, 3) of ``bone`` after adding ``noise_deg`` of noise and a
    40-degree glitch on frames 400-401 to its rotation curves."""
    curves = rot_curves(obj, bone)
    co = [key_co(fc) for fc in curves]
    truth = np.stack([c[:, 1] for c in co], 1).astype(np.float64)
    noisy = truth + rng.normal(0, math.radians(noise_deg), truth.shape)
    noisy[400:402] += math.radians(40) * np.array([1.0, -0.5, 0.3])
    for fc, c, i in zip(curves, co, range(3), strict=True):
        c = c.copy()
        c[:, 1] = noisy[:, i]
        set_keys(fc, c)
    return truth, noisy


def test_noisy_bone_rotation_is_cleaned_and_revert_restores_it(blank, rng):
    obj = import_bvh()
    bone = "LeftKnee"
    truth, noisy = noisy_knee(obj, rng, 1.0)
    before = rot_snapshots(obj, bone)
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=False) == {"FINISHED"}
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
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=False) == {"FINISHED"}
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
        bpy.ops.mocap_clean.clean_bones(scope="SELECTED")
    compat.select_bone(obj, "LeftKnee", True)
    compat.select_bone(obj, "RightKnee", True)
    obj.pose.bones["RightKnee"].lock_rotation[1] = True
    before = rot_snapshots(obj, "RightKnee")
    assert bpy.ops.mocap_clean.clean_bones(scope="SELECTED") == {"FINISHED"}
    assert [r.bone for r in obj.mocap_clean.rotation_reports] == ["LeftKnee"]
    assert same_snapshots(rot_snapshots(obj, "RightKnee"), before)


def test_axis_angle_bone_is_cleaned_in_its_own_mode(blank, rng):
    obj = import_bvh()
    bone = "LeftKnee"
    pb = obj.pose.bones[bone]
    euler_curves = rot_curves(obj, bone)
    co = [key_co(fc) for fc in euler_curves]
    frames = co[0][:, 0]
    truth = [mathutils.Euler(v, pb.rotation_mode).to_quaternion() for v in np.stack(
        [c[:, 1] for c in co], 1).astype(np.float64)]  # fmt: skip
    noisy = []
    for q in truth:
        d = mathutils.Quaternion(rng.normal(0, 1.0, 3), math.radians(1.0))  # ~1 degree noise
        noisy.append(q @ d)
    noisy[300] = noisy[300] @ mathutils.Quaternion((0.6, -0.6, 0.5), math.radians(40.0))
    pb.rotation_mode = "AXIS_ANGLE"
    cont = compat.fcurve_container(obj)
    path = f'pose.bones["{bone}"].rotation_axis_angle'
    aa = np.array([[q.angle, *q.axis] for q in noisy])
    for i in range(4):
        fc = cont.fcurves.find(path, index=i) or compat.new_fcurve(cont, path, i, bone)
        set_keys(fc, np.stack([frames, aa[:, i]], 1))
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=False) == {"FINISHED"}
    item = next(r for r in obj.mocap_clean.rotation_reports if r.bone == bone)
    assert item.mode == "AXIS_ANGLE" and item.frames_repaired >= 1
    out = np.stack([key_co(cont.fcurves.find(path, index=i))[:, 1] for i in range(4)], 1)
    q_out = [mathutils.Quaternion(v[1:], v[0]) for v in out.astype(np.float64)]
    err = angles_deg(q_out, truth)
    raw = angles_deg(noisy, truth)
    assert err[300] < 5.0 and raw[300] > 30.0
    assert np.sqrt(np.mean(err**2)) < 0.6 * np.sqrt(np.mean(raw**2))


def test_whole_body_cleans_the_hip_location_too(blank, rng):
    obj = import_bvh()
    curves = hip_curves(obj)
    for fc in curves:
        c = key_co(fc).astype(np.float64)
        c[:, 1] += rng.normal(0, 0.05, len(c))  # ~3 mm in CMU units
        set_keys(fc, c)
    before = snapshots(obj)
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=False) == {"FINISHED"}
    st = obj.mocap_clean
    assert [r.bone for r in st.reports] == ["Hips"] and len(st.rotation_reports) > 10
    assert not same_snapshots(snapshots(obj), before)
    assert same_snapshots(snapshots(obj, action=st.raw_action), before)
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    assert same_snapshots(snapshots(obj), before)


def test_reduce_keys_keeps_the_tolerance_and_revert_restores_the_raw(blank, rng):
    obj = import_bvh()
    before = snapshots(obj)
    with pytest.raises(RuntimeError, match="not cleaned yet"):
        bpy.ops.mocap_clean.reduce_keys()
    assert same_snapshots(snapshots(obj), before)
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=False) == {"FINISHED"}
    st = obj.mocap_clean
    dense = {}
    for pb in obj.pose.bones:
        for fc in rot_curves(obj, pb.name) + hip_curves(obj, pb.name):
            if fc is not None:
                dense[fc.data_path, fc.array_index] = key_co(fc).astype(np.float64)
    settings = bpy.context.scene.mocap_clean
    settings.key_location_mm, settings.key_rotation_deg = 0.5, 0.5
    assert bpy.ops.mocap_clean.reduce_keys() == {"FINISHED"}
    note = st.keys_note
    cont = compat.fcurve_container(obj)
    kept = total = 0
    for (path, index), co in dense.items():
        fc = cont.fcurves.find(path, index=index)
        kept += len(fc.keyframe_points)
        total += len(co)
        # Blender's own evaluation of the reduced curve on every baked frame
        got = np.array([fc.evaluate(f) for f in co[:, 0]])
        bone = path.split('"')[1]
        if path.endswith("location"):  # CMU units: 0.5 mm is 0.0089 units; per axis share
            assert np.abs(got - co[:, 1]).max() < 0.5e-3 / 0.05644 + 1e-5, path
        else:
            assert np.abs(got - co[:, 1]).max() < math.radians(0.5) / 3 + 1e-5, (path, bone)
    assert total >= 5 * kept, (total, kept)
    ratio = float(re.search(r"\(([\d.]+)x fewer\)", note).group(1))
    assert ratio == pytest.approx(total / kept, rel=0.01)
    worst = re.search(r"worst error ([\d.]+) mm, ([\d.]+) deg", note)
    assert float(worst.group(1)) <= 0.5 and float(worst.group(2)) <= 0.5
    # reducing again leaves the reduced curves alone and says so
    assert bpy.ops.mocap_clean.reduce_keys() == {"FINISHED"}
    assert "no baked curve" in st.keys_note
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    assert same_snapshots(snapshots(obj), before)


def test_reduce_keys_on_quaternion_bones(blank):
    obj = import_bvh(rotate_mode="QUATERNION")
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=False) == {"FINISHED"}
    dense = {}
    for pb in obj.pose.bones:
        for fc in rot_curves(obj, pb.name):
            if fc is not None:
                dense[fc.data_path, fc.array_index] = key_co(fc).astype(np.float64)
    assert bpy.ops.mocap_clean.reduce_keys() == {"FINISHED"}
    note = obj.mocap_clean.keys_note
    cont = compat.fcurve_container(obj)
    kept = 0
    for (path, index), co in dense.items():
        fc = cont.fcurves.find(path, index=index)
        kept += len(fc.keyframe_points)
        got = np.array([fc.evaluate(f) for f in co[:, 0]])
        # a quaternion channel's share of 0.5 degrees: a quarter (ROTATION_CHANNEL_SHARE)
        assert np.abs(got - co[:, 1]).max() < math.radians(0.5) / 4 + 1e-5, path
    assert sum(len(c) for c in dense.values()) >= 5 * kept
    assert float(re.search(r"([\d.]+) deg$", note).group(1)) <= 0.5


def test_nan_rotation_keys_stop_the_whole_body_with_a_message(blank):
    # the hip still has location curves to clean: the rotation problem must not be swallowed
    obj = import_bvh()
    fc = rot_curves(obj, "LeftKnee")[1]
    co = key_co(fc)
    co[100, 1] = np.nan
    set_keys(fc, co)
    before = snapshots(obj)
    with pytest.raises(RuntimeError, match="LeftKnee has NaN"):
        bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=False)
    assert same_snapshots(snapshots(obj), before)  # the hip's location left alone too
    assert np.array_equal(key_co(fc), co.astype(np.float32), equal_nan=True)
    assert obj.mocap_clean.raw_action is None


def test_min_pop_from_the_panel_reaches_the_cleaner(blank, rng):
    obj = import_bvh()
    bone = "LeftKnee"
    truth, _ = noisy_knee(obj, rng, 0.5)
    compat.select_bone(obj, bone, True)
    settings = bpy.context.scene.mocap_clean
    assert settings.rotation_pop_min_deg == 10.0
    settings.rotation_pop_min_deg = 60.0  # the panel's value: not given, the operator takes it
    assert bpy.ops.mocap_clean.clean_bones(scope="SELECTED") == {"FINISHED"}

    def err_at_pop():
        cleaned = np.stack([key_co(fc)[:, 1] for fc in rot_curves(obj, bone)], 1)
        return angles_deg(quats(obj, bone, cleaned[400:402]), quats(obj, bone, truth[400:402]))

    assert err_at_pop().min() > 30.0  # a 40-degree glitch under 60: kept as captured
    assert obj.mocap_clean.rotation_reports[0].frames_repaired == 0
    # the redo panel's value (the operator's own property) decides when given
    assert bpy.ops.mocap_clean.clean_bones(scope="SELECTED", rotation_pop_min_deg=5.0) == {
        "FINISHED"
    }
    assert err_at_pop().max() < 5.0
    assert obj.mocap_clean.rotation_reports[0].frames_repaired >= 2


def test_whole_body_keeps_the_t_pose_frame_whole(blank):
    # 05_20-mb starts in a T-pose: Whole Body keeps frame 0 as captured on the joints whose
    # rotation is far from the motion, and the hip's location with it (moved 60 mm off here);
    # Clean Hip follows the same first-frame rule (issue 17 §4: it used to repair it)
    obj = import_bvh("05_20-mb.bvh")
    curves = hip_curves(obj)
    co = [key_co(fc) for fc in curves]
    co[1] = co[1].copy()
    co[1][0, 1] -= 60.0 / 56.44  # Blender's BVH import keeps the file's units
    set_keys(curves[1], co[1])
    before = np.array([c[0, 1] for c in co])
    assert bpy.ops.mocap_clean.clean(bones="Hips") == {"FINISHED"}
    hip_alone = np.array([key_co(fc)[0, 1] for fc in hip_curves(obj)])
    assert np.abs(hip_alone - before).max() < 1e-4  # kept
    hip_keys = [key_co(fc) for fc in hip_curves(obj)]
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=False) == {"FINISHED"}
    body = np.array([key_co(fc)[0, 1] for fc in hip_curves(obj)])
    assert np.abs(body - before).max() < 1e-4  # kept
    for fc, keys in zip(hip_curves(obj), hip_keys, strict=True):  # the same hip
        assert np.array_equal(key_co(fc), keys)
    raw = {r.bone: r for r in obj.mocap_clean.rotation_reports}
    far = [b for b in ("LeftArm", "RightArm", "LeftForeArm") if b in raw]
    assert far
    for bone in far:
        first = [key_co(fc)[0, 1] for fc in rot_curves(obj, bone)]
        first_raw = [key_co(fc)[0, 1] for fc in rot_curves(obj, bone, obj.mocap_clean.raw_action)]
        assert np.allclose(first, first_raw, atol=1e-6)


def test_bone_of_a_curve_path_survives_quotes_in_its_name():
    from mocap_clean.blender import rig

    name = 'Arm "L"\\1'
    assert rig.bone_of_path(rig.rotation_path(name, "QUATERNION")) == name
    assert rig.bone_of_path(rig.location_path(name)) == name
    assert rig.bone_of_path("location") is None
