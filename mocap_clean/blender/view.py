"""What the Graph Editor shows: the cleaned curves after a clean, and the raw take as ghosts.

An armature imported in Object mode shows no bone curves in a Graph Editor with the default
"Only Show Selected" (no bone is selected). After Clean the hip bones are selected, their
location curves are the selected channels (keys deselected, so each curve draws in its own
colour), the hip bones' other curves are hidden (Alt+H in the Graph Editor shows them again;
their rotations would set the scale), and every Graph Editor frames them. The raw
curves become ghost curves drawn in a neutral grey, so they can be told apart from the cleaned
curves (which keep Blender's X/Y/Z = red/green/blue).

Ghosts follow what is on show: they are made of the curves the Graph Editor shows (not of
every curve of the raw take), and a draw handler compares that set at every redraw with the
one the ghosts were made of; when it changed (another bone selected, a curve hidden) a timer
makes them anew (ghost curves are the editor's runtime data: the Graph Editor has no Python
access to them, and a draw callback may not edit ID data). A ghost is drawn on the cleaned
curve's winding (``core.winding``): each raw Euler value moved by the whole turns that bring
it nearest the cleaned value on that frame, each raw quaternion into the cleaned one's
hemisphere, so ghost and curve overlay wherever the motion is the same. Framing with ghosts
fits both the keys and the ghosts' values (Blender's View All fits the keys alone): after
Ghost Raw Curves, after a clean with ghosts on, and on Home while ghosts are on (the add-on's
``mocap_clean.view_all``; without ghosts its poll is false and Home is Blender's own), and
Frame Selected (numpad ., ``mocap_clean.view_selected``) fits the selected keys and their
ghosts between those frames.

Curves Only: a baked take has a key on every frame, and at whole-take zoom Blender draws them
as black bands over the curves' colours and the ghosts. Blender's preference "Only Selected
Curve Keyframes" draws no keys on unselected curves; Curves Only switches it and leaves the
curves on show unselected (measured in the real-window test).
"""

from __future__ import annotations

import functools

import bpy
import numpy as np

from ..core import winding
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
    # with Blender's "Only Selected Curve Keyframes" on (Curves Only), unselected curves draw
    # without their per-frame keys: the cleaned curves are then left unselected, in colour
    select = not keys_hidden(context)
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
                fc.select, fc.hide = select, False
                n = len(fc.keyframe_points)
                off = np.zeros(n, bool)
                for attr in ("select_control_point", "select_left_handle", "select_right_handle"):
                    fc.keyframe_points.foreach_set(attr, off)
            else:
                fc.select = False
                if fc.group is not None and fc.group.name in bones:
                    fc.hide = True
    context.view_layer.update()
    for editor in graph_editors(context):
        win, area, region = editor
        state = _ghosts.get(area.spaces.active.as_pointer())
        try:
            if state is not None and state["object"] == obj.name:
                # ghosts on in this editor: of the curves now on show, on the new winding
                sync_ghosts(context, editor, obj, frame=True)
            else:
                with context.temp_override(**_override(win, area, region)):
                    bpy.ops.graph.view_all()
        except RuntimeError:
            pass  # an editor that shows nothing of this object (e.g. pinned elsewhere)
        area.tag_redraw()


def keys_hidden(context) -> bool:
    """Whether Blender draws the keys of selected curves only (Preferences > Animation >
    Only Selected Curve Keyframes): the Curves Only view."""
    return bool(context.preferences.edit.show_only_selected_curve_keyframes)


def curves_only(context, obj, on: bool) -> None:
    """Curves Only view: the per-frame keys of a baked take are not drawn (a take's
    thousands of black key points hide the curves' colours and the ghosts at whole-take
    zoom), the curves on show stay in colour. Sets Blender's own preference "Only Selected
    Curve Keyframes" (a preference: it holds in every Graph Editor and is saved with the
    preferences) and deselects ``obj``'s curves on show; off: the preference off, the
    curves on show selected again."""
    context.preferences.edit.show_only_selected_curve_keyframes = on
    container = compat.fcurve_container(obj) if obj is not None else None
    editors = graph_editors(context)
    if container is not None and editors:
        win, area, region = editors[0]
        with context.temp_override(**_override(win, area, region)):
            shown = shown_curves(context, obj)
        for fc in container.fcurves:
            if (fc.data_path, fc.array_index) in shown:
                fc.select = not on
    for _win, area, _region in editors:
        area.tag_redraw()


#: Ghosts on show, per Graph Editor space (``as_pointer()``): {"object": name, "curves":
#: the (data path, index) set on show when they were made, "ghosted": whether any ghost was
#: made of it, "pending": a refresh is queued}. Runtime only, as the ghost curves themselves.
_ghosts: dict[int, dict] = {}

CurveKey = tuple[str, int]


def shown_curves(context, obj) -> set[CurveKey]:
    """(data path, index) of the curves of ``obj``'s assigned action that the Graph Editor
    of ``context`` shows (its ``visible_fcurves``: eye on, bone shown by the filters)."""
    action = compat.assigned_action(obj)
    if action is None:
        return set()
    curves = getattr(context, "visible_fcurves", None) or []
    return {(fc.data_path, fc.array_index) for fc in curves if fc.id_data == action}


def _co(fc, attr: str = "co") -> np.ndarray:
    """(n, 2) float64 of a keyframe attribute (co, handle_left, handle_right), in bulk."""
    kp = fc.keyframe_points
    out = np.empty(2 * len(kp), np.float32)
    kp.foreach_get(attr, out)
    return out.reshape(-1, 2).astype(np.float64)


def _shift_values(fc, offset: np.ndarray, scale: np.ndarray | None = None) -> None:
    """Value of each key (and its handles) times ``scale`` plus ``offset`` (one per key)."""
    kp = fc.keyframe_points
    for attr in ("co", "handle_left", "handle_right"):
        co = _co(fc, attr)
        if scale is not None:
            co[:, 1] *= scale
        co[:, 1] += offset
        kp.foreach_set(attr, co.astype(np.float32).ravel())


def _reference(clean_fc, frames: np.ndarray) -> np.ndarray | None:
    """The cleaned curve's key values at ``frames`` (linear between its keys)."""
    if clean_fc is None or not len(clean_fc.keyframe_points):
        return None
    cco = _co(clean_fc)
    return np.interp(frames, cco[:, 0], cco[:, 1])


def wind_ghost_curves(ghost, clean, keys: set[CurveKey]) -> int:
    """Put the curves ``keys`` of container ``ghost`` (a copy of the raw take) on the winding
    of the same curves in container ``clean``; returns how many curves changed.

    Euler angles (rad) get whole turns, frame by frame; quaternions the sign of the cleaned
    one's hemisphere (all four of a bone at once). Keys stay on their frames.
    """
    changed = 0
    quats = set()
    for path, index in keys:
        if path.endswith("rotation_quaternion"):
            quats.add(path)
            continue
        if not path.endswith("rotation_euler"):
            continue
        gfc = ghost.fcurves.find(path, index=index)
        if gfc is None or not len(gfc.keyframe_points):
            continue
        frames = _co(gfc)[:, 0]
        ref = _reference(clean.fcurves.find(path, index=index), frames)
        if ref is None:
            continue
        offset = winding.wind_onto(_co(gfc)[:, 1], ref)
        if offset.any():
            _shift_values(gfc, offset)
            changed += 1
    for path in quats:
        gfcs = [ghost.fcurves.find(path, index=i) for i in range(4)]
        cfcs = [clean.fcurves.find(path, index=i) for i in range(4)]
        if any(f is None or not len(f.keyframe_points) for f in gfcs + cfcs):
            continue
        cos = [_co(f) for f in gfcs]
        frames = cos[0][:, 0]
        if any(len(c) != len(frames) or not np.array_equal(c[:, 0], frames) for c in cos):
            continue  # keys on different frames: no per-frame quaternion to compare
        refs = [_reference(f, frames) for f in cfcs]
        signs = winding.quaternion_signs(np.stack([c[:, 1] for c in cos], 1), np.stack(refs, 1))
        if (signs < 0).any():
            for f in gfcs:
                _shift_values(f, np.zeros(len(frames)), signs)
            changed += 4
    return changed


def display_factor(obj, scene, data_path: str) -> float:
    """What the Graph Editor multiplies a curve's values by to draw them: 180/pi for
    rotation-unit properties (Euler, axis-angle) when the scene shows degrees, else 1."""
    owner_path, _, name = data_path.rpartition(".")
    if not owner_path or scene.unit_settings.system_rotation == "RADIANS":
        return 1.0
    try:
        owner = obj.path_resolve(owner_path)
        prop = owner.bl_rna.properties.get(name)
    except (ValueError, AttributeError):
        return 1.0
    return float(np.degrees(1.0)) if prop is not None and prop.unit == "ROTATION" else 1.0


def _bounds(container, keys: set[CurveKey], obj, scene) -> np.ndarray | None:
    """[frame min, frame max, value min, value max] of the keys of ``keys`` in ``container``,
    values as drawn (display units)."""
    parts = []
    for path, index in keys:
        fc = container.fcurves.find(path, index=index)
        if fc is None or not len(fc.keyframe_points):
            continue
        co = _co(fc)
        v = co[:, 1] * display_factor(obj, scene, path)
        parts.append([co[:, 0].min(), co[:, 0].max(), v.min(), v.max()])
    if not parts:
        return None
    parts = np.array(parts)
    return np.r_[parts[:, 0].min(), parts[:, 1].max(), parts[:, 2].min(), parts[:, 3].max()]


def frame_rect(win, area, region, rect, context) -> None:
    """Frame the view rectangle ``rect`` = [frame min, frame max, value min, value max]
    (display units) in a Graph Editor, with a margin (Blender's View All has none for
    ghosts, so this zooms to a border computed here)."""
    x0, x1, y0, y1 = (float(v) for v in rect)
    dx, dy = max(x1 - x0, 1.0), max(y1 - y0, 1e-3)
    x0, x1, y0, y1 = x0 - 0.02 * dx, x1 + 0.02 * dx, y0 - 0.1 * dy, y1 + 0.1 * dy
    v2d = region.view2d
    px0, py0 = v2d.view_to_region(x0, y0, clip=False)
    px1, py1 = v2d.view_to_region(x1, y1, clip=False)
    with context.temp_override(**_override(win, area, region)):
        bpy.ops.view2d.zoom_border(
            xmin=int(px0), xmax=int(px1), ymin=int(py0), ymax=int(py1), wait_for_input=False
        )


def view_rect(region) -> tuple[float, float, float, float]:
    """(frame min, frame max, value min, value max) the region shows now."""
    x0, y0 = region.view2d.region_to_view(0, 0)
    x1, y1 = region.view2d.region_to_view(region.width, region.height)
    return x0, x1, y0, y1


def _make_ghosts(context, editor, obj, raw_action, keys: set[CurveKey]):
    """Ghosts of the raw take's curves ``keys`` in ``editor``, on the assigned (cleaned)
    action's winding; returns the ghosts' bounds (as ``_bounds``) or None, and their key
    values as drawn ({curve: (frames (n,), values (n,))}, for Frame Selected).

    A temporary copy of the raw take carries the wound curves (the raw copy itself is
    never touched) and is removed once the editor has sampled it.
    """
    win, area, region = editor
    current = compat.assigned_action(obj)
    clean = compat.fcurve_container(obj)
    temp = raw_action.copy()
    temp.use_fake_user = False
    selection = {pb.name: compat.bone_selected(obj, pb.name) for pb in obj.pose.bones}
    try:
        ghost = compat.fcurve_container(obj, temp)
        wind_ghost_curves(ghost, clean, keys)
        for fc in ghost.fcurves:
            shown = (fc.data_path, fc.array_index) in keys
            fc.select, fc.hide = shown, not shown
            fc.color_mode = "CUSTOM"
            fc.color = GHOST_RGB
        bounds = _bounds(ghost, keys, obj, context.scene)
        samples = {}
        for path, index in keys:
            fc = ghost.fcurves.find(path, index=index)
            if fc is not None and len(fc.keyframe_points):
                co = _co(fc)
                samples[(path, index)] = (
                    co[:, 0],
                    co[:, 1] * display_factor(obj, context.scene, path),
                )
        compat.assign_action(obj, temp)
        for name in {rig.bone_of_path(p) for p, _ in keys} - {None}:
            if name in obj.pose.bones:  # Only Show Selected shows selected bones' curves
                compat.select_bone(obj, name, True)
        context.view_layer.update()
        with context.temp_override(**_override(win, area, region)):
            result = bpy.ops.graph.ghost_curves_create()
    finally:
        compat.assign_action(obj, current)
        for name, sel in selection.items():
            compat.select_bone(obj, name, sel)
        bpy.data.actions.remove(temp)
        context.view_layer.update()
    area.tag_redraw()
    if "FINISHED" not in result:
        raise RuntimeError("the Graph Editor could not create ghost curves")
    return bounds, samples


def sync_ghosts(context, editor, obj, frame: bool = False) -> set[CurveKey]:
    """Make ``editor``'s ghosts those of the raw take's curves ``obj`` has on show there
    (cleared if none); ``frame``: then fit the view to the curves and the ghosts.

    Returns the curves ghosted. Raises RuntimeError if the editor refuses.
    """
    win, area, region = editor
    space = area.spaces.active
    st = obj.mocap_clean
    with context.temp_override(**_override(win, area, region)):
        shown = shown_curves(context, obj)
    raw = compat.fcurve_container(obj, st.raw_action) if st.raw_action is not None else None
    keys = {k for k in shown if raw is not None and raw.fcurves.find(k[0], index=k[1])}
    state = {"object": obj.name, "curves": shown, "ghosted": bool(keys), "pending": False}
    _ghosts[space.as_pointer()] = state
    if not keys:
        if space.has_ghost_curves:
            with context.temp_override(**_override(win, area, region)):
                bpy.ops.graph.ghost_curves_clear()
        area.tag_redraw()
        return keys
    state["bounds"], state["samples"] = _make_ghosts(context, editor, obj, st.raw_action, keys)
    if frame:
        frame_with_ghosts(context, editor)
    return keys


def ghosts_of(space) -> dict | None:
    """The add-on's ghost state of a Graph Editor space, if its ghosts are on show."""
    state = _ghosts.get(space.as_pointer())
    if state is None or not state["ghosted"] or not space.has_ghost_curves:
        return None
    return state


def frame_with_ghosts(context, editor) -> None:
    """Fit ``editor``'s view to its curves on show and its ghosts (Blender's View All fits
    the keys alone and cuts a ghost's spikes off); normalized curves or no ghosts: Blender's
    own View All."""
    win, area, region = editor
    space = area.spaces.active
    state = ghosts_of(space)
    obj = bpy.data.objects.get(state["object"]) if state is not None else None
    parts = []
    if obj is not None and not space.use_normalization:
        with context.temp_override(**_override(win, area, region)):
            shown = shown_curves(context, obj)
        container = compat.fcurve_container(obj)
        for b in (_bounds(container, shown, obj, context.scene), state.get("bounds")):
            if b is not None:
                parts.append(b)
    if not parts:
        with context.temp_override(**_override(win, area, region)):
            bpy.ops.graph.view_all()
        return
    parts = np.array(parts)
    rect = [parts[:, 0].min(), parts[:, 1].max(), parts[:, 2].min(), parts[:, 3].max()]
    frame_rect(win, area, region, rect, context)


def selected_keys_rect(context, editor) -> list[float] | None:
    """[frame min, frame max, value min, value max] (display units) of the selected keys of
    the curves on show and of their ghosts between those frames; None without ghosts or
    selected keys (Frame Selected is then Blender's own)."""
    win, area, region = editor
    state = ghosts_of(area.spaces.active)
    obj = bpy.data.objects.get(state["object"]) if state is not None else None
    if obj is None or area.spaces.active.use_normalization:
        return None
    with context.temp_override(**_override(win, area, region)):
        shown = shown_curves(context, obj)
    container = compat.fcurve_container(obj)
    picked = []
    for path, index in shown:
        fc = container.fcurves.find(path, index=index)
        if fc is None or not len(fc.keyframe_points):
            continue
        sel = np.empty(len(fc.keyframe_points), bool)
        fc.keyframe_points.foreach_get("select_control_point", sel)
        if sel.any():
            co = _co(fc)[sel]
            picked.append(
                ((path, index), co[:, 0], co[:, 1] * display_factor(obj, context.scene, path))
            )
    if not picked:
        return None
    x0 = min(f.min() for _, f, _ in picked)
    x1 = max(f.max() for _, f, _ in picked)
    values = [v for _, _, v in picked]
    for key, _, _ in picked:
        frames, ghost = state.get("samples", {}).get(key, (np.empty(0), np.empty(0)))
        values.append(ghost[(frames >= x0) & (frames <= x1)])
    values = np.concatenate(values)
    return [x0, x1, values.min(), values.max()]


def ghost_raw(context, obj, frame: bool = True) -> tuple[set[CurveKey], str | None]:
    """Ghost curves of the raw take of the curves ``obj`` has on show in the first Graph
    Editor, kept following what is on show; ``frame``: fit the view to curves and ghosts.

    Returns (the curves ghosted, None) on success, else (empty set, a message for the user).
    """
    editors = graph_editors(context)
    if not editors:
        return set(), "open a Graph Editor to see ghost curves"
    try:
        keys = sync_ghosts(context, editors[0], obj, frame=frame)
    except RuntimeError as exc:
        return set(), f"the Graph Editor could not create ghost curves: {exc}"
    if not keys:
        _ghosts.pop(editors[0][1].spaces.active.as_pointer(), None)
        return set(), f"no curve of {obj.name}'s raw take is on show in the Graph Editor"
    return keys, None


def clear_ghosts(context) -> str | None:
    editors = graph_editors(context)
    if not editors:
        return "open a Graph Editor to clear ghost curves"
    for win, area, region in editors:
        _ghosts.pop(area.spaces.active.as_pointer(), None)
        with context.temp_override(**_override(win, area, region)):
            bpy.ops.graph.ghost_curves_clear()
    return None


def _editor_of(pointer: int):
    for editor in graph_editors(bpy.context):
        if editor[1].spaces.active.as_pointer() == pointer:
            return editor
    return None


def _refresh(pointer: int) -> None:
    """Timer: make the ghosts of an editor whose curves on show changed anew."""
    state = _ghosts.get(pointer)
    if state is None:
        return None
    state["pending"] = False
    editor = _editor_of(pointer)
    obj = bpy.data.objects.get(state["object"])
    if editor is None or obj is None or obj.mocap_clean.raw_action is None:
        _ghosts.pop(pointer, None)
        return None
    try:
        sync_ghosts(bpy.context, editor, obj)
    except RuntimeError:
        _ghosts.pop(pointer, None)  # the editor refused: ghosts off there
    return None


def ghosts_outdated(context) -> bool:
    """Whether the Graph Editor of ``context`` (a draw callback's) shows other curves than
    its ghosts were made of; forgets the ghosts if they were cleared by Blender's own
    Clear Ghost Curves or their take is gone."""
    space = context.space_data
    if space is None or space.type != "GRAPH_EDITOR" or space.mode != "FCURVES":
        return False
    pointer = space.as_pointer()
    state = _ghosts.get(pointer)
    if state is None or state["pending"]:
        return False
    obj = bpy.data.objects.get(state["object"])
    if obj is None or obj.type != "ARMATURE" or obj.mocap_clean.raw_action is None:
        _ghosts.pop(pointer, None)
        return False
    if state["ghosted"] and not space.has_ghost_curves:
        _ghosts.pop(pointer, None)  # cleared in the Graph Editor's own menu
        return False
    if obj.mocap_clean.showing_raw:
        return False  # the raw take itself is on show: its ghost would be itself
    return shown_curves(context, obj) != state["curves"]


def _on_draw() -> None:
    """Graph Editor draw handler: queue a refresh when the curves on show changed (a draw
    callback must not edit data, so the ghosts are made in a timer)."""
    context = bpy.context
    if ghosts_outdated(context):
        pointer = context.space_data.as_pointer()
        timer = functools.partial(_refresh, pointer)
        _ghosts[pointer]["pending"] = True
        _timers[:] = [t for t in _timers if bpy.app.timers.is_registered(t)] + [timer]
        bpy.app.timers.register(timer, first_interval=0.0)


_handle = None
_keymap_items: list = []
#: Refresh timers queued by the draw handler, unregistered with the add-on (a timer still
#: queued at exit hangs the bpy module 4.5's interpreter exit).
_timers: list = []


def register() -> None:
    global _handle
    if _handle is None:
        _handle = bpy.types.SpaceGraphEditor.draw_handler_add(_on_draw, (), "WINDOW", "POST_VIEW")
    # Home in the Graph Editor frames the ghosts too while the add-on's ghosts are on; its
    # poll is false otherwise and the key falls through to Blender's own View All
    keyconfig = bpy.context.window_manager.keyconfigs.addon
    if keyconfig is not None and not _keymap_items:
        km = keyconfig.keymaps.new(name="Graph Editor", space_type="GRAPH_EDITOR")
        _keymap_items.append((km, km.keymap_items.new("mocap_clean.view_all", "HOME", "PRESS")))
        # Frame Selected (numpad .): the selected keys and their ghosts, the same way
        kmi = km.keymap_items.new("mocap_clean.view_selected", "NUMPAD_PERIOD", "PRESS")
        _keymap_items.append((km, kmi))


def unregister() -> None:
    global _handle
    if _handle is not None:
        bpy.types.SpaceGraphEditor.draw_handler_remove(_handle, "WINDOW")
        _handle = None
    for km, kmi in _keymap_items:
        km.keymap_items.remove(kmi)
    _keymap_items.clear()
    for timer in _timers:
        if bpy.app.timers.is_registered(timer):
            bpy.app.timers.unregister(timer)
    _timers.clear()
    _ghosts.clear()
