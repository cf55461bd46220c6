"""Blender properties: the cleaning settings (mirroring core ``Params``) and per-object state.

The settings live on the scene (``scene.mocap_clean``) for the sidebar, and the same
properties are declared on the Clean operator for its redo panel; both are generated from the
core's one parameter table (labels, help, units, ranges: ``core.params.param_infos``), so
they cannot drift from the core's fields and defaults. Values are stored in SI as the core
has them; the lengths the panel shows in mm are display-only properties reading and writing
the SI ones (:func:`display_properties`).
"""

from __future__ import annotations

import dataclasses
import math

import bpy
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

from ..core import Params
from ..core.keys import TOLERANCE_INFO, KeyTolerance
from ..core.params import DISPLAY_UNITS, METHODS, PRESETS, display_unit, param_infos
from ..core.rotations import ROTATION_INFO, RotationSettings
from ..take.frames import FPS_MAX
from ..take.ranges import BLEND_DEFAULT_S, BLEND_INFO
from . import compat

#: The bundled presets by their one name (upper case: Blender's enum convention), then Custom.
PRESET_ITEMS = [(key.upper(), label, desc) for key, (label, desc, _) in PRESETS.items()] + [
    ("CUSTOM", "Custom", "The parameters below")
]
UNIT_ITEMS = [
    (
        "AUTO",
        "Auto",
        "Scene units, unless the skeleton's size shows the take came in at another "
        "scale (e.g. a 170-unit-tall skeleton in a metre scene is in centimetres)",
    ),
    ("SCENE", "Scene", "Blender units times the scene's Unit Scale"),
    ("M", "m", "The take is in metres"),
    ("CM", "cm", "The take is in centimetres"),
    ("MM", "mm", "The take is in millimetres"),
    ("INCH", "inch", "The take is in inches"),
    ("CMU", "CMU", "CMU BVH conversion units: 1/0.45 inch = 5.644 cm"),
]
METHOD_ITEMS = list(METHODS)
#: Blender's unit for each SI unit of the table (lengths then follow the scene's unit system).
_BLENDER_UNIT = {"m": "LENGTH", "s": "TIME_ABSOLUTE", "m/s": "VELOCITY"}
_NOISE_START_M = 0.005  # what the noise field shows before a value is typed

#: The false-alarm rate is chosen in decades: a float field would show 1e-7 as "0.000000".
FALSE_ALARM_ITEMS = [
    (f"{10.0**-k:.0e}", f"1e-{k}", f"False-alarm probability {10.0**-k:g} per tested segment")
    for k in range(2, 16)
]


def false_alarm_item(value: float) -> str:
    """The decade item nearest to ``value`` (log scale)."""
    return min(
        (item[0] for item in FALSE_ALARM_ITEMS),
        key=lambda ident: abs(math.log10(float(ident)) - math.log10(value)),
    )


# Blender's own presets switch to a custom state when a value is edited; so do these.
# ``_applying`` is set while a preset (or the scene's settings) is being written, so those
# writes do not count as edits.
_applying = False


def _param_edited(self, context) -> None:
    if not _applying and self.preset != "CUSTOM":
        self.preset = "CUSTOM"


def _preset_chosen(self, context) -> None:
    if self.preset != "CUSTOM":
        write_params(self, preset_params(self.preset))


def param_properties() -> dict:
    """RNA properties for every core parameter, from its one description (``ParamInfo``).

    Names are the table's short labels so they fit the sidebar at its default width; the
    tooltip is the help text. Lengths and speeds are stored in metres and m/s (the panel
    draws the lengths through their mm properties, :func:`display_properties`). A parameter
    that may be estimated (``noise_m``) gets an "Estimate" checkbox beside its value.
    """
    edited = compat.update_callback(_param_edited)
    out = {}
    for f, info in param_infos():
        name, default = f.name, f.default
        desc = info.help + (f" ({info.unit})" if info.unit else "")
        if name == "method":
            out[name] = EnumProperty(
                name=info.label, description=desc, items=METHOD_ITEMS, default=default,
                update=edited,
            )  # fmt: skip
        elif info.optional:
            out["estimate_" + name.removesuffix("_m")] = BoolProperty(
                name="Estimate " + info.label,
                description=f"Estimate it from the take: {desc}",
                default=default is None,
                update=edited,
            )
            out[name] = _float(info, desc, _NOISE_START_M, edited)
        elif info.decades:
            out[name] = EnumProperty(
                name=info.label, description=desc, items=FALSE_ALARM_ITEMS,
                default=false_alarm_item(default), update=edited,
            )  # fmt: skip
        elif isinstance(default, bool):
            out[name] = BoolProperty(name=info.label, description=desc, default=default,
                                     update=edited)  # fmt: skip
        elif isinstance(default, int):
            out[name] = IntProperty(
                name=info.label, description=desc, default=default, min=int(info.lo),
                max=int(info.hi), update=edited,
            )  # fmt: skip
        elif isinstance(default, float):
            out[name] = _float(info, desc, default, edited)
        else:
            out[name] = StringProperty(name=info.label, description=desc, default=default,
                                       update=edited)  # fmt: skip
    return out


def _float(info, desc: str, default: float, update) -> FloatProperty:
    hi = info.hi if math.isfinite(info.hi) else 1e6
    return FloatProperty(
        name=info.label,
        description=desc,
        default=default,
        unit=_BLENDER_UNIT.get(info.unit, "NONE"),
        min=info.lo,
        max=hi,
        soft_max=info.soft_hi if info.soft_hi is not None else hi,
        step=info.step,
        precision=info.precision,
        update=update,
    )


def display_name(name: str) -> str:
    """The property the panel draws for the parameter ``name``: ``pop_min_offset_m`` is
    shown as ``pop_min_offset_mm`` (:data:`core.params.DISPLAY_UNITS`), the rest as
    themselves."""
    unit, scale = display_unit(_INFOS[name])
    return name if scale == 1.0 else name.removesuffix("_" + _INFOS[name].unit) + "_" + unit


def display_properties(operator: bool = False) -> dict:
    """Properties of the parameters the panel shows in another unit (lengths in mm).

    On the scene's settings (``operator=False``) each reads and writes its SI property: one
    value stored, in SI as the core, the presets and scripts have it. Blender's unit display
    would not do: a length property in a metre scene shows metres. Writing one writes the SI
    property, so it counts as an edit of it (the preset switches to Custom). Where Python
    callbacks crash the process (the bpy 4.2 module, :data:`compat.UPDATE_CALLBACKS`) they
    are plain properties there, not linked.

    On an operator (``operator=True``) they are stored values that
    :func:`take_display_properties` and :func:`show_display_properties` reconcile
    with the SI ones when it runs: Blender applies
    an operator call's keyword arguments to a copy, so a setter writing the SI property
    there is lost (``bpy.ops.mocap_clean.clean(pop_min_offset_mm=8)`` ran with 5 mm).
    """
    edited = compat.update_callback(_param_edited)
    out = {}
    for f, info in param_infos():
        unit, scale = display_unit(info)
        if scale == 1.0:
            continue
        si = f.name
        desc = f"{info.help} ({unit}; stored in {info.unit})"
        default = _NOISE_START_M if info.optional else f.default
        hi = info.hi if math.isfinite(info.hi) else 1e6
        out[display_name(si)] = FloatProperty(
            name=f"{info.label} {unit}",
            description=desc,
            default=default * scale,
            min=info.lo * scale,
            max=hi * scale,
            soft_max=(info.soft_hi if info.soft_hi is not None else hi) * scale,
            step=DISPLAY_UNITS[info.unit][2],
            # the same significant digits as the SI value had
            precision=max(0, info.precision - round(math.log10(scale))),
            **(
                {"update": edited}
                if operator
                else compat.getset(_display_get(si, scale), _display_set(si, scale))
            ),
        )
    return out


def take_display_properties(op) -> None:
    """Before an operator runs: its lengths given in mm (a script's keyword, the redo panel)
    become the SI values it runs with, and a setting given that differs from the preset's
    makes it Custom (where update callbacks do not run, the bpy 4.2 module, a script's
    ``pop_min_offset_m=0.07`` ran with the preset's 5 mm)."""
    for f, shown, scale in _display_pairs():
        if not op.properties.is_property_set(shown):
            continue
        si = getattr(op, shown) / scale
        if not math.isclose(si, getattr(op, f), rel_tol=1e-6, abs_tol=1e-12):
            setattr(op, f, si)
            op.preset = "CUSTOM"
    if op.preset == "CUSTOM":
        return
    preset = preset_params(op.preset)
    for name in PARAM_NAMES:
        if not op.properties.is_property_set(name):
            continue
        value = getattr(op, name)
        if name == "estimate_noise":
            same = value == (preset.noise_m is None)
        elif name == "noise_m":
            same = preset.noise_m is None or math.isclose(value, preset.noise_m, rel_tol=1e-6)
        elif name == "outlier_false_alarm":
            same = value == false_alarm_item(preset.outlier_false_alarm)
        elif isinstance(value, str):
            same = value == getattr(preset, name)
        else:
            same = math.isclose(value, getattr(preset, name), rel_tol=1e-6, abs_tol=1e-12)
        if not same:
            op.preset = "CUSTOM"
            return


def show_display_properties(op) -> None:
    """After an operator has its final settings: the mm properties show the SI values (the
    redo panel draws them)."""
    global _applying
    was, _applying = _applying, True
    try:
        for f, shown, scale in _display_pairs():
            setattr(op, shown, getattr(op, f) * scale)
    finally:
        _applying = was


def _display_pairs() -> list[tuple[str, str, float]]:
    """(SI property, display property, scale) of every parameter shown in another unit."""
    out = []
    for f, info in param_infos():
        scale = display_unit(info)[1]
        if scale != 1.0:
            out.append((f.name, display_name(f.name), scale))
    return out


def _display_get(si: str, scale: float):
    def get(self) -> float:
        return getattr(self, si) * scale

    return get


def _display_set(si: str, scale: float):
    def set_(self, value: float) -> None:
        setattr(self, si, value / scale)  # the SI property's update: an edit (-> Custom)

    return set_


def common_properties() -> dict:
    return {
        "preset": EnumProperty(
            name="Preset",
            items=PRESET_ITEMS,
            default="DEFAULT",
            description="Parameter set; editing a parameter switches to Custom",
            update=compat.update_callback(_preset_chosen),
        ),
        "unit": EnumProperty(
            name="Unit",
            items=UNIT_ITEMS,
            default="AUTO",
            description="Take unit: the length unit the take's values are in",
        ),
        "fps": FloatProperty(
            name="Frame Rate",
            description="The take's frame rate, Hz (0.1-10000); 0: the scene's (Output "
            "Properties > Frame Rate). Blender keeps no frame rate per action: set it for a take "
            "of another rate",
            default=0.0,
            min=0.0,
            max=FPS_MAX,
            soft_max=240.0,
            step=100,
            precision=3,
        ),
        "lock_feet": BoolProperty(
            name="Lock Feet",
            default=True,
            description="Clean bones: keep planted feet planted (contacts found on each leg, "
            "the leg solved by two-bone IK, the hip lowered only where a foot is out of reach); "
            "the contacts are keyed 0/1 on the armature (mocap_contact <foot>): key them to "
            "force or remove a contact",
        ),
        "bones": StringProperty(
            name="Bones",
            default="",
            description="Comma-separated bones to clean; empty: the root and hip/pelvis bones",
        ),
    }


_INFOS = {f.name: info for f, info in param_infos()}
PARAM_NAMES = tuple(param_properties())


def part_properties() -> dict:
    """Clean Hip's and Clean Bones' part of the take (issue 17 §8): the selected keys only,
    and the blend at the edges (the preview range is the scene's own Use Preview Range)."""
    return {
        "selected_keys_only": BoolProperty(
            name="Selected Keys Only",
            default=False,
            description="Clean only the frames of the selected keys (of each bone's curves), "
            "blended into the rest at each edge; off: the preview range when the scene's Use "
            "Preview Range is on, else the whole take. Keys outside stay exactly as they are",
        ),
        "blend_s": FloatProperty(
            name=BLEND_INFO.label,
            description=f"{BLEND_INFO.help}",
            default=BLEND_DEFAULT_S,
            unit="TIME_ABSOLUTE",
            min=BLEND_INFO.lo,
            max=BLEND_INFO.hi,
            soft_max=BLEND_INFO.soft_hi,
            step=BLEND_INFO.step,
            precision=BLEND_INFO.precision,
        ),
    }


PART_NAMES = tuple(part_properties())


def smoothing_property() -> FloatProperty:
    """The strength (``Params.smoothing``) as Clean Bones' own property (its redo panel),
    from the one description in the parameter table."""
    info = dict((f.name, i) for f, i in param_infos())["smoothing"]
    return FloatProperty(
        name=info.label,
        description=info.help,
        default=1.0,
        min=info.lo,
        max=info.hi,
        soft_max=info.soft_hi,
        step=info.step,
        precision=info.precision,
    )


def preset_params(preset: str) -> Params:
    """Core ``Params`` of a bundled preset ('DEFAULT', 'PAPER2016', ...)."""
    return PRESETS[preset.lower()][2]


def params_from(props) -> Params:
    """Core ``Params`` for a preset, or from the properties for 'CUSTOM'."""
    if props.preset != "CUSTOM":
        return preset_params(props.preset)
    values = {}
    for f in dataclasses.fields(Params):
        if f.name == "noise_m":
            values["noise_m"] = None if props.estimate_noise else props.noise_m
        elif f.name == "outlier_false_alarm":
            values[f.name] = float(props.outlier_false_alarm)
        else:
            values[f.name] = _from_float32(getattr(props, f.name))
    if values["noise_m"] is not None:
        values["noise_m"] = _from_float32(values["noise_m"])
    return Params(**values)


def float_setting(value: float) -> float:
    """A float property's value as the number typed (Blender stores float32)."""
    return _from_float32(value)


def _from_float32(value):
    """The decimal a user typed, from Blender's float32 storage (0.005 is kept as
    0.0050000002): 7 significant digits are what float32 holds."""
    if isinstance(value, float):
        return float(f"{value:.7g}")
    return value


def write_params(props, params: Params) -> None:
    """Show ``params`` in the properties, without switching the preset to Custom."""
    global _applying
    was, _applying = _applying, True
    try:
        for f in dataclasses.fields(Params):
            value = getattr(params, f.name)
            if f.name == "noise_m":
                props.estimate_noise = value is None
                if value is not None:
                    props.noise_m = value
            elif f.name == "outlier_false_alarm":
                props.outlier_false_alarm = false_alarm_item(value)
            else:
                setattr(props, f.name, value)
    finally:
        _applying = was


def copy_settings(src, dst) -> None:
    """Copy every setting from ``src`` to ``dst`` (the preset too, not as an edit)."""
    global _applying
    was, _applying = _applying, True
    try:
        for name in ("unit", "fps", "bones", *PARAM_NAMES, *PART_NAMES, "preset"):
            setattr(dst, name, getattr(src, name))
    finally:
        _applying = was


def _float_properties(cls, infos: dict, prefix: str) -> dict:
    """``<prefix><field>`` FloatProperties of a settings dataclass from its one table."""
    out = {}
    for f in dataclasses.fields(cls):
        info = infos[f.name]
        out[prefix + f.name] = FloatProperty(
            name=info.label,
            description=f"{info.help} ({info.unit})",
            default=f.default,
            min=info.lo,
            max=info.hi,
            soft_max=info.soft_hi,
            step=info.step,
            precision=info.precision,
        )
    return out


def rotation_properties() -> dict:
    """``rotation_<field>`` RNA properties for Clean Bones, from
    :data:`core.rotations.ROTATION_INFO`."""
    return _float_properties(RotationSettings, ROTATION_INFO, "rotation_")


def _settings_from(cls, source, prefix: str):
    """A settings dataclass from the ``<prefix><field>`` properties of ``source``."""
    return cls(**{f.name: getattr(source, prefix + f.name) for f in dataclasses.fields(cls)})


def rotation_settings_from(settings) -> RotationSettings:
    """Clean Bones' rotation settings from the scene's (or an operator's) properties."""
    return _settings_from(RotationSettings, settings, "rotation_")


def key_tolerance_properties() -> dict:
    """``key_<field>`` RNA properties for Reduce Keys, from :data:`core.keys.TOLERANCE_INFO`."""
    return _float_properties(KeyTolerance, TOLERANCE_INFO, "key_")


def key_tolerance_from(settings) -> KeyTolerance:
    """The scene's Reduce Keys tolerances."""
    return _settings_from(KeyTolerance, settings, "key_")


class MOCAP_CLEAN_PG_settings(bpy.types.PropertyGroup):
    """Scene-level cleaning settings shown in the sidebar."""

    __annotations__ = {
        **common_properties(),
        **param_properties(),
        **display_properties(),
        **rotation_properties(),
        **key_tolerance_properties(),
        **part_properties(),
    }


class MOCAP_CLEAN_PG_bone_report(bpy.types.PropertyGroup):
    bone: StringProperty(name="Bone")
    noise_mm: FloatVectorProperty(name="Noise (mm)", size=3)
    frames: IntProperty(name="Frames")
    frames_repaired: IntProperty(name="Frames Repaired")
    largest_correction_mm: FloatProperty(name="Largest Correction (mm)")
    largest_frame: FloatProperty(name="Largest Correction Frame", description="Scene frame")
    jerk_before: FloatProperty(name="RMS Jerk Before (m/s^3)")
    jerk_after: FloatProperty(name="RMS Jerk After (m/s^3)")
    segments: IntProperty(name="Swaps/Pops Found")
    frames_kept_raw: IntProperty(name="Frames Kept Raw")
    warnings: StringProperty(name="Warnings", description="What to check, one per line")
    notes: StringProperty(name="Notes", description="How the take was treated, one per line")


class MOCAP_CLEAN_PG_rotation_report(bpy.types.PropertyGroup):
    bone: StringProperty(name="Bone")
    mode: StringProperty(name="Rotation Mode")
    noise_deg: FloatProperty(name="Noise (degrees)")
    frames_repaired: IntProperty(name="Frames Repaired")
    largest_correction_deg: FloatProperty(name="Largest Correction (degrees)")
    largest_frame: FloatProperty(name="Largest Correction Frame", description="Scene frame")
    warnings: StringProperty(name="Warnings", description="What to check, one per line")


class MOCAP_CLEAN_PG_repair(bpy.types.PropertyGroup):
    """A run of repaired frames of the last clean (previous / next repair step through them)."""

    bone: StringProperty(name="Bone")
    kind: StringProperty(name="Kind", description="location or rotation")
    frame: FloatProperty(name="Frame", description="First repaired scene frame")
    stop: FloatProperty(name="Stop", description="The scene frame after the last repaired one")
    size: FloatProperty(name="Largest Correction", description="In the unit below")
    unit: StringProperty(name="Unit", description="mm or degrees")


class MOCAP_CLEAN_PG_changed_curve(bpy.types.PropertyGroup):
    """A curve the cleans since the last Revert changed (``cleaning.write_curve``)."""

    data_path: StringProperty(name="Data Path")
    index: IntProperty(name="Index")
    group: StringProperty(name="Group", description="Its group when Revert recreates it")
    existed: BoolProperty(
        name="Existed", description="False: a clean created it, and Revert removes it"
    )
    digest: StringProperty(name="Digest", description="Of the keys the last clean wrote")
    edited: BoolProperty(name="Edited", description="Hand edits since a clean wrote it")
    keep_edited: BoolProperty(
        name="Keep Edited",
        description="Revert keeps it when edited since (the animator's contact keys)",
    )


class MOCAP_CLEAN_PG_object(bpy.types.PropertyGroup):
    """Per-armature state: the raw copy, the working action and the last report."""

    raw_action: PointerProperty(
        name="Raw Take",
        type=bpy.types.Action,
        description="Untouched copy of the take, kept with a fake user",
    )
    clean_action: PointerProperty(name="Cleaned Take", type=bpy.types.Action)
    owner: StringProperty(
        name="Owner",
        description="The object whose clean history this is (a duplicate of the object "
        "copies it: cleaning.copied_from tells them apart)",
    )
    showing_raw: BoolProperty(name="Showing Raw", default=False)
    raw_view: PointerProperty(
        name="Raw Take Shown",
        type=bpy.types.Action,
        description="The copy of the raw take Show Raw shows (edits there never reach it)",
    )
    raw_digest: StringProperty(name="Raw Digest", description="Of the raw copy's keys")
    changed: CollectionProperty(type=MOCAP_CLEAN_PG_changed_curve)
    before_action: PointerProperty(
        name="Before the Cleans",
        type=bpy.types.Action,
        description="The curves the cleans since the last Revert changed, as they were",
    )
    before_state: StringProperty(
        name="State Before the Cleans",
        description="JSON: the custom properties and contact fingerprints the cleans since "
        "the last Revert changed, as they were (Revert puts them back)",
    )
    reports: CollectionProperty(type=MOCAP_CLEAN_PG_bone_report)
    rotation_reports: CollectionProperty(type=MOCAP_CLEAN_PG_rotation_report)
    repairs: CollectionProperty(type=MOCAP_CLEAN_PG_repair)
    rotation_note: StringProperty(name="Rotations")
    feet_note: StringProperty(name="Feet", description="What the last Lock Feet did")
    contacts_written: StringProperty(
        name="Contacts Keyed",
        description="Fingerprints of the contact curves Lock Feet keyed (edited ones differ)",
    )
    keys_note: StringProperty(name="Keys", description="What the last Reduce Keys did")
    unit_note: StringProperty(name="Unit")
    timing_note: StringProperty(name="Timing")
    summary: StringProperty(name="Summary")


CLASSES = (
    MOCAP_CLEAN_PG_settings,
    MOCAP_CLEAN_PG_bone_report,
    MOCAP_CLEAN_PG_rotation_report,
    MOCAP_CLEAN_PG_repair,
    MOCAP_CLEAN_PG_changed_curve,
    MOCAP_CLEAN_PG_object,
)


def register() -> None:
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.mocap_clean = PointerProperty(type=MOCAP_CLEAN_PG_settings)
    bpy.types.Object.mocap_clean = PointerProperty(type=MOCAP_CLEAN_PG_object)


def unregister() -> None:
    del bpy.types.Object.mocap_clean
    del bpy.types.Scene.mocap_clean
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
