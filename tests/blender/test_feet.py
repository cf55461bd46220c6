"""Lock Feet in Blender (issue 15): Whole Body with Lock Feet in every rotation mode plants the
feet (measured by Blender's own pose evaluation), keys the contacts on the armature, reads
them back when the animator keys them, and Revert restores every curve bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_clean.blender import compat, fcurve_io, feet
from tests.blender.conftest import bpy, import_bvh

FRAMES = np.arange(1, 400, dtype=float)  # 131_01 starts at frame 1


BONES = ("LeftAnkle", "LeftToe", "RightAnkle", "RightToe")


def ankle_tracks(obj, bones=BONES) -> np.ndarray:
    """World heads (4, N, 3) m of the ankles and toes at FRAMES from Blender's own pose
    evaluation."""
    scene = bpy.context.scene
    out = np.empty((len(bones), len(FRAMES), 3))
    for i, f in enumerate(FRAMES):
        scene.frame_set(int(f))
        for k, b in enumerate(bones):
            out[k, i] = np.array(obj.matrix_world @ obj.pose.bones[b].head)
    return out * (0.0254 / 0.45)  # CMU units to metres (the importer keeps the file's numbers)


def planted_speed(points: np.ndarray, planted: np.ndarray, up, fps: float) -> float:
    """Mean over consecutive planted frames of the slower of the heel's and the toe's
    horizontal speeds, cm/s (a planted foot rests on one of them at least)."""
    flat = points - (points @ up)[..., None] * up
    speed = np.linalg.norm(np.diff(flat, axis=1), axis=2).min(axis=0) * fps * 100
    both = planted[1:] & planted[:-1]
    return float(speed[both].mean())


def all_snapshots(obj, action=None) -> dict:
    cont = compat.fcurve_container(obj, action)
    return {(fc.data_path, fc.array_index): fcurve_io.snapshot(fc) for fc in cont.fcurves}


def same(a, b) -> bool:
    return a.count == b.count and all(np.array_equal(a.arrays[k], b.arrays[k]) for k in a.arrays)


def whole_body(lock: bool):
    return bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=lock)


@pytest.mark.parametrize("rotate_mode", ["NATIVE", "QUATERNION", "XYZ"])
def test_whole_body_with_lock_feet(blank, rotate_mode):
    obj = import_bvh("131_01.bvh", rotate_mode=rotate_mode)
    raw = all_snapshots(obj)
    assert whole_body(False) == {"FINISHED"}
    plain = ankle_tracks(obj)
    assert not feet.contact_feet(compat.fcurve_container(obj))
    assert whole_body(True) == {"FINISHED"}
    locked = ankle_tracks(obj)
    cont = compat.fcurve_container(obj)
    assert sorted(feet.contact_feet(cont)) == ["LeftAnkle", "RightAnkle"]
    assert obj.mocap_clean.feet_note.startswith("LeftAnkle:")
    up = np.array([0.0, 0.0, 1.0])  # the BVH importer turns the take Z-up
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
    for k, foot in enumerate(("LeftAnkle", "RightAnkle")):
        fc = cont.fcurves.find(feet.contact_path(foot))
        planted = fcurve_io.sample(fc, FRAMES) > 0.5
        assert 0.1 < planted.mean() < 0.9
        before = planted_speed(plain[2 * k : 2 * k + 2], planted, up, fps)
        after = planted_speed(locked[2 * k : 2 * k + 2], planted, up, fps)
        assert after < 0.3 * before, (foot, before, after)
    # the raw copy is untouched and Revert restores every curve the clean changed
    raw_after = all_snapshots(obj, obj.mocap_clean.raw_action)
    assert raw_after.keys() == raw.keys() and all(same(raw[k], raw_after[k]) for k in raw)
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    now = all_snapshots(obj)
    assert now.keys() == raw.keys()  # the contact curves the lock keyed are gone too
    assert all(same(raw[k], now[k]) for k in raw)
    assert not any(k.startswith(feet.CONTACT_PREFIX) for k in obj.keys())
    assert obj.mocap_clean.feet_note == ""


def test_keyed_contacts_are_what_the_lock_reads(blank):
    obj = import_bvh("131_01.bvh")
    assert whole_body(False) == {"FINISHED"}
    plain = all_snapshots(obj)
    assert whole_body(True) == {"FINISHED"}
    cont = compat.fcurve_container(obj)
    # the animator removes every contact: the legs come out as without the lock
    for foot in ("LeftAnkle", "RightAnkle"):
        fc = cont.fcurves.find(feet.contact_path(foot))
        fc.keyframe_points.clear()
        fc.keyframe_points.insert(1, 0.0)
    assert whole_body(True) == {"FINISHED"}
    now = all_snapshots(obj)
    for key, snap in plain.items():
        assert same(snap, now[key]), key
    assert "as keyed" in obj.mocap_clean.feet_note
    # Revert keeps the animator's contact keys (their work); unedited ones would go
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    assert sorted(feet.contact_feet(cont)) == ["LeftAnkle", "RightAnkle"]
    # Detect Contacts keys them anew from the motion
    assert bpy.ops.mocap_clean.detect_contacts() == {"FINISHED"}
    fc = cont.fcurves.find(feet.contact_path("LeftAnkle"))
    assert fcurve_io.sample(fc, FRAMES).max() == 1.0
    assert not fc.hide and fc.select  # on show, to edit


def test_lock_feet_without_legs_in_scope_is_told(blank):
    obj = import_bvh("131_01.bvh")
    bpy.ops.object.mode_set(mode="POSE")
    for pb in obj.pose.bones:
        compat.select_bone(obj, pb.name, pb.name == "LeftShoulder")
    bpy.ops.object.mode_set(mode="OBJECT")
    assert bpy.ops.mocap_clean.clean_bones(scope="SELECTED", lock_feet=True) == {"FINISHED"}
    assert obj.mocap_clean.feet_note.startswith("feet not locked")
    assert not feet.contact_feet(compat.fcurve_container(obj))


def test_contacts_the_lock_keyed_are_found_again_not_taken_as_keyed(blank):
    obj = import_bvh("131_01.bvh")
    assert whole_body(True) == {"FINISHED"}
    assert "as keyed" not in obj.mocap_clean.feet_note
    assert whole_body(True) == {"FINISHED"}  # its own contacts, unedited: detected again
    assert "as keyed" not in obj.mocap_clean.feet_note


def test_legs_alone_lock_the_feet_without_touching_the_hip_and_revert_exactly(blank):
    obj = import_bvh("131_01.bvh")
    raw = all_snapshots(obj)
    legs = ("LeftHip", "LeftKnee", "LeftAnkle", "RightHip", "RightKnee", "RightAnkle")
    for pb in obj.pose.bones:
        compat.select_bone(obj, pb.name, pb.name in legs)
    assert bpy.ops.mocap_clean.clean_bones(scope="SELECTED", lock_feet=True) == {"FINISHED"}
    assert obj.mocap_clean.feet_note.startswith("LeftAnkle:")
    now = all_snapshots(obj)
    changed = {k for k in raw if not same(raw[k], now[k])}
    assert changed and {k[0] for k in changed} <= {
        f'pose.bones["{b}"].rotation_euler' for b in legs
    }  # the hip's location is not the clean's: never lowered
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    now = all_snapshots(obj)
    assert now.keys() == raw.keys() and all(same(raw[k], now[k]) for k in raw)


def test_a_rig_the_lock_cannot_model_is_told_and_the_clean_stays(blank):
    obj = import_bvh("131_01.bvh")
    obj.pose.bones["LeftKnee"].constraints.new("LIMIT_ROTATION")
    assert whole_body(True) == {"FINISHED"}
    note = obj.mocap_clean.feet_note
    assert note.startswith("feet not locked") and "LeftKnee has constraints" in note
    assert not feet.contact_feet(compat.fcurve_container(obj))
    assert len(obj.mocap_clean.rotation_reports) > 20  # the bones are cleaned all the same


def test_revert_after_a_reclean_over_hand_edits_gives_back_the_contacts(blank):
    """Whole Body (keys the contact curves), a hand edit of a knee key, Whole Body again (it
    warns, Revert brings the edit back), Revert: the edit came back but the contact curves
    and properties that existed before the second clean were gone (torture 18, W11)."""
    obj = import_bvh("131_01.bvh")
    assert whole_body(True) == {"FINISHED"}
    cont = compat.fcurve_container(obj)
    knee = cont.fcurves.find('pose.bones["LeftKnee"].rotation_euler', index=0)
    k = knee.keyframe_points[60]
    k.co.y += 0.5
    k.handle_left.y += 0.5
    k.handle_right.y += 0.5
    knee.update()
    edited = all_snapshots(obj)
    props = {k: obj[k] for k in obj.keys() if k.startswith(feet.CONTACT_PREFIX)}
    assert sorted(props) == ["mocap_contact LeftAnkle", "mocap_contact RightAnkle"]
    written = obj.mocap_clean.contacts_written
    assert whole_body(True) == {"FINISHED"}
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    now = all_snapshots(obj)
    assert sorted(now) == sorted(edited)  # the contact curves too (they were gone)
    assert [key for key in edited if not same(edited[key], now[key])] == []
    assert {k: obj[k] for k in obj.keys() if k.startswith(feet.CONTACT_PREFIX)} == props
    # the contacts are the lock's own again: the next Whole Body detects them anew
    assert obj.mocap_clean.contacts_written == written
    assert whole_body(True) == {"FINISHED"}
    assert "as keyed" not in obj.mocap_clean.feet_note
    # and a Revert of that clean goes back to the same state, then to nothing to revert
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    again = all_snapshots(obj)
    assert sorted(again) == sorted(edited)
    assert [key for key in edited if not same(edited[key], again[key])] == []


def test_revert_says_what_it_restored_and_removed(blank):
    obj = import_bvh("131_01.bvh")
    raw = all_snapshots(obj)
    assert whole_body(True) == {"FINISHED"}
    message = cleaning_revert(obj)
    assert message.startswith("131_01: restored the rotation and location curves of Hips and ")
    assert message.endswith(
        "; removed the mocap_contact LeftAnkle and mocap_contact RightAnkle curves of the "
        "armature and the properties mocap_contact LeftAnkle, mocap_contact RightAnkle, which "
        "the cleans added"
    )
    assert sorted(all_snapshots(obj)) == sorted(raw)
    assert not [k for k in obj.keys() if k.startswith(feet.CONTACT_PREFIX)]


def cleaning_revert(obj) -> str:
    from mocap_clean.blender import cleaning

    return cleaning.revert(obj)
