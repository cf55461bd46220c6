"""Cleaning part of a take in Blender (issue 17 §8, §9): Clean Hip and Clean Bones on the
scene's preview range or on the selected keys only, every key outside it bit for bit as it
was, the cleaned part ramped in at each edge, clear messages for ranges that cannot be
cleaned; the Smoothing strength in both operators."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mocap_clean.blender import compat, fcurve_io
from tests.blender.conftest import bpy, hip_curves, import_bvh, key_co, set_keys

CMU = 0.0254 / 0.45


def noisy_hip(obj, rng, sigma_m: float = 0.004) -> None:
    """4 mm of noise on the hip's location keys (CMU units in a metre scene)."""
    for fc in hip_curves(obj):
        co = key_co(fc).copy()
        co[:, 1] += rng.normal(0, sigma_m / CMU, len(co))
        set_keys(fc, co)


def all_curves(obj) -> list:
    return [fc for fc in compat.fcurve_container(obj).fcurves if fc.data_path.startswith("pose")]


def keys_outside_unchanged(before, after, lo: float, hi: float) -> bool:
    """Every stored attribute of the keys outside [lo, hi] equal bit for bit (snapshots of one
    curve, before and after: the keys outside are matched in order)."""
    fb, fa = before.arrays["co"][0::2], after.arrays["co"][0::2]
    ob, oa = (fb < lo) | (fb > hi), (fa < lo) | (fa > hi)
    if ob.sum() != oa.sum():
        return False
    for name, a in before.arrays.items():
        width = 2 if name in ("co", "handle_left", "handle_right") else 1
        x = a.reshape(-1, width)[ob]
        y = after.arrays[name].reshape(-1, width)[oa]
        if not np.array_equal(x, y):
            return False
    return True


def preview(scene, first: int, last: int) -> None:
    scene.use_preview_range = True
    scene.frame_preview_start, scene.frame_preview_end = first, last


def test_clean_hip_on_the_preview_range(blank, rng):
    obj = import_bvh()  # 994 frames at 120 fps, keys on frames 1-994
    noisy_hip(obj, rng)
    preview(bpy.context.scene, 301, 600)
    before = [fcurve_io.snapshot(fc) for fc in hip_curves(obj)]
    raw = np.stack([key_co(fc)[:, 1] for fc in hip_curves(obj)], 1).astype(np.float64)
    assert bpy.ops.mocap_clean.clean() == {"FINISHED"}
    after = [fcurve_io.snapshot(fc) for fc in hip_curves(obj)]
    for b, a in zip(before, after, strict=True):
        assert keys_outside_unchanged(b, a, 301, 600)
        assert a.count == b.count  # one key per frame inside, as before
    out = np.stack([key_co(fc)[:, 1] for fc in hip_curves(obj)], 1).astype(np.float64)
    dev = np.linalg.norm(out - raw, axis=1) * CMU  # m
    k0, k1 = 300, 600  # key indices of frames 301 and 600 (+1)
    blend = 12  # the default 0.1 s at 120 fps
    middle = dev[k0 + blend : k1 - blend]
    assert middle.mean() > 0.002  # the noise taken out
    # the ramp: the d-th frame in moves at most sin^2(pi d / 26) of 4 sigma (the clean moves a
    # frame less than that), w * clean + (1 - w) * raw
    d = np.arange(1, blend + 1)
    bound = 4 * 0.004 * np.sin(math.pi * d / (2 * (blend + 1))) ** 2 + 1e-6
    assert np.all(dev[k0 : k0 + blend] <= bound)
    assert np.all(dev[k1 - blend : k1][::-1] <= bound)
    note = "\n".join(obj.mocap_clean.reports[0].notes.split("\n"))
    assert "cleaned only the part 301-600 of the take" in note
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    for b, fc in zip(before, hip_curves(obj), strict=True):
        assert keys_outside_unchanged(b, fcurve_io.snapshot(fc), -1e9, -1e8)  # all of them
        assert np.array_equal(b.arrays["co"], fcurve_io.snapshot(fc).arrays["co"])


def test_whole_body_on_the_preview_range(blank):
    obj = import_bvh("131_03.bvh")
    preview(bpy.context.scene, 201, 500)
    before = {(fc.data_path, fc.array_index): fcurve_io.snapshot(fc) for fc in all_curves(obj)}
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=True) == {"FINISHED"}
    changed = 0
    for fc in all_curves(obj):
        b = before[fc.data_path, fc.array_index]
        a = fcurve_io.snapshot(fc)
        assert keys_outside_unchanged(b, a, 201, 500), fc.data_path
        changed += not np.array_equal(b.arrays["co"], a.arrays["co"])
    assert changed > 30  # rotations and the hip's location
    assert "feet not locked" in obj.mocap_clean.feet_note


def test_selected_keys_only(blank, rng):
    obj = import_bvh()
    noisy_hip(obj, rng)
    for fc in all_curves(obj):
        kp = fc.keyframe_points
        sel = np.zeros(len(kp), bool)
        if fc.data_path == 'pose.bones["Hips"].location':
            sel[399:480] = True  # frames 400-480
        kp.foreach_set("select_control_point", sel)
    before = {(fc.data_path, fc.array_index): fcurve_io.snapshot(fc) for fc in all_curves(obj)}
    assert bpy.ops.mocap_clean.clean(selected_keys_only=True) == {"FINISHED"}
    for fc in hip_curves(obj):
        b, a = before[fc.data_path, fc.array_index], fcurve_io.snapshot(fc)
        assert keys_outside_unchanged(b, a, 400, 480)
        assert not np.array_equal(b.arrays["co"], a.arrays["co"])
    # Clean Bones on the selected keys: only the hip's location has any; every rotation stays
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    for fc in hip_curves(obj):
        kp = fc.keyframe_points
        sel = np.zeros(len(kp), bool)
        sel[399:480] = True
        kp.foreach_set("select_control_point", sel)
    before = {(fc.data_path, fc.array_index): fcurve_io.snapshot(fc) for fc in all_curves(obj)}
    res = bpy.ops.mocap_clean.clean_bones(scope="ALL", selected_keys_only=True)
    assert res == {"FINISHED"}
    for fc in all_curves(obj):
        b, a = before[fc.data_path, fc.array_index], fcurve_io.snapshot(fc)
        if fc.data_path == 'pose.bones["Hips"].location':
            assert keys_outside_unchanged(b, a, 400, 480)
            assert not np.array_equal(b.arrays["co"], a.arrays["co"])
        else:
            assert np.array_equal(b.arrays["co"], a.arrays["co"]), fc.data_path


def test_no_selected_keys_is_a_message(blank):
    obj = import_bvh()
    for fc in all_curves(obj):
        fc.keyframe_points.foreach_set(
            "select_control_point", np.zeros(len(fc.keyframe_points), bool)
        )
    with pytest.raises(RuntimeError, match="no selected keys on the location curves of Hips"):
        bpy.ops.mocap_clean.clean(selected_keys_only=True)
    with pytest.raises(RuntimeError, match="no selected keys"):
        bpy.ops.mocap_clean.clean_bones(scope="ALL", selected_keys_only=True)
    assert obj.mocap_clean.raw_action is None  # nothing was changed


@pytest.mark.parametrize(
    ("first", "last", "message"),
    [
        (2000, 2100, "the preview range 2000-2100 lies outside the take"),
        (-60, -20, "the preview range -60 to -20 lies outside the take"),
        (100, 105, "frames 100-105 holds 6 frames; cleaning needs at least 16"),
        (990, 1200, "frames 990-994 holds 5 frames"),
    ],
)
def test_unusable_preview_ranges_are_messages(blank, first, last, message):
    obj = import_bvh()
    preview(bpy.context.scene, first, last)
    before = [fcurve_io.snapshot(fc) for fc in hip_curves(obj)]
    with pytest.raises(RuntimeError, match=message):
        bpy.ops.mocap_clean.clean()
    for b, fc in zip(before, hip_curves(obj), strict=True):
        assert np.array_equal(b.arrays["co"], fcurve_io.snapshot(fc).arrays["co"])


def rms_jerk(values: np.ndarray) -> float:
    """RMS third difference away from the take's ends (0.33 s each side)."""
    d3 = np.diff(values, n=3, axis=0)[40:-40]
    return float(np.sqrt(np.mean(np.sum(d3**2, axis=1))))


def test_smoothing_in_both_operators(blank, rng):
    obj = import_bvh()
    noisy_hip(obj, rng)
    jerks = []
    for s in (0.25, 1.0, 4.0):
        assert bpy.ops.mocap_clean.clean(preset="CUSTOM", smoothing=s) == {"FINISHED"}
        jerks.append(rms_jerk(np.stack([key_co(fc)[:, 1] for fc in hip_curves(obj)], 1)))
    assert jerks[0] > jerks[1] > jerks[2]
    # Clean Bones' redo panel: its own strength, for the rotations too (3 degrees of noise:
    # at 1 degree this take's own motion has as much jerk as the noise leaves below 1)
    path = 'pose.bones["LeftShoulder"].rotation_euler'
    for i in range(3):
        fc = compat.fcurve_container(obj, obj.mocap_clean.raw_action).fcurves.find(path, index=i)
        co = key_co(fc).copy()
        co[:, 1] += rng.normal(0, math.radians(3.0), len(co))
        set_keys(fc, co)
    rot = []
    for s in (0.25, 1.0, 4.0):
        assert bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=False, smoothing=s) == {
            "FINISHED"
        }
        cont = compat.fcurve_container(obj)
        curves = [cont.fcurves.find(path, index=i) for i in range(3)]
        rot.append(rms_jerk(np.stack([key_co(fc)[:, 1] for fc in curves], 1)))
    assert rot[0] > rot[1] > rot[2]
    # the panel's own strength (not given to the operator) is the one used
    scene = bpy.context.scene.mocap_clean
    scene.preset = "CUSTOM"  # what editing it in the panel does (bpy 4.2's module: no callbacks)
    scene.smoothing = 4.0
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=False) == {"FINISHED"}
    curves = [compat.fcurve_container(obj).fcurves.find(path, index=i) for i in range(3)]
    assert rms_jerk(np.stack([key_co(fc)[:, 1] for fc in curves], 1)) == pytest.approx(rot[2])


def test_a_part_of_a_key_reduced_curve_leaves_the_frames_outside_as_they_were(blank, rng):
    # keys not on every frame (irregular: the clean resamples every frame): the frames between
    # the part's edges and the nearest keys outside are baked from the curve as it was, so
    # nothing outside the part moves, and the keys outside keep every attribute
    obj = import_bvh()
    keep = np.unique(np.concatenate([np.arange(0, 994, 7), np.arange(0, 994, 11), [993]]))
    for fc in hip_curves(obj):
        set_keys(fc, key_co(fc)[keep])
    noisy_hip(obj, rng, 0.01)  # on the keys: kinks the smoother rounds off between them
    outside = np.array([f for f in range(1, 995) if not 301 <= f <= 600], float)
    before_keys = [fcurve_io.snapshot(fc) for fc in hip_curves(obj)]
    before = [np.array([fc.evaluate(f) for f in outside]) for fc in hip_curves(obj)]
    preview(bpy.context.scene, 301, 600)
    # no blend: the first frame inside takes the cleaned value, which re-interpolated the
    # segment from the last key outside (it moved frames 299-300)
    assert bpy.ops.mocap_clean.clean(blend_s=0.0, preset="CUSTOM", smoothing=4.0) == {"FINISHED"}
    for b, k, fc in zip(before, before_keys, hip_curves(obj), strict=True):
        after = np.array([fc.evaluate(f) for f in outside])
        np.testing.assert_allclose(after, b, rtol=0, atol=2e-6 * max(1.0, np.abs(b).max()))
        old_f = k.arrays["co"][0::2]
        new = fcurve_io.snapshot(fc)
        new_f = new.arrays["co"][0::2]
        for name, arr in k.arrays.items():
            width = 2 if name in ("co", "handle_left", "handle_right") else 1
            old_rows = arr.reshape(-1, width)[(old_f < 301) | (old_f > 600)]
            rows = new.arrays[name].reshape(-1, width)
            picked = rows[np.isin(new_f, old_f[(old_f < 301) | (old_f > 600)])]
            assert np.array_equal(old_rows, picked), name
