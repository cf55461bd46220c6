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

