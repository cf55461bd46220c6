"""Lock Feet on an armature: its rest skeleton and baked curves in world metres for
:func:`mocap_clean.core.feet.lock_feet`, the legs' rotation curves (each bone's own rotation
mode) and the root's location written back, and the contacts as animated 0/1 properties.

Each foot's contacts are a custom property on the armature object, ``mocap_contact <foot>``,
keyed 0/1 in the take's action (Graph Editor and Dope Sheet show it under "Contacts"). The
lock reads it when present - key it to 1 to force a contact, to 0 to remove one - and
writes it when absent; **Detect Contacts** writes it anew from the motion. Within a keyed
contact the heel and the toe are told apart as detected (a forced contact the detector did
not see holds the whole foot).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass

import bpy
import numpy as np

from ..core.feet import (
    Contacts,
    FootLock,
    detect_contacts,
    find_legs,
    lock_feet,
    root_of,
    runs_of,
)
from ..core.skeleton import Skeleton, forward
from ..take.feet import feet_lines, feet_summary, matrices_in_mode, values_in_mode
from . import cleaning, compat, fcurve_io, rig
from .cleaning import CleanError

CONTACT_PREFIX = "mocap_contact "
#: How the data paths of the contact curves start.
CONTACT_PATH_START = '["' + CONTACT_PREFIX
CONTACT_GROUP = "Contacts"
_CONSTANT = 0  # Blender's keyframe interpolation enum value for CONSTANT


def contact_property(foot: str) -> str:
    return CONTACT_PREFIX + foot


def contact_path(foot: str) -> str:
    return f'["{bpy.utils.escape_identifier(contact_property(foot))}"]'


@dataclass
class ArmatureTake:
    """An armature's skeleton and motion, and how to write the motion back."""

    skeleton: Skeleton
    bones: list[str]
    modes: list[str]
    rotation_values: list[np.ndarray]  # per bone (N, 3 or 4), the curves' values
    rotation: np.ndarray  # (N, J, 3, 3)
    location: np.ndarray  # (N, J, 3) m
    location_units: np.ndarray  # (N, J, 3) the curves' values
    frames: np.ndarray
    metres: float  # metres per location unit


def _ordered_bones(obj) -> list:
    """The armature's bones, parents before children."""
    depth = {}
    for b in obj.data.bones:
        d, p = 0, b.parent
        while p is not None:
            d, p = d + 1, p.parent
        depth[b.name] = d
    return sorted(obj.data.bones, key=lambda b: depth[b.name])


def read_take(obj, scene, container, unit: str, frames: np.ndarray | None = None):
    """The armature's skeleton (world metres: the object's transform on the roots) and its
    motion sampled from ``container``'s curves (a bone without curves: its pose values)."""
    m_per_bu, _ = rig.metres_per_unit(obj, scene, unit)
    mw = np.array(obj.matrix_world, dtype=np.float64)
    scales = np.linalg.norm(mw[:3, :3], axis=0)
    if np.ptp(scales) > 1e-6 * scales.max() or scales.min() <= 0:
        raise CleanError(
            f"{obj.name}: Lock Feet needs a uniform object scale (it is "
            f"{' x '.join(f'{s:.3g}' for s in scales)}): apply the scale first"
        )
    s = m_per_bu * float(scales[0])
    obj_rot = mw[:3, :3] / scales[0]
    bones = _ordered_bones(obj)
    names = [b.name for b in bones]
    index = {n: i for i, n in enumerate(names)}
    j = len(bones)
    offsets, rest, tips = np.zeros((j, 3)), np.zeros((j, 3, 3)), np.full((j, 3), np.nan)
    for i, b in enumerate(bones):
        m = np.array(b.matrix_local, dtype=np.float64)
        if b.parent is None:
            rest[i] = obj_rot @ m[:3, :3]
            offsets[i] = (mw[:3, :3] @ m[:3, 3] + mw[:3, 3]) * m_per_bu
        else:
            rel = np.linalg.inv(np.array(b.parent.matrix_local, dtype=np.float64)) @ m
            rest[i] = rel[:3, :3]
            offsets[i] = rel[:3, 3] * s
        if not b.children:
            tips[i] = (0.0, b.length * s, 0.0)
    parents = tuple(index[b.parent.name] if b.parent is not None else -1 for b in bones)
    skeleton = Skeleton(tuple(names), parents, offsets, rest, tips)
    # the curves the clean just wrote: their keys known without reading them again
    known = {
        (fc.data_path, fc.array_index): snap
        for fc in container.fcurves
        if (snap := cleaning.written_snapshot(container, fc)) is not None
    }

    def sample(fc, at):
        return fcurve_io.sample(fc, at, None, known.get((fc.data_path, fc.array_index)))

    if frames is None:
        keyed = [
            fcurve_io.snapshot_keys(known[fc.data_path, fc.array_index])[0]
            if (fc.data_path, fc.array_index) in known
            else fcurve_io.key_frames_values(fc)[0]
            for fc in container.fcurves
            if rig.bone_of_path(fc.data_path) in index and len(fc.keyframe_points)
        ]
        if not keyed:
            raise CleanError(f"{obj.name}: no bone curves to lock the feet on")
        frames, _, _ = cleaning.sample_grid(keyed)
    n = len(frames)
    loc_curves = rig.location_curves(container)
    rot_values, modes = [], []
    rotation = np.empty((n, j, 3, 3))
    location = np.zeros((n, j, 3))
    for i, name in enumerate(names):
        pb = obj.pose.bones[name]
        mode = pb.rotation_mode
        curves = rig.rotation_curves(container, name, mode)
        static = {"QUATERNION": pb.rotation_quaternion, "AXIS_ANGLE": pb.rotation_axis_angle}
        still = np.array(static.get(mode, pb.rotation_euler), dtype=np.float64)
        values = np.tile(still, (n, 1))
        for c, fc in enumerate(curves):
            if fc is not None and len(fc.keyframe_points):  # a curve without keys: no motion
                values[:, c] = sample(fc, frames)
        rot_values.append(values)
        modes.append(mode)
        rotation[:, i] = matrices_in_mode(values, mode)
        loc = np.tile(np.array(pb.location, dtype=np.float64), (n, 1))
        for c, fc in enumerate(loc_curves.get(name, [None, None, None])):
            if fc is not None and len(fc.keyframe_points):
                loc[:, c] = sample(fc, frames)
        location[:, i] = loc
    if not (np.isfinite(rotation).all() and np.isfinite(location).all()):
        raise CleanError(f"{obj.name}: NaN or infinite keys: the feet cannot be locked")
    return ArmatureTake(
        skeleton,
        names,
        modes,
        rot_values,
        rotation,
        location * s,
        location,
        np.asarray(frames, dtype=np.float64),
        s,
    )


def _contact_curve(container, foot: str):
    return container.fcurves.find(contact_path(foot))


def _fingerprint(fc) -> str:
    """A digest of a curve's keys (frames, values, interpolation): whether it changed."""
    n = len(fc.keyframe_points)
    co = np.empty(2 * n, np.float32)
    interp = np.empty(n, np.int32)
    fc.keyframe_points.foreach_get("co", co)
    fc.keyframe_points.foreach_get("interpolation", interp)
    return hashlib.sha1(co.tobytes() + interp.tobytes()).hexdigest()


def _written(obj) -> dict:
    """{foot: fingerprint} of the contact curves the add-on keyed itself."""
    try:
        return dict(json.loads(obj.mocap_clean.contacts_written or "{}"))
    except ValueError:
        return {}


def _is_own(obj, fc, foot: str) -> bool:
    """Whether a contact curve is as the add-on keyed it (not edited since)."""
    return _written(obj).get(foot) == _fingerprint(fc)


def read_contacts(obj, container, take: ArmatureTake, legs, auto: list[Contacts]):
    """The animator's contacts where keyed (the auto-detected heel/toe inside them), else
    ``auto``; and whether any were keyed. Curves the add-on keyed and nobody edited since are
    found again (``auto``): a clean with other settings sees its own motion's contacts."""
    out, keyed = [], False
    for leg, det in zip(legs, auto, strict=True):
        foot = take.bones[leg.ankle]
        fc = _contact_curve(container, foot)
        if fc is None or not len(fc.keyframe_points) or _is_own(obj, fc, foot):
            out.append(det)
            continue
        keyed = True
        planted = fcurve_io.sample(fc, take.frames) > 0.5
        heel = planted & (det.ankle | ~det.toe)
        out.append(Contacts(heel, planted & det.toe))
    return out, keyed


def write_contacts(obj, container, take: ArmatureTake, legs, contacts, changes=None) -> None:
    """Key each foot's 0/1 contact property (constant keys where it changes). ``changes``:
    the clean's :class:`cleaning.Changes`, which keeps the curves and properties as they
    were for Revert (None: Detect Contacts, which is no clean)."""
    for leg, con in zip(legs, contacts, strict=True):
        foot = take.bones[leg.ankle]
        prop = contact_property(foot)
        if prop not in obj.keys():
            if changes is not None:
                changes.keep_property(prop)  # Revert removes it again
            obj[prop] = 0.0
            try:
                obj.id_properties_ui(prop).update(
                    min=0.0,
                    max=1.0,
                    description=(
                        f"1 where {foot} is planted (Mocap Clean's Lock Feet reads these keys)"
                    ),
                )
            except (AttributeError, TypeError):  # pragma: no cover - older UI data API
                pass
        value = (con.ankle | con.toe).astype(np.float64)
        keep = np.ones(len(value), bool)
        keep[1:] = value[1:] != value[:-1]
        frames, value = take.frames[keep], value[keep]
        if changes is None:
            fc = _contact_curve(container, foot) or compat.new_fcurve(
                container, contact_path(foot), 0, CONTACT_GROUP
            )
            _key_contact(fc, frames, value)
        else:  # (its return value: the lock rewrites only contacts nobody keyed by hand)
            changes.write(
                contact_path(foot), 0, CONTACT_GROUP, _key_contact, frames, value,
                keep_edited=True,
            )  # fmt: skip
            fc = _contact_curve(container, foot)
        written = _written(obj)
        written[foot] = _fingerprint(fc)
        obj.mocap_clean.contacts_written = json.dumps(written)


def _key_contact(fc, frames: np.ndarray, value: np.ndarray) -> None:
    """Replace a contact curve's keys by constant keys ``value`` at ``frames``."""
    kp = fc.keyframe_points
    k = len(frames)
    kp.clear()
    kp.add(k)
    co = np.empty(2 * k, np.float32)
    co[0::2] = frames
    co[1::2] = value
    kp.foreach_set("co", co)
    kp.foreach_set("interpolation", np.full(k, _CONSTANT, np.int32))
    fc.update()


def contact_feet(container) -> list[str]:
    """The feet that have contact curves in ``container``."""
    out = []
    for fc in container.fcurves:
        if fc.data_path.startswith(CONTACT_PATH_START):
            out.append(bpy.utils.unescape_identifier(fc.data_path[2:-2])[len(CONTACT_PREFIX) :])
    return out


@dataclass
class FeetResult:
    name: str
    summary: dict
    keyed: bool  # the lock used the animator's keyed contacts

    def lines(self) -> list[str]:
        return feet_lines(self.summary)


def _first_frame(take: ArmatureTake) -> int:
    return int(round(take.frames[0]))


def _legs_and_contacts(obj, scene, unit: str, fps: float, why: str = ""):
    """(F-curve container, take, legs, detected contacts, the take's pose) of an armature's
    working action;
    CleanError without an action's curves or without legs (``why`` ends the message)."""
    cleaning._check_object(obj)
    target = compat.fcurve_container(obj, cleaning.working_action(obj))
    if target is None:
        raise CleanError(f"{obj.name}: its action has no F-curves for this object")
    take = read_take(obj, scene, target, unit)
    pose = forward(take.skeleton, take.rotation, take.location)
    legs, up = find_legs(take.skeleton, pose)
    if not legs:
        raise CleanError(
            f"{obj.name}: no legs found (a hip, knee and ankle chain hanging from the root)" + why
        )
    auto = [
        detect_contacts(
            pose.position[:, g.ankle], g.toe_position(pose) if g.toe >= 0 else None, up, fps
        )
        for g in legs
    ]
    return target, take, legs, auto, pose


def detect(obj, scene, unit: str = "AUTO") -> FeetResult:
    """Detect Contacts: the contacts found on the current curves, keyed anew."""
    fps = cleaning.take_fps(scene)
    target, take, legs, auto, _ = _legs_and_contacts(obj, scene, unit, fps)
    write_contacts(obj, target, take, legs, auto)
    for fc in target.fcurves:  # on show in the Graph Editor, for the animator to edit
        if fc.data_path.startswith(CONTACT_PATH_START):
            fc.hide, fc.select = False, True
    first = _first_frame(take)
    legs_out = []
    for g, c in zip(legs, auto, strict=True):
        spans = [[a + first, b - 1 + first] for a, b in runs_of(c.ankle | c.toe)]
        legs_out.append({"foot": take.bones[g.ankle], "contacts": spans})
    summary = {"legs": legs_out, "hip_lowered_mm": 0.0, "notes": []}
    return FeetResult(obj.name, summary, False)


def lock(obj, scene, unit: str, fps: float, keep_first: int = 0, bones=None) -> FeetResult:
    """Lock the planted feet of an armature's working action (after a clean): the legs'
    rotation curves and the root's location rewritten where the lock changed them, the
    contacts keyed (or read, when the animator keyed them).

    ``bones``: the bones the clean worked on (None: all); every leg joint must be among them.

    Raises
    ------
    CleanError
        With a message; nothing changed.
    """
    fps = cleaning.take_fps(scene, fps)
    target, take, legs, auto, pose = _legs_and_contacts(obj, scene, unit, fps, ": feet not locked")
    joints = {take.bones[j] for g in legs for j in (g.hip, g.knee, g.ankle)}
    if bones is not None and not joints <= set(bones):
        raise CleanError(
            f"{obj.name}: Lock Feet moves the legs ({', '.join(sorted(joints))}); "
            "clean them too (Whole Body)"
        )
    _check_rig(obj, target, take, legs)
    contacts, keyed = read_contacts(obj, target, take, legs, auto)
    root = take.bones[root_of(take.skeleton, legs[0].hip)]
    # the hip is lowered only where the clean owns its location curves (Revert restores them)
    lower = (bones is None or root in bones) and all(
        fc is not None for fc in rig.location_curves(target).get(root, [None])
    )
    result = lock_feet(
        take.skeleton, take.rotation, take.location, fps, contacts, legs,
        keep_first=keep_first, lower_hip=lower, pose=pose,
    )  # fmt: skip
    _check_writable(obj, target, take, result)
    changes = cleaning.Changes(obj, target)  # Revert puts back what the lock changed too
    _write(changes, take, result)
    if not keyed:
        write_contacts(obj, target, take, legs, contacts, changes)
    summary = feet_summary(result, fps, _first_frame(take))
    if keyed:
        summary["notes"].append("contacts as keyed on the armature's contact properties")
    obj.mocap_clean.feet_note = "\n".join(FeetResult(obj.name, summary, keyed).lines())
    return FeetResult(obj.name, summary, keyed)


def _check_rig(obj, target, take: ArmatureTake, legs) -> None:
    """Refuse, with a message, rigs whose legs the lock's forward kinematics does not model
    (pose scale, no inherited rotation, local location, constraints) and leg joints without
    rotation curves (the lock would add curves no clean made)."""
    for g in legs:
        chain, j = [], g.toe if g.toe >= 0 else g.ankle
        while j >= 0:
            chain.append(take.bones[j])
            j = take.skeleton.parents[j]
        for name in chain:
            pb, bone = obj.pose.bones[name], obj.data.bones[name]
            why = None
            scales = [
                fcurve_io.key_frames_values(fc)[1]
                for fc in target.fcurves
                if fc.data_path == rig.scale_path(name)
            ]
            scaled = any(len(v) and np.abs(v - 1.0).max() > 1e-6 for v in scales)
            if scaled or any(abs(x - 1.0) > 1e-6 for x in pb.scale):
                why = "is scaled"
            elif not bone.use_inherit_rotation:
                why = "does not inherit its parent's rotation"
            elif not bone.use_local_location:
                why = "uses a non-local location"
            elif any(c.enabled and c.influence > 0 for c in pb.constraints):
                why = "has constraints"
            if why:
                raise CleanError(
                    f"{obj.name}: bone {name} {why}: Lock Feet works on plain FK legs "
                    "(clean without Lock Feet)"
                )
        for j in (g.hip, g.knee, g.ankle):
            name = take.bones[j]
            curves = rig.rotation_curves(target, name, take.modes[j])
            if not all(curves):
                raise CleanError(
                    f"{obj.name}: bone {name} has no {take.modes[j].lower()} rotation curves: "
                    "Lock Feet turns the legs' own curves only"
                )


def _check_writable(obj, target, take: ArmatureTake, result: FootLock) -> None:
    for j in np.flatnonzero(result.changed.any(axis=0)):
        name = take.bones[j]
        pb = obj.pose.bones[name]
        curves = rig.rotation_curves(target, name, take.modes[j])
        four_d = pb.lock_rotations_4d and len(curves) == 4
        locks = [*pb.lock_rotation] + ([pb.lock_rotation_w] if four_d else [])
        if any(locks) or any(fc is not None and (fc.lock or fc.mute) for fc in curves):
            raise CleanError(
                f"{obj.name}: {name}'s rotation is locked or muted: Lock Feet needs "
                "to turn it (unlock it, or clean without Lock Feet)"
            )
    if result.root_moved.any():
        name = take.bones[result.root]
        curves = rig.location_curves(target).get(name, [None, None, None])
        if any(obj.pose.bones[name].lock_location) or any(
            fc is not None and (fc.lock or fc.mute) for fc in curves
        ):
            raise CleanError(
                f"{obj.name}: {name}'s location is locked or muted: Lock Feet needs to lower it"
            )


def _write(changes, take: ArmatureTake, result: FootLock) -> None:
    for j in np.flatnonzero(result.changed.any(axis=0)):
        name, mode = take.bones[j], take.modes[j]
        rows = result.changed[:, j]
        old = take.rotation_values[j]
        new = old.copy()
        new[rows] = values_in_mode(result.rotation[rows, j], mode, old[rows])
        path = rig.rotation_path(name, mode)
        for c in range(new.shape[1]):
            changes.write(path, c, name, fcurve_io.write_baked, take.frames, new[:, c])
    if result.root_moved.any():
        name = take.bones[result.root]
        loc = take.location_units[:, result.root].copy()
        rows = result.root_moved
        loc[rows] = result.location[rows, result.root] / take.metres
        path = rig.location_path(name)
        for c in range(3):
            changes.write(path, c, name, fcurve_io.write_baked, take.frames, loc[:, c])
