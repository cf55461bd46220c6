"""The extension in headless Blender: registration, cleaning real takes, invariances, raw copy,
idempotence, revert, undo, A/B, ghosts, and the panel's presets."""

from __future__ import annotations

import math

import numpy as np
import pytest

import mocap_clean  # noqa: E402  (after bpy)
from mocap_clean.blender import compat, fcurve_io, rig  # noqa: E402
from mocap_clean.core import Params, clean_positions
from mocap_clean.take.naming import is_hip_name
from tests.blender.conftest import (
    CMU,
    SAMPLES,
    bpy,
    ensure_registered,
    hip_curves,
    import_bvh,
    key_co,
    key_frames,
    same_snapshots,
    set_keys,
    snapshots,
    world_track,
)


def test_register_unregister_twice(blank):
    for _ in range(2):
        mocap_clean.unregister()
        assert not hasattr(bpy.types.Scene, "mocap_clean")
        mocap_clean.register()
    for op in ("clean", "revert", "toggle_raw", "ghost_raw"):
        assert getattr(bpy.ops.mocap_clean, op).get_rna_type() is not None
    assert bpy.types.MOCAP_CLEAN_PT_graph.bl_space_type == "GRAPH_EDITOR"
    assert bpy.types.MOCAP_CLEAN_PT_view3d.bl_category == "Mocap Clean"


def test_clean_equals_core_on_world_positions(blank):
    obj = import_bvh("131_01.bvh")
    fps = blank.render.fps / blank.render.fps_base
    frames = key_frames(hip_curves(obj)[0])
    raw_world = world_track(obj, "Hips", frames) * CMU
    expected = clean_positions(raw_world, fps).position
    assert bpy.ops.mocap_clean.clean() == {"FINISHED"}
    got = world_track(obj, "Hips", frames) * CMU
    assert np.abs(got - expected).max() < 1e-5
    assert obj.mocap_clean.unit_note.startswith("auto: CMU")
    rep = obj.mocap_clean.reports[0]
    assert rep.bone == "Hips" and rep.frames == len(frames)


def _cleaned_world(obj, bone="Hips") -> np.ndarray:
    frames = key_frames(hip_curves(obj, bone)[0])
    bpy.ops.mocap_clean.clean()
    return world_track(obj, bone, frames)


def test_import_scale_and_axes_do_not_matter(blank):
    ref = _cleaned_world(import_bvh("131_01.bvh")) * CMU
    for kw in (
        {"global_scale": 0.01},
        {"axis_forward": "Y", "axis_up": "Z"},
        {"axis_forward": "X", "axis_up": "Y", "global_scale": 0.01},
    ):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        ensure_registered()
        obj = import_bvh("131_01.bvh", **kw)
        got = _cleaned_world(obj)
        scale = kw.get("global_scale", 1.0)
        # the world frame differs by the import's axis conversion: compare after aligning
        got_m = got * CMU / scale
        r, *_ = np.linalg.lstsq(got_m - got_m.mean(0), ref - ref.mean(0), rcond=None)
        aligned = (got_m - got_m.mean(0)) @ r + ref.mean(0)
        assert np.allclose(r @ r.T, np.eye(3), atol=1e-6)
        assert np.abs(aligned - ref).max() < 1e-5, kw


def test_object_scale_and_rotated_parent(blank):
    ref = _cleaned_world(import_bvh("131_01.bvh")) * CMU
    bpy.ops.wm.read_factory_settings(use_empty=True)
    ensure_registered()
    obj = import_bvh("131_01.bvh")
    parent = bpy.data.objects.new("Root", None)
    bpy.context.scene.collection.objects.link(parent)
    parent.rotation_euler = (-math.pi / 2, 0, 0)
    parent.scale = (100, 100, 100)
    parent.location = (1.0, 2.0, 3.0)
    obj.parent = parent
    obj.scale = (0.01, 0.01, 0.01)
    bpy.context.view_layer.update()
    got = _cleaned_world(obj) * CMU
    rot = np.array(parent.matrix_world.to_3x3().normalized())
    back = (got - np.array(parent.location) * CMU) @ rot  # undo the parent's rotation
    assert np.abs((back - back.mean(0)) - (ref - ref.mean(0))).max() < 1e-5


def test_fractional_frames_match_whole_frames(blank):
    ref = _cleaned_world(import_bvh("131_01.bvh")) * CMU
    bpy.ops.wm.read_factory_settings(use_empty=True)
    ensure_registered()
    blank = bpy.context.scene
    blank.render.fps = 24
    obj = import_bvh("131_01.bvh", update_scene_fps=False, use_fps_scale=True)
    fc = hip_curves(obj)[0]
    frames = key_frames(fc)
    assert np.allclose(np.diff(frames), 0.2, atol=1e-4)
    got = world_track(obj, "Hips", frames)
    bpy.ops.mocap_clean.clean()
    got = world_track(obj, "Hips", key_frames(hip_curves(obj)[0])) * CMU
    assert "every 0.2 frames" in obj.mocap_clean.timing_note
    assert np.abs(got - ref).max() < 1e-5


def test_key_reduced_bezier_and_missing_axis(blank):
    obj = import_bvh("131_01.bvh")
    fx, fy, fz = hip_curves(obj)
    # thin x to every third key, make y Bezier, drop z entirely
    set_keys(fx, key_co(fx)[::3])
    bez = bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items["BEZIER"].value
    fy.keyframe_points.foreach_set("interpolation", np.full(len(fy.keyframe_points), bez, np.int32))
    fy.update()
    z_value = fz.keyframe_points[0].co[1]
    compat.fcurve_container(obj).fcurves.remove(fz)
    obj.pose.bones["Hips"].location[2] = z_value
    first, last = key_frames(fy)[0], key_frames(fy)[-1]
    frames = np.arange(math.ceil(first), math.floor(last) + 1, dtype=float)
    raw_world = world_track(obj, "Hips", frames) * CMU
    expected = clean_positions(raw_world, 120.0).position
    bpy.ops.mocap_clean.clean()
    assert "resampled at every frame" in obj.mocap_clean.timing_note
    new = hip_curves(obj)
    assert all(fc is not None and len(fc.keyframe_points) == len(frames) for fc in new)
    got = world_track(obj, "Hips", frames) * CMU
    assert np.abs(got - expected).max() < 1e-5
    bpy.ops.mocap_clean.revert()
    assert hip_curves(obj)[2] is None  # the axis Clean created is gone again


def test_raw_copy_idempotence_revert_and_untouched_curves(blank):
    obj = import_bvh("05_20-mb.bvh")
    before = snapshots(obj)
    cont = compat.fcurve_container(obj)
    other = cont.fcurves.find('pose.bones["LeftUpLeg"].rotation_euler', index=0)
    other_before = fcurve_io.snapshot(other)
    bpy.ops.mocap_clean.clean()
    st = obj.mocap_clean
    assert st.raw_action.use_fake_user
    assert same_snapshots(snapshots(obj, action=st.raw_action), before)
    first = snapshots(obj)
    assert not same_snapshots(first, before)
    for fc in hip_curves(obj):
        interp = np.empty(len(fc.keyframe_points), np.int32)
        fc.keyframe_points.foreach_get("interpolation", interp)
        assert (interp == compat.LINEAR).all()
    assert same_snapshots([fcurve_io.snapshot(other)], [other_before])
    bpy.ops.mocap_clean.clean()
    assert same_snapshots(snapshots(obj), first)  # cleaning twice: identical keys
    bpy.ops.mocap_clean.clean(preset="PAPER2016")
    assert not same_snapshots(snapshots(obj), first)
    bpy.ops.mocap_clean.revert()
    assert same_snapshots(snapshots(obj), before)


def test_toggle_raw_and_save_reload(blank, tmp_path):
    obj = import_bvh("05_20-mb.bvh")
    before = snapshots(obj)
    bpy.ops.mocap_clean.clean()
    cleaned = snapshots(obj)
    bpy.ops.mocap_clean.toggle_raw()
    assert obj.mocap_clean.showing_raw and same_snapshots(snapshots(obj), before)
    bpy.ops.mocap_clean.clean()  # while raw is shown, Clean still writes the clean action
    assert same_snapshots(snapshots(obj, action=obj.mocap_clean.clean_action), cleaned)
    bpy.ops.mocap_clean.toggle_raw()
    assert same_snapshots(snapshots(obj), cleaned)
    path = str(tmp_path / "take.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    ensure_registered()
    obj = bpy.data.objects[obj.name] if False else bpy.data.objects["05_20-mb"]
    assert same_snapshots(snapshots(obj), cleaned)
    assert same_snapshots(snapshots(obj, action=obj.mocap_clean.raw_action), before)
    assert obj.mocap_clean.reports[0].bone == "Hips"


def test_assigning_another_take_starts_afresh(blank):
    obj = import_bvh("131_01.bvh")
    bpy.ops.mocap_clean.clean()
    first_raw = obj.mocap_clean.raw_action
    other = import_bvh("05_20-mb.bvh")
    take = other.animation_data.action
    before = snapshots(other)
    bpy.data.objects.remove(other)
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    compat.assign_action(obj, take)  # same rig layout: Hips
    obj.pose.bones["Hips"].location = (0, 0, 0)
    with pytest.raises(RuntimeError, match="was assigned after the last clean"):
        bpy.ops.mocap_clean.revert()  # the first take's raw keys must not land in this one
    assert same_snapshots(snapshots(obj), before)
    bpy.ops.mocap_clean.clean()
    st = obj.mocap_clean
    assert st.raw_action is not first_raw and st.raw_action.name == take.name + ".raw"
    assert same_snapshots(snapshots(obj, action=st.raw_action), before)
    assert first_raw.use_fake_user  # the first take's raw copy is kept


def test_undo_restores(blank):
    obj = import_bvh("131_01.bvh")
    before = snapshots(obj)
    bpy.ops.ed.undo_push(message="imported")
    assert bpy.ops.mocap_clean.clean("EXEC_DEFAULT", True) == {"FINISHED"}
    assert not same_snapshots(snapshots(bpy.data.objects["131_01"]), before)
    bpy.ops.ed.undo()
    obj = bpy.data.objects["131_01"]  # references die with undo
    assert same_snapshots(snapshots(obj), before)
    assert obj.mocap_clean.raw_action is None


def test_ghost_raw_in_graph_editor(blank):
    import_bvh("131_01.bvh")
    bpy.ops.mocap_clean.clean()
    win = bpy.context.window_manager.windows[0]
    area = max(win.screen.areas, key=lambda a: a.width * a.height)
    area.type = "GRAPH_EDITOR"
    region = next(r for r in area.regions if r.type == "WINDOW")
    with bpy.context.temp_override(window=win, screen=win.screen, area=area, region=region):
        bpy.context.space_data.dopesheet.show_only_selected = False
        assert bpy.ops.mocap_clean.ghost_raw() == {"FINISHED"}
        assert bpy.ops.mocap_clean.ghost_raw(clear=True) == {"FINISHED"}
    assert compat.assigned_action(bpy.data.objects["131_01"]).name == "131_01"


def test_selected_armatures_all_cleaned_and_bone_override(blank):
    a = import_bvh("131_01.bvh")
    b = import_bvh("05_20-mb.bvh")
    a.select_set(True)
    b.select_set(True)
    bpy.context.view_layer.objects.active = b
    bpy.ops.mocap_clean.clean()
    assert a.mocap_clean.raw_action is not None and b.mocap_clean.raw_action is not None
    with pytest.raises(RuntimeError, match="no bone named 'Nope'"):
        bpy.ops.mocap_clean.clean(bones="Nope")
    with pytest.raises(RuntimeError, match="no location F-curves"):
        bpy.ops.mocap_clean.clean(bones="LeftUpLeg")


def test_custom_parameters_reach_the_core(blank):
    obj = import_bvh("131_01.bvh")
    frames = key_frames(hip_curves(obj)[0])
    raw = world_track(obj, "Hips", frames) * CMU
    p = Params(noise_m=0.002, adapt_window_s=0.0)
    expected = clean_positions(raw, 120.0, p).position
    bpy.ops.mocap_clean.clean(
        preset="CUSTOM", estimate_noise=False, noise_m=0.002, adapt_window_s=0.0
    )
    got = world_track(obj, "Hips", frames) * CMU
    assert np.abs(got - expected).max() < 1e-5


def test_hip_name_rules():
    yes = ["Hips", "hip", "pelvis", "mixamorig:Hips", "Bip01 Pelvis", "CC_Base_Hip", "HIPS"]
    no = ["LHipJoint", "RHipJoint", "LeftHip", "RightUpLeg", "pelvis_ctrl", "Hip.L", "hip_r"]
    assert all(is_hip_name(n) for n in yes)
    assert not any(is_hip_name(n) for n in no)


def test_root_track_with_captured_hip_below(blank):
    """A separate smooth root bone with the captured hip under it: both are cleaned."""
    obj = import_bvh("05_20-mb.bvh")
    bpy.ops.object.mode_set(mode="EDIT")
    ebones = obj.data.edit_bones
    root = ebones.new("Root")
    root.head, root.tail = (0, 0, 0), (0, 0.1, 0)
    ebones["Hips"].parent = root
    bpy.ops.object.mode_set(mode="OBJECT")
    cont = compat.fcurve_container(obj)
    for i in range(3):
        fc = compat.new_fcurve(cont, rig.location_path("Root"), i, "Root")
        fc.keyframe_points.add(2)
        fc.keyframe_points.foreach_set("co", np.array([1, 0, 1096, 0.0], np.float32))
        fc.update()
    bpy.ops.mocap_clean.clean()
    assert [r.bone for r in obj.mocap_clean.reports] == ["Hips", "Root"] or [
        r.bone for r in obj.mocap_clean.reports
    ] == ["Root", "Hips"]
    hips = next(r for r in obj.mocap_clean.reports if r.bone == "Hips")
    assert hips.frames_repaired > 0  # the take's real spikes were repaired on the hip


def test_bundled_presets_match_the_core(blank):
    import importlib.util
    from pathlib import Path

    tools = Path(__file__).resolve().parents[2] / "tools" / "make_presets.py"
    spec = importlib.util.spec_from_file_location("make_presets", tools)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    from mocap_clean.blender.operators import BUNDLED_PRESETS

    for name, preset, params in (
        ("Default.py", "DEFAULT", Params()),
        ("Classic Kalman.py", "CLASSIC_KALMAN", Params.classic_kalman()),
        ("Paper 2016.py", "PAPER2016", Params.paper2016()),
    ):
        path = Path(BUNDLED_PRESETS) / name
        assert path.read_text() == mod.preset_text(preset, params)
        bpy.ops.script.execute_preset(filepath=str(path), menu_idname="MOCAP_CLEAN_MT_presets")
        assert blank.mocap_clean.preset == preset
    assert blank.mocap_clean.velocity_limit_m_s == pytest.approx(1.5)


def test_user_preset_saved_where_blender_keeps_presets(blank):
    blank.mocap_clean.preset = "CUSTOM"
    blank.mocap_clean.adapt_window_s = 2.5
    assert bpy.ops.mocap_clean.preset_add(name="Long Window") == {"FINISHED"}
    path = bpy.utils.preset_find("Long Window", "mocap_clean", display_name=True)
    assert path and "adapt_window_s = 2.5" in open(path).read()
    blank.mocap_clean.adapt_window_s = 1.0
    bpy.ops.script.execute_preset(filepath=path, menu_idname="MOCAP_CLEAN_MT_presets")
    assert blank.mocap_clean.adapt_window_s == pytest.approx(2.5)


def test_sample_fbx_take(blank):
    bpy.ops.import_scene.fbx(filepath=str(SAMPLES / "07_01_cmu.fbx"))
    obj = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    bpy.context.view_layer.objects.active = obj
    fps = blank.render.fps / blank.render.fps_base
    frames = key_frames(hip_curves(obj)[0])
    raw = world_track(obj, "Hips", frames) * CMU
    # the take opens on its T-pose (the rotations keep their first frame as a reference pose):
    # by the one first-frame rule that frame stays as captured, left out of the clean
    gap = raw.copy()
    gap[0] = np.nan
    expected = clean_positions(gap, fps).position
    expected[0] = raw[0]
    assert clean_positions(raw, fps).repaired[0]  # the frame the cleaner alone would repair
    assert bpy.ops.mocap_clean.clean() == {"FINISHED"}
    assert obj.mocap_clean.unit_note.startswith("auto: CMU")
    got = world_track(obj, "Hips", frames) * CMU
    assert np.abs(got - expected).max() < 1e-5
