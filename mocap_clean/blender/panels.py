"""Sidebar panels: the "Mocap Clean" tab of the Graph Editor and of the 3D Viewport.

Each tab has the main panel (the presets menu - the one preset control -, unit, bones and
the buttons), a Parameters sub-panel with the parameters people change (lengths in mm), a
collapsed Advanced sub-panel with the rest, and a Last Clean sub-panel with the report.
Every text a panel draws comes from the tables below, so :func:`drawn_labels` can list them
for the label-width check of the UI test; the operators' redo panels draw
:data:`REDO_PROPS`.
"""

from __future__ import annotations

import textwrap

import bpy

from ..core.params import METHODS, PRESETS, param_infos
from ..take.ranges import frame_span
from .cleaning import copied_from
from .properties import display_name


def _parameters() -> dict[str, tuple[tuple[str, ...], tuple[str, ...]]]:
    """Per method: (the Parameters sub-panel's properties, the Advanced sub-panel's), in the
    order of the core's parameter table."""
    out = {}
    for method, _, _ in METHODS:
        main: list[str] = []
        advanced: list[str] = []
        for f, info in param_infos():
            if f.name == "method" or info.method not in (method, "both"):
                continue
            # lengths are drawn through their mm properties (stored in metres)
            shown = display_name(f.name)
            names = ["estimate_" + f.name.removesuffix("_m"), shown] if info.optional else [shown]
            (advanced if info.advanced else main).extend(names)
        out[method] = (tuple(main), tuple(advanced))
    return out


#: Parameters shown per method: (in the Parameters sub-panel, in the Advanced sub-panel).
PARAMETERS = _parameters()
#: The noise field, hidden while the noise is estimated.
NOISE = display_name("noise_m")
MAIN_PROPS = ("unit", "fps", "bones")
CUSTOM_HINT = "Editing a value switches to Custom"
#: The one preset control is the presets menu (with add / remove), named after the preset in
#: use: the bundled presets' labels by their enum name, then "Custom" (edited values, or a
#: preset of the user's).
PRESET_LABELS = {key.upper(): label for key, (label, _, _) in PRESETS.items()} | {
    "CUSTOM": "Custom"
}

#: What each operator's redo panel shows: only what people tweak after a clean (the rest stays
#: in the sidebar). Per operator, (property, methods it is shown for; () = always); a new
#: setting for the redo panel is one more entry here.
REDO_PROPS: dict[str, tuple[tuple[str, tuple[str, ...]], ...]] = {
    "mocap_clean.clean": (
        ("pop_min_offset_mm", ("robust",)),
        ("swap_min_offset_mm", ("robust",)),
        ("smoothing", ("robust",)),  # issue 17 §9: the strength
        ("velocity_limit_m_s", ("wavelet_kalman",)),
        ("weak_tracking", ("wavelet_kalman",)),
    ),
    "mocap_clean.clean_bones": (
        ("rotation_pop_min_deg", ()),
        ("smoothing", ()),
        ("lock_feet", ()),
    ),
}


def redo_props(idname: str, method: str = "robust") -> list[str]:
    """The properties the redo panel of operator ``idname`` draws, in order."""
    return [name for name, methods in REDO_PROPS[idname] if not methods or method in methods]


def preset_menu_text(settings) -> str:
    """The presets menu's text: the preset in use."""
    return PRESET_LABELS.get(settings.preset, "Custom")


#: Average width of a character of the UI font, px at UI scale 1 (for wrapping long notes).
_CHAR_PX = 6.5


def _scene_fps_text(context) -> str:
    r = context.scene.render
    return f"0 = scene: {r.fps / r.fps_base:.4g} fps"


def _toggle_text(obj) -> str:
    showing_raw = obj is not None and obj.type == "ARMATURE" and obj.mocap_clean.showing_raw
    return "Show Clean" if showing_raw else "Show Raw"


#: The part of the take Clean Hip and Clean Bones work on (issue 17 §8), under the main
#: properties; the preview range is the scene's own Use Preview Range (the timeline's clock).
PART_PROPS = ("selected_keys_only", "blend_s")


def part_text(scene, selected_keys_only: bool) -> str:
    """What part of the take a clean works on now."""
    if selected_keys_only:
        return "Cleans: the selected keys' frames"
    if scene.use_preview_range:
        span = frame_span(scene.frame_preview_start, scene.frame_preview_end)
        return f"Cleans: preview range {span}"
    return "Cleans: the whole take"


def draw_part(layout, context, props) -> None:
    """The part rows (selected keys, blend, what will be cleaned) of a panel or redo panel."""
    layout.prop(props, "selected_keys_only")
    layout.prop(props, "blend_s")
    layout.label(text=part_text(context.scene, props.selected_keys_only), icon="PREVIEW_RANGE")


BONES_LABEL = "Clean bones:"
#: The rotation settings drawn under it (Clean Bones reads them), in order.
ROTATION_PROPS = ("rotation_pop_min_deg", "lock_feet")


#: The row of repair buttons (blender/repairs.py): (operator, text, icon).
REPAIR_BUTTONS = (
    ("mocap_clean.previous_repair", "Previous Repair", "TRIA_LEFT"),
    ("mocap_clean.next_repair", "Next Repair", "TRIA_RIGHT"),
)


def _buttons(obj) -> list[list[tuple]]:
    """Rows of (operator, text, icon, properties): a row of two is two half-width buttons;
    a row of one text is a label."""
    return [
        [("mocap_clean.clean", "Clean Hip", "MOD_SMOOTH", {})],
        [(BONES_LABEL,)],
        [
            ("mocap_clean.clean_bones", "Selected", "CON_ROTLIKE", {"scope": "SELECTED"}),
            ("mocap_clean.clean_bones", "Whole Body", "ARMATURE_DATA", {"scope": "ALL"}),
        ],
        [("mocap_clean.detect_contacts", "Detect Contacts", "CON_FLOOR", {})],
        [
            ("mocap_clean.revert", "Revert", "LOOP_BACK", {}),
            ("mocap_clean.toggle_raw", _toggle_text(obj), "HIDE_OFF", {}),
        ],
        [("mocap_clean.ghost_raw", "Ghost Raw Curves", "GHOST_ENABLED", {})],
        [(idname, text, icon, {}) for idname, text, icon in REPAIR_BUTTONS],
    ]


def _wrap(text: str, width_px: float, scale: float) -> list[str]:
    chars = max(16, int(width_px / (_CHAR_PX * scale)))
    return textwrap.wrap(text, chars) or [""]


def _region_width(context) -> tuple[float, float]:
    scale = context.preferences.system.ui_scale or 1.0  # 0 in background mode
    region = getattr(context, "region", None)
    width = region.width if region is not None and region.width > 1 else 240 * scale
    return width - 30 * scale, scale  # panel margins


def _status_lines(context, obj) -> list[str]:
    if obj is None or obj.type != "ARMATURE":
        return ["Select an armature"]
    st = obj.mocap_clean
    if st.raw_action is None:
        return []
    source = copied_from(obj)
    if source is not None:  # a duplicate's copy of another object's state
        return [f"A copy of {source}: not cleaned itself"]
    width, scale = _region_width(context)
    head = "Showing RAW: " if st.showing_raw else "Raw kept in: "
    return _wrap(head + st.raw_action.name, width - 25 * scale, scale)


def report_lines(context, obj) -> list[tuple[str, str]]:
    """(text, icon) lines of the Last Clean report, wrapped to the region's width."""
    if obj is None or obj.type != "ARMATURE":
        return []
    st = obj.mocap_clean
    if not st.reports and not st.rotation_reports:
        return []
    width, scale = _region_width(context)
    lines: list[tuple[str, str]] = []
    if st.rotation_reports:
        lines += [(t, "NONE") for t in _wrap(st.rotation_note, width, scale)]
        for text in filter(None, st.feet_note.split("\n")):
            wrapped = _wrap(text, width - 25 * scale, scale)
            lines += [(t, "CON_FLOOR" if i == 0 else "BLANK1") for i, t in enumerate(wrapped)]
        for k, item in enumerate(st.rotation_reports):  # the worst first
            warned = [w for w in item.warnings.split("\n") if w]
            if k >= 5 and not warned:  # the five worst, and every bone with a warning
                continue
            text = (
                f"{item.bone}: noise {item.noise_deg:.2f} deg, {item.frames_repaired} repaired, "
                f"max {item.largest_correction_deg:.1f} deg"
                + _at(item.largest_frame, item.largest_correction_deg)
            )
            lines += [(t, "CON_ROTLIKE" if i == 0 else "BLANK1")
                      for i, t in enumerate(_wrap(text, width - 25 * scale, scale))]  # fmt: skip
            for w in warned:
                wrapped = _wrap(w, width - 25 * scale, scale)
                lines += [(t, "ERROR" if i == 0 else "BLANK1") for i, t in enumerate(wrapped)]
    if not st.reports:
        return lines
    # bones with nothing to report (no measurable noise, nothing repaired, no warning) are one
    # line: 31 blocks of "no measurable noise" pushed the news out of sight
    quiet = [it for it in st.reports if _nothing_to_report(it)]
    if len(quiet) > 1:
        text = f"{len(quiet)} bones: no measurable noise, kept as they are"
        lines += [(t, "BONE_DATA" if i == 0 else "BLANK1")
                  for i, t in enumerate(_wrap(text, width - 25 * scale, scale))]  # fmt: skip
    for item in st.reports:
        if len(quiet) > 1 and _nothing_to_report(item):
            continue
        lines.append((item.bone, "BONE_DATA"))
        ratio = item.jerk_before / item.jerk_after if item.jerk_after > 0 else 0.0
        for text in (
            "Noise: " + " / ".join(f"{v:.2f}" for v in item.noise_mm) + " mm",
            f"Repaired: {item.frames_repaired} of {item.frames} frames",
            f"Largest correction: {item.largest_correction_mm:.1f} mm"
            + _at(item.largest_frame, item.largest_correction_mm),
            f"Swaps/pops: {item.segments}; jerk {ratio:.1f}x lower",
        ):
            lines += [(t, "NONE") for t in _wrap(text, width, scale)]
        for text in filter(None, item.warnings.split("\n")):
            wrapped = _wrap(text, width - 25 * scale, scale)
            lines += [(t, "ERROR" if i == 0 else "BLANK1") for i, t in enumerate(wrapped)]
        for text in filter(None, item.notes.split("\n")):
            wrapped = _wrap(text, width - 25 * scale, scale)
            lines += [(t, "INFO" if i == 0 else "BLANK1") for i, t in enumerate(wrapped)]
    for note in (st.unit_note, st.timing_note):
        if note:
            lines += [(t, "NONE") for t in _wrap(note, width, scale)]
    return lines


def _at(frame: float, size: float) -> str:
    """Where the largest correction ``size`` is, as the report's warnings name a scene frame
    (" at frame 101"; "" without a correction)."""
    return f" at frame {round(frame, 3):g}" if size > 0 else ""


def repairs_line(obj) -> str:
    """What the repair buttons step through: "Repairs: 12 on 3 bones"."""
    if obj is None or obj.type != "ARMATURE" or not len(obj.mocap_clean.repairs):
        return ""
    reps = obj.mocap_clean.repairs
    bones = {r.bone for r in reps}
    return f"Repairs: {len(reps)} on {len(bones)} bone{'s' if len(bones) != 1 else ''}"


def _nothing_to_report(item) -> bool:
    """A cleaned bone whose take had no measurable noise and nothing to repair or warn of."""
    return (
        "no measurable noise" in item.notes
        and item.frames_repaired == 0
        and not item.warnings.strip()
    )


def _param_names(settings, advanced: bool) -> list[str]:
    names = PARAMETERS[settings.method][1 if advanced else 0]
    if not advanced:
        names = ("method", *names)
    return [n for n in names if not (n == NOISE and settings.estimate_noise)]


def _slot(data, name: str) -> str:
    prop = data.bl_rna.properties[name]
    return "checkbox" if prop.type == "BOOLEAN" else "split_label"


def drawn_labels(context, obj=None) -> list[tuple[str, str]]:
    """Every text the Graph Editor tab draws now, with where it goes.

    Slots: ``split_label`` (the label column of a property row), ``checkbox`` (a checkbox's
    text, in the value column), ``button`` / ``half_button`` (a full or half-width button),
    ``line`` (a label across the panel).
    """
    settings = context.scene.mocap_clean
    obj = obj if obj is not None else context.active_object
    out = [(preset_menu_text(settings), "button")]
    out += [(settings.bl_rna.properties[n].name, "split_label") for n in MAIN_PROPS]
    if not settings.fps:
        out.append((_scene_fps_text(context), "checkbox"))  # in the value column
    out += [(settings.bl_rna.properties[n].name, _slot(settings, n)) for n in PART_PROPS]
    out.append((part_text(context.scene, settings.selected_keys_only), "line"))
    for row in _buttons(obj):
        if len(row[0]) == 1:
            out.append((row[0][0], "line"))
            if row[0][0] == BONES_LABEL:
                out += [(settings.bl_rna.properties[n].name, _slot(settings, n))
                        for n in ROTATION_PROPS]  # fmt: skip
            continue
        slot = "button" if len(row) == 1 else "half_button"
        out += [(text, slot) for _, text, _, _ in row]
    out += [(t, "line") for t in _status_lines(context, obj)]
    for advanced in (False, True):
        for name in _param_names(settings, advanced):
            out.append((settings.bl_rna.properties[name].name, _slot(settings, name)))
    out.append((CUSTOM_HINT, "line"))
    out += [(settings.bl_rna.properties[n].name, "split_label") for n in KEY_PROPS]
    out.append(("Reduce Keys", "button"))
    width, scale = _region_width(context)
    out += [(t, "line") for text in _keys_lines(obj) for t in _wrap(text, width, scale)]
    if repairs_line(obj):
        out.append((repairs_line(obj), "line"))
    out += [(t, "line") for t, _ in report_lines(context, obj)]
    return out


class _Main:
    bl_region_type = "UI"
    bl_category = "Mocap Clean"
    bl_label = "Mocap Clean"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.mocap_clean
        obj = context.active_object

        row = layout.row(align=True)
        row.menu("MOCAP_CLEAN_MT_presets", text=preset_menu_text(settings), icon="PRESET")
        row.operator("mocap_clean.preset_add", text="", icon="ADD")
        row.operator("mocap_clean.preset_add", text="", icon="REMOVE").remove_active = True

        col = layout.column()
        col.use_property_split = True
        col.use_property_decorate = False
        for name in MAIN_PROPS:
            if name == "bones":
                col.prop(settings, name, placeholder="auto: root and hips")
            else:
                col.prop(settings, name)
            if name == "fps" and not settings.fps:
                col.label(text=_scene_fps_text(context))
        draw_part(col, context, settings)

        for i, buttons in enumerate(_buttons(obj)):
            if len(buttons[0]) == 1:
                layout.label(text=buttons[0][0])
                if buttons[0][0] == BONES_LABEL:
                    col = layout.column()
                    col.use_property_split = True
                    col.use_property_decorate = False
                    for name in ROTATION_PROPS:
                        col.prop(settings, name)
                continue
            row = layout.row(align=True)
            if i == 0:
                row.scale_y = 1.4
            for idname, text, icon, props in buttons:
                op = row.operator(idname, text=text, icon=icon)
                for key, value in props.items():
                    setattr(op, key, value)
            if buttons[0][0] == "mocap_clean.ghost_raw":
                row.operator("mocap_clean.ghost_raw", text="", icon="GHOST_DISABLED").clear = True
                row.operator(
                    "mocap_clean.curves_only",
                    text="",
                    icon="FCURVE"
                    if context.preferences.edit.show_only_selected_curve_keyframes
                    else "KEYFRAME_HLT",
                    depress=context.preferences.edit.show_only_selected_curve_keyframes,
                )
        status = _status_lines(context, obj)
        icon = "ACTION" if obj is not None and obj.type == "ARMATURE" else "INFO"
        col = layout.column(align=True)
        for i, text in enumerate(status):
            col.label(text=text, icon=icon if i == 0 else "BLANK1")


class _Parameters:
    bl_region_type = "UI"
    bl_category = "Mocap Clean"
    bl_label = "Parameters"
    advanced = False

    def draw(self, context):
        settings = context.scene.mocap_clean
        layout = self.layout
        if not self.advanced and settings.preset != "CUSTOM":
            layout.label(text=CUSTOM_HINT, icon="INFO")
        col = layout.column()
        col.use_property_split = True
        col.use_property_decorate = False
        for name in _param_names(settings, self.advanced):
            col.prop(settings, name)


#: The Reduce Keys sub-panel's properties, in order.
KEY_PROPS = ("key_location_mm", "key_rotation_deg")


def _keys_lines(obj) -> list[str]:
    if obj is None or obj.type != "ARMATURE" or not obj.mocap_clean.keys_note:
        return []
    return [obj.mocap_clean.keys_note]


class _Keys:
    bl_region_type = "UI"
    bl_category = "Mocap Clean"
    bl_label = "Reduce Keys"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        settings = context.scene.mocap_clean
        layout = self.layout
        col = layout.column()
        col.use_property_split = True
        col.use_property_decorate = False
        for name in KEY_PROPS:
            col.prop(settings, name)
        layout.operator("mocap_clean.reduce_keys", text="Reduce Keys", icon="IPO_BEZIER")
        col = layout.column(align=True)
        width, scale = _region_width(context)
        for text in _keys_lines(context.active_object):
            for line in _wrap(text, width, scale):
                col.label(text=line)


class _Report:
    bl_region_type = "UI"
    bl_category = "Mocap Clean"
    bl_label = "Last Clean"

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        if obj is None or obj.type != "ARMATURE":
            return False
        return len(obj.mocap_clean.reports) > 0 or len(obj.mocap_clean.rotation_reports) > 0

    def draw(self, context):
        obj = context.active_object
        line = repairs_line(obj)
        if line:  # what Previous / Next Repair step through (blender/repairs.py)
            self.layout.label(text=line, icon="VIEWZOOM")
        col = self.layout.column(align=True)
        for text, icon in report_lines(context, obj):
            col.label(text=text, icon=icon)


def _panels(space: str, prefix: str) -> tuple[type, ...]:
    main_id = f"MOCAP_CLEAN_PT_{prefix}"
    main = type(main_id, (_Main, bpy.types.Panel), {"bl_idname": main_id, "bl_space_type": space})
    params = type(
        f"{main_id}_parameters",
        (_Parameters, bpy.types.Panel),
        {
            "bl_idname": f"{main_id}_parameters",
            "bl_space_type": space,
            "bl_parent_id": main_id,
        },
    )
    advanced = type(
        f"{main_id}_advanced",
        (_Parameters, bpy.types.Panel),
        {
            "bl_idname": f"{main_id}_advanced",
            "bl_space_type": space,
            "bl_parent_id": params.bl_idname,
            "bl_label": "Advanced",
            "bl_options": {"DEFAULT_CLOSED"},
            "advanced": True,
        },
    )
    report = type(
        f"{main_id}_report",
        (_Report, bpy.types.Panel),
        {"bl_idname": f"{main_id}_report", "bl_space_type": space, "bl_parent_id": main_id},
    )
    keys_panel = type(
        f"{main_id}_keys",
        (_Keys, bpy.types.Panel),
        {"bl_idname": f"{main_id}_keys", "bl_space_type": space, "bl_parent_id": main_id},
    )
    return main, params, advanced, keys_panel, report


CLASSES = (*_panels("GRAPH_EDITOR", "graph"), *_panels("VIEW_3D", "view3d"))
