"""Operators: Clean, Revert, Show Raw (A/B), Ghost Raw, and the preset menu.

Their ``bl_idname`` s are public API for scripts: ``mocap_clean.clean``, ``mocap_clean.revert``,
``mocap_clean.toggle_raw``, ``mocap_clean.ghost_raw``.
"""

from __future__ import annotations

import functools
import os

import bpy
from bl_operators.presets import AddPresetBase
from bpy.props import BoolProperty, EnumProperty, FloatProperty

from ..take.body import reference_pose_frames
from ..take.frames import FPS_MAX
from ..take.pipeline import parse_bones
from . import bones, bones_job, cleaning, feet, keys, rig, view
from .panels import redo_props
from .properties import (
    PARAM_NAMES,
    PART_NAMES,
    common_properties,
    copy_settings,
    display_properties,
    float_setting,
    key_tolerance_from,
    param_properties,
    params_from,
    part_properties,
    rotation_properties,
    rotation_settings_from,
    show_display_properties,
    smoothing_property,
    take_display_properties,
    write_params,
)

PRESET_SUBDIR = "mocap_clean"
BUNDLED_PRESETS = os.path.join(os.path.dirname(__file__), "presets")


def _one_clean(execute):
    """An operator's ``execute`` as one clean (:func:`.cleaning.one_clean`: each curve's keys
    read about once however many steps write them)."""

    @functools.wraps(execute)
    def wrapped(self, context):
        with cleaning.one_clean():
            return execute(self, context)

    return wrapped


def _armatures(context) -> list:
    """The active object first, then every other selected armature."""
    active = context.active_object
    objs = [active] if active is not None else []
    objs += [o for o in context.selected_objects if o.type == "ARMATURE" and o != active]
    return objs


class MOCAP_CLEAN_OT_clean(bpy.types.Operator):
    """Clean the hip trajectory of the active (and every selected) armature and bake keys"""

    bl_idname = "mocap_clean.clean"
    bl_label = "Clean Hip"
    bl_options = {"REGISTER", "UNDO"}
    # every setting (scripts pass any of them), the lengths also in mm for the redo panel,
    # the part of the take (issue 17 §8)
    __annotations__ = {
        **common_properties(),
        **param_properties(),
        **display_properties(operator=True),
        **part_properties(),
    }

    def invoke(self, context, event):
        # from the sidebar: start from the scene's settings
        copy_settings(context.scene.mocap_clean, self)
        return self.execute(context)

    def draw(self, context):
        # the redo panel: only what is tweaked after a clean (panels.REDO_PROPS); a 14-row
        # panel covered a third of the Graph Editor, the rest is in the sidebar
        _draw_redo(self, redo_props("mocap_clean.clean", self.method))

    @_one_clean
    def execute(self, context):
        take_display_properties(self)  # lengths a script or the redo panel gave in mm
        try:
            params = params_from(self)
            # the first-frame rule reads the take's rotations with the panel's settings
            rotation = rotation_settings_from(context.scene.mocap_clean)
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        if self.preset != "CUSTOM":
            write_params(self, params)
        show_display_properties(self)
        objs = _armatures(context)
        if not objs:
            self.report({"ERROR"}, "no active object: select an armature with an imported take")
            return {"CANCELLED"}
        part = cleaning.part_request(context.scene, self.selected_keys_only, self.blend_s)
        wm = context.window_manager
        wm.progress_begin(0, len(objs))
        done, failed = [], []
        try:
            for i, obj in enumerate(objs):
                # the one first-frame rule reads the take's rotations (only when the hip's
                # first frame would be repaired), with the panel's rotation settings
                def rotations(obj=obj):
                    return bones.take_rotation_reports(obj, context.scene, self.fps, rotation)

                try:
                    done.append(
                        cleaning.clean_armature(
                            obj,
                            context.scene,
                            params,
                            self.unit,
                            parse_bones(self.bones),
                            self.fps,
                            rotations,
                            part=part,
                        )
                    )
                except rig.RigError as exc:
                    failed.append(str(exc))
                wm.progress_update(i + 1)
        finally:
            wm.progress_end()
        for msg in failed:
            self.report({"WARNING"} if done else {"ERROR"}, msg)
        if not done:
            return {"CANCELLED"}
        for res in done:
            self.report({"INFO"}, f"{res.summary()} [{res.unit_note}; {res.timing_note}]")
            for warning in res.warnings:
                self.report({"WARNING"}, warning)
        # the result on screen: the cleaned hip curves shown and framed in the Graph Editor
        active = context.active_object
        shown = next((r for r in done if active is not None and r.name == active.name), done[0])
        # exclusive: only the hip curves (an FBX import leaves every bone selected)
        view.show_cleaned(
            context, bpy.data.objects[shown.name], [b.bone for b in shown.bones], exclusive=True
        )
        return {"FINISHED"}


def _draw_redo(op, names) -> None:
    layout = op.layout
    layout.use_property_split = True
    layout.use_property_decorate = False
    for name in names:
        layout.prop(op, name)


_ROTATION_PROPS = rotation_properties()
_POP_MIN_DEG = _ROTATION_PROPS["rotation_pop_min_deg"]
_PART_PROPS = part_properties()
_SELECTED_KEYS_ONLY, _BLEND_S = _PART_PROPS["selected_keys_only"], _PART_PROPS["blend_s"]


class MOCAP_CLEAN_OT_clean_bones(bpy.types.Operator):
    """Clean the selected bones (or the whole body) of the active armature: every bone's
    rotation in its own rotation mode and the location of bones with location curves, baked"""

    bl_idname = "mocap_clean.clean_bones"
    bl_label = "Clean Bones"
    bl_options = {"REGISTER", "UNDO"}

    scope: EnumProperty(
        name="Bones",
        items=[
            ("SELECTED", "Selected Bones", "The selected bones (select them in Pose mode)"),
            ("ALL", "Whole Body", "Every bone's rotation and location curves"),
        ],
        default="SELECTED",
    )
    fps: FloatProperty(
        name="Frame Rate",
        description="The take's frame rate, Hz (0.1-10000); 0: the scene's",
        default=0.0,
        min=0.0,
        max=FPS_MAX,
    )
    # the panel's rotation settings (taken when not given), here so the redo panel tweaks them
    rotation_pop_min_deg: _POP_MIN_DEG
    smoothing: smoothing_property()
    selected_keys_only: _SELECTED_KEYS_ONLY
    blend_s: _BLEND_S
    lock_feet: BoolProperty(
        name="Lock Feet",
        default=True,
        description="Keep planted feet planted after the clean (two-bone IK on each leg)",
    )

    def invoke(self, context, event):
        self.fps = context.scene.mocap_clean.fps
        # in the window: bone by bone from a timer, progress shown, Esc cancels (bones_job);
        # scripts and background runs (no invoke) and its end take execute
        started = self._start_job(context)
        return started if started is not None else self.execute(context)

    def _start_job(self, context):
        obj = context.active_object
        if bpy.app.background or obj is None or obj.type != "ARMATURE":
            return None
        self._panel_settings(context)
        try:
            rotation = rotation_settings_from(self)
        except ValueError:
            return None  # execute says why
        if cleaning.part_request(context.scene, self.selected_keys_only, self.blend_s):
            return None  # a part of the take: execute cleans it (the job cleans whole takes)
        names = bones.bones_in_scope(obj, self.scope)
        smoothing = float_setting(self.smoothing)
        return bones_job.start(self, context, names, rotation, smoothing) if names else None

    def modal(self, context, event):
        return bones_job.modal(self, context, event)

    def cancel(self, context):
        bones_job.stop(self, context)

    def _panel_settings(self, context) -> None:
        settings = context.scene.mocap_clean
        # not given (the panel, a script): the panel's
        for name in (*_ROTATION_PROPS, "lock_feet", "smoothing", *PART_NAMES):
            if not self.properties.is_property_set(name):
                setattr(self, name, getattr(settings, name))

    def draw(self, context):
        _draw_redo(self, redo_props("mocap_clean.clean_bones"))

    @_one_clean
    def execute(self, context):
        obj = context.active_object
        if obj is None or obj.type != "ARMATURE":
            self.report({"ERROR"}, "select an armature with an imported take")
            return {"CANCELLED"}
        settings = context.scene.mocap_clean
        self._panel_settings(context)
        try:
            params = params_from(settings)
            # the redo panel's strength (the panel's, when not given)
            params = params.replace(smoothing=float_setting(self.smoothing))
            rotation = rotation_settings_from(self)
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        part = cleaning.part_request(context.scene, self.selected_keys_only, self.blend_s)
        names = bones.bones_in_scope(obj, self.scope)
        if not names:
            self.report({"ERROR"}, "no bone selected: select bones in Pose mode, or Whole Body")
            return {"CANCELLED"}
        wm = context.window_manager
        wm.progress_begin(0, 1)
        try:
            res = bones.clean_bones(
                obj,
                context.scene,
                params,
                settings.unit,
                names,
                self.fps,
                progress=lambda done, total: wm.progress_update(done / max(total, 1)),
                rotation=rotation,
                part=part,
            )
        except rig.RigError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        if res.rotations is not None:
            self.report({"INFO"}, res.rotations.summary())
            for msg in res.rotations.warnings:
                self.report({"WARNING"}, msg)
            for msg in res.rotations.skipped:
                self.report({"WARNING"}, f"{obj.name} {msg}: left as it was")
        if res.locations is not None:
            self.report({"INFO"}, f"{res.locations.summary()} [{res.locations.unit_note}]")
            for warning in res.locations.warnings:
                self.report({"WARNING"}, warning)
        if res.location_problem:
            self.report({"WARNING"}, f"locations left as they were: {res.location_problem}")
        obj.mocap_clean.feet_note = ""
        if self.lock_feet and part is not None:
            # Lock Feet solves the whole take's legs: it would reach outside the part
            obj.mocap_clean.feet_note = "feet not locked: only part of the take was cleaned"
            self.report({"WARNING"}, f"{obj.name}: feet not locked (only part of the take "
                        "was cleaned; Lock Feet works on the whole take)")  # fmt: skip
        elif self.lock_feet:
            self._lock_feet(context, obj, res, names)
        if res.rotations is not None and res.rotations.bones:
            # the bone with the largest correction is the one to look at first
            worst = res.rotations.bones[0][0]
            view.show_cleaned(context, obj, [worst], "rotation", exclusive=self.scope == "ALL")
        return {"FINISHED"}

    def _lock_feet(self, context, obj, res, names) -> None:
        """Lock Feet after the clean; a take without legs in scope is told, not refused."""
        rotated = [r for _, _, r in res.rotations.bones] if res.rotations is not None else []
        try:
            out = feet.lock(
                obj,
                context.scene,
                context.scene.mocap_clean.unit,
                self.fps,
                keep_first=reference_pose_frames(rotated),
                bones=names,
            )
        except rig.RigError as exc:
            obj.mocap_clean.feet_note = f"feet not locked: {exc}"
            self.report({"WARNING"}, f"feet not locked: {exc}")
            return
        for line in out.lines():
            self.report({"INFO"}, f"{obj.name} {line}")


class MOCAP_CLEAN_OT_detect_contacts(bpy.types.Operator):
    """Find the planted feet of the active armature on its current curves and key them as
    0/1 contact properties on the armature (mocap_contact <foot>), replacing keyed ones;
    Clean bones with Lock Feet then locks them"""

    bl_idname = "mocap_clean.detect_contacts"
    bl_label = "Detect Contacts"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        obj = context.active_object
        try:
            out = feet.detect(obj, context.scene, context.scene.mocap_clean.unit)
        except rig.RigError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        for leg in out.summary["legs"]:
            self.report({"INFO"}, f"{obj.name} {leg['foot']}: {len(leg['contacts'])} contacts")
        return {"FINISHED"}


class MOCAP_CLEAN_OT_reduce_keys(bpy.types.Operator):
    """Reduce the baked keys of the cleaned bones of the active (and every selected)
    armature to few Bezier keys within the tolerances (mm, degrees)"""

    bl_idname = "mocap_clean.reduce_keys"
    bl_label = "Reduce Keys"
    bl_options = {"REGISTER", "UNDO"}

    @_one_clean
    def execute(self, context):
        settings = context.scene.mocap_clean
        try:
            tolerance = key_tolerance_from(settings)
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        objs = [o for o in _armatures(context) if o.type == "ARMATURE"]
        if not objs:
            self.report({"ERROR"}, "select an armature with a cleaned take")
            return {"CANCELLED"}
        done, failed = [], []
        for obj in objs:
            try:
                res = keys.reduce_object_keys(obj, context.scene, tolerance, settings.unit)
            except rig.RigError as exc:
                failed.append(str(exc))
                continue
            obj.mocap_clean.keys_note = res.summary()
            done.append(res)
        for msg in failed:
            self.report({"WARNING"} if done else {"ERROR"}, msg)
        if not done:
            return {"CANCELLED"}
        for res in done:
            self.report({"INFO"}, res.summary())
            for msg in res.left:
                self.report({"WARNING"}, f"{res.name} {msg}: left as it was")
        return {"FINISHED"}


def _cleaned(obj) -> bool:
    """The armature was cleaned (a raw copy of its own: a duplicate's copied state is not)."""
    return (
        obj is not None
        and obj.type == "ARMATURE"
        and obj.mocap_clean.raw_action is not None
        and cleaning.copied_from(obj) is None
    )


def _poll_cleaned(cls, context, what: str) -> bool:
    """Poll of Show Raw and Ghost: the active armature has a raw copy (a clean was done)."""
    if _cleaned(context.active_object):
        return True
    cls.poll_message_set(f"{what}: clean an armature first (there is no raw copy yet)")
    return False


class MOCAP_CLEAN_OT_revert(bpy.types.Operator):
    """Put back exactly the curves the cleans since the last Revert changed, as they were"""

    bl_idname = "mocap_clean.revert"
    bl_label = "Revert"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        objs = [o for o in _armatures(context) if o.type == "ARMATURE"]
        if any(len(o.mocap_clean.changed) and cleaning.copied_from(o) is None for o in objs):
            return True
        objs = [o for o in objs if _cleaned(o)]
        cls.poll_message_set(
            "nothing was cleaned since the last Revert, so there is nothing to revert"
            if objs
            else "clean first: nothing to revert"
        )
        return False

    def execute(self, context):
        restored, nothing = [], []
        for obj in _armatures(context):
            if obj.type != "ARMATURE" or not (_cleaned(obj) or len(obj.mocap_clean.changed)):
                continue  # never cleaned: nothing of it to revert
            try:
                restored.append(cleaning.revert(obj))
            except cleaning.NothingToRevert as exc:
                nothing.append(str(exc))
                continue
            except rig.RigError as exc:
                self.report({"ERROR"}, str(exc))
                return {"CANCELLED"}
        if not restored and not nothing:
            self.report({"ERROR"}, "select an armature that was cleaned")
            return {"CANCELLED"}
        for msg in nothing:
            self.report({"WARNING"} if not restored else {"INFO"}, msg)
        if not restored:
            return {"CANCELLED"}
        for msg in restored:
            self.report({"INFO"}, msg)
        return {"FINISHED"}


class MOCAP_CLEAN_OT_toggle_raw(bpy.types.Operator):
    """Show the raw take (a copy of it: edits there never reach the raw copy) or the cleaned
    one (A/B comparison in the viewport)"""

    bl_idname = "mocap_clean.toggle_raw"
    bl_label = "Show Raw / Clean"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return _poll_cleaned(cls, context, "no raw copy to show")

    def execute(self, context):
        obj = context.active_object
        try:
            if obj is None or obj.type != "ARMATURE":
                raise cleaning.CleanError("select an armature that was cleaned")
            message = cleaning.show_raw(obj, not obj.mocap_clean.showing_raw)
        except rig.RigError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"WARNING"} if "edits made" in message else {"INFO"}, message)
        return {"FINISHED"}


class MOCAP_CLEAN_OT_ghost_raw(bpy.types.Operator):
    """Draw the raw take of the curves on show as ghost curves behind the cleaned ones in
    the Graph Editor (or clear the ghosts)"""

    bl_idname = "mocap_clean.ghost_raw"
    bl_label = "Ghost Raw Curves"
    bl_options = {"REGISTER"}

    clear: BoolProperty(name="Clear", description="Clear the ghost curves", default=False)

    @classmethod
    def poll(cls, context):
        return _poll_cleaned(cls, context, "no raw take to ghost")

    def execute(self, context):
        obj = context.active_object
        st = obj.mocap_clean if obj is not None and obj.type == "ARMATURE" else None
        if not self.clear and (st is None or st.raw_action is None or st.clean_action is None):
            self.report({"ERROR"}, "clean an armature first: the ghost shows its raw take")
            return {"CANCELLED"}
        if not self.clear:
            try:
                cleaning.check_assignable(obj)
            except rig.RigError as exc:
                self.report({"ERROR"}, str(exc))
                return {"CANCELLED"}
        if self.clear:
            error = view.clear_ghosts(context)
        else:
            # the raw take of the curves on show (Clean shows the hip's, Clean Bones the
            # worst bone's rotation), kept following what is on show
            keys, error = view.ghost_raw(context, obj)
        if error:
            self.report({"ERROR"}, error)
            return {"CANCELLED"}
        if not self.clear:
            bones = sorted({b for b in (rig.bone_of_path(p) for p, _ in keys) if b is not None})
            self.report({"INFO"}, f"raw curves of {', '.join(bones) or obj.name} ghosted")
        return {"FINISHED"}


class MOCAP_CLEAN_OT_view_all(bpy.types.Operator):
    """Frame the curves on show and the raw take's ghosts (Home in the Graph Editor while
    ghosts are on; without ghosts Home is Blender's own View All)"""

    bl_idname = "mocap_clean.view_all"
    bl_label = "Frame All with Ghosts"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        space = context.space_data
        if space is None or space.type != "GRAPH_EDITOR" or view.ghosts_of(space) is None:
            cls.poll_message_set("no ghost curves of a clean in this Graph Editor")
            return False
        return True

    def execute(self, context):
        view.frame_with_ghosts(context, (context.window, context.area, _window_region(context)))
        return {"FINISHED"}


def _window_region(context):
    region = context.region
    if region is None or region.type != "WINDOW":
        region = next(r for r in context.area.regions if r.type == "WINDOW")
    return region


class MOCAP_CLEAN_OT_view_selected(bpy.types.Operator):
    """Frame the selected keys and their raw take's ghosts (numpad . in the Graph Editor
    while ghosts are on; otherwise Blender's own Frame Selected)"""

    bl_idname = "mocap_clean.view_selected"
    bl_label = "Frame Selected with Ghosts"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        space, area = context.space_data, context.area
        if space is None or space.type != "GRAPH_EDITOR" or view.ghosts_of(space) is None:
            cls.poll_message_set("no ghost curves of a clean in this Graph Editor")
            return False
        editor = (context.window, area, _window_region(context))
        if view.selected_keys_rect(context, editor) is None:
            cls.poll_message_set("no selected key of the curves on show")
            return False
        return True

    def execute(self, context):
        editor = (context.window, context.area, _window_region(context))
        rect = view.selected_keys_rect(context, editor)
        if rect is None:
            return {"CANCELLED"}
        view.frame_rect(*editor, rect, context)
        return {"FINISHED"}


class MOCAP_CLEAN_OT_curves_only(bpy.types.Operator):
    """Curves Only: draw the curves in colour without their per-frame keys (a baked take's
    thousands of keys hide the colours and the ghosts at whole-take zoom); click a curve to
    see its keys. Switches Blender's preference "Only Selected Curve Keyframes" (saved with
    the preferences); press again to draw every key"""

    bl_idname = "mocap_clean.curves_only"
    bl_label = "Curves Only"
    bl_options = {"REGISTER"}

    def execute(self, context):
        on = not view.keys_hidden(context)
        obj = context.active_object
        view.curves_only(context, obj if obj is not None and obj.type == "ARMATURE" else None, on)
        self.report(
            {"INFO"},
            "Curves Only: keys drawn on selected curves only (click a curve to see its keys)"
            if on
            else "every curve's keys drawn again",
        )
        return {"FINISHED"}


class MOCAP_CLEAN_MT_presets(bpy.types.Menu):
    bl_label = "Cleaning Presets"
    preset_subdir = PRESET_SUBDIR
    preset_operator = "script.execute_preset"

    def draw(self, context):
        # the presets shipped with the extension, then the user's saved ones
        self.path_menu(
            [BUNDLED_PRESETS, *bpy.utils.preset_paths(PRESET_SUBDIR)],
            self.preset_operator,
            filter_ext=lambda ext: ext.lower() == ".py",
            display_name=lambda name: bpy.path.display_name(name, title_case=False),
        )


class MOCAP_CLEAN_OT_preset_add(AddPresetBase, bpy.types.Operator):
    """Save or remove a cleaning preset"""

    bl_idname = "mocap_clean.preset_add"
    bl_label = "Add Cleaning Preset"
    preset_menu = "MOCAP_CLEAN_MT_presets"
    preset_subdir = PRESET_SUBDIR
    preset_defines = ["settings = bpy.context.scene.mocap_clean"]
    # the preset last: the values before it would each switch it to Custom
    preset_values = [f"settings.{n}" for n in ("unit", *PARAM_NAMES, "preset")]


CLASSES = (
    MOCAP_CLEAN_OT_clean,
    MOCAP_CLEAN_OT_clean_bones,
    MOCAP_CLEAN_OT_detect_contacts,
    MOCAP_CLEAN_OT_reduce_keys,
    MOCAP_CLEAN_OT_revert,
    MOCAP_CLEAN_OT_toggle_raw,
    MOCAP_CLEAN_OT_ghost_raw,
    MOCAP_CLEAN_OT_curves_only,
    MOCAP_CLEAN_OT_view_all,
    MOCAP_CLEAN_OT_view_selected,
    MOCAP_CLEAN_MT_presets,
    MOCAP_CLEAN_OT_preset_add,
)
