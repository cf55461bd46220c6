"""Blender properties: the cleaning settings (mirroring core ``Params``) and per-object state.

The settings live on the scene (``scene.mocap_clean``) for the sidebar, and the same
properties are declared on the Clean operator for its redo panel; both are generated from one
table so they cannot drift from the core's fields and defaults.
"""

from __future__ import annotations

import dataclasses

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
    )


def param_properties() -> dict:
    """RNA properties for every core parameter, defaults from ``Params()``.

    Lengths and speeds are stored in metres and m/s (Blender's unit display scales them by
    the scene's Unit Scale, like every length in Blender).
    """
    return {
        "method": EnumProperty(name="Method", items=METHOD_ITEMS, default=_D.method),
        "estimate_noise": BoolProperty(
            name="Estimate Noise",
            default=_D.noise_m is None,
            description="Estimate the measurement noise from the take itself",
        ),
        "noise_m": _float(
            "Noise",
            "Measurement noise (standard deviation per axis)",
            0.0052,
            "LENGTH",
            1e-7,
            1.0,
            0.05,
            0.01,
            5,
        ),
        "adapt_window_s": _float(
            "Adapt Window",
            "Blocks over which the smoothing adapts to the "
            "motion (0: one smoothing for the whole take)",
            _D.adapt_window_s,
            "TIME_ABSOLUTE",
            0.0,
            60.0,
            5.0,
            10,
            2,
        ),
        "pop_min_offset_m": _float(
            "Min Pop Offset",
            "Smallest one-frame pop that is repaired",
            _D.pop_min_offset_m,
            "LENGTH",
            0.0,
            10.0,
            0.1,
            0.1,
            4,
        ),
        "swap_min_offset_m": _float(
            "Min Swap Offset",
            "Smallest marker-swap (multi-frame) displacement that is repaired",
            _D.swap_min_offset_m,
            "LENGTH",
            0.0,
            10.0,
            0.1,
            0.1,
            4,
        ),
        "outlier_max_segment_s": _float(
            "Max Swap Length",
            "Longest displaced segment searched",
            _D.outlier_max_segment_s,
            "TIME_ABSOLUTE",
            0.0,
            10.0,
            3.0,
            10,
            2,
        ),
        "outlier_false_alarm": _float(
            "False Alarm Rate",
            "Probability that noise alone is taken for a displaced segment",
            _D.outlier_false_alarm,
            "NONE",
            1e-15,
            0.01,
            1e-3,
            1,
            9,
        ),
        "bridge_max_s": _float(
            "Bridge Up To",
            "Displaced segments up to this long are left out "
            "and bridged; longer ones keep their frames with a fitted offset",
            _D.bridge_max_s,
            "TIME_ABSOLUTE",
            0.0,
            10.0,
            1.0,
            1,
            3,
        ),
        "holds_are_dropouts": BoolProperty(
            name="Holds Are Dropouts",
            default=_D.holds_are_dropouts,
            description="Frames exactly repeating the previous one are treated as missing",
        ),
        "velocity_limit_m_s": _float(
            "Velocity Limit",
            "V1 of the paper's error-point rejection",
            _D.velocity_limit_m_s,
            "VELOCITY",
            1e-6,
            1e3,
            10.0,
            10,
            3,
        ),
        "wavelet": StringProperty(
            name="Wavelet", default=_D.wavelet, description="PyWavelets discrete wavelet name"
        ),
        "wavelet_levels": IntProperty(
            name="Wavelet Levels", default=_D.wavelet_levels, min=1, max=12
        ),
        "wavelet_mode": StringProperty(
            name="Wavelet Mode",
            default=_D.wavelet_mode,
            description="PyWavelets signal extension mode",
        ),
        "threshold_scale": _float(
            "Threshold Scale",
            "Multiplier of the universal threshold",
            _D.threshold_scale,
            "NONE",
            0.0,
            100.0,
            5.0,
            10,
            3,
        ),
        "kalman_jerk_variance": _float(
            "Jerk Variance",
            "Q of the Kalman filter, (m/s^3)^2",
            _D.kalman_jerk_variance,
            "NONE",
            1e-12,
            1e12,
            1e4,
            100,
            2,
        ),
        "kalman_noise_m": _float(
            "Measurement Noise",
            "R = this squared",
            _D.kalman_noise_m,
            "LENGTH",
            1e-9,
            10.0,
            0.1,
            0.01,
            5,
        ),
        "weak_tracking": _float(
            "Weak Tracking", "Gain factor beta", _D.weak_tracking, "NONE", 1e-6, 1.0, 1.0, 1, 3
        ),
        "use_wavelet_acceleration": BoolProperty(
            name="Wavelet Acceleration", default=_D.use_wavelet_acceleration
        ),
    }


def common_properties() -> dict:
    return {
        "preset": EnumProperty(name="Preset", items=PRESET_ITEMS, default="DEFAULT"),
        "unit": EnumProperty(name="Take Unit", items=UNIT_ITEMS, default="AUTO"),
        "bones": StringProperty(
            name="Bones",
            default="",
            description="Comma-separated bones to clean; empty: the root and hip/pelvis bones",
        ),
    }


PARAM_NAMES = tuple(param_properties())


def params_from(props) -> Params:
    """Core ``Params`` for a preset, or from the properties for 'CUSTOM'."""
    if props.preset == "DEFAULT":
        return Params()
    if props.preset == "PAPER2016":
        return Params.paper2016()
    values = {}
    for f in dataclasses.fields(Params):
        if f.name == "noise_m":
            values["noise_m"] = None if props.estimate_noise else props.noise_m
        else:
            values[f.name] = getattr(props, f.name)
    return Params(**values)


def write_params(props, params: Params) -> None:
    """Show ``params`` in the properties (the redo panel then starts Custom from them)."""
    for f in dataclasses.fields(Params):
        value = getattr(params, f.name)
        if f.name == "noise_m":
            props.estimate_noise = value is None
            if value is not None:
                props.noise_m = value
        else:
            setattr(props, f.name, value)


def copy_settings(src, dst) -> None:
    for name in ("preset", "unit", "bones", *PARAM_NAMES):
        setattr(dst, name, getattr(src, name))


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
