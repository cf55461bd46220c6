"""Drive a real Blender window the way an animator would; run by tests/real_blender/test_ui.py.

    xvfb-run -s '-screen 0 1600x900x24' blender -noaudio --enable-event-simulate \
        --python ui_session.py -- TAKE OUTDIR

Imports TAKE, turns the largest area into a Graph Editor with its sidebar on the Mocap Clean
tab, presses Clean, Ghost Raw, Toggle and Clean Bones (Whole Body) as buttons of that sidebar
would (operator calls with the sidebar's context; the last Clean Hip through F3 search with
simulated key presses, so it gets a redo panel, and 60 typed into that redo panel), and
grabs the X screen after each step (``bpy.ops.screen.screenshot`` is black under Xvfb).
Writes OUTDIR/found.json with what it saw for the test to assert on. Every step runs from a
timer so the window exists and is redrawn between steps.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import traceback

import blf
import bpy
import numpy as np

TAKE, OUT = sys.argv[sys.argv.index("--") + 1 :][:2]
ARM_BONE = "LeftElbow"  # the bone the test gives a glitch on file frame 400 (Blender's 401)
found: dict = {"steps": [], "errors": []}


def shot(name: str) -> None:
    path = os.path.join(OUT, name + ".png")
    subprocess.run(
        ["sh", "-c", f"xwd -root -display $DISPLAY | convert xwd:- '{path}'"], check=True
    )
    found["steps"].append(name)


def graph_area():
    win = bpy.context.window_manager.windows[0]
    for area in win.screen.areas:
        if area.type == "GRAPH_EDITOR":
            return win, area
    area = max(win.screen.areas, key=lambda a: a.width * a.height)
    area.type = "GRAPH_EDITOR"
    return win, area


def region(area, kind):
    return next(r for r in area.regions if r.type == kind)


def sidebar_override():
    win, area = graph_area()
    return {"window": win, "screen": win.screen, "area": area, "region": region(area, "UI")}


def curve_names(kind: str) -> list[str]:
    """F-curves the Graph Editor lists as ``kind`` (visible_fcurves, selected_visible_...)."""
    win, area = graph_area()
    with bpy.context.temp_override(
        window=win, screen=win.screen, area=area, region=region(area, "WINDOW")
    ):
        curves = getattr(bpy.context, kind, None) or []
        return sorted(f"{fc.data_path}[{fc.array_index}]" for fc in curves)


def label_widths() -> list:
    """[text, slot, px] of every text the tab draws (both methods), in the UI font at the
    current UI scale."""
    from bl_ext.user_default.mocap_clean.blender import panels

    scale = bpy.context.preferences.system.ui_scale
    blf.size(0, 11 * scale)
    settings = bpy.context.scene.mocap_clean
    out = []
    with bpy.context.temp_override(**sidebar_override()):
        for method in ("wavelet_kalman", "robust"):
            settings.method = method
            for text, slot in panels.drawn_labels(bpy.context):
                out.append([text, slot, blf.dimensions(0, text)[0]])
    settings.preset = "DEFAULT"
    return out


def step_setup():
    bpy.ops.import_anim.bvh(filepath=TAKE, update_scene_fps=True, update_scene_duration=True)
    obj = bpy.context.active_object
    found["object"] = obj.name
    win, area = graph_area()
    space = area.spaces.active
    space.show_region_ui = True
    return 1.0


def step_tab():
    win, area = graph_area()
    ui = region(area, "UI")
    try:
        ui.active_panel_category = "Mocap Clean"
    except (TypeError, AttributeError, ValueError) as exc:
        found["errors"].append(f"set tab: {exc}")
    return 1.0


def step_panel():
    win, area = graph_area()
    ui = region(area, "UI")
    found["tab"] = ui.active_panel_category
    found["sidebar_width"] = ui.width
    found["ui_scale"] = bpy.context.preferences.system.ui_scale
    found["window"] = [win.x, win.y, win.width, win.height]
    wr = region(area, "WINDOW")
    found["graph_region"] = [wr.x, wr.y, wr.width, wr.height]
    found["ui_region"] = [ui.x, ui.y, ui.width, ui.height]
    found["visible_before"] = curve_names("visible_fcurves")
    shot("01_panel")
    with bpy.context.temp_override(**sidebar_override()):
        found["clean"] = sorted(bpy.ops.mocap_clean.clean("INVOKE_DEFAULT"))
    return 1.5


def step_cleaned():
    obj = bpy.context.active_object
    st = obj.mocap_clean
    found["label_widths"] = label_widths()  # with the report and the raw-copy line
    found["raw_action"] = st.raw_action.name if st.raw_action else None
    found["report_bones"] = [r.bone for r in st.reports]
    found["visible_after_clean"] = curve_names("visible_fcurves")
    found["selected_after_clean"] = curve_names("selected_visible_fcurves")
    shot("02_cleaned")
    with bpy.context.temp_override(**sidebar_override()):
        found["ghost"] = sorted(bpy.ops.mocap_clean.ghost_raw())
    return 1.5


def frame_keys(curves, frame_lo: float, frame_hi: float) -> None:
    """Frame ``curves`` between two frames, as an animator zooming in on a pop would: their
    keys there selected (in bulk, as the add-on does), View Selected, deselected again."""
    win, area = graph_area()
    for fc in curves:
        kp = fc.keyframe_points
        co = np.empty(2 * len(kp), np.float32)
        kp.foreach_get("co", co)
        kp.foreach_set("select_control_point", (co[0::2] >= frame_lo) & (co[0::2] <= frame_hi))
    with bpy.context.temp_override(
        window=win, screen=win.screen, area=area, region=region(area, "WINDOW")
    ):
        bpy.ops.graph.view_selected()
    for fc in curves:
        fc.keyframe_points.foreach_set(
            "select_control_point", np.zeros(len(fc.keyframe_points), bool)
        )


def zoom_on(frame_lo: float, frame_hi: float, axis: int) -> None:
    """Frame one hip curve between two frames."""
    obj = bpy.context.active_object
    curves = [
        fc
        for fc in action_fcurves(obj, obj.animation_data.action)
        if fc.data_path.endswith(".location") and fc.array_index == axis
    ]
    frame_keys(curves, frame_lo, frame_hi)


def action_fcurves(obj, action):
    from bl_ext.user_default.mocap_clean.blender import compat

    return compat.fcurve_container(obj, action).fcurves


def step_ghost():
    win, area = graph_area()
    found["has_ghost_curves"] = area.spaces.active.has_ghost_curves
    shot("03_ghost")
    zoom_on(200, 300, 0)  # the 60 mm pop at frame 250 (file frame 249)
    return 1.0


def step_zoomed():
    shot("05_ghost_zoom")
    with bpy.context.temp_override(**sidebar_override()):
        found["ghost_clear"] = sorted(bpy.ops.mocap_clean.ghost_raw(clear=True))
    win, area = graph_area()
    found["has_ghost_after_clear"] = area.spaces.active.has_ghost_curves
    area.tag_redraw()
    return 1.0


def step_zoomed_no_ghost():
    shot("06_zoom_no_ghost")
    with bpy.context.temp_override(**sidebar_override()):
        found["toggle"] = sorted(bpy.ops.mocap_clean.toggle_raw())
    return 1.5


def take_digest() -> str:
    """sha256 of every key of every action in the file and of the assigned action's name."""
    import hashlib

    obj = bpy.context.active_object
    h = hashlib.sha256(obj.animation_data.action.name.encode())
    for action in sorted(bpy.data.actions, key=lambda a: a.name):
        h.update(action.name.encode())
        for fc in action_fcurves(obj, action):
            co = np.empty(2 * len(fc.keyframe_points), np.float32)
            fc.keyframe_points.foreach_get("co", co)
            h.update(f"{fc.data_path}[{fc.array_index}]".encode() + co.tobytes())
    return h.hexdigest()


def step_raw():
    found["showing_raw"] = bpy.context.active_object.mocap_clean.showing_raw
    shot("04_showing_raw")
    with bpy.context.temp_override(**sidebar_override()):
        bpy.ops.mocap_clean.toggle_raw()  # back to the cleaned take
    # Whole Body started and cancelled with Esc (issue 17 §1): the take exactly as it was
    found["digest_before_esc"] = take_digest()
    with bpy.context.temp_override(**sidebar_override()):
        found["clean_bones_esc"] = sorted(
            bpy.ops.mocap_clean.clean_bones("INVOKE_DEFAULT", scope="ALL")
        )
    return 0.5


def step_bones_esc():
    shot("10_whole_body_progress")  # the status bar's progress line while it runs
    win, _ = graph_area()
    try:  # Blender started with --enable-event-simulate: a real Esc in the window's queue
        win.event_simulate(type="ESC", value="PRESS")
        win.event_simulate(type="ESC", value="RELEASE")
    except Exception as exc:
        found["errors"].append(f"Esc: {exc}")
    return 1.0


def step_bones():
    found["digest_after_esc"] = take_digest()
    found["reports_after_esc"] = len(bpy.context.active_object.mocap_clean.rotation_reports)
    import time

    found["bones_started"] = time.perf_counter()
    with bpy.context.temp_override(**sidebar_override()):
        found["clean_bones"] = sorted(
            bpy.ops.mocap_clean.clean_bones("INVOKE_DEFAULT", scope="ALL")
        )
    return 0.2


def step_bones_wait():
    """Wait for the modal Whole Body to finish (its report filled), at most 60 s."""
    import time

    waited = time.perf_counter() - found["bones_started"]
    if not bpy.context.active_object.mocap_clean.rotation_reports and waited < 60:
        STEPS.insert(0, step_bones_wait)
        return 0.2
    found["bones_seconds"] = waited
    found["bones_done"] = bool(bpy.context.active_object.mocap_clean.rotation_reports)
    return 0.5


def step_arm():
    """The left elbow's rotation curves on screen, its raw take ghosted, zoomed on its pop."""
    from bl_ext.user_default.mocap_clean.blender import view

    obj = bpy.context.active_object
    arm = "LeftElbow"
    found["arm_report"] = next(
        {"frames_repaired": r.frames_repaired, "largest_correction_deg": r.largest_correction_deg}
        for r in obj.mocap_clean.rotation_reports
        if r.bone == arm
    )
    view.show_cleaned(bpy.context, obj, [arm], "rotation", exclusive=True)
    found["visible_arm"] = curve_names("visible_fcurves")
    with bpy.context.temp_override(**sidebar_override()):
        found["arm_ghost"] = sorted(bpy.ops.mocap_clean.ghost_raw())
    win, area = graph_area()
    found["has_arm_ghost"] = area.spaces.active.has_ghost_curves
    curves = [fc for fc in action_fcurves(obj, obj.animation_data.action) if fc.select]
    frame_keys(curves, 365, 435)  # the pop at file frame 400
    area.tag_redraw()
    return 1.0


def step_arm_shot():
    shot("07_arm_ghost")
    obj = bpy.context.active_object
    found["feet_note"] = obj.mocap_clean.feet_note
    with bpy.context.temp_override(**sidebar_override()):
        found["detect_contacts"] = sorted(bpy.ops.mocap_clean.detect_contacts())
    # the left foot: its ankle's rotation and its 0/1 contact curve on screen, the whole take
    from bl_ext.user_default.mocap_clean.blender import feet, view

    view.show_cleaned(bpy.context, obj, ["LeftAnkle"], "rotation", exclusive=True)
    for fc in action_fcurves(obj, obj.animation_data.action):
        if fc.data_path == feet.contact_path("LeftAnkle"):
            fc.hide, fc.select = False, True
    found["visible_feet"] = curve_names("visible_fcurves")
    with bpy.context.temp_override(**sidebar_override()):
        bpy.ops.mocap_clean.ghost_raw(clear=True)
    win, area = graph_area()
    area.spaces.active.use_normalization = True  # the 0/1 contact beside the angles
    with bpy.context.temp_override(
        window=win, screen=win.screen, area=area, region=region(area, "WINDOW")
    ):
        bpy.ops.graph.view_all()
    area.tag_redraw()
    return 1.0


def step_feet_shot():
    shot("08_contacts")
    return 0.5


def _values(obj, action) -> list[float]:
    """Every key of ``action``'s curves (data path, index, frame, value) for a bit-for-bit
    comparison."""
    out = []
    for fc in sorted(action_fcurves(obj, action), key=lambda c: (c.data_path, c.array_index)):
        co = np.zeros(2 * len(fc.keyframe_points))
        fc.keyframe_points.foreach_get("co", co)
        out.append([fc.data_path, fc.array_index, co.tolist()])
    return out


def step_raw_edit():
    """Show Raw, then move a key of the hip as an animator would (a Graph Editor transform
    of the selected key): the raw copy must stay as captured."""
    obj = bpy.context.active_object
    st = obj.mocap_clean
    found["raw_before_edit"] = _values(obj, st.raw_action)
    with bpy.context.temp_override(**sidebar_override()):
        found["show_raw_for_edit"] = sorted(bpy.ops.mocap_clean.toggle_raw())
    from bl_ext.user_default.mocap_clean.blender import view

    shown = obj.animation_data.action
    found["shown_action"] = shown.name
    view.show_cleaned(bpy.context, obj, ["Hips"], "location", exclusive=True)
    win, area = graph_area()
    area.spaces.active.use_normalization = False
    for fc in action_fcurves(obj, shown):
        fc.select = fc.data_path == 'pose.bones["Hips"].location' and fc.array_index == 0
        if fc.select:
            fc.keyframe_points[50].select_control_point = True
            found["edited_key_before"] = list(fc.keyframe_points[50].co)
    win, area = graph_area()
    with bpy.context.temp_override(
        window=win, screen=win.screen, area=area, region=region(area, "WINDOW")
    ):
        found["edit"] = sorted(bpy.ops.transform.translate(value=(0, 5.0, 0)))
    fc = next(
        c for c in action_fcurves(obj, shown)
        if c.data_path == 'pose.bones["Hips"].location' and c.array_index == 0
    )  # fmt: skip
    found["edited_key_after"] = list(fc.keyframe_points[50].co)
    zoom_on(1, 120, 0)  # the edited key on screen
    area.tag_redraw()
    return 1.0


def step_repairs_clean():
    """Whole Body again (the Revert before undid it): the repairs to go to."""
    import time

    found["repairs_clean_started"] = time.perf_counter()
    with bpy.context.temp_override(**sidebar_override()):
        found["repairs_clean"] = sorted(
            bpy.ops.mocap_clean.clean_bones("INVOKE_DEFAULT", scope="ALL")
        )
    return 0.2


def step_repairs_wait():
    """Wait for that modal Whole Body to finish (its report filled), at most 60 s."""
    import time

    waited = time.perf_counter() - found["repairs_clean_started"]
    if not bpy.context.active_object.mocap_clean.rotation_reports and waited < 60:
        STEPS.insert(0, step_repairs_wait)
        return 0.2
    found["repairs_clean_done"] = bool(bpy.context.active_object.mocap_clean.rotation_reports)
    return 0.5


def step_repairs():
    """Issue 17 §2: the left elbow on show, the current frame before its glitch, Next Repair
    pressed in the sidebar; the Last Clean report (its warnings with Blender frames) scrolled
    into view."""
    from bl_ext.user_default.mocap_clean.blender import panels, view

    obj = bpy.context.active_object
    scene = bpy.context.scene
    view.show_cleaned(bpy.context, obj, [ARM_BONE], "rotation", exclusive=True)
    win, area = graph_area()
    area.spaces.active.use_normalization = False
    found["repairs"] = [[r.bone, r.kind, r.frame, r.size] for r in obj.mocap_clean.repairs]
    scene.frame_set(380)
    with bpy.context.temp_override(**sidebar_override()):
        found["next_repair"] = sorted(bpy.ops.mocap_clean.next_repair())
        found["frame_after_next"] = scene.frame_current
        found["report_texts"] = [t for t, _ in panels.report_lines(bpy.context, obj)]
        found["repairs_line"] = panels.repairs_line(obj)
    with bpy.context.temp_override(
        window=win, screen=win.screen, area=area, region=region(area, "WINDOW")
    ):
        bpy.ops.graph.view_all()
    ui = region(area, "UI")
    with bpy.context.temp_override(window=win, screen=win.screen, area=area, region=ui):
        for _ in range(40):  # the Last Clean sub-panel is below the others: scroll to it
            bpy.ops.view2d.scroll_down()
    area.tag_redraw()
    return 1.0


def step_raw_edit_shot():
    shot("09_raw_edited")
    obj = bpy.context.active_object
    st = obj.mocap_clean
    found["raw_after_edit"] = _values(obj, st.raw_action)
    with bpy.context.temp_override(**sidebar_override()):
        found["show_clean_after_edit"] = sorted(bpy.ops.mocap_clean.toggle_raw())
    found["kept_edit"] = sorted(a.name for a in bpy.data.actions if a.name.endswith(" edited"))
    with bpy.context.temp_override(**sidebar_override()):
        found["revert"] = sorted(bpy.ops.mocap_clean.revert())
    live = {(p, i): co for p, i, co in _values(obj, obj.animation_data.action)}
    raw = _values(obj, st.raw_action)
    found["reverted_equal_raw"] = all(live.get((p, i)) == co for p, i, co in raw)
    found["reverted_curves"] = len(raw)
    return step_units()


def step_units():
    """Issue 17 §6: one preset control, lengths edited in mm reaching the SI values; then
    Clean Hip pressed as a person does (F3, "Clean Hip", Enter: simulated events, so it is
    registered and gets its redo panel, unlike an operator call from Python), with other
    bones selected as after Whole Body."""
    from bl_ext.user_default.mocap_clean.blender import compat, panels

    settings = bpy.context.scene.mocap_clean
    settings.preset = "DEFAULT"
    settings.swap_min_offset_mm = 12.0  # as typed in the Parameters sub-panel
    found["swap_m_after_mm_edit"] = settings.swap_min_offset_m
    found["preset_after_mm_edit"] = settings.preset
    settings.preset = "DEFAULT"
    with bpy.context.temp_override(**sidebar_override()):
        found["menu_text"] = panels.preset_menu_text(settings)
        found["drawn_final"] = [text for text, _ in panels.drawn_labels(bpy.context)]
    obj = bpy.context.active_object
    for name in ("LeftAnkle", "Chest"):
        compat.select_bone(obj, name, True)
    found["visible_before_hip_again"] = curve_names("visible_fcurves")
    bpy.context.preferences.view.show_developer_ui = True  # F3 lists every operator
    win, area = graph_area()
    wr = region(area, "WINDOW")
    x, y = wr.x + wr.width // 2, wr.y + wr.height // 2
    win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
    win.event_simulate(type="F3", value="PRESS", x=x, y=y)
    win.event_simulate(type="F3", value="RELEASE", x=x, y=y)
    return 1.0


_DIGITS = ("ZERO", "ONE", "TWO", "THREE", "FOUR", "FIVE", "SIX", "SEVEN", "EIGHT", "NINE")


def _keys(win, text: str) -> None:
    for ch in text:
        kind = "SPACE" if ch == " " else _DIGITS[int(ch)] if ch.isdigit() else ch.upper()
        win.event_simulate(type=kind, value="PRESS", unicode=ch)
        win.event_simulate(type=kind, value="RELEASE")


def step_search():
    win, _ = graph_area()
    _keys(win, "Clean Hip")
    return 1.0


def step_search_enter():
    win, _ = graph_area()
    win.event_simulate(type="RET", value="PRESS")
    win.event_simulate(type="RET", value="RELEASE")
    return 2.5


def step_cleaned_again():
    wm = bpy.context.window_manager
    op = wm.operators[-1] if len(wm.operators) else None
    found["last_op"] = op.bl_idname if op is not None else None
    found["visible_hip_again"] = curve_names("visible_fcurves")
    if op is not None and op.bl_idname == "MOCAP_CLEAN_OT_clean":
        # as typed in the redo panel: an edit (Custom); the redo runs with it in metres
        # (step_redone checks a real redo)
        op.properties.pop_min_offset_mm = 8.0
        found["redo_pop_mm"] = op.properties.pop_min_offset_mm
        found["redo_preset"] = op.properties.preset
        op.properties.pop_min_offset_mm = 5.0  # what the clean ran with, for the screenshot
    win, area = graph_area()
    hud = next((r for r in area.regions if r.type == "HUD"), None)
    found["hud_closed"] = [hud.x, hud.y, hud.width, hud.height] if hud is not None else None
    if hud is not None and hud.height < 40:  # shown collapsed: open it by its header
        x, y = hud.x + 40, hud.y + hud.height // 2
        win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
        win.event_simulate(type="LEFTMOUSE", value="PRESS", x=x, y=y)
        win.event_simulate(type="LEFTMOUSE", value="RELEASE", x=x, y=y)
    area.tag_redraw()
    return 1.0


def step_units_shot():
    win, area = graph_area()
    hud = next((r for r in area.regions if r.type == "HUD"), None)
    found["hud"] = [hud.x, hud.y, hud.width, hud.height] if hud is not None else None
    shot("11_panel_units")
    if hud is None:
        return None
    # then type 60 into the redo panel's Min Pop mm (its first row) as a person would: a click
    # on the field, the digits, Enter; the clean is redone with 0.06 m
    obj = bpy.context.active_object
    found["largest_before_redo"] = obj.mocap_clean.reports[0].largest_correction_mm
    obj.mocap_clean.summary = "before the redo"  # a redo (undo + clean) replaces it
    x, y = hud.x + int(0.7 * hud.width), hud.y + hud.height - 42
    win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
    win.event_simulate(type="LEFTMOUSE", value="PRESS", x=x, y=y)
    win.event_simulate(type="LEFTMOUSE", value="RELEASE", x=x, y=y)
    return 1.0


def step_redo_type():
    win, _ = graph_area()
    win.event_simulate(type="A", value="PRESS", ctrl=True)
    win.event_simulate(type="A", value="RELEASE", ctrl=True)
    _keys(win, "60")
    win.event_simulate(type="RET", value="PRESS")
    win.event_simulate(type="RET", value="RELEASE")
    return 3.0


def step_redone():
    wm = bpy.context.window_manager
    obj = bpy.context.active_object
    op = wm.operators[-1] if len(wm.operators) else None
    found["redone_op"] = op.bl_idname if op is not None else None
    found["redone_pop_m"] = op.properties.pop_min_offset_m if op is not None else None
    found["redone_summary"] = obj.mocap_clean.summary
    found["largest_after_redo"] = obj.mocap_clean.reports[0].largest_correction_mm
    return 0.5


def step_repairs_shot():
    shot("12_repairs")
    scene = bpy.context.scene
    with bpy.context.temp_override(**sidebar_override()):
        found["previous_repair"] = sorted(bpy.ops.mocap_clean.previous_repair())
    found["frame_after_previous"] = scene.frame_current
    return 1.0


ELBOW_X = ('pose.bones["LeftElbow"].rotation_euler', 0)


def _view():
    from bl_ext.user_default.mocap_clean.blender import view

    return view


def _ghost_curves() -> list[str]:
    """The curves the add-on's ghosts in the Graph Editor were made of."""
    win, area = graph_area()
    state = _view()._ghosts.get(area.spaces.active.as_pointer(), {})
    return sorted(f"{p}[{i}]" for p, i in state.get("curves", ()))


def step_reclean():
    """Whole Body again (the steps before reverted it), lock feet off: the ghosts below are of
    a cleaned take."""
    with bpy.context.temp_override(**sidebar_override()):
        found["reclean"] = sorted(bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=False))
    return 1.5


def step_wind():
    """Issue 17 §3: the cleaned elbow's X rotation wound one turn further from frame 300 on
    (as a cleaner unwrapping otherwise than the import would), only that curve on show, its
    raw take ghosted, zoomed on frames 450-600: the ghost must overlay the curve."""
    from bl_ext.user_default.mocap_clean.blender import compat

    view = _view()
    obj = bpy.context.active_object
    win, area = graph_area()
    area.spaces.active.use_normalization = False
    view.show_cleaned(bpy.context, obj, ["LeftElbow"], "rotation", exclusive=True)
    fcs = action_fcurves(obj, obj.animation_data.action)
    fc = fcs.find(ELBOW_X[0], index=0)
    kp = fc.keyframe_points
    for attr in ("co", "handle_left", "handle_right"):
        co = np.empty(2 * len(kp), np.float32)
        kp.foreach_get(attr, co)
        co[1::2][co[0::2] >= 300] += 2 * np.pi
        kp.foreach_set(attr, co)
    fc.update()
    for other in fcs:
        if other.data_path == ELBOW_X[0] and other.array_index != 0:
            other.hide = True
    found["wound_visible"] = curve_names("visible_fcurves")
    found["wound_raw_x"] = (
        compat.fcurve_container(obj, obj.mocap_clean.raw_action)
        .fcurves.find(ELBOW_X[0], index=0)
        .evaluate(500)
    )
    found["wound_clean_x"] = fc.evaluate(500)
    with bpy.context.temp_override(**sidebar_override()):
        found["wound_ghost"] = sorted(bpy.ops.mocap_clean.ghost_raw())
    frame_keys([fc], 450, 600)
    area.tag_redraw()
    return 1.0


def step_wind_shot():
    shot("13_wound_ghost_zoom")
    found["wound_ghost_curves"] = _ghost_curves()
    with bpy.context.temp_override(**sidebar_override()):
        bpy.ops.mocap_clean.ghost_raw(clear=True)
    win, area = graph_area()
    area.tag_redraw()
    return 1.0


def step_wind_no_ghost():
    """The same view without the ghost; then the ghost made again and the wrist shown
    instead of the elbow: the draw handler must make the ghosts of the wrist."""
    from bl_ext.user_default.mocap_clean.blender import compat

    shot("14_wound_no_ghost")
    obj = bpy.context.active_object
    with bpy.context.temp_override(**sidebar_override()):
        bpy.ops.mocap_clean.ghost_raw()
    found["ghost_before_follow"] = _ghost_curves()
    compat.select_bone(obj, "LeftElbow", False)
    compat.select_bone(obj, "LeftWrist", True)
    found["visible_follow"] = curve_names("visible_fcurves")
    win, area = graph_area()
    area.tag_redraw()
    return 1.0


def step_follow():
    view = _view()
    obj = bpy.context.active_object
    win, area = graph_area()
    found["ghost_followed"] = _ghost_curves()
    found["has_follow_ghost"] = area.spaces.active.has_ghost_curves
    with bpy.context.temp_override(**sidebar_override()):
        bpy.ops.mocap_clean.ghost_raw(clear=True)
    # the whole take of the left ankle's rotation, every key drawn (Blender's default)
    view.show_cleaned(bpy.context, obj, ["LeftAnkle"], "rotation", exclusive=True)
    area.tag_redraw()
    return 1.0


def step_whole_keys():
    shot("15_whole_take_keys")
    with bpy.context.temp_override(**sidebar_override()):
        found["curves_only"] = sorted(bpy.ops.mocap_clean.curves_only())
    found["keys_hidden"] = bpy.context.preferences.edit.show_only_selected_curve_keyframes
    found["visible_curves_only"] = curve_names("visible_fcurves")
    win, area = graph_area()
    area.tag_redraw()
    return 1.0


def step_whole_curves_only():
    shot("16_whole_take_curves_only")
    with bpy.context.temp_override(**sidebar_override()):
        bpy.ops.mocap_clean.curves_only()  # back: every key drawn, the preference as it was
    found["keys_hidden_after"] = bpy.context.preferences.edit.show_only_selected_curve_keyframes
    return 1.0


def press_home() -> None:
    """Home with the mouse over the Graph Editor's curves, as a key press (Blender runs with
    --enable-event-simulate here, so the window's own keymaps decide what it does)."""
    win, area = graph_area()
    wr = region(area, "WINDOW")
    x, y = wr.x + wr.width // 2, wr.y + wr.height // 2
    win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
    win.event_simulate(type="HOME", value="PRESS", x=x, y=y)
    win.event_simulate(type="HOME", value="RELEASE", x=x, y=y)


def _rect() -> list[float]:
    win, area = graph_area()
    return list(_view().view_rect(region(area, "WINDOW")))


def step_home():
    """Home while ghosts are on: the elbow's curves and ghosts framed from a zoomed view."""
    view = _view()
    obj = bpy.context.active_object
    view.show_cleaned(bpy.context, obj, ["LeftElbow"], "rotation", exclusive=True)
    with bpy.context.temp_override(**sidebar_override()):
        found["home_ghost"] = sorted(bpy.ops.mocap_clean.ghost_raw())
    win, area = graph_area()
    state = view._ghosts.get(area.spaces.active.as_pointer(), {})
    found["home_ghost_bounds"] = [float(v) for v in state.get("bounds", [])]
    fcs = [fc for fc in action_fcurves(obj, obj.animation_data.action) if fc.select]
    found["home_key_frames"] = [
        min(fc.keyframe_points[0].co[0] for fc in fcs),
        max(fc.keyframe_points[-1].co[0] for fc in fcs),
    ]
    frame_keys(fcs, 450, 600)
    press_home()
    return 1.0


def step_home_read():
    found["home_rect"] = _rect()
    with bpy.context.temp_override(**sidebar_override()):
        bpy.ops.mocap_clean.ghost_raw(clear=True)
    obj = bpy.context.active_object
    frame_keys([fc for fc in action_fcurves(obj, obj.animation_data.action) if fc.select], 450, 600)
    found["zoomed_rect"] = _rect()
    press_home()  # no ghosts: Blender's own View All
    return 1.0


def step_home_plain():
    found["home_plain_rect"] = _rect()
    return None


#: issue 17 §8: Clean Hip again on the scene's preview range (file frames 301-500)
RANGE = (301, 500)


def _hip_keys(obj) -> dict:
    """{curve: (frames, values, every stored key attribute)} of the hip's location curves."""
    out = {}
    for fc in action_fcurves(obj, obj.animation_data.action):
        if fc.data_path == 'pose.bones["Hips"].location':
            n = len(fc.keyframe_points)
            arrays = []
            for name in ("co", "handle_left", "handle_right"):
                a = np.empty(2 * n, np.float32)
                fc.keyframe_points.foreach_get(name, a)
                arrays.append(a.reshape(n, 2))
            for name in ("interpolation", "handle_left_type", "handle_right_type"):
                a = np.empty(n, np.int32)
                fc.keyframe_points.foreach_get(name, a)
                arrays.append(a[:, None].astype(np.float32))
            out[fc.array_index] = np.concatenate(arrays, axis=1)  # (n, 9)
    return out


def step_range():
    """At the end: the preview range on, Clean Hip pressed from the sidebar: only those
    frames cleaned."""
    from bl_ext.user_default.mocap_clean.blender import view

    obj = bpy.context.active_object
    scene = bpy.context.scene
    scene.use_preview_range = True
    scene.frame_preview_start, scene.frame_preview_end = RANGE
    before = _hip_keys(obj)
    with bpy.context.temp_override(**sidebar_override()):
        found["range_clean"] = sorted(bpy.ops.mocap_clean.clean("INVOKE_DEFAULT"))
    after = _hip_keys(obj)
    same, changed = [], []
    for axis, b in before.items():
        a = after[axis]
        ob = (b[:, 0] < RANGE[0]) | (b[:, 0] > RANGE[1])
        oa = (a[:, 0] < RANGE[0]) | (a[:, 0] > RANGE[1])
        same.append(bool(ob.sum() == oa.sum() and np.array_equal(b[ob], a[oa])))
        changed.append(int(np.sum(b[~ob, 1] != a[~oa, 1])))
    found["range_outside_identical"] = same
    found["range_inside_changed"] = changed
    found["range_note"] = obj.mocap_clean.reports[0].notes if len(obj.mocap_clean.reports) else ""
    view.show_cleaned(bpy.context, obj, ["Hips"], exclusive=True)
    win, area = graph_area()
    area.spaces.active.use_normalization = False
    curves = [fc for fc in action_fcurves(obj, obj.animation_data.action) if fc.select]
    frame_keys(curves, RANGE[0] - 60, RANGE[1] + 60)  # the range and its edges
    area.tag_redraw()
    return 1.0


def step_range_shot():
    shot("17_range")
    bpy.context.scene.use_preview_range = False  # the steps after clean whole takes
    return 1.0


STEPS = [
    step_setup,
    step_tab,
    step_panel,
    step_cleaned,
    step_ghost,
    step_zoomed,
    step_zoomed_no_ghost,
    step_raw,
    step_bones_esc,
    step_bones,
    step_bones_wait,
    step_arm,
    step_arm_shot,
    step_feet_shot,
    step_raw_edit,
    step_raw_edit_shot,
    step_search,
    step_search_enter,
    step_cleaned_again,
    step_units_shot,
    step_redo_type,
    step_redone,
    step_repairs_clean,
    step_repairs_wait,
    step_repairs,
    step_repairs_shot,
    step_range,
    step_range_shot,
    step_reclean,
    step_wind,
    step_wind_shot,
    step_wind_no_ghost,
    step_follow,
    step_whole_keys,
    step_whole_curves_only,
    step_home,
    step_home_read,
    step_home_plain,
]


def run():
    try:
        step = STEPS.pop(0)
        delay = step()
    except Exception:
        found["errors"].append(traceback.format_exc())
        delay = None
    if delay is not None and STEPS:
        return delay
    with open(os.path.join(OUT, "found.json"), "w") as fh:
        json.dump(found, fh, indent=1)
    bpy.ops.wm.quit_blender()
    return None


bpy.app.timers.register(run, first_interval=2.0)
