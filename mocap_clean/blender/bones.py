"""Cleaning bones (Clean Bones: the selected bones or the whole body): each bone's rotation
in its own rotation mode, and the location of the bones with location curves.

Rotation curves (quaternion, axis-angle, any Euler order) are read on their frame grid,
cleaned by :func:`mocap_clean.take.body.clean_rotation_tracks` (continuity, pops, zero-lag
smoothing, noise from the take) and baked back in the same mode. Location curves go through
Clean Hip's path (:func:`.cleaning.clean_armature`: physical units, the bone's own space).
Like Clean Hip, the first change keeps the take as ``<action>.raw`` and every clean reads from
it; Revert restores it. Bones whose rotation is locked or whose rotation curves are muted or
locked are left as they are, and the report says so.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..core import MIN_FRAMES, Params
from ..core.rotations import RotationReport, RotationSettings
from ..take.body import (
    RotationCache,
    clean_rotation_tracks,
    worst_first,
)
from ..take.frames import SceneFrames
from ..take.naming import missing_names
from ..take.ranges import clean_part_rotations
from . import cleaning, compat, fcurve_io, rig
from .cleaning import CleanError, ObjectResult

#: Every bone's cleaned rotation by its input and settings, for the session: a redo (the redo
#: panel's Lock Feet, Whole Body run in the window and then finished by the operator's own
#: execute) cleans again only the bones whose input or settings changed.
ROTATION_CACHE = RotationCache()


class NoRotations(CleanError):
    """None of the bones has rotation curves to clean (Clean Bones may still clean their
    locations); nothing was changed."""


@dataclass
class RotationsResult:
    name: str
    bones: list[tuple[str, str, RotationReport]]  # (bone, rotation mode, report), worst first
    skipped: list[str] = field(default_factory=list)
    fps: float = 0.0  # the rate the rotations were cleaned at, Hz
    warnings: list[str] = field(default_factory=list)  # for the user, in full

    def summary(self) -> str:
        if not self.bones:
            return f"{self.name}: no rotation cleaned"
        worst = self.bones[0]
        repaired = sum(r.frames_repaired for _, _, r in self.bones)
        return (
            f"{self.name}: {len(self.bones)} bones' rotations cleaned, {repaired} frames "
            f"repaired; largest correction {worst[2].largest_correction_deg:.1f} degrees "
            f"({worst[0]}, frame {worst[2].largest_correction_frame:g})"
        )


def _skip_reason(pb, curves) -> str | None:
    if any(curves) and not all(curves):
        return "rotation curves missing on some channels"
    if not any(curves):
        return None  # nothing animated: not a candidate at all
    if not all(len(fc.keyframe_points) for fc in curves):
        return "a rotation curve without keys"
    four_d = pb.lock_rotations_4d and len(curves) == 4
    locks = [*pb.lock_rotation] + ([pb.lock_rotation_w] if four_d else [])
    if any(locks):
        return "rotation locked"
    if any(fc.mute or fc.lock for fc in curves):
        return "rotation curves muted or locked"
    return None


def _scene_frames(frames: np.ndarray) -> SceneFrames:
    """Rows -> scene frames of a rotation read on ``frames`` (a uniform grid:
    :func:`.cleaning.sample_grid`)."""
    step = float(frames[-1] - frames[0]) / (len(frames) - 1) if len(frames) > 1 else 1.0
    return SceneFrames(float(frames[0]), step)


def take_rotation_reports(
    obj, scene, fps: float = 0.0, rotation: RotationSettings | None = None
) -> dict[str, RotationReport]:
    """``{bone: RotationReport}`` of every bone's rotation in the take (its raw copy once
    cleaned), cleaned but not written: what Clean Hip reads the first-frame rule from
    (:func:`mocap_clean.take.body.clean_locations_first_frame`). Row frames, as the core's."""
    st = obj.mocap_clean
    action = st.raw_action if st.raw_action is not None else compat.assigned_action(obj)
    source = compat.fcurve_container(obj, action)
    if source is None:
        return {}
    try:
        jobs, _ = rotation_jobs(obj, source, [pb.name for pb in obj.pose.bones])
    except NoRotations:
        return {}
    fps = cleaning.take_fps(scene, fps)
    # from the cache Whole Body fills (and fills it): the same rotations clean once
    tracks = [(j[3], j[1]) for j in jobs]
    cleaned = clean_rotation_tracks(tracks, fps, rotation, None, ROTATION_CACHE)
    return {j[0]: r.report for j, r in zip(jobs, cleaned, strict=True)}


def clean_bone_rotations(
    obj,
    scene,
    bones=(),
    fps: float = 0.0,
    progress=None,
    rotation: RotationSettings | None = None,
    smoothing: float = 1.0,
    part: cleaning.PartRequest | None = None,
) -> RotationsResult:
    """Clean the rotation curves of ``bones`` (empty: every bone with rotation curves) with
    the ``rotation`` settings (None: the defaults) and the strength ``smoothing``
    (``Params.smoothing``).

    ``progress(done, total)`` is called after each bone (a long take's whole body takes
    seconds: the operator shows it in the cursor). ``part``: only that part of the take
    (:func:`.cleaning.clean_armature`); a bone without selected keys is left as it is.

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
        raise CleanError(
            missing_names(obj.name, "bone", missing, [pb.name for pb in obj.pose.bones])
        )
    fps = cleaning.take_fps(scene, fps)

    # gather everything first: any error below leaves the file untouched
    jobs, skipped = rotation_jobs(obj, source, names)
    if part is not None:
        jobs = _part_jobs(obj, target, jobs, part, fps)
    if part is None:
        cleaned = clean_rotation_tracks(
            [(j[3], j[1]) for j in jobs], fps, rotation, progress, ROTATION_CACHE, smoothing
        )
    else:  # each bone's own part (selected keys differ from bone to bone)
        cleaned = []
        for k, (_, mode, _, values, cut, now) in enumerate(jobs):
            cleaned += clean_part_rotations(
                [(values, mode)], fps, cut, rotation, smoothing, partners=[now]
            )
            if progress is not None:
                progress(k + 1, len(jobs))
    results = [(*job[:3], res) for job, res in zip(jobs, cleaned, strict=True)]
    parts = {job[0]: job[4] if part is not None else None for job in jobs}
    # the report names scene frames (the rows' frames: the action's first key on)
    reports = {j[0]: _scene_frames(j[2]).rotation_report(r.report)
               for j, r in zip(jobs, cleaned, strict=True)}  # fmt: skip

    target, notes = cleaning.prepare_write(obj)
    changes = cleaning.Changes(obj, target)
    edited = []
    for name, mode, frames, res in results:
        path = rig.rotation_path(name, mode)
        cut = parts[name]
        for i in range(res.rotations.shape[1]):
            if cut is None:
                args = (fcurve_io.write_baked, frames, res.rotations[:, i])
            else:  # only the part: every key outside it stays as it is
                args = (fcurve_io.write_part, frames, res.rotations[:, i], cut.inside)
            if changes.write(path, i, name, *args):
                edited.append(f"{name} rotation")
    ordered = worst_first(results, lambda r: r[3].report)
    result = RotationsResult(obj.name, [(n, m, reports[n]) for n, m, _, _ in ordered], skipped, fps)
    result.warnings = [f"{obj.name}: {n}" for n in notes]
    # every rotation warning, worst bone first, with the bone and its scene frame
    result.warnings += [
        f"{obj.name} {b} rotation: {w}" for b, _, r in result.bones for w in r.warnings
    ]
    result.warnings += cleaning.replaced_edits(obj, list(dict.fromkeys(edited)))
    result.warnings += cleaning.modifier_notes(
        obj,
        {
            f"{name} rotation[{i}]": fc
            for name, mode, _, _ in results
            for i, fc in enumerate(rig.rotation_curves(target, name, mode))
        },
    )
    st.rotation_reports.clear()
    for bone, mode, rep in result.bones:
        item = st.rotation_reports.add()
        item.bone, item.mode = bone, mode
        item.noise_deg = rep.noise_deg
        item.frames_repaired = rep.frames_repaired
        item.largest_correction_deg = rep.largest_correction_deg
        item.largest_frame = float(rep.largest_correction_frame)
        item.warnings = "\n".join(rep.warnings)
    cleaning.store_repairs(obj, "rotation", [(b, r.repairs) for b, _, r in result.bones], "degrees")
    st.rotation_note = result.summary()
    return result


def rotation_jobs(obj, source, names) -> tuple[list[tuple], list[str]]:
    """The rotations to clean of bones ``names`` read from the F-curve container ``source``,
    changing nothing: ``([(bone, mode, frames, values (N, 3|4))], skipped ["bone: why"])``.

    Raises
    ------
    CleanError
        A bone has NaN or infinite rotation keys.
    NoRotations
        No bone has rotation curves to clean.
    """
    jobs, skipped = [], []
    for name in names:
        pb = obj.pose.bones[name]
        mode = pb.rotation_mode
        curves = rig.rotation_curves(source, name, mode)
        why = _skip_reason(pb, curves)
        if why:
            skipped.append(f"{name}: {why}")
            continue
        if not any(curves):
            other = _curves_of_another_mode(source, name, mode)
            if other:  # skipped without a word before (torture run 18b, W7)
                skipped.append(
                    f"{name}: its rotation mode is {_mode_label(pb)} but its curves are "
                    f"{other} (Blender plays the mode's own property: set the bone's rotation "
                    "mode to match its curves)"
                )
            continue
        read = [cleaning.source_keys(obj, source, fc) for fc in curves]
        frames, _, _ = cleaning.sample_grid([k[0] for k, _ in read])
        if len(frames) < MIN_FRAMES:
            skipped.append(f"{name}: {len(frames)} frames, at least {MIN_FRAMES} needed")
            continue
        values = np.stack(
            [fcurve_io.sample(fc, frames, k, s) for fc, (k, s) in zip(curves, read, strict=True)],
            axis=1,
        )
        if not np.isfinite(values).all():
            raise CleanError(f"{obj.name}: bone {name} has NaN or infinite rotation keys")
        jobs.append((name, mode, frames, values))
    if not jobs:
        raise NoRotations(
            f"{obj.name}: no bone rotation to clean"
            + (f" ({_fold_reasons(skipped)})" if skipped else " (no rotation curves)")
        )
    return jobs, skipped


def _mode_label(pb) -> str:
    """The bone's rotation mode as Blender's menu names it ("Quaternion (WXYZ)")."""
    items = pb.bl_rna.properties["rotation_mode"].enum_items
    return items[pb.rotation_mode].name if pb.rotation_mode in items else pb.rotation_mode


def _curves_of_another_mode(source, name: str, mode: str) -> str:
    """The rotation property (``rotation_euler`` ...) of the bone's curves when they are not
    those of its rotation mode, else ""."""
    own = rig.rotation_path(name, mode)
    for other in ("XYZ", "QUATERNION", "AXIS_ANGLE"):
        path = rig.rotation_path(name, other)
        if path != own and any(rig.rotation_curves(source, name, other)):
            return path.rpartition(".")[2]
    return ""


def _fold_reasons(skipped: list[str]) -> str:
    """ "bone: why" lines with the bones sharing a reason folded ("31 bones: 10 frames, at
    least 16 needed"), so a short take's message is one line, not 31 clauses."""
    by_reason: dict[str, list[str]] = {}
    for line in skipped:
        bone, _, why = line.partition(": ")
        by_reason.setdefault(why, []).append(bone)
    return "; ".join(
        f"{names[0]}: {why}" if len(names) == 1 else f"{len(names)} bones: {why}"
        for why, names in by_reason.items()
    )


def _part_jobs(obj, target, jobs: list[tuple], part, fps: float) -> list[tuple]:
    """The rotation jobs with the part of each bone's take and its rotation as it is now in
    the working action ``target`` (what the part meets): ``[(bone, mode, frames, values,
    Part, now)]``; bones without selected keys (``part.selected_keys``) dropped.

    Raises
    ------
    NoRotations
        Selected keys asked for and no bone has any on its rotation curves.
    CleanError
        The part cannot be cleaned (off the take, too few frames), NaN keys.
    """
    out = []
    for name, mode, frames, values in jobs:
        shown = rig.rotation_curves(target, name, mode)
        cut = cleaning.part_for(part, frames, fps, f"{obj.name} {name}", shown)
        if cut is None:
            continue  # no selected keys: not asked for
        now = np.stack(
            [fcurve_io.sample(fc, frames) if fc is not None and len(fc.keyframe_points)
             else values[:, i] for i, fc in enumerate(shown)], axis=1
        )  # fmt: skip
        if not np.isfinite(now).all():
            raise CleanError(f"{obj.name}: bone {name} has NaN or infinite rotation keys")
        out.append((name, mode, frames, values, cut, now))
    if not out:
        raise NoRotations(
            f"{obj.name}: no selected keys on the rotation curves of the bones in scope: "
            "select keys in the Graph Editor or Dope Sheet (or turn Selected Keys Only off)"
        )
    return out


@dataclass
class BonesResult:
    """What Clean Bones did: the rotations, and the locations (None: no bone in scope has
    location curves), and the location problems that left them as they were."""

    rotations: RotationsResult | None
    locations: ObjectResult | None
    location_problem: str | None = None


def bones_in_scope(obj, scope: str) -> list[str]:
    """The bones Clean Bones works on: ``"SELECTED"`` or ``"ALL"``."""
    if scope == "ALL":
        return [pb.name for pb in obj.pose.bones]
    return [pb.name for pb in obj.pose.bones if compat.bone_selected(obj, pb.name)]


def clean_bones(
    obj,
    scene,
    params: Params,
    unit: str,
    bones: list[str],
    fps: float = 0.0,
    progress=None,
    rotation: RotationSettings | None = None,
    part: cleaning.PartRequest | None = None,
) -> BonesResult:
    """Clean the rotation curves of ``bones`` (with the ``rotation`` settings) and the
    location curves of those that have them.

    Rotations first; the locations then go through Clean Hip's path with the scene's
    parameters. A location problem (a locked curve, too few keys) leaves the locations as they
    were and is returned as ``location_problem``; the rotations stay cleaned.

    Raises
    ------
    CleanError
        With a message, nothing changed: nothing to clean at all (no rotation and no location
        curves in ``bones``), an unknown bone, NaN rotation keys.
    """
    cleaning._check_object(obj)
    source_action = obj.mocap_clean.raw_action or cleaning.working_action(obj)
    source = compat.fcurve_container(obj, source_action)
    located = set(rig.location_curves(source)) if source is not None else set()
    loc_bones = [b for b in bones if b in located]
    rot = none = None
    try:
        rot = clean_bone_rotations(
            obj, scene, bones, fps, progress, rotation, params.smoothing, part
        )
    except NoRotations as exc:  # other problems (NaN keys, unknown bones) are the user's to see
        if not loc_bones:
            raise
        none = exc
    if not loc_bones:
        return BonesResult(rot, None)
    # the one first-frame rule: a reference pose the rotations kept keeps its locations too
    rotated = {b: r for b, _, r in rot.bones} if rot is not None else {}
    try:
        locs = cleaning.clean_armature(obj, scene, params, unit, loc_bones, fps, rotated, part)
    except CleanError as exc:
        if rot is None:
            # nothing cleaned at all (a take of 10 frames said FINISHED and went on to Lock
            # Feet): an error, nothing was changed
            raise CleanError(f"{exc}; {none}: nothing was changed") from exc
        return BonesResult(rot, None, str(exc))
    return BonesResult(rot, locs)
