"""Every bad input gets a clear error and changes nothing."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_clean.blender import compat, rig
from tests.blender.conftest import (
    bpy,
    hip_curves,
    import_bvh,
    key_co,
    same_snapshots,
    set_keys,
    snapshots,
)


def _unchanged(obj, before):
    assert obj.mocap_clean.raw_action is None
    assert same_snapshots(snapshots(obj), before)
    assert not [a for a in bpy.data.actions if a.name.endswith(".raw")]


def test_no_active_object(blank):
    with pytest.raises(RuntimeError, match="no active object"):
        bpy.ops.mocap_clean.clean()


def test_not_an_armature(blank):
    bpy.ops.mesh.primitive_cube_add()
    with pytest.raises(RuntimeError, match="not an armature"):
        bpy.ops.mocap_clean.clean()


def test_no_animation(blank):
    arm = bpy.data.armatures.new("Rig")
    obj = bpy.data.objects.new("Rig", arm)
    blank.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    with pytest.raises(RuntimeError, match="no animation"):
        bpy.ops.mocap_clean.clean()


def test_no_hip_location_curves(blank):
    obj = import_bvh()
    cont = compat.fcurve_container(obj)
    for fc in hip_curves(obj):
        cont.fcurves.remove(fc)
    before = snapshots(obj)
    with pytest.raises(RuntimeError, match="no hip bone with location F-curves"):
        bpy.ops.mocap_clean.clean()
    _unchanged(obj, before)


def test_too_few_frames(blank):
    obj = import_bvh()
    for fc in hip_curves(obj):
        set_keys(fc, key_co(fc)[:5])
    before = snapshots(obj)
    with pytest.raises(RuntimeError, match="5 frames; at least 16"):
        bpy.ops.mocap_clean.clean()
    _unchanged(obj, before)


def test_nan_keys(blank):
    obj = import_bvh()
    fc = hip_curves(obj)[1]
    co = key_co(fc)
    co[100, 1] = np.nan
    fc.keyframe_points.foreach_set("co", co.ravel())
    before = snapshots(obj)
    with pytest.raises(RuntimeError, match="NaN or infinite"):
        bpy.ops.mocap_clean.clean()
    assert obj.mocap_clean.raw_action is None
    after = snapshots(obj)
    for a, b in zip(before, after, strict=True):  # NaN != NaN: compare bit patterns
        assert a.arrays["co"].tobytes() == b.arrays["co"].tobytes()


def test_locked_curve_is_left_as_it_is_and_reported(blank):
    """A locked F-curve (the animator froze it) is left bit for bit as it is, like a locked
    axis, the other axes cleaned, and the report says so (torture run 19, W8: Clean Hip
    refused the whole clean while the README says locked curves are left alone)."""
    from mocap_clean.blender import cleaning
    from mocap_clean.core import Params

    obj = import_bvh()
    hip_curves(obj)[0].lock = True
    before = snapshots(obj)
    res = cleaning.clean_armature(obj, bpy.context.scene, Params())
    after = snapshots(obj)
    assert same_snapshots([after[0]], [before[0]])
    assert not same_snapshots(after[1:], before[1:])  # Y and Z were cleaned
    assert any("location X (locked curve) left as it was" in w for w in res.warnings)


def test_zero_scale(blank):
    obj = import_bvh()
    obj.scale = (0.0, 0.0, 0.0)
    bpy.context.view_layer.update()
    before = snapshots(obj)
    with pytest.raises(RuntimeError, match="zero scale"):
        bpy.ops.mocap_clean.clean()
    _unchanged(obj, before)


def test_linked_action(blank, tmp_path):
    obj = import_bvh()
    name = obj.animation_data.action.name
    lib = str(tmp_path / "lib.blend")
    bpy.data.libraries.write(lib, {obj.animation_data.action})
    bpy.ops.wm.read_factory_settings(use_empty=True)
    from tests.blender.conftest import ensure_registered

    ensure_registered()
    obj = import_bvh()
    with bpy.data.libraries.load(lib, link=True) as (src, dst):
        dst.actions = [name]
    linked = dst.actions[0]
    assert linked.library is not None
    compat.assign_action(obj, linked)
    with pytest.raises(RuntimeError, match="linked"):
        bpy.ops.mocap_clean.clean()
    assert obj.mocap_clean.raw_action is None


def test_revert_and_toggle_before_any_clean(blank):
    import_bvh()
    with pytest.raises(RuntimeError, match="nothing to revert"):
        bpy.ops.mocap_clean.revert()
    with pytest.raises(RuntimeError, match="no raw copy"):
        bpy.ops.mocap_clean.toggle_raw()
    with pytest.raises(RuntimeError, match="clean an armature first"):
        bpy.ops.mocap_clean.ghost_raw()


def test_bad_custom_parameter(blank):
    obj = import_bvh()
    before = snapshots(obj)
    with pytest.raises(RuntimeError, match="wavelet"):
        bpy.ops.mocap_clean.clean(preset="CUSTOM", method="wavelet_kalman", wavelet="nope")
    _unchanged(obj, before)


def test_unit_detection_notes(blank):
    obj = import_bvh("eyesjapan_sample.bvh")
    f, note = rig.metres_per_unit(obj, bpy.context.scene, "AUTO")
    assert f == pytest.approx(0.0254) and "inch" in note
    f, note = rig.metres_per_unit(obj, bpy.context.scene, "SCENE")
    assert f == 1.0
    bpy.ops.wm.read_factory_settings(use_empty=True)
    obj = import_bvh("scaled_131_01.bvh")
    f, note = rig.metres_per_unit(obj, bpy.context.scene, "AUTO")
    assert f == 1.0 and note.startswith("scene units")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    obj = import_bvh("131_01.bvh", global_scale=0.01)
    f, _ = rig.metres_per_unit(obj, bpy.context.scene, "AUTO")
    assert f == pytest.approx(0.0254 / 0.45 * 100)


def test_blender_s_reasons_read_without_class_or_number():
    # torture run of issue 18: an FBX output to a full disk said "OSError: [Errno 28] ..."
    from mocap_clean.blender.batch import _blender_reason

    exc = RuntimeError(
        'Error: Python: Traceback (most recent call last):\n  File "x.py", line 1\n'
        "OSError: [Errno 28] No space left on device: '/o/.take.partial12.fbx'"
    )
    assert _blender_reason(exc) == "No space left on device: '/o/take.fbx'"
