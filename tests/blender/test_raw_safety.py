"""Nothing lost from the panel (issue 18): Revert restores what the cleans changed and no
more, the raw copy survives everything short of deleting it, shared actions, F-curve
modifiers, and no internal error reaches the user."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_clean.blender import bones, cleaning, compat, fcurve_io, panels, rig
from mocap_clean.core import Params
from tests.blender.conftest import (
    SAMPLES,
    bpy,
    ensure_registered,
    hip_curves,
    import_bvh,
    key_co,
    same_snapshots,
    set_keys,
    snapshots,
)


def test_whole_body_on_a_take_of_18_frames(blank):
    # was a traceback popup (a broadcast error in the rotation references)
    obj = import_bvh()
    for fc in compat.fcurve_container(obj).fcurves:
        set_keys(fc, key_co(fc)[:18])
    before = snapshots(obj)
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL") == {"FINISHED"}
    assert len(obj.mocap_clean.rotation_reports) > 10
    assert all(len(fc.keyframe_points) == 18 for fc in compat.fcurve_container(obj).fcurves
               if fc.data_path.startswith("pose.bones"))  # fmt: skip
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    assert same_snapshots(snapshots(obj), before)


@pytest.mark.parametrize("frames", [10, 15])
def test_whole_body_on_a_take_too_short_to_clean_changes_nothing_and_says_so(blank, frames):
    """Clean Hip refused a take of 10 or 15 frames; Whole Body said FINISHED, cleaned nothing
    without a word, then Lock Feet turned the legs and keyed contact curves Revert could not
    remove (torture run 18b, W4)."""
    obj = import_bvh()
    for fc in compat.fcurve_container(obj).fcurves:
        set_keys(fc, key_co(fc)[:frames])
    before = all_curves(obj)
    with pytest.raises(RuntimeError) as err:
        bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=True)
    message = str(err.value)
    assert f"{frames} frames; at least 16 needed" in message  # the hip's locations
    assert f"(31 bones: {frames} frames, at least 16 needed)" in message  # one clause
    assert message.rstrip().endswith("nothing was changed")
    assert same_curves(all_curves(obj), before)  # no contact curves, no leg turned
    assert obj.mocap_clean.raw_action is None


def test_show_raw_in_nla_tweak_mode_is_a_message(blank):
    obj = import_bvh()
    assert bpy.ops.mocap_clean.clean() == {"FINISHED"}
    adt = obj.animation_data
    adt.nla_tracks.new().strips.new("take", 1, adt.action)
    adt.use_tweak_mode = True
    for op in (bpy.ops.mocap_clean.toggle_raw, bpy.ops.mocap_clean.ghost_raw):
        with pytest.raises(RuntimeError, match="NLA tweak mode") as info:
            op()
        assert "Traceback" not in str(info.value)
    assert not obj.mocap_clean.showing_raw
    adt.use_tweak_mode = False
    assert bpy.ops.mocap_clean.toggle_raw() == {"FINISHED"}
    assert obj.mocap_clean.showing_raw


def rot_curves(obj, bone: str, action=None) -> list:
    path = rig.rotation_path(bone, obj.pose.bones[bone].rotation_mode)
    cont = compat.fcurve_container(obj, action)
    return [cont.fcurves.find(path, index=i) for i in range(3)]


def curve_snapshots(curves) -> list:
    return [fcurve_io.snapshot(fc) for fc in curves]


def hand_edit(fc, frame_index: int = 200, delta: float = 0.3) -> None:
    """Move one key, as dragging it in the Graph Editor would."""
    co = key_co(fc)
    co[frame_index, 1] += delta
    set_keys(fc, co)


def test_revert_leaves_a_hand_edit_on_a_bone_the_clean_never_touched(blank):
    obj = import_bvh()
    raw_hip = snapshots(obj)
    assert bpy.ops.mocap_clean.clean() == {"FINISHED"}  # Clean Hip: the hip's location only
    hand_edit(rot_curves(obj, "LeftKnee")[0])
    edited = curve_snapshots(rot_curves(obj, "LeftKnee"))
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    assert same_snapshots(curve_snapshots(rot_curves(obj, "LeftKnee")), edited)  # kept
    assert same_snapshots(snapshots(obj), raw_hip)
    # Clean bones on one bone: only that bone's rotation comes back
    for pb in obj.pose.bones:  # (Clean Hip selected the hip, to show its curves)
        compat.select_bone(obj, pb.name, pb.name == "LeftShoulder")
    assert bpy.ops.mocap_clean.clean_bones(scope="SELECTED") == {"FINISHED"}
    hand_edit(rot_curves(obj, "RightKnee")[1])
    right = curve_snapshots(rot_curves(obj, "RightKnee"))
    other = import_bvh("05_20-mb.bvh")  # selected too, never cleaned: left out, no error
    other_before = all_curves(other)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    assert same_curves(all_curves(other), other_before)
    assert same_snapshots(curve_snapshots(rot_curves(obj, "RightKnee")), right)
    assert same_snapshots(curve_snapshots(rot_curves(obj, "LeftKnee")), edited)


def test_a_second_revert_changes_nothing_and_says_so(blank):
    obj = import_bvh()
    assert bpy.ops.mocap_clean.clean() == {"FINISHED"}
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    hand_edit(hip_curves(obj)[1])
    edited = snapshots(obj)
    with pytest.raises(RuntimeError, match="nothing was cleaned since the last Revert"):
        bpy.ops.mocap_clean.revert()  # disabled, and its tooltip says why
    assert same_snapshots(snapshots(obj), edited)
    with pytest.raises(cleaning.NothingToRevert, match="nothing was cleaned since the last"):
        cleaning.revert(obj)
    assert same_snapshots(snapshots(obj), edited)


def test_a_reclean_over_hand_edits_warns_and_revert_brings_them_back(blank):
    obj = import_bvh()
    raw = snapshots(obj)
    first = cleaning.clean_armature(obj, bpy.context.scene, Params())
    assert not [w for w in first.warnings if "hand edits" in w]
    cleaned = snapshots(obj)
    hand_edit(hip_curves(obj)[2])
    edited = snapshots(obj)
    again = cleaning.clean_armature(obj, bpy.context.scene, Params())
    assert [w for w in again.warnings if "replaced hand edits" in w and "Hips location Z" in w]
    assert same_snapshots(snapshots(obj), cleaned)  # cleaned from the raw take again
    # a third clean over its own keys replaces nothing of the animator's
    third = cleaning.clean_armature(obj, bpy.context.scene, Params())
    assert not [w for w in third.warnings if "hand edits" in w]
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    assert same_snapshots(snapshots(obj), edited)  # the hand-edited version, bit for bit
    assert same_snapshots(snapshots(obj, action=obj.mocap_clean.raw_action), raw)
    # Whole Body over a hand-edited baked rotation key says so too
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=False) == {"FINISHED"}
    body = snapshots(obj)
    hand_edit(rot_curves(obj, "LeftKnee")[0])
    knee = curve_snapshots(rot_curves(obj, "LeftKnee"))
    res = bones.clean_bones(
        obj, bpy.context.scene, Params(), "AUTO", bones.bones_in_scope(obj, "ALL")
    )
    assert [w for w in res.rotations.warnings if "LeftKnee rotation" in w]
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    # the take as it was before that clean: the hand-edited knee on the cleaned body
    assert same_snapshots(curve_snapshots(rot_curves(obj, "LeftKnee")), knee)
    assert same_snapshots(snapshots(obj), body)


def test_a_clean_that_changes_nothing_leaves_revert_as_it_was(blank):
    """Clean Hip, Reduce Keys, a hand edit of a reduced key, Reduce Keys again (nothing to
    reduce: it writes nothing), Revert: the take as imported, bit for bit (torture run 19, D3:
    the refused Reduce Keys had made the hand edit Revert's target, and Revert said it
    restored the hip while it left the 17 reduced keys)."""
    obj = import_bvh()
    raw = snapshots(obj)
    assert bpy.ops.mocap_clean.clean() == {"FINISHED"}
    assert bpy.ops.mocap_clean.reduce_keys() == {"FINISHED"}
    fc = hip_curves(obj)[0]
    co = key_co(fc)
    co[len(co) // 2, 1] += 0.3  # one reduced key dragged
    fc.keyframe_points.foreach_set("co", co.ravel())
    fc.update()
    edited = snapshots(obj)
    bpy.ops.mocap_clean.reduce_keys()  # a reduced curve is not a bake: left as it was
    assert same_snapshots(snapshots(obj), edited)
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    assert same_snapshots(snapshots(obj), raw)


def test_revert_after_whole_body_with_lock_feet_says_what_it_restored(blank):
    obj = import_bvh()
    cont = compat.fcurve_container(obj)
    raw = {(fc.data_path, fc.array_index): fcurve_io.snapshot(fc) for fc in cont.fcurves}
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=True) == {"FINISHED"}
    rotated = len(obj.mocap_clean.rotation_reports)
    assert rotated > 20
    message = cleaning.revert(obj)
    assert message == (
        f"131_01: restored the rotation and location curves of Hips and the rotation curves "
        f"of {rotated - 1} bones as they were before the cleans; removed the mocap_contact "
        "LeftAnkle and mocap_contact RightAnkle curves of the armature and the properties "
        "mocap_contact LeftAnkle, mocap_contact RightAnkle, which the cleans added"
    )
    assert sorted((fc.data_path, fc.array_index) for fc in cont.fcurves) == sorted(raw)
    for key, snap in raw.items():  # every curve the clean and the lock changed, bit for bit
        fc = cont.fcurves.find(key[0], index=key[1])
        assert same_snapshots([fcurve_io.snapshot(fc)], [snap]), key
    assert obj.mocap_clean.before_action is None


def all_curves(obj, action=None) -> dict:
    cont = compat.fcurve_container(obj, action)
    return {(fc.data_path, fc.array_index): fcurve_io.snapshot(fc) for fc in cont.fcurves}


def same_curves(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(same_snapshots([a[k]], [b[k]]) for k in a)


def test_the_raw_copy_picked_in_the_action_editor_is_never_written(blank):
    obj = import_bvh()
    raw = all_curves(obj)
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL") == {"FINISHED"}
    st = obj.mocap_clean
    raw_action = st.raw_action
    compat.assign_action(obj, raw_action)  # picked in the Action Editor
    for op, kw in (
        (bpy.ops.mocap_clean.clean, {}),
        (bpy.ops.mocap_clean.clean_bones, {"scope": "ALL"}),
        (bpy.ops.mocap_clean.reduce_keys, {}),
        (bpy.ops.mocap_clean.detect_contacts, {}),
        (bpy.ops.mocap_clean.revert, {}),
    ):
        with pytest.raises(RuntimeError, match=r"131_01\.raw is the raw take of 131_01"):
            op(**kw)
    assert st.raw_action == raw_action and compat.assigned_action(obj) == raw_action
    assert same_curves(all_curves(obj, raw_action), raw)  # bit for bit
    compat.assign_action(obj, st.clean_action)
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    now = all_curves(obj)  # (the contact curves Lock Feet keyed stay)
    assert same_curves({k: now[k] for k in raw}, raw)
    # a copy the animator makes of it to work on is cleaned once unmarked
    mine = raw_action.copy()
    compat.assign_action(obj, mine)
    with pytest.raises(RuntimeError, match=f"delete its custom property {cleaning.KEPT_MARK}"):
        bpy.ops.mocap_clean.clean()
    del mine[cleaning.KEPT_MARK]
    assert bpy.ops.mocap_clean.clean() == {"FINISHED"}  # a new take, with its own raw copy
    assert st.raw_action not in (None, raw_action)
    assert same_curves(all_curves(obj, st.raw_action), raw)
    assert same_curves(all_curves(obj, raw_action), raw)


def test_edits_while_the_raw_take_is_shown_never_reach_the_raw_copy(blank):
    obj = import_bvh()
    raw = all_curves(obj)
    assert bpy.ops.mocap_clean.clean() == {"FINISHED"}
    st = obj.mocap_clean
    cleaned = snapshots(obj)
    actions = set(bpy.data.actions)
    assert bpy.ops.mocap_clean.toggle_raw() == {"FINISHED"}
    shown = compat.assigned_action(obj)
    assert shown != st.raw_action and same_curves(all_curves(obj), raw)
    assert bpy.ops.mocap_clean.toggle_raw() == {"FINISHED"}  # nothing edited: nothing left
    assert set(bpy.data.actions) == actions
    assert bpy.ops.mocap_clean.toggle_raw() == {"FINISHED"}
    hand_edit(hip_curves(obj)[1])  # an edit while looking at the raw take
    edited = snapshots(obj)
    assert same_curves(all_curves(obj, st.raw_action), raw)
    message = cleaning.show_raw(obj, False)
    assert "131_01.raw edited" in message
    assert same_snapshots(snapshots(obj, action=bpy.data.actions["131_01.raw edited"]), edited)
    assert same_snapshots(snapshots(obj), cleaned)
    assert bpy.ops.mocap_clean.clean() == {"FINISHED"}  # from the raw take as captured
    assert same_snapshots(snapshots(obj), cleaned)
    assert same_curves(all_curves(obj, st.raw_action), raw)
    # an edit of the raw copy itself (there is no stopping a script) is told at the next clean
    hand_edit(hip_curves(obj, action=st.raw_action)[0])
    res = bones.clean_bones(obj, bpy.context.scene, Params(), "AUTO", ["Hips", "LeftKnee"])
    told = res.rotations.warnings + res.locations.warnings
    assert len([w for w in told if "131_01.raw was edited since" in w]) == 1  # once


def test_two_armatures_sharing_one_action(blank):
    a = import_bvh()
    b = a.copy()  # a linked duplicate: the same action (and slot)
    bpy.context.scene.collection.objects.link(b)
    assert b.animation_data.action == a.animation_data.action
    raw = all_curves(a)
    b.select_set(False)
    adt = a.animation_data
    track = adt.nla_tracks.new()
    track.strips.new("take", 1, adt.action)
    adt.use_tweak_mode = True  # the action cannot be swapped for a copy: refused, untouched
    with pytest.raises(cleaning.CleanError, match="NLA tweak mode"):
        cleaning.clean_armature(a, bpy.context.scene, Params())
    assert a.mocap_clean.raw_action is None and same_curves(all_curves(b), raw)
    adt.use_tweak_mode = False
    adt.nla_tracks.remove(track)
    res = cleaning.clean_armature(a, bpy.context.scene, Params())
    assert [w for w in res.warnings if "shared with" in w and b.name in w]
    assert compat.assigned_action(a) != compat.assigned_action(b)
    assert same_curves(all_curves(b), raw)  # the other armature's take is left as it was
    assert not same_snapshots(snapshots(a), [raw[rig.location_path("Hips"), i] for i in range(3)])
    cleaning.clean_armature(b, bpy.context.scene, Params())
    assert same_curves(all_curves(b, b.mocap_clean.raw_action), raw)
    assert same_curves(all_curves(a, a.mocap_clean.raw_action), raw)
    assert same_snapshots(snapshots(a), snapshots(b))  # the same take, cleaned alike
    cleaning.revert(b)
    assert same_curves(all_curves(b), raw)
    cleaning.revert(a)
    assert same_curves(all_curves(a), raw)


def test_a_duplicate_made_after_a_clean_has_a_history_of_its_own(blank):
    # a probe after torture run 20: Clean + Revert, then a linked duplicate (the object's
    # state copied with it: the same raw copy and Revert's copy), both cleaned, both
    # reverted: Revert said "restored" and left the take cleaned (1.45 mm off), with a
    # warning of hand edits nobody made
    a = import_bvh()
    raw = all_curves(a)
    cleaning.clean_armature(a, bpy.context.scene, Params())
    cleaning.revert(a)
    assert same_curves(all_curves(a), raw)
    b = a.copy()  # Alt+D: the same action, and a copy of a's state
    bpy.context.scene.collection.objects.link(b)
    assert b.mocap_clean.raw_action == a.mocap_clean.raw_action
    assert cleaning.copied_from(b) == a.name and cleaning.copied_from(a) is None
    with pytest.raises(cleaning.CleanError, match=f"a copy of {a.name}"):
        cleaning.revert(b)  # nothing of b's to revert; a's history untouched
    assert a.mocap_clean.raw_action is not None and b.mocap_clean.raw_action is None
    res_a = cleaning.clean_armature(a, bpy.context.scene, Params())
    assert [w for w in res_a.warnings if "shared with" in w and b.name in w]
    assert same_curves(all_curves(b), raw)  # the duplicate's take is left as it was
    res_b = cleaning.clean_armature(b, bpy.context.scene, Params())
    assert not [w for w in res_b.warnings if "hand edits" in w]
    assert b.mocap_clean.raw_action != a.mocap_clean.raw_action
    assert b.mocap_clean.before_action != a.mocap_clean.before_action
    assert same_curves(all_curves(b, b.mocap_clean.raw_action), raw)
    cleaning.revert(a)
    assert same_curves(all_curves(a), raw)
    cleaning.revert(b)
    assert same_curves(all_curves(b), raw)


def test_a_duplicate_of_a_cleaned_take_keeps_the_original_s_revert(blank):
    a = import_bvh()
    raw = all_curves(a)
    cleaning.clean_armature(a, bpy.context.scene, Params())
    cleaned = all_curves(a)
    b = a.copy()  # the cleaned take shared, a's state copied
    bpy.context.scene.collection.objects.link(b)
    res = cleaning.clean_armature(b, bpy.context.scene, Params())
    assert [w for w in res.warnings if "shared with" in w and a.name in w]
    assert same_curves(all_curves(a), cleaned)  # a's take as it was
    assert same_curves(all_curves(b, b.mocap_clean.raw_action), cleaned)  # b's take: its own
    cleaning.revert(b)
    assert same_curves(all_curves(b), cleaned)
    cleaning.revert(a)
    assert same_curves(all_curves(a), raw)  # a's Revert still reaches the capture


def test_a_noise_modifier_is_neither_baked_nor_applied_twice(blank):
    obj = import_bvh()
    frames = key_co(hip_curves(obj)[0])[:, 0].astype(float)
    assert bpy.ops.mocap_clean.clean() == {"FINISHED"}
    reference = snapshots(obj)  # the clean of the keys alone
    bpy.ops.wm.read_factory_settings(use_empty=True)
    ensure_registered()
    obj = import_bvh()  # the same take, with a Noise modifier on the hip before any clean
    fc = hip_curves(obj)[0]
    noise = fc.modifiers.new("NOISE")
    noise.strength, noise.scale = 4.0, 3.0  # CMU units: 23 cm of noise
    with_noise = np.array([fc.evaluate(f) for f in frames])
    keys_only = key_co(fc)[:, 1].astype(float)
    assert np.abs(with_noise - keys_only).max() > 0.5
    res = cleaning.clean_armature(obj, bpy.context.scene, Params())
    assert same_snapshots(snapshots(obj), reference)  # baked without the modifier
    fc = hip_curves(obj)[0]
    assert [m.type for m in fc.modifiers] == ["NOISE"] and not fc.modifiers[0].mute
    cleaned = key_co(fc)[:, 1].astype(float)
    got = np.array([fc.evaluate(f) for f in frames])  # the noise once, on the cleaned keys
    assert np.abs(got - (cleaned + (with_noise - keys_only))).max() < 1e-4
    assert [w for w in res.warnings if "Hips location X" in w and "Noise" in w and "left on" in w]
    raw_fc = hip_curves(obj, action=obj.mocap_clean.raw_action)[0]
    assert [m.mute for m in raw_fc.modifiers] == [False]  # muted only while it was read
    # Whole Body says it for a rotation curve
    rot_curves(obj, "LeftKnee")[0].modifiers.new("NOISE").strength = 0.5
    res = bones.clean_bones(
        obj, bpy.context.scene, Params(), "AUTO", bones.bones_in_scope(obj, "ALL")
    )
    assert [w for w in res.rotations.warnings if "LeftKnee rotation[0]" in w and "Noise" in w]
    # and Reduce Keys reduces the keys of a bake with a modifier (it was "not a bake")
    dense = len(rot_curves(obj, "LeftKnee")[0].keyframe_points)
    assert bpy.ops.mocap_clean.reduce_keys() == {"FINISHED"}
    assert len(rot_curves(obj, "LeftKnee")[0].keyframe_points) < dense / 3
    assert len(hip_curves(obj)[0].keyframe_points) < dense / 3


def test_a_bezier_curve_is_sampled_without_its_modifiers(blank):
    obj = import_bvh()
    fc = rot_curves(obj, "LeftKnee")[0]
    kp = fc.keyframe_points
    kp.foreach_set("interpolation", np.full(len(kp), compat.BEZIER, np.int32))
    fc.update()
    frames = np.arange(1.0, 200.0, 0.5)
    plain = np.array([fc.evaluate(f) for f in frames])
    fc.modifiers.new("NOISE").strength = 2.0
    assert np.abs(np.array([fc.evaluate(f) for f in frames]) - plain).max() > 0.1
    assert np.array_equal(fcurve_io.sample(fc, frames), plain)
    assert not fc.modifiers[0].mute


def test_revert_show_raw_and_ghost_are_off_until_a_clean_and_revert_clears_its_notes(blank):
    obj = import_bvh()
    for op in ("revert", "toggle_raw", "ghost_raw"):
        assert not getattr(bpy.ops.mocap_clean, op).poll()
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL") == {"FINISHED"}
    assert all(getattr(bpy.ops.mocap_clean, op).poll() for op in ("revert", "toggle_raw"))
    assert bpy.ops.mocap_clean.reduce_keys() == {"FINISHED"}
    st = obj.mocap_clean
    assert st.keys_note and st.feet_note and st.rotation_note
    assert panels._keys_lines(obj)
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    assert not (st.keys_note or st.feet_note or st.rotation_note or st.summary)
    assert not panels._keys_lines(obj) and not panels.report_lines(bpy.context, obj)
    assert not bpy.ops.mocap_clean.revert.poll()  # nothing left to revert
    assert bpy.ops.mocap_clean.toggle_raw.poll()  # the raw copy is still there to look at


def test_revert_after_the_raw_copy_was_deleted(blank):
    obj = import_bvh()
    raw = all_curves(obj)
    assert bpy.ops.mocap_clean.clean() == {"FINISHED"}
    bpy.data.actions.remove(obj.mocap_clean.raw_action)  # the user deletes it
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}  # what Revert needs is kept apart
    assert same_curves(all_curves(obj), raw)


def test_a_clean_after_the_raw_copy_was_deleted_says_it_starts_from_the_cleaned_take(blank):
    """Clean, delete <take>.raw, clean again: a new raw copy was made from the cleaned keys
    without a word, and Show Raw showed cleaned data as the capture (torture run 18b, W5)."""
    obj = import_bvh()
    raw = all_curves(obj)
    first = cleaning.clean_armature(obj, bpy.context.scene, Params())
    assert not [w for w in first.warnings if "raw copy was deleted" in w]
    bpy.data.actions.remove(obj.mocap_clean.raw_action)
    again = cleaning.clean_armature(obj, bpy.context.scene, Params())
    (note,) = [w for w in again.warnings if "raw copy was deleted" in w]
    assert "started from the take as it is now (already cleaned)" in note
    assert obj.mocap_clean.raw_action is not None
    third = cleaning.clean_armature(obj, bpy.context.scene, Params())  # told once
    assert not [w for w in third.warnings if "raw copy was deleted" in w]
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    assert same_curves(all_curves(obj), raw)  # Revert: the take before the cleans


def test_curves_without_keys_and_an_unassigned_action_are_no_tracebacks(blank):
    obj = import_bvh()
    hip_curves(obj)[0].keyframe_points.clear()  # every key of the hip's X deleted
    rot_curves(obj, "LeftKnee")[0].keyframe_points.clear()
    assert bpy.ops.mocap_clean.clean() == {"FINISHED"}  # X keeps the pose value, as a missing axis
    assert len(hip_curves(obj)[0].keyframe_points) == len(hip_curves(obj)[1].keyframe_points)
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL") == {"FINISHED"}
    assert "LeftKnee" not in [r.bone for r in obj.mocap_clean.rotation_reports]
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    assert len(hip_curves(obj)[0].keyframe_points) == 0  # as it was
    assert bpy.ops.mocap_clean.clean() == {"FINISHED"}
    obj.animation_data.action = None
    with pytest.raises(RuntimeError, match="has no action assigned: assign 131_01") as info:
        bpy.ops.mocap_clean.revert()
    assert "Traceback" not in str(info.value)


def test_an_fbx_output_of_the_batch_carries_the_cleaned_take_alone(blank, tmp_path):
    from mocap_clean.blender import batch

    out = str(tmp_path / "take.fbx")
    batch.clean_file(str(SAMPLES / "131_01.bvh"), out, "fbx", Params(), "AUTO", [])
    cleaned = snapshots(bpy.data.objects["131_01"])
    bpy.ops.wm.read_factory_settings(use_empty=True)
    ensure_registered()
    bpy.ops.import_scene.fbx(filepath=out)
    assert len(bpy.data.actions) == 1  # neither the raw copy nor what Revert keeps
    arm = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    got = hip_curves(arm)[0]
    assert got is not None and len(got.keyframe_points) == cleaned[0].count


def test_a_blend_saved_showing_the_raw_take_is_written_as_the_clean_take(blank, tmp_path):
    """The batch exported the assigned action: a .blend saved while Show Raw was on gave the
    raw take as its 'cleaned' output, ok, exit 0 (torture run 18b, W1)."""
    from mocap_clean.blender import batch

    obj = import_bvh()
    assert bpy.ops.mocap_clean.clean() == {"FINISHED"}
    assert bpy.ops.mocap_clean.toggle_raw() == {"FINISHED"}
    assert obj.mocap_clean.showing_raw
    src = str(tmp_path / "shown.blend")
    bpy.ops.wm.save_as_mainfile(filepath=src)
    out = str(tmp_path / "out.blend")
    ((name, hip, *_),) = batch.clean_file(src, out, "blend", Params(), "AUTO", [])
    assert hip.warnings[0].startswith("the file showed the raw take: cleaned and written")
    bpy.ops.wm.open_mainfile(filepath=out)
    arm = bpy.data.objects[name]
    st = arm.mocap_clean
    assert not st.showing_raw and compat.assigned_action(arm) == st.clean_action
    raw = snapshots(arm, action=st.raw_action)
    written = snapshots(arm)
    assert not same_snapshots(written, raw)  # the cleaned keys, not the capture
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    assert same_snapshots(snapshots(arm), raw)


def test_whole_body_reads_each_curve_about_once_and_still_sees_hand_edits(blank, monkeypatch):
    """One operator call keeps the digests it read or wrote (cleaning.one_clean): a Whole
    Body with Lock Feet read every curve's keys 8 times (4-6 s on a 4,500-frame take);
    between two calls nothing is assumed, so an edit is still seen and kept for Revert."""
    obj = import_bvh()
    curves = len(compat.fcurve_container(obj).fcurves)
    reads = []
    real = fcurve_io.snapshot
    monkeypatch.setattr(fcurve_io, "snapshot", lambda fc: reads.append(1) or real(fc))
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=True) == {"FINISHED"}
    # the raw copy's digest, the curve as it was (for Revert and the raw comparison) and
    # each write's digest (the lock rewrites the legs): about 3 reads per curve
    assert len(reads) <= 3.5 * curves, (len(reads), curves)
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=False) == {"FINISHED"}
    body = all_curves(obj)
    hand_edit(rot_curves(obj, "LeftKnee")[0])
    edited = all_curves(obj)
    with cleaning.one_clean():  # as an operator call runs it
        res = bones.clean_bones(
            obj, bpy.context.scene, Params(), "AUTO", bones.bones_in_scope(obj, "ALL")
        )
    assert [w for w in res.rotations.warnings if "LeftKnee rotation" in w]  # the edit seen
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    assert same_curves(all_curves(obj), edited)  # given back, bit for bit
    assert not same_curves(edited, body)


def test_a_bone_whose_curves_are_not_of_its_rotation_mode_is_named(blank):
    """LeftKnee set to Quaternion with its Euler curves: "30 bones' rotations cleaned" and
    nothing named it (torture run 18b, W7)."""
    obj = import_bvh()
    obj.pose.bones["LeftKnee"].rotation_mode = "QUATERNION"
    res = bones.clean_bones(
        obj, bpy.context.scene, Params(), "AUTO", bones.bones_in_scope(obj, "ALL")
    )
    assert res.rotations.skipped == [
        "LeftKnee: its rotation mode is Quaternion (WXYZ) but its curves are rotation_euler "
        "(Blender plays the mode's own property: set the bone's rotation mode to match its "
        "curves)"
    ]
    assert "LeftKnee" not in [b for b, _, _ in res.rotations.bones]


@pytest.mark.parametrize("fps", [0.001, 0.05])
def test_a_frame_rate_the_batch_refuses_is_refused_by_the_panel_too(blank, fps):
    """0.001 fps was cleaned ("contacts 5000 s") and 2000 silently clamped to 1000, where the
    batch takes 0.1-10000 fps (torture run 18b, W6): one range, take.frames.FPS_MIN/MAX."""
    from mocap_clean.take.frames import FPS_MAX, FPS_MIN

    obj = import_bvh()
    before = all_curves(obj)
    for call in (
        lambda: bpy.ops.mocap_clean.clean(fps=fps),
        lambda: bpy.ops.mocap_clean.clean_bones(scope="ALL", fps=fps),
    ):
        with pytest.raises(
            RuntimeError, match=rf"a frame rate of {fps:g} fps is outside 0.1-10000"
        ):
            call()
    assert same_curves(all_curves(obj), before)
    assert (FPS_MIN, FPS_MAX) == (0.1, 10000.0)
    rna = bpy.ops.mocap_clean.clean_bones.get_rna_type().properties["fps"]
    assert rna.hard_max == FPS_MAX  # a script's 2000 is not clamped to 1000
    assert bpy.context.scene.mocap_clean.bl_rna.properties["fps"].hard_max == FPS_MAX
