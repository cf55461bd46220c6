"""What the animator sees after Clean: the hip curves shown, warnings in the report and the
status bar, ghosts that leave the raw copy exactly as it was."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_clean.blender import compat, panels, rig
from tests.blender.conftest import (
    SAMPLES,
    bpy,
    hip_curves,
    import_bvh,
    key_co,
    same_snapshots,
    set_keys,
    snapshots,
)


def graph_editor():
    win = bpy.context.window_manager.windows[0]
    area = max(win.screen.areas, key=lambda a: a.width * a.height)
    area.type = "GRAPH_EDITOR"
    region = next(r for r in area.regions if r.type == "WINDOW")
    return win, area, region


def bone_selected(obj, name: str) -> bool:
    if "select" in bpy.types.PoseBone.bl_rna.properties:
        return obj.pose.bones[name].select
    return obj.data.bones[name].select


def test_clean_shows_the_hip_curves(blank):
    obj = import_bvh()
    assert not bone_selected(obj, "Hips")
    win, area, region = graph_editor()
    with bpy.context.temp_override(window=win, screen=win.screen, area=area, region=region):
        assert len(bpy.context.visible_fcurves or []) == 0  # Only Show Selected, Object mode
        bpy.ops.mocap_clean.clean()
        visible = {(fc.data_path, fc.array_index) for fc in bpy.context.visible_fcurves}
        selected = {(fc.data_path, fc.array_index) for fc in bpy.context.selected_visible_fcurves}
    hips = {(rig.location_path("Hips"), i) for i in range(3)}
    assert bone_selected(obj, "Hips") and obj.data.bones.active.name == "Hips"
    assert visible == hips and selected == hips  # the hip's rotation curves hidden
    for fc in hip_curves(obj):
        sel = np.empty(len(fc.keyframe_points), bool)
        fc.keyframe_points.foreach_get("select_control_point", sel)
        assert not sel.any()  # each curve draws in its own colour


def _has_operator(mod: str, name: str) -> bool:
    try:
        getattr(getattr(bpy.ops, mod), name).get_rna_type()
    except (AttributeError, KeyError):
        return False
    return True


#: The Python importer, and the C++ one where it exists (4.5+; "Import FBX" in 5.0).
FBX_IMPORTERS = ["import_scene.fbx"] + (
    ["wm.fbx_import"] if _has_operator("wm", "fbx_import") else []
)


@pytest.mark.parametrize("importer", FBX_IMPORTERS)
def test_clean_hip_shows_only_the_hip_curves_of_an_fbx(blank, importer):
    # issue 17: after Clean Hip on an FBX every bone's curves stayed on screen (the Python
    # importer selects every bone; the C++ one keys the armature object's own transform)
    mod, op = importer.split(".")
    getattr(getattr(bpy.ops, mod), op)(filepath=str(SAMPLES / "07_01_cmu.fbx"))
    obj = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    win, area, region = graph_editor()
    with bpy.context.temp_override(window=win, screen=win.screen, area=area, region=region):
        assert bpy.ops.mocap_clean.clean() == {"FINISHED"}
        visible = {(fc.data_path, fc.array_index) for fc in bpy.context.visible_fcurves}
    assert visible == {(rig.location_path("Hips"), i) for i in range(3)}
    # the other bones' curves are back when their bones are selected (deselected, not hidden)
    compat.select_bone(obj, "LeftUpLeg", True)
    with bpy.context.temp_override(window=win, screen=win.screen, area=area, region=region):
        shown = {fc.data_path for fc in bpy.context.visible_fcurves}
    assert 'pose.bones["LeftUpLeg"].rotation_quaternion' in shown


def test_clean_hip_on_a_bvh_with_other_bones_selected_shows_only_the_hip(blank):
    obj = import_bvh()
    for name in ("LeftHip", "Chest"):
        compat.select_bone(obj, name, True)
    win, area, region = graph_editor()
    with bpy.context.temp_override(window=win, screen=win.screen, area=area, region=region):
        assert len(bpy.context.visible_fcurves) == 6  # the two bones' rotations
        bpy.ops.mocap_clean.clean()
        visible = {(fc.data_path, fc.array_index) for fc in bpy.context.visible_fcurves}
    assert visible == {(rig.location_path("Hips"), i) for i in range(3)}


def test_large_correction_is_reported_in_panel_and_status_bar(blank):
    obj = import_bvh()
    fc = hip_curves(obj)[1]
    co = key_co(fc)
    co[400, 1] += 3.0  # ~170 mm in CMU units: a pop the report must flag
    set_keys(fc, co)
    bpy.ops.mocap_clean.clean()
    item = obj.mocap_clean.reports[0]
    assert "largest correction" in item.warnings
    ctx = type("C", (), {})()
    ctx.preferences, ctx.region, ctx.scene = bpy.context.preferences, None, bpy.context.scene
    lines = panels.report_lines(ctx, obj)
    assert any(icon == "ERROR" and text.startswith("largest correction") for text, icon in lines)
    # the operator reports it as a warning too (its messages go to the status bar / log)
    from mocap_clean.blender.cleaning import clean_armature
    from mocap_clean.core import Params

    res = clean_armature(obj, bpy.context.scene, Params())
    assert any("largest correction" in w for w in res.warnings)


def test_ghost_leaves_the_raw_copy_as_it_was(blank):
    obj = import_bvh()
    bpy.ops.mocap_clean.clean()
    raw = obj.mocap_clean.raw_action
    before = snapshots(obj, action=raw)
    looks = [(fc.color_mode, tuple(fc.color)) for fc in compat.fcurve_container(obj, raw).fcurves]
    win, area, region = graph_editor()
    with bpy.context.temp_override(window=win, screen=win.screen, area=area, region=region):
        assert bpy.ops.mocap_clean.ghost_raw() == {"FINISHED"}
        assert bpy.context.space_data.has_ghost_curves
        assert bpy.ops.mocap_clean.ghost_raw(clear=True) == {"FINISHED"}
        assert not bpy.context.space_data.has_ghost_curves
    assert same_snapshots(snapshots(obj, action=raw), before)
    after = [(fc.color_mode, tuple(fc.color)) for fc in compat.fcurve_container(obj, raw).fcurves]
    assert after == looks
    assert compat.assigned_action(obj) == obj.mocap_clean.clean_action


def test_clean_bones_shows_the_worst_bone_and_ghosts_its_raw_rotation(blank):
    obj = import_bvh()
    win, area, region = graph_editor()
    with bpy.context.temp_override(window=win, screen=win.screen, area=area, region=region):
        assert bpy.ops.mocap_clean.clean_bones(scope="ALL") == {"FINISHED"}
        worst = obj.mocap_clean.rotation_reports[0].bone  # 131_01: a thumb's 179-degree flip
        path = f'pose.bones["{worst}"].rotation_euler'
        visible = {(f.data_path, f.array_index) for f in bpy.context.visible_fcurves}
        assert visible == {(path, i) for i in range(3)}  # Lock Feet's contacts hidden here
        assert bone_selected(obj, worst) and obj.data.bones.active.name == worst
        assert bpy.ops.mocap_clean.ghost_raw() == {"FINISHED"}
        assert bpy.context.space_data.has_ghost_curves
    raw = compat.fcurve_container(obj, obj.mocap_clean.raw_action)
    assert {f.data_path for f in raw.fcurves if f.select} == {path}


def test_bones_with_nothing_to_report_are_one_line(blank):
    # issue 17: on an FBX whose bones carry constant location keys, 31 blocks of "no
    # measurable noise" pushed the rotation lines out of sight; "jerk /15.7" meant nothing
    obj = import_bvh()
    names = ["Hips", "LHipJoint", "RHipJoint", "lowerback"]
    cont = compat.fcurve_container(obj)
    for b in names[1:]:  # constant location keys, as FBX imports carry
        for i in range(3):
            fc = cont.fcurves.find(rig.location_path(b), index=i) or compat.new_fcurve(
                cont, rig.location_path(b), i, b
            )
            set_keys(fc, np.stack([np.arange(1.0, 301.0), np.zeros(300)], 1))
    assert bpy.ops.mocap_clean.clean(bones=",".join(names)) == {"FINISHED"}
    ctx = type("C", (), {})()
    ctx.preferences, ctx.region, ctx.scene = bpy.context.preferences, None, bpy.context.scene
    texts = [t for t, _ in panels.report_lines(ctx, obj)]
    assert "3 bones: no measurable noise, kept as they are" in " ".join(texts)  # wrapped
    assert texts.count("Hips") == 1 and not any(t in names[1:] for t in texts)
    assert any("x lower" in t for t in texts) and not any("jerk /" in t for t in texts)
