"""Per-armature frame rate, locked axes and muted curves, and a new action after a clean."""

from __future__ import annotations

import pytest

from mocap_clean.blender import cleaning
from mocap_clean.core import Params
from tests.blender.conftest import bpy, hip_curves, import_bvh, same_snapshots, snapshots


def test_frame_rate_can_be_set_and_is_reported(blank):
    obj = import_bvh()  # the scene is at the take's 120 fps
    res = cleaning.clean_armature(obj, bpy.context.scene, Params(), fps=30.0)
    assert res.bones[0].report.fps == 30.0
    assert "cleaned at 30 fps (set for the clean)" in obj.mocap_clean.timing_note
    res = cleaning.clean_armature(obj, bpy.context.scene, Params())
    assert res.bones[0].report.fps == pytest.approx(120.0, rel=1e-5)
    assert "(the scene's)" in obj.mocap_clean.timing_note
    assert bpy.ops.mocap_clean.clean(fps=60.0) == {"FINISHED"}
    assert "cleaned at 60 fps" in obj.mocap_clean.timing_note


def test_locked_axes_and_muted_curves_are_left_as_they_are(blank):
    obj = import_bvh()
    before = snapshots(obj)
    obj.pose.bones["Hips"].lock_location[0] = True
    hip_curves(obj)[2].mute = True
    res = cleaning.clean_armature(obj, bpy.context.scene, Params())
    after = snapshots(obj)
    assert same_snapshots([after[0]], [before[0]]) and same_snapshots([after[2]], [before[2]])
    assert not same_snapshots([after[1]], [before[1]])  # Y was cleaned
    assert any("location X (locked), Z (muted curve) left as it was" in w for w in res.warnings)
    assert "left as it was" in obj.mocap_clean.reports[0].notes


def test_every_axis_locked_is_a_clear_refusal(blank):
    obj = import_bvh()
    before = snapshots(obj)
    obj.pose.bones["Hips"].lock_location = (True, True, True)
    with pytest.raises(cleaning.CleanError, match="every location axis of Hips is locked"):
        cleaning.clean_armature(obj, bpy.context.scene, Params())
    assert same_snapshots(snapshots(obj), before) and obj.mocap_clean.raw_action is None


def test_new_action_after_a_clean_gets_a_message_that_says_so(blank):
    obj = import_bvh()
    bpy.ops.mocap_clean.clean()
    obj.animation_data.action = obj.animation_data.action.copy()
    with pytest.raises(RuntimeError, match="was assigned after the last clean"):
        bpy.ops.mocap_clean.revert()
