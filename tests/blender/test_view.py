"""What the animator sees after Clean: the hip curves shown, warnings in the report and the
status bar, ghosts that leave the raw copy exactly as it was."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_clean.blender import compat, panels, rig, view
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
        assert view._ghosts[bpy.context.space_data.as_pointer()]["curves"] == {
            (path, i) for i in range(3)
        }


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


ELBOW = "LeftElbow"
ELBOW_PATH = f'pose.bones["{ELBOW}"].rotation_euler'


def clean_elbow():
    """131_01 with only the left elbow cleaned (Clean bones: Selected), a Graph Editor, no
    smooth view (the view moves at once, as the tests read it)."""
    bpy.context.preferences.view.smooth_view = 0
    obj = import_bvh()
    compat.select_bone(obj, ELBOW, True)
    editor = graph_editor()
    with bpy.context.temp_override(**view._override(*editor)):
        assert bpy.ops.mocap_clean.clean_bones(scope="SELECTED", lock_feet=False) == {"FINISHED"}
    return obj, editor


def wind_raw(obj, turns: int, spike_deg: float = 0.0, frame: int = 400) -> np.ndarray:
    """The raw copy's elbow Euler curves set to the cleaned ones plus ``turns`` whole turns
    (and a spike of ``spike_deg`` on X at ``frame``); returns the cleaned (n, 3) values."""
    clean = compat.fcurve_container(obj)
    raw = compat.fcurve_container(obj, obj.mocap_clean.raw_action)
    values = []
    for i in range(3):
        co = key_co(clean.fcurves.find(ELBOW_PATH, index=i))
        values.append(co[:, 1].copy())
        co[:, 1] += 2 * np.pi * turns
        if i == 0 and spike_deg:
            co[np.searchsorted(co[:, 0], frame), 1] += np.radians(spike_deg)
        set_keys(raw.fcurves.find(ELBOW_PATH, index=i), co)
    return np.stack(values, 1)


def test_ghost_is_drawn_on_the_cleaned_curves_winding(blank):
    # issue 17: where the cleaned Euler curves are wound differently from the imported
    # ones, ghost and curve sat hundreds of degrees apart. Closed form: a raw curve wound
    # +720 degrees against the cleaned one gives a ghost on the cleaned curve
    obj, _ = clean_elbow()
    cleaned = wind_raw(obj, turns=2)
    n_actions = len(bpy.data.actions)
    temp = obj.mocap_clean.raw_action.copy()
    ghost = compat.fcurve_container(obj, temp)
    keys = {(ELBOW_PATH, i) for i in range(3)}
    assert view.wind_ghost_curves(ghost, compat.fcurve_container(obj), keys) == 3
    for i in range(3):
        co = key_co(ghost.fcurves.find(ELBOW_PATH, index=i))
        assert np.abs(co[:, 1] - cleaned[:, i]).max() < 1e-5  # float32 keys
        hl = np.empty(2 * len(co), np.float32)
        ghost.fcurves.find(ELBOW_PATH, index=i).keyframe_points.foreach_get("handle_left", hl)
        assert np.abs(hl[1::2] - co[:, 1]).max() < 0.5  # handles moved with their keys
    bpy.data.actions.remove(temp)
    # through the operator: the raw copy untouched, the temporary copy gone
    raw = compat.fcurve_container(obj, obj.mocap_clean.raw_action)
    before = [key_co(raw.fcurves.find(ELBOW_PATH, index=i)) for i in range(3)]
    with bpy.context.temp_override(**view._override(*graph_editor())):
        assert bpy.ops.mocap_clean.ghost_raw() == {"FINISHED"}
        assert bpy.context.space_data.has_ghost_curves
    after = [key_co(raw.fcurves.find(ELBOW_PATH, index=i)) for i in range(3)]
    assert all(np.array_equal(a, b) for a, b in zip(before, after, strict=True))
    assert len(bpy.data.actions) == n_actions
    assert compat.assigned_action(obj) == obj.mocap_clean.clean_action


def test_framing_fits_the_ghosts_spikes(blank):
    # issue 17: framing fitted the cleaned keys and cut the ghost's spikes off
    obj, editor = clean_elbow()
    cleaned = np.degrees(wind_raw(obj, turns=2, spike_deg=150.0))
    frames = key_co(compat.fcurve_container(obj).fcurves.find(ELBOW_PATH, index=0))[:, 0]
    peak = cleaned[np.searchsorted(frames, 400), 0] + 150.0  # the ghost's spike, degrees
    top = cleaned.max()
    assert peak > top + 40  # the spike is far above every cleaned curve
    with bpy.context.temp_override(**view._override(*editor)):
        bpy.ops.graph.view_all()  # Blender's own framing: the keys alone
        assert view.view_rect(editor[2])[3] < peak
        assert bpy.ops.mocap_clean.ghost_raw() == {"FINISHED"}
    x0, x1, y0, y1 = view.view_rect(editor[2])
    assert y1 > peak and y0 < cleaned.min()  # spike and curves in view
    assert y1 < peak + 0.5 * (peak - cleaned.min())  # and not far beyond (a margin)
    assert x0 <= frames[0] and x1 >= frames[-1]
    assert x1 - x0 < 1.2 * (frames[-1] - frames[0])
    # Home: Blender's View All cuts the spike off again, the add-on's (Home while ghosts
    # are on) fits it; without ghosts its poll is false (Home is Blender's own)
    with bpy.context.temp_override(**view._override(*editor)):
        bpy.ops.graph.view_all()
        assert view.view_rect(editor[2])[3] < peak
        assert bpy.ops.mocap_clean.view_all() == {"FINISHED"}
        assert view.view_rect(editor[2])[3] > peak
        # Frame Selected (numpad .): the keys of frames 380-420 and their ghosts there
        assert not bpy.ops.mocap_clean.view_selected.poll()  # no key selected
        fc = compat.fcurve_container(obj).fcurves.find(ELBOW_PATH, index=0)
        fc.keyframe_points.foreach_set("select_control_point", (frames >= 380) & (frames <= 420))
        bpy.ops.graph.view_selected()  # Blender's: the keys alone
        assert view.view_rect(editor[2])[3] < peak
        assert bpy.ops.mocap_clean.view_selected() == {"FINISHED"}
        x0, x1, y0, y1 = view.view_rect(editor[2])
        near = cleaned[(frames >= 380) & (frames <= 420), 0]
        assert y1 > peak and y0 < near.min() and y1 - y0 < 1.5 * (peak - near.min())
        assert 378 < x0 < 380 and 420 < x1 < 422  # 2% margins of 40 frames
        assert bpy.ops.mocap_clean.ghost_raw(clear=True) == {"FINISHED"}
        assert not bpy.ops.mocap_clean.view_all.poll()
        assert not bpy.ops.mocap_clean.view_selected.poll()
    km = bpy.context.window_manager.keyconfigs.addon.keymaps["Graph Editor"]
    assert any(k.idname == "mocap_clean.view_all" and k.type == "HOME" for k in km.keymap_items)
    assert any(
        k.idname == "mocap_clean.view_selected" and k.type == "NUMPAD_PERIOD"
        for k in km.keymap_items
    )


def test_ghosts_follow_the_curves_on_show(blank):
    # issue 17: ghosts of curves shown earlier stayed behind the next bone's curves
    obj, editor = clean_elbow()
    space = editor[1].spaces.active
    pointer = space.as_pointer()
    cont = compat.fcurve_container(obj)
    with bpy.context.temp_override(**view._override(*editor)):
        assert bpy.ops.mocap_clean.ghost_raw() == {"FINISHED"}
        elbow = {(ELBOW_PATH, i) for i in range(3)}
        assert view._ghosts[pointer]["curves"] == elbow
        assert not view.ghosts_outdated(bpy.context)
        # a curve hidden: the draw handler queues a refresh, the refresh ghosts the rest
        cont.fcurves.find(ELBOW_PATH, index=1).hide = True
        assert view.ghosts_outdated(bpy.context)
        view._on_draw()
        assert view._ghosts[pointer]["pending"]
        view._on_draw()  # one refresh queued, not one per redraw
        assert len(view._timers) == 1
        # the timer runs only in a window's event loop: run it here, then take it off (a
        # timer left queued hangs the bpy module 4.5 at exit)
        bpy.app.timers.unregister(view._timers.pop())
        view._refresh(pointer)
        assert view._ghosts[pointer]["curves"] == elbow - {(ELBOW_PATH, 1)}
        assert space.has_ghost_curves and not view.ghosts_outdated(bpy.context)
        # another bone selected (Only Show Selected): its curves ghosted, the elbow's gone
        compat.select_bone(obj, ELBOW, False)
        compat.select_bone(obj, "LeftWrist", True)
        shown = view.shown_curves(bpy.context, obj)
        assert shown and all("LeftWrist" in p for p, _ in shown)
        assert view.ghosts_outdated(bpy.context)
        view._refresh(pointer)
        assert view._ghosts[pointer]["curves"] == shown and space.has_ghost_curves
        # nothing on show: no ghost; shown again: ghosted again
        compat.select_bone(obj, "LeftWrist", False)
        assert view.shown_curves(bpy.context, obj) == set()
        view._refresh(pointer)
        assert not space.has_ghost_curves and pointer in view._ghosts
        assert not view.ghosts_outdated(bpy.context)  # ghosts off: not taken as cleared
        compat.select_bone(obj, ELBOW, True)
        assert view.ghosts_outdated(bpy.context)
        view._refresh(pointer)
        assert space.has_ghost_curves
        # cleared with the Graph Editor's own menu: forgotten, not made again
        bpy.ops.graph.ghost_curves_clear()
        assert not view.ghosts_outdated(bpy.context) and pointer not in view._ghosts
        # cleared with the add-on's button: the same
        assert bpy.ops.mocap_clean.ghost_raw() == {"FINISHED"}
        assert bpy.ops.mocap_clean.ghost_raw(clear=True) == {"FINISHED"}
        assert pointer not in view._ghosts and not space.has_ghost_curves


def test_curves_only_leaves_the_cleaned_curves_unselected_and_the_preference_as_it_was(blank):
    # with Blender's "Only Selected Curve Keyframes", unselected curves draw without their
    # per-frame keys; Curves Only turns it on and deselects the curves on show (the
    # real-window test measures the colours)
    import_bvh()
    edit = bpy.context.preferences.edit
    assert not edit.show_only_selected_curve_keyframes
    editor = graph_editor()
    with bpy.context.temp_override(**view._override(*editor)):
        assert bpy.ops.mocap_clean.clean() == {"FINISHED"}
        hips = {(rig.location_path("Hips"), i) for i in range(3)}
        assert {(f.data_path, f.array_index) for f in bpy.context.selected_visible_fcurves} == hips
        assert bpy.ops.mocap_clean.curves_only() == {"FINISHED"}
        assert edit.show_only_selected_curve_keyframes
        assert {(f.data_path, f.array_index) for f in bpy.context.visible_fcurves} == hips
        assert not bpy.context.selected_visible_fcurves
        # a clean while it is on keeps the cleaned curves unselected (in colour)
        assert bpy.ops.mocap_clean.clean() == {"FINISHED"}
        assert {(f.data_path, f.array_index) for f in bpy.context.visible_fcurves} == hips
        assert not bpy.context.selected_visible_fcurves
        assert bpy.ops.mocap_clean.curves_only() == {"FINISHED"}
        assert not edit.show_only_selected_curve_keyframes
        assert {(f.data_path, f.array_index) for f in bpy.context.selected_visible_fcurves} == hips
