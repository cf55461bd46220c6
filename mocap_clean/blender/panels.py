"""Sidebar panels: the "Mocap Clean" tab of the Graph Editor and of the 3D Viewport."""

from __future__ import annotations

import bpy

from .properties import PARAM_NAMES

_ROBUST = (
    "estimate_noise",
    "noise_m",
    "adapt_window_s",
    "pop_min_offset_m",
    "swap_min_offset_m",
    "outlier_max_segment_s",
    "outlier_false_alarm",
    "bridge_max_s",
    "holds_are_dropouts",
)


class _MocapCleanPanel:
    bl_region_type = "UI"
    bl_category = "Mocap Clean"
    bl_label = "Mocap Clean"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.mocap_clean
        obj = context.active_object

        row = layout.row(align=True)
        row.menu("MOCAP_CLEAN_MT_presets", text="Presets")
        row.operator("mocap_clean.preset_add", text="", icon="ADD")
        row.operator("mocap_clean.preset_add", text="", icon="REMOVE").remove_active = True

        col = layout.column()
        col.use_property_split = True
        col.prop(settings, "preset")
        col.prop(settings, "unit")
        col.prop(settings, "bones", placeholder="auto: root and hips")

        box = layout.box()
        box.label(text="Parameters")
        sub = box.column()
        sub.use_property_split = True
        sub.enabled = settings.preset == "CUSTOM"
        sub.prop(settings, "method")
        names = (
            _ROBUST
            if settings.method == "robust"
            else [n for n in PARAM_NAMES if n not in _ROBUST and n != "method"]
        )
        for name in names:
            if name == "noise_m" and settings.estimate_noise:
                continue
            sub.prop(settings, name)

        layout.operator("mocap_clean.clean", icon="MOD_SMOOTH")
        row = layout.row(align=True)
        row.operator("mocap_clean.revert", icon="LOOP_BACK")
        row.operator("mocap_clean.toggle_raw", icon="HIDE_OFF")
        row = layout.row(align=True)
        row.operator("mocap_clean.ghost_raw", icon="GHOST_ENABLED")
        row.operator("mocap_clean.ghost_raw", text="", icon="GHOST_DISABLED").clear = True

        if obj is None or obj.type != "ARMATURE":
            layout.label(text="Select an armature", icon="INFO")
            return
        st = obj.mocap_clean
        if st.raw_action is not None:
            layout.label(
                text=("Showing RAW: " if st.showing_raw else "Raw kept in: ") + st.raw_action.name,
                icon="ACTION",
            )
        if not st.reports:
            return
        box = layout.box()
        box.label(text="Last clean", icon="INFO")
        for item in st.reports:
            col = box.column(align=True)
            col.label(text=item.bone, icon="BONE_DATA")
            col.label(text="Noise: " + " / ".join(f"{v:.2f}" for v in item.noise_mm) + " mm")
            col.label(text=f"Frames repaired: {item.frames_repaired} of {item.frames}")
            col.label(text=f"Largest correction: {item.largest_correction_mm:.1f} mm")
            ratio = item.jerk_before / item.jerk_after if item.jerk_after > 0 else 0.0
            col.label(text=f"Jerk reduction: {ratio:.1f}x ({item.segments} swaps/pops)")
        box.label(text=st.unit_note)
        box.label(text=st.timing_note)


class MOCAP_CLEAN_PT_graph(_MocapCleanPanel, bpy.types.Panel):
    bl_idname = "MOCAP_CLEAN_PT_graph"
    bl_space_type = "GRAPH_EDITOR"


class MOCAP_CLEAN_PT_view3d(_MocapCleanPanel, bpy.types.Panel):
    bl_idname = "MOCAP_CLEAN_PT_view3d"
    bl_space_type = "VIEW_3D"


CLASSES = (MOCAP_CLEAN_PT_graph, MOCAP_CLEAN_PT_view3d)
