"""Reduce Keys: after a clean, the baked curves of the cleaned bones get few Bezier keys.

Only curves that are still a bake (one key per frame step, as Clean wrote them) are reduced,
always from those dense keys, so the tolerance is measured against the cleaned take itself;
a curve reduced before is left alone (clean again to reduce with another tolerance). The
tolerances are converted to each curve's units: mm through the bone's world mapping, degrees
per rotation channel by :data:`~mocap_clean.core.keys.ROTATION_CHANNEL_SHARE`. The worst
error is then measured on every frame, on the bone as a whole (its world distance, the angle
between its rotations), from the reduced curves as Blender evaluates them. Revert still puts
the raw take back; the reduction is undoable like any operator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..core.keys import ROTATION_CHANNEL_SHARE, KeyTolerance, reduce_curves
from ..core.rotations import as_quaternions, quat_conj, quat_log, quat_mul
from ..take.body import rotation_representation
from . import compat, fcurve_io, rig
from .cleaning import Changes, CleanError, working_action


@dataclass
class KeysResult:
    name: str
    keys_before: int = 0
    keys_after: int = 0
    worst_mm: float = 0.0
    worst_deg: float = 0.0
    curves: int = 0
    left: list[str] = field(default_factory=list)

    def summary(self) -> str:
        if not self.curves:
            return f"{self.name}: no baked curve to reduce"
        ratio = self.keys_before / max(self.keys_after, 1)
        return (
            f"{self.name}: {self.curves} curves, keys {self.keys_before} -> {self.keys_after} "
            f"({ratio:.1f}x fewer); worst error {self.worst_mm:.2f} mm, {self.worst_deg:.2f} deg"
        )


def _dense(fc) -> tuple[np.ndarray, np.ndarray] | None:
    """The keys of a curve that is still a bake (linear keys on an even grid), else None."""
    kf, kv = fcurve_io.key_frames_values(fc)
    if len(kf) < 3 or not fcurve_io.is_linear(fc):
        return None
    steps = np.diff(kf)
    if np.abs(steps - steps[0]).max() > 1e-3 * steps[0]:
        return None
    return kf, kv


def _write(fc, curve) -> None:
    """Replace the curve's keys by the reduced ones (bulk): Bezier, aligned handles."""
    k = len(curve.frames)
    kp = fc.keyframe_points
    kp.clear()
    kp.add(k)
    left, right = curve.handles()
    kp.foreach_set("co", np.stack([curve.frames, curve.values], 1).astype(np.float32).ravel())
    kp.foreach_set("handle_left", left.astype(np.float32).ravel())
    kp.foreach_set("handle_right", right.astype(np.float32).ravel())
    kp.foreach_set("interpolation", np.full(k, compat.BEZIER, np.int32))
    kp.foreach_set("handle_left_type", np.full(k, compat.HANDLE_ALIGNED, np.int32))
    kp.foreach_set("handle_right_type", np.full(k, compat.HANDLE_ALIGNED, np.int32))
    fc.update()


def reduce_object_keys(obj, scene, tolerance: KeyTolerance, unit: str = "AUTO") -> KeysResult:
    """Reduce the baked curves of the bones the last cleans of ``obj`` cleaned.

    Raises
    ------
    CleanError
        Nothing cleaned yet, or the working action cannot be edited.
    """
    st = obj.mocap_clean
    if st.raw_action is None or not (len(st.reports) or len(st.rotation_reports)):
        raise CleanError(f"{obj.name}: not cleaned yet: Clean first, then reduce the keys")
    if st.showing_raw:
        raise CleanError(f"{obj.name}: showing the raw take: Show Clean first")
    action = working_action(obj)
    if not compat.action_is_editable(action):
        raise CleanError(f"{obj.name}: the action {action.name} is linked or locked")
    cont = compat.fcurve_container(obj, action)
    result = KeysResult(obj.name)
    jobs = []  # (bone, kind, mode, curves, their dense keys, per-channel tolerance, space)
    loc_curves = rig.location_curves(cont)
    m_per_bu = rig.metres_per_unit(obj, scene, unit)[0] if len(st.reports) else 1.0
    for item in st.reports:
        curves = [fc for fc in loc_curves.get(item.bone, []) if fc is not None]
        dense = [_dense(fc) for fc in curves]
        # (a locked or muted axis is left as it is below, bake or not)
        if not curves or any(
            d is None and not (fc.lock or fc.mute) for d, fc in zip(dense, curves, strict=True)
        ):
            result.left.append(f"{item.bone} location: not a bake (reduced before?)")
            continue
        space = rig.bone_space(obj, item.bone, m_per_bu)
        # a location error e per channel moves the bone by at most sqrt(3) |A| e metres
        gain = m_per_bu * float(np.linalg.norm(space.a, 2)) * math.sqrt(3.0)
        tol = tolerance.location_mm * 1e-3 / gain
        jobs.append((item.bone, "location", None, curves, dense, tol, space))
    for item in st.rotation_reports:
        mode = item.mode
        curves = rig.rotation_curves(cont, item.bone, mode)
        dense = [_dense(fc) if fc is not None else None for fc in curves]
        if not curves or any(d is None for d in dense):
            result.left.append(f"{item.bone} rotation: not a bake (reduced before?)")
            continue
        rep = rotation_representation(mode)[0]
        tol = math.radians(tolerance.rotation_deg) * ROTATION_CHANNEL_SHARE[rep]
        jobs.append((item.bone, "rotation", mode, curves, dense, tol, None))
    changes = Changes(obj, cont)  # Revert puts back what the cleans and this changed
    for bone, kind, mode, curves, dense, tol, space in jobs:
        # a locked or muted curve is the animator's to keep: the cleans leave it (a bone's
        # rotation whole, a location axis alone) and so does this (torture run 20: a locked
        # hip axis Clean Hip had left went from 200 keys to 22)
        held = [bool(fc.lock or fc.mute) for fc in curves]
        if all(held) or (kind == "rotation" and any(held)):
            result.left.append(f"{bone} {kind}: curves muted or locked")
            continue
        if any(held):
            axes = ", ".join("XYZ"[fc.array_index] for fc, h in zip(curves, held, strict=True) if h)
            result.left.append(f"{bone} {kind} {axes}: muted or locked")
            # its values where the others have keys, for the error of the bone's position
            at = next(d[0] for d, h in zip(dense, held, strict=True) if not h)
            dense = [
                d if d is not None else (at, fcurve_io.sample(fc, at))
                for d, fc in zip(dense, curves, strict=True)
            ]
        frames = dense[0][0]
        if any(len(d[0]) != len(frames) or np.any(d[0] != frames) for d in dense):
            result.left.append(f"{bone} {kind}: its channels are on different frames")
            continue
        values = np.stack([d[1] for d in dense])
        free = [i for i, h in enumerate(held) if not h]
        reduced = reduce_curves(frames, values[free], np.full(len(free), tol))
        back = values.T.copy()  # a held channel as it is
        for i, r in zip(free, reduced, strict=True):
            back[:, i] = r.evaluate(frames)
        if kind == "location":
            err_mm = np.linalg.norm(space.to_world(back) - space.to_world(values.T), axis=1)
            result.worst_mm = max(result.worst_mm, float(err_mm.max()) * 1e3)
        else:
            qa, qb = (as_quaternions(v, *rotation_representation(mode)) for v in (back, values.T))
            ang = np.linalg.norm(quat_log(quat_mul(quat_conj(qa), qb)), axis=1)
            result.worst_deg = max(result.worst_deg, math.degrees(float(ang.max())))
        for i, r in zip(free, reduced, strict=True):
            changes.write(curves[i].data_path, curves[i].array_index, bone, _write, r)
        result.curves += len(free)
        result.keys_before += values[free].size
        result.keys_after += sum(len(r.frames) for r in reduced)
    return result
