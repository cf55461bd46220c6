"""What the Graph Editor shows: the cleaned curves after a clean, and the raw take as ghosts.

An armature imported in Object mode shows no bone curves in a Graph Editor with the default
"Only Show Selected" (no bone is selected). After Clean the hip bones are selected, their
location curves are the selected channels (keys deselected, so each curve draws in its own
colour), the hip bones' other curves are hidden (Alt+H in the Graph Editor shows them again;
their rotations would set the scale), and every Graph Editor frames them. The raw
curves become ghost curves drawn in a neutral grey, so they can be told apart from the cleaned
curves (which keep Blender's X/Y/Z = red/green/blue).
"""

from __future__ import annotations

import bpy
import numpy as np

from . import compat, rig

#: Colour of the raw take's ghost curves (the Graph Editor draws ghosts in their curve's
#: colour at creation, faded).
GHOST_RGB = (0.78, 0.78, 0.78)


def graph_editors(context) -> list[tuple]:
    """(window, area, WINDOW region) of every Graph Editor in F-curve mode, the current first."""
    found = []
    current = context.area
    for win in context.window_manager.windows:
        for area in win.screen.areas:
            if area.type != "GRAPH_EDITOR" or area.spaces.active.mode != "FCURVES":
                continue
            region = next((r for r in area.regions if r.type == "WINDOW"), None)
            if region is not None:
                item = (win, area, region)
                found.insert(0, item) if area == current else found.append(item)
    return found


def _override(win, area, region) -> dict:
    return {"window": win, "screen": win.screen, "area": area, "region": region}


def curve_paths(obj, bones, kind: str = "location") -> set[str]:
    """Data paths of the ``kind`` ("location" or "rotation") curves of ``bones``."""
    if kind == "location":
        return {rig.location_path(b) for b in bones}
    return {
        rig.rotation_path(b, obj.pose.bones[b].rotation_mode) for b in bones if b in obj.pose.bones
    }


def select_curves(container, paths: set[str]) -> None:
    """Select (and unhide) exactly the curves with ``paths`` in ``container``."""
    for fc in container.fcurves:
        fc.select = fc.data_path in paths
        if fc.select:
            fc.hide = False


def show_cleaned(context, obj, bones, kind: str = "location", exclusive: bool = False) -> None:
    """Make the cleaned curves (``kind`` of ``bones``) visible and framed in every Graph
    Editor; the bones' other curves are hidden. ``exclusive``: the other bones are
    deselected too (Only Show Selected then shows these curves alone) and the curves of no
    bone (the object's transform, contact properties) hidden."""
    for pb in obj.pose.bones:
        if pb.name in bones:
            compat.select_bone(obj, pb.name, True)
        elif exclusive:
            compat.select_bone(obj, pb.name, False)
    if bones and bones[0] in obj.data.bones:
        obj.data.bones.active = obj.data.bones[bones[0]]
    container = compat.fcurve_container(obj)
    if container is not None:
        paths = curve_paths(obj, bones, kind)
        if exclusive:
            # curves of no bone are on show whenever the armature is selected: Lock Feet's 0/1
            # contacts (the Dope Sheet has them) and the object's own transform, which the
            # FBX importers key on the armature (curves "location", group "<object name>")
            for fc in container.fcurves:
                if rig.bone_of_path(fc.data_path) is None:
                    fc.hide = True
        for fc in container.fcurves:
            if fc.data_path in paths:
                fc.select, fc.hide = True, False
                n = len(fc.keyframe_points)
                off = np.zeros(n, bool)
                for attr in ("select_control_point", "select_left_handle", "select_right_handle"):
                    fc.keyframe_points.foreach_set(attr, off)
            else:
                fc.select = False
                if fc.group is not None and fc.group.name in bones:
                    fc.hide = True
    context.view_layer.update()
    for win, area, region in graph_editors(context):
        try:
            with context.temp_override(**_override(win, area, region)):
                bpy.ops.graph.view_all()
        except RuntimeError:
            pass  # an editor that shows nothing of this object (e.g. pinned elsewhere)
        area.tag_redraw()


def selected_paths(obj) -> set[str]:
    """Data paths of the object's selected, visible curves in its working action."""
    container = compat.fcurve_container(obj)
    if container is None:
        return set()
    return {fc.data_path for fc in container.fcurves if fc.select and not fc.hide}


def ghost_raw(context, obj, raw_action, paths: set[str], bones) -> str | None:
    """Ghost curves of the raw take's curves with ``paths`` (of ``bones``) in the first
    Graph Editor.

    Returns None on success, else a message for the user.
    """
    editors = graph_editors(context)
    if not editors:
        return "open a Graph Editor to see ghost curves"
    win, area, region = editors[0]
    current = compat.assigned_action(obj)
    raw = compat.fcurve_container(obj, raw_action)
    saved = [(fc, fc.color_mode, tuple(fc.color)) for fc in raw.fcurves]
    try:
        compat.assign_action(obj, raw_action)
        select_curves(raw, paths)
        for fc in raw.fcurves:
            fc.color_mode = "CUSTOM"
            fc.color = GHOST_RGB
        for name in bones:
            if name in obj.pose.bones:
                compat.select_bone(obj, name, True)
        context.view_layer.update()
        with context.temp_override(**_override(win, area, region)):
            result = bpy.ops.graph.ghost_curves_create()
    except RuntimeError as exc:
        return f"the Graph Editor could not create ghost curves: {exc}"
    finally:
        # the raw copy's look is restored (its keys are never touched)
        for fc, mode, color in saved:
            fc.color_mode = mode
            fc.color = color
        compat.assign_action(obj, current)
    area.tag_redraw()
    if "FINISHED" not in result:
        return "the Graph Editor could not create ghost curves"
    return None


def clear_ghosts(context) -> str | None:
    editors = graph_editors(context)
    if not editors:
        return "open a Graph Editor to clear ghost curves"
    for win, area, region in editors:
        with context.temp_override(**_override(win, area, region)):
            bpy.ops.graph.ghost_curves_clear()
    return None
