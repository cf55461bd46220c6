"""Blender properties: the cleaning settings (mirroring core ``Params``) and per-object state.

The settings live on the scene (``scene.mocap_clean``) for the sidebar, and the same
properties are declared on the Clean operator for its redo panel; both are generated from one
table so they cannot drift from the core's fields and defaults.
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
from . import compat

PRESET_ITEMS = [
    ("DEFAULT", "Default", "Robust zero-lag smoother with pop and marker-swap repair"),
    ("PAPER2016", "Paper 2016", "Feng et al. 2016: velocity clamp, wavelet, weak-tracking Kalman"),
    ("CUSTOM", "Custom", "The parameters below"),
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
METHOD_ITEMS = [
    ("robust", "Robust", "Self-tuning zero-lag smoother with outlier repair (the default)"),
    ("wavelet_kalman", "Wavelet + Kalman", "The 2016 paper's pipeline"),
]

_D = Params()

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


def _float(name, desc, value, unit="NONE", lo=0.0, hi=1e6, soft_hi=None, step=1, precision=4):
    return FloatProperty(
        name=name,
        description=desc,
        default=value,
        unit=unit,
        min=lo,
        max=hi,
        soft_max=soft_hi if soft_hi is not None else hi,
        step=step,
        precision=precision,
        update=compat.update_callback(_param_edited),
    )


def param_properties() -> dict:
    """RNA properties for every core parameter, defaults from ``Params()``.

    Names are short so they fit the sidebar at its default width; the tooltip (description)
    starts with the full name. Lengths and speeds are stored in metres and m/s (Blender's
    unit display scales them by the scene's Unit Scale, like every length in Blender).
    """
    return {
        "method": EnumProperty(
            name="Method",
            items=METHOD_ITEMS,
            default=_D.method,
            update=compat.update_callback(_param_edited),
        ),
        "estimate_noise": BoolProperty(
            name="Estimate Noise",
            default=_D.noise_m is None,
            description="Estimate the measurement noise from the take itself",
            update=compat.update_callback(_param_edited),
        ),
        "noise_m": _float(
            "Noise",
            "Measurement noise: standard deviation of each axis",
            0.0052,
            "LENGTH",
            1e-7,
            1.0,
            0.05,
            0.01,
            5,
        ),
        "adapt_window_s": _float(
            "Adapt",
            "Adapt window: blocks over which the smoothing adapts to the motion "
            "(0: one smoothing for the whole take)",
            _D.adapt_window_s,
            "TIME_ABSOLUTE",
            0.0,
            60.0,
            5.0,
            10,
            2,
        ),
        "pop_min_offset_m": _float(
            "Min Pop",
            "Smallest pop offset: the smallest one-frame displacement repaired as a pop",
            _D.pop_min_offset_m,
            "LENGTH",
            0.0,
            10.0,
            0.1,
            0.1,
            4,
        ),
        "swap_min_offset_m": _float(
            "Min Swap",
            "Smallest swap offset: the smallest marker-swap (multi-frame) displacement repaired",
            _D.swap_min_offset_m,
            "LENGTH",
            0.0,
            10.0,
            0.1,
            0.1,
            4,
        ),
        "outlier_max_segment_s": _float(
            "Max Swap",
            "Longest swap: the longest displaced segment searched for",
            _D.outlier_max_segment_s,
            "TIME_ABSOLUTE",
            0.0,
            10.0,
            3.0,
            10,
            2,
        ),
        "outlier_false_alarm": EnumProperty(
            name="False Alarm",
            description="False-alarm rate: probability that noise alone is taken for a "
            "displaced segment",
            items=FALSE_ALARM_ITEMS,
            default=false_alarm_item(_D.outlier_false_alarm),
            update=compat.update_callback(_param_edited),
        ),
        "bridge_max_s": _float(
            "Bridge",
            "Bridge up to: displaced segments up to this long are left out and bridged; "
            "longer ones keep their frames with a fitted offset",
            _D.bridge_max_s,
            "TIME_ABSOLUTE",
            0.0,
            10.0,
            1.0,
            1,
            3,
        ),
        "holds_are_dropouts": BoolProperty(
            name="Holds Are Gaps",
            default=_D.holds_are_dropouts,
            description="Holds are dropouts: frames exactly repeating the previous one are "
            "treated as missing",
            update=compat.update_callback(_param_edited),
        ),
        "velocity_limit_m_s": _float(
            "Speed Limit",
            "Velocity limit V1 of the paper's error-point rejection",
            _D.velocity_limit_m_s,
            "VELOCITY",
            1e-6,
            1e3,
            10.0,
            10,
            3,
        ),
        "wavelet": StringProperty(
            name="Wavelet",
            default=_D.wavelet,
            description="PyWavelets discrete wavelet name",
            update=compat.update_callback(_param_edited),
        ),
        "wavelet_levels": IntProperty(
            name="Levels",
            description="Wavelet decomposition levels",
            default=_D.wavelet_levels,
            min=1,
            max=12,
            update=compat.update_callback(_param_edited),
        ),
        "wavelet_mode": StringProperty(
            name="Extension",
            default=_D.wavelet_mode,
            description="Wavelet mode: PyWavelets signal extension mode",
            update=compat.update_callback(_param_edited),
        ),
        "threshold_scale": _float(
            "Threshold",
            "Threshold scale: multiplier of the universal threshold",
            _D.threshold_scale,
            "NONE",
            0.0,
            100.0,
            5.0,
            10,
            3,
        ),
        "kalman_jerk_variance": _float(
            "Jerk Q",
            "Jerk variance Q of the Kalman filter, (m/s^3)^2",
            _D.kalman_jerk_variance,
            "NONE",
            1e-12,
            1e12,
            1e4,
            100,
            2,
        ),
        "kalman_noise_m": _float(
            "Noise",
            "Measurement noise of the Kalman filter (R is its square)",
            _D.kalman_noise_m,
            "LENGTH",
            1e-9,
            10.0,
            0.1,
            0.01,
            5,
        ),
        "weak_tracking": _float(
            "Beta",
            "Weak-tracking gain factor beta",
            _D.weak_tracking,
            "NONE",
            1e-6,
            1.0,
            1.0,
            1,
            3,
        ),
        "use_wavelet_acceleration": BoolProperty(
            name="Wavelet Accel",
            description="Wavelet acceleration: substitute the wavelet-denoised acceleration "
            "into the filter's state",
            default=_D.use_wavelet_acceleration,
            update=compat.update_callback(_param_edited),
        ),
    }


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
            description="The take's frame rate, Hz; 0: the scene's (Output Properties > Frame "
            "Rate). Blender keeps no frame rate per action: set it for a take of another rate",
            default=0.0,
            min=0.0,
            max=1000.0,
            soft_max=240.0,
            step=100,
            precision=3,
        ),
        "bones": StringProperty(
            name="Bones",
            default="",
            description="Comma-separated bones to clean; empty: the root and hip/pelvis bones",
        ),
    }


PARAM_NAMES = tuple(param_properties())


def preset_params(preset: str) -> Params:
    """Core ``Params`` of a bundled preset ('DEFAULT' or 'PAPER2016')."""
    return Params.paper2016() if preset == "PAPER2016" else Params()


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
        for name in ("unit", "fps", "bones", *PARAM_NAMES, "preset"):
            setattr(dst, name, getattr(src, name))
    finally:
        _applying = was


def bones_list(text: str) -> list[str]:
    return [b.strip() for b in text.split(",") if b.strip()]


class MOCAP_CLEAN_PG_settings(bpy.types.PropertyGroup):
    """Scene-level cleaning settings shown in the sidebar."""

    __annotations__ = {**common_properties(), **param_properties()}


class MOCAP_CLEAN_PG_bone_report(bpy.types.PropertyGroup):
    bone: StringProperty(name="Bone")
    noise_mm: FloatVectorProperty(name="Noise (mm)", size=3)
    frames: IntProperty(name="Frames")
    frames_repaired: IntProperty(name="Frames Repaired")
    largest_correction_mm: FloatProperty(name="Largest Correction (mm)")
    jerk_before: FloatProperty(name="RMS Jerk Before (m/s^3)")
    jerk_after: FloatProperty(name="RMS Jerk After (m/s^3)")
    segments: IntProperty(name="Swaps/Pops Found")
    frames_kept_raw: IntProperty(name="Frames Kept Raw")
    warnings: StringProperty(name="Warnings", description="What to check, one per line")
    notes: StringProperty(name="Notes", description="How the take was treated, one per line")


class MOCAP_CLEAN_PG_object(bpy.types.PropertyGroup):
    """Per-armature state: the raw copy, the working action and the last report."""

    raw_action: PointerProperty(
        name="Raw Take",
        type=bpy.types.Action,
        description="Untouched copy of the take, kept with a fake user",
    )
    clean_action: PointerProperty(name="Cleaned Take", type=bpy.types.Action)
    showing_raw: BoolProperty(name="Showing Raw", default=False)
    reports: CollectionProperty(type=MOCAP_CLEAN_PG_bone_report)
    unit_note: StringProperty(name="Unit")
    timing_note: StringProperty(name="Timing")
    summary: StringProperty(name="Summary")


CLASSES = (MOCAP_CLEAN_PG_settings, MOCAP_CLEAN_PG_bone_report, MOCAP_CLEAN_PG_object)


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
