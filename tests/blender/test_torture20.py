"""What the torture run 20 (the second rerun of issue 18) found in the panel."""

from __future__ import annotations

from mocap_clean.blender import compat, fcurve_io
from tests.blender.conftest import bpy, import_bvh, same_snapshots


def curves(obj) -> dict:
    cont = compat.fcurve_container(obj)
    return {(fc.data_path, fc.array_index): fcurve_io.snapshot(fc) for fc in cont.fcurves}


def same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(same_snapshots([a[k]], [b[k]]) for k in a)


def test_detect_contacts_between_the_cleans_leaves_revert_its_take(blank, capfd):
    # Whole Body, Detect Contacts, Reduce Keys, Revert: Revert said it restored the curves "as
    # they were before the cleans" and left the Whole Body's rotations (the contact curves
    # Detect Contacts rewrote counted as hand edits: Revert's copy became the cleaned take);
    # the next Clean Hip warned of hand edits nobody made
    obj = import_bvh()
    take = curves(obj)
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=True) == {"FINISHED"}
    assert bpy.ops.mocap_clean.detect_contacts() == {"FINISHED"}
    contacts = {k: v for k, v in curves(obj).items() if not k[0].startswith("pose.bones")}
    assert len(contacts) == 2
    assert bpy.ops.mocap_clean.reduce_keys() == {"FINISHED"}
    capfd.readouterr()
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    said = capfd.readouterr().out
    now = curves(obj)
    assert same({k: now[k] for k in take}, take)  # the take, bit for bit
    # Detect Contacts' keys, made after the clean, stay as they are (the animator's to keep)
    assert same({k: v for k, v in now.items() if k not in take}, contacts)
    assert "the contact keys edited since are kept" in said, said
    assert bpy.ops.mocap_clean.clean() == {"FINISHED"}
    assert "replaced hand edits" not in capfd.readouterr().out
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    now = curves(obj)
    assert same({k: now[k] for k in take}, take)


def test_reduce_keys_leaves_a_locked_or_muted_curve_as_it_is(blank, capfd):
    # Clean Hip leaves a locked hip axis alone (and says so); Reduce Keys then reduced it from
    # 994 keys to a few dozen: a locked curve changed
    obj = import_bvh()
    cont = compat.fcurve_container(obj)
    locked = cont.fcurves.find('pose.bones["Hips"].location', index=2)
    locked.lock = True
    muted = cont.fcurves.find('pose.bones["LeftKnee"].rotation_euler', index=0)
    take = curves(obj)
    assert bpy.ops.mocap_clean.clean() == {"FINISHED"}
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=False) == {"FINISHED"}
    muted.mute = True  # after the clean: its bone's rotation was cleaned
    capfd.readouterr()
    assert bpy.ops.mocap_clean.reduce_keys() == {"FINISHED"}
    said = capfd.readouterr().out
    now = curves(obj)
    key = ('pose.bones["Hips"].location', 2)
    assert same({key: now[key]}, {key: take[key]})  # as captured, bit for bit
    assert "Hips location Z: muted or locked: left as it was" in said, said
    assert "LeftKnee rotation: curves muted or locked: left as it was" in said, said
    for i in range(3):  # the knee's rotation as the clean left it: all 994 keys
        assert (
            len(cont.fcurves.find('pose.bones["LeftKnee"].rotation_euler', index=i).keyframe_points)
            == 994
        )
    for i in range(2):  # the free hip axes reduced
        assert len(cont.fcurves.find('pose.bones["Hips"].location', index=i).keyframe_points) < 200
    muted.mute = False
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    assert same(curves(obj), take)
