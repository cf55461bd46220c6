"""Cleaning bones' rotation curves (Clean Rotations): each bone in its own rotation mode.

Euler curves (any order) and quaternion curves are read on their frame grid, cleaned by
:func:`mocap_clean.core.clean_rotations` (continuity, pops, zero-lag smoothing, noise from the
take) and baked back in the same mode. Like Clean Hip, the first change keeps the take as
``<action>.raw`` and every clean reads from it; Revert restores it. Bones in AXIS_ANGLE mode,
and bones whose rotation is locked or whose rotation curves are muted or locked, are left as
they are, and the report says so.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core import MIN_FRAMES, clean_rotations
from ..core.rotations import RotationReport
from . import cleaning, compat, fcurve_io, rig
from .cleaning import CleanError


@dataclass
class RotationsResult:
    name: str
    bones: list[tuple[str, str, RotationReport]]  # (bone, rotation mode, report), worst first
    skipped: list[str] = field(default_factory=list)

    def summary(self) -> str:
        if not self.bones:
            return f"{self.name}: no rotation cleaned"
        worst = self.bones[0]
        repaired = sum(r.frames_repaired for _, _, r in self.bones)
        return (
            f"{self.name}: {len(self.bones)} bones' rotations cleaned, {repaired} frames "
            f"repaired; largest correction {worst[2].largest_correction_deg:.1f} degrees "
            f"({worst[0]})"
        )


def _skip_reason(pb, curves) -> str | None:
    if pb.rotation_mode == "AXIS_ANGLE":
        return "axis-angle rotation (not cleaned yet: switch it to quaternion)"
    if any(curves) and not all(curves):
        return "rotation curves missing on some channels"
    if not any(curves):
        return None  # nothing animated: not a candidate at all
    locks = [*pb.lock_rotation] + ([pb.lock_rotation_w] if len(curves) == 4 else [])
    if any(locks):
        return "rotation locked"
    if any(fc.mute or fc.lock for fc in curves):
        return "rotation curves muted or locked"
    return None


def clean_bone_rotations(obj, scene, bones=(), fps: float = 0.0) -> RotationsResult:
    """Clean the rotation curves of ``bones`` (empty: every bone with rotation curves).

    Raises
    ------
    CleanError
        With a message; nothing has been changed.
    """
    cleaning._check_object(obj)
    cleaning._forget_other_take(obj)
    st = obj.mocap_clean
    target_action = cleaning.working_action(obj)
    source_action = st.raw_action if st.raw_action is not None else target_action
    source = compat.fcurve_container(obj, source_action)
    target = compat.fcurve_container(obj, target_action)
    if source is None or target is None:
        raise CleanError(f"{obj.name}: its action has no F-curves for this object")
    names = list(bones) or [pb.name for pb in obj.pose.bones]
    missing = [b for b in names if b not in obj.pose.bones]
    if missing:
        raise CleanError(f"{obj.name}: no bone named {', '.join(missing)}")
    fps = float(fps) if fps else scene.render.fps / scene.render.fps_base

    # gather everything first: any error below leaves the file untouched
    jobs, skipped = [], []
    for name in names:
        pb = obj.pose.bones[name]
        mode = pb.rotation_mode
        prop, curves = rig.rotation_curves(source, name, mode)
        why = _skip_reason(pb, curves)
        if why:
            skipped.append(f"{name}: {why}")
            continue
        if not any(curves):
            continue
        keys = [fcurve_io.key_frames_values(fc) for fc in curves]
        frames, _, _ = cleaning.sample_grid([k[0] for k in keys])
        if len(frames) < MIN_FRAMES:
            skipped.append(f"{name}: {len(frames)} frames, at least {MIN_FRAMES} needed")
            continue
        values = np.stack(
            [fcurve_io.sample(fc, frames, k) for fc, k in zip(curves, keys, strict=True)], axis=1
        )
        if not np.isfinite(values).all():
            raise CleanError(f"{obj.name}: bone {name} has NaN or infinite rotation keys")
        jobs.append((name, mode, prop, frames, values))
    if not jobs:
        raise CleanError(
            f"{obj.name}: no bone rotation to clean"
            + (f" ({'; '.join(skipped)})" if skipped else " (no rotation curves)")
        )
    results = []
    for name, mode, prop, frames, values in jobs:
        if mode == "QUATERNION":
            res = clean_rotations(values, fps, representation="quaternion")
        else:
            res = clean_rotations(values, fps, representation="euler", order=mode)
        results.append((name, mode, prop, frames, res))

    cleaning.ensure_raw_copy(obj, target_action)
    for name, mode, _prop, frames, res in results:
        _, out_curves = rig.rotation_curves(target, name, mode)
        for i, fc in enumerate(out_curves):
            fcurve_io.write_baked(fc, frames, res.rotations[:, i])
    ordered = sorted(results, key=lambda r: -r[4].report.largest_correction_deg)
    result = RotationsResult(obj.name, [(n, m, r.report) for n, m, _, _, r in ordered], skipped)
    st.rotation_reports.clear()
    for bone, mode, rep in result.bones:
        item = st.rotation_reports.add()
        item.bone, item.mode = bone, mode
        item.noise_deg = rep.noise_deg
        item.frames_repaired = rep.frames_repaired
        item.largest_correction_deg = rep.largest_correction_deg
    st.rotation_note = result.summary()
    return result
