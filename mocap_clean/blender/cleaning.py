"""Cleaning an armature's hip curves: gather, one core call, write back; revert; A/B swap.

Non-destructive design: the first Clean copies the object's action to ``<name>.raw`` (fake
user, so it survives saving) and remembers both actions on the object. Every Clean reads the
raw copy and bakes into the working action, so cleaning twice gives identical keys, and Revert
copies the raw keys back bit for bit. Nothing is changed until every check has passed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..core import MIN_FRAMES, CleanReport, Params
from ..take.body import clean_locations
from ..take.pipeline import bone_summary
from . import compat, fcurve_io, rig
from .rig import RigError

_GRID_TOL = 1e-3  # frames: keys closer than this to a uniform grid are on it


class CleanError(RigError):
    """A clean that cannot be done; the message says why. Nothing was changed."""


@dataclass
class BoneResult:
    bone: str
    report: CleanReport
    raw_world: np.ndarray  # (N, 3) m
    clean_world: np.ndarray  # (N, 3) m
    clean_acc: np.ndarray  # (N, 3) m/s^2


@dataclass
class ObjectResult:
    name: str
    bones: list[BoneResult]
    unit_note: str
    timing_note: str
    warnings: list[str] = field(default_factory=list)

    def summary(self) -> str:
        parts = []
        for b in self.bones:
            r = b.report
            parts.append(
                f"{b.bone}: noise {max(r.noise_mm):.2f} mm, {r.frames_repaired} frames repaired, "
                f"max correction {r.largest_correction_mm:.1f} mm, jerk /{r.jerk_reduction:.1f}"
            )
        return f"{self.name}: " + "; ".join(parts)


def _state(obj):
    return obj.mocap_clean


def working_action(obj):
    """The action Clean writes to: the assigned one, or the clean one while raw is shown."""
    st = _state(obj)
    if st.showing_raw and st.clean_action is not None:
        return st.clean_action
    return compat.assigned_action(obj)


def _forget_other_take(obj) -> str | None:
    """A different action was assigned since the last clean: it is a new take, with no raw
    copy yet. (The old raw copy stays in the file, with its fake user.) Returns the name of
    the old raw copy when that happened."""
    st = _state(obj)
    current = compat.assigned_action(obj)
    if st.raw_action is not None and current not in (st.raw_action, st.clean_action):
        old = st.raw_action.name
        st.raw_action = None
        st.clean_action = None
        st.showing_raw = False
        st.reports.clear()
        st.rotation_reports.clear()
        st.summary = ""
        return old
    return None


def _not_cleaned(obj, forgotten: str | None, what: str) -> CleanError:
    current = compat.assigned_action(obj)
    if forgotten is not None:
        return CleanError(
            f"{obj.name}: its action {current.name if current else '(none)'} was assigned after "
            f"the last clean, so it has no raw copy yet ({forgotten}, the earlier take's, is "
            f"kept in the file): clean it first"
        )
    return CleanError(f"{obj.name} has not been cleaned: {what}")


def _check_object(obj) -> None:
    if obj is None:
        raise CleanError("no active object: select an armature with an imported take")
    if obj.type != "ARMATURE":
        raise CleanError(f"{obj.name} is a {obj.type.lower()}, not an armature")
    if obj.animation_data is None or compat.assigned_action(obj) is None:
        raise CleanError(f"{obj.name} has no animation (no action assigned)")
    action = working_action(obj)
    if not compat.action_is_editable(action):
        raise CleanError(f"action {action.name} is linked from a library and cannot be edited")
    if obj.library is not None:
        raise CleanError(f"{obj.name} is linked from a library and cannot be edited")


def sample_grid(keyed: list[np.ndarray]) -> tuple[np.ndarray, float, str]:
    """Frames to sample, their step in frames, and a note, from the curves' key frames.

    Keys on one uniform grid (a key on every frame, or on fractional frames with BVH
    ``use_fps_scale``) are used as they are; otherwise (key-reduced curves, different key
    counts per axis) every whole frame from the first key to the last.
    """
    first = min(k[0] for k in keyed)
    last = max(k[-1] for k in keyed)
    ref = keyed[0]
    if len(ref) > 1:
        step = float(ref[-1] - ref[0]) / (len(ref) - 1)
        if 0 < step <= 1.0 + _GRID_TOL:
            grid = ref[0] + step * np.arange(len(ref))
            same = all(len(k) == len(grid) and np.abs(k - grid).max() <= _GRID_TOL for k in keyed)
            if same:
                note = (
                    "keys on every frame"
                    if abs(step - 1) <= _GRID_TOL
                    else (f"keys every {step:.4g} frames")
                )
                return ref.copy(), step, note
    start, stop = math.ceil(first - _GRID_TOL), math.floor(last + _GRID_TOL)
    frames = np.arange(start, stop + 1, dtype=np.float64)
    counts = "/".join(str(len(k)) for k in keyed)
    return frames, 1.0, f"resampled at every frame {start}-{stop} (keys per axis {counts})"


def _read_bone(obj, curves: list, keys: list, frames: np.ndarray, bone: str) -> np.ndarray:
    """(N, 3) location values; an axis without a curve keeps the pose bone's value."""
    loc = np.empty((len(frames), 3))
    pose = obj.pose.bones[bone]
    for i, (fc, k) in enumerate(zip(curves, keys, strict=True)):
        if fc is None:
            loc[:, i] = pose.location[i]
            continue
        if fc.lock:
            raise CleanError(f"{fc.data_path}[{i}] is locked: unlock it to clean")
        loc[:, i] = fcurve_io.sample(fc, frames, k)
    if not np.isfinite(loc).all():
        raise CleanError(f"{obj.name}: bone {bone} has NaN or infinite location keys")
    return loc


def clean_armature(
    obj,
    scene,
    params: Params,
    unit: str = "AUTO",
    bones=(),
    fps: float = 0.0,
    keep_first: dict[str, int] | None = None,
) -> ObjectResult:
    """Clean the hip of one armature in place (see the module docstring).

    Parameters
    ----------
    obj : bpy.types.Object
    scene : bpy.types.Scene
        For the frame rate (fps / fps_base) and the unit scale.
    params : Params
        Core parameters, physical units.
    unit : str
        'AUTO', 'SCENE' or a key of :data:`rig.UNIT_METRES`.
    bones : sequence of str
        Bones to clean; empty: the root and hip/pelvis bones with location curves.
    fps : float
        The take's frame rate, Hz; 0: the scene's. (Takes of different rates can sit in one
        scene: Blender keeps no frame rate per action.)
    keep_first : dict, optional
        Leading frames kept as captured per bone (Clean Bones: the reference pose its
        rotations kept; :func:`mocap_clean.take.body.location_keep_first`).

    Location axes whose pose bone has the axis locked, or whose curve is muted, are left as
    they are (their raw values still inform the 3-D clean); the result says so.

    Raises
    ------
    CleanError, RigError
        With a message for the user; nothing has been changed.
    """
    _check_object(obj)
    _forget_other_take(obj)
    st = _state(obj)
    target_action = working_action(obj)
    source_action = st.raw_action if st.raw_action is not None else target_action
    source = compat.fcurve_container(obj, source_action)
    target = compat.fcurve_container(obj, target_action)
    if source is None or target is None:
        raise CleanError(f"{obj.name}: its action has no F-curves for this object")
    curves = rig.location_curves(source)
    names = rig.choose_bones(obj, curves, [b.strip() for b in bones if b.strip()])
    target_curves = rig.location_curves(target)
    for bone in names:
        for fc in target_curves.get(bone, []):
            if fc is not None and fc.lock:
                raise CleanError(f"{fc.data_path}[{fc.array_index}] is locked: unlock it to clean")
    scene_fps = scene.render.fps / scene.render.fps_base
    fps_note = "the scene's" if not fps else "set for the clean"
    fps = float(fps) if fps else scene_fps
    m_per_bu, unit_note = rig.metres_per_unit(obj, scene, unit)
    skipped: dict[str, list[str]] = {}
    for bone in names:
        pb = obj.pose.bones[bone]
        for i, fc in enumerate(curves[bone]):
            if pb.lock_location[i]:
                skipped.setdefault(bone, []).append(f"{'XYZ'[i]} (locked)")
            elif fc is not None and fc.mute:
                skipped.setdefault(bone, []).append(f"{'XYZ'[i]} (muted curve)")
    names = [b for b in names if len(skipped.get(b, ())) < 3]
    if not names:
        raise CleanError(
            f"{obj.name}: every location axis of {', '.join(skipped)} is locked or muted: "
            "nothing to clean (unlock or unmute an axis)"
        )

    # gather everything first: any error below leaves the file untouched
    gathered = []
    for bone in names:
        keys = [fcurve_io.key_frames_values(fc) if fc else None for fc in curves[bone]]
        frames, step, timing = sample_grid([k[0] for k in keys if k is not None])
        if len(frames) < MIN_FRAMES:
            raise CleanError(
                f"{obj.name}: bone {bone} has {len(frames)} frames; at least {MIN_FRAMES} needed"
            )
        loc = _read_bone(obj, curves[bone], keys, frames, bone)
        space = rig.bone_space(obj, bone, m_per_bu)
        gathered.append((bone, frames, step, timing, space, space.to_world(loc)))

    results: list[BoneResult] = []
    baked = []
    # bones sharing a grid are cleaned in one vectorised core call
    groups: dict[tuple, list[int]] = {}
    for i, (_, frames, step, *_rest) in enumerate(gathered):
        groups.setdefault((len(frames), float(frames[0]), step), []).append(i)
    for (_, _, step), idx in groups.items():
        world = np.stack([gathered[i][5] for i in idx])
        keep = [(keep_first or {}).get(gathered[i][0], 0) for i in idx]
        out = clean_locations(world, fps / step, params, keep)
        for j, i in enumerate(idx):
            bone, frames, _, _, space, _ = gathered[i]
            baked.append((bone, frames, space.to_local(out.position[j])))
            results.append(
                BoneResult(bone, out.report[j], world[j], out.position[j], out.acceleration[j])
            )

    ensure_raw_copy(obj, target_action)
    path_curves = rig.location_curves(target)
    for bone, frames, local in baked:
        existing = path_curves.get(bone, [None, None, None])
        keep = {s.split()[0] for s in skipped.get(bone, ())}
        for i in range(3):
            if "XYZ"[i] in keep:
                continue
            fc = existing[i] or compat.new_fcurve(target, rig.location_path(bone), i, bone)
            fcurve_io.write_baked(fc, frames, local[:, i])
    timing = "; ".join(dict.fromkeys(g[3] for g in gathered))
    warnings = [f"{obj.name} {b.bone}: {w}" for b in results for w in b.report.warnings]
    warnings += [
        f"{obj.name} {bone}: location {', '.join(axes)} left as it was"
        for bone, axes in skipped.items()
    ]
    result = ObjectResult(obj.name, results, unit_note, timing, warnings)
    _store_report(obj, result, fps, fps_note, skipped)
    return result


def ensure_raw_copy(obj, target_action) -> None:
    """Before the first change to a take: keep it as ``<action>.raw`` (fake user)."""
    st = _state(obj)
    if st.raw_action is None:
        raw = target_action.copy()
        raw.name = target_action.name + ".raw"
        raw.use_fake_user = True
        st.raw_action = raw
        st.clean_action = target_action


def _store_report(obj, result: ObjectResult, fps: float, fps_note: str, skipped: dict) -> None:
    st = _state(obj)
    st.reports.clear()
    for b in result.bones:
        item = st.reports.add()
        summary = bone_summary(b.report)  # the same summary the batch report gives
        item.bone = b.bone
        for key in ("noise_mm", "frames", "frames_repaired", "largest_correction_mm"):
            setattr(item, key, summary[key])
        item.jerk_before, item.jerk_after = summary["jerk_before"], summary["jerk_after"]
        item.segments = len(summary["segments"])
        item.frames_kept_raw = summary["frames_kept_raw"]
        item.warnings = "\n".join(summary["warnings"])
        item.notes = "\n".join(
            [*summary["notes"], *(f"location {a} left as it was" for a in skipped.get(b.bone, ()))]
        )
    st.unit_note = result.unit_note
    st.timing_note = f"{result.timing_note}; cleaned at {fps:g} fps ({fps_note})"
    st.summary = result.summary()


def revert(obj) -> list[str]:
    """Put the raw keys of the cleaned bones back, bit for bit. Returns the bones restored."""
    if obj is None or obj.type != "ARMATURE":
        raise CleanError("select an armature that was cleaned")
    forgotten = _forget_other_take(obj)
    st = _state(obj)
    if st.raw_action is None:
        raise _not_cleaned(obj, forgotten, "nothing to revert")
    target_action = working_action(obj)
    if not compat.action_is_editable(target_action):
        raise CleanError(f"action {target_action.name} is linked and cannot be edited")
    raw = compat.fcurve_container(obj, st.raw_action)
    target = compat.fcurve_container(obj, target_action)
    bones = [r.bone for r in st.reports] or (
        [] if len(st.rotation_reports) else list(rig.location_curves(raw))
    )
    raw_curves = rig.location_curves(raw)
    tgt_curves = rig.location_curves(target)
    for bone in bones:
        src = raw_curves.get(bone, [None, None, None])
        dst = tgt_curves.get(bone, [None, None, None])
        for i in range(3):
            if src[i] is None:
                if dst[i] is not None:  # an axis Clean created
                    target.fcurves.remove(dst[i])
                continue
            fc = dst[i] or compat.new_fcurve(target, rig.location_path(bone), i, bone)
            fcurve_io.restore(fc, fcurve_io.snapshot(src[i]))
    # rotation curves (Clean Bones changes them in place, never adds any)
    for src in raw.fcurves:
        if rig.is_rotation_path(src.data_path):
            dst = target.fcurves.find(src.data_path, index=src.array_index)
            if dst is not None:
                fcurve_io.restore(dst, fcurve_io.snapshot(src))
    st.reports.clear()
    st.rotation_reports.clear()
    st.summary = ""
    return bones


def show_raw(obj, raw: bool) -> None:
    """Assign the raw copy (``raw=True``) or the cleaned action, for an A/B look."""
    forgotten = _forget_other_take(obj)
    st = _state(obj)
    if st.raw_action is None or st.clean_action is None:
        raise _not_cleaned(obj, forgotten, "there is no raw copy to show")
    adt = obj.animation_data
    if adt.use_tweak_mode:  # the tweaked strip's action is assigned, read-only
        raise CleanError(
            f"{obj.name} is in NLA tweak mode (editing a strip's action): leave tweak mode "
            "(Tab in the NLA Editor) to show the raw or the clean take"
        )
    compat.assign_action(obj, st.raw_action if raw else st.clean_action)
    st.showing_raw = raw
