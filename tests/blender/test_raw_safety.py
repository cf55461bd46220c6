"""Nothing lost from the panel (issue 18): Revert restores what the cleans changed and no
more, the raw copy survives everything short of deleting it, shared actions, F-curve
modifiers, and no internal error reaches the user."""

from __future__ import annotations

import pytest

from mocap_clean.blender import compat
from tests.blender.conftest import bpy, import_bvh, key_co, same_snapshots, set_keys, snapshots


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


def test_show_raw_in_nla_tweak_mode_is_a_message(blank):
    obj = import_bvh()
    assert bpy.ops.mocap_clean.clean() == {"FINISHED"}
    adt = obj.animation_data
    adt.nla_tracks.new().strips.new("take", 1, adt.action)
    adt.use_tweak_mode = True
    with pytest.raises(RuntimeError, match="NLA tweak mode") as info:
        bpy.ops.mocap_clean.toggle_raw()
    assert "Traceback" not in str(info.value)
    assert not obj.mocap_clean.showing_raw
    adt.use_tweak_mode = False
    assert bpy.ops.mocap_clean.toggle_raw() == {"FINISHED"}
    assert obj.mocap_clean.showing_raw
