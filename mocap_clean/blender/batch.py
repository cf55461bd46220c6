"""The batch command's Blender path: import a take, clean its armatures, export it.

Used for FBX and .blend takes (and BVH takes written as FBX or .blend). Each take starts from
an empty scene.
"""

from __future__ import annotations

import contextlib
import ctypes
import io
import math
import os
import re
import sys
import tempfile

import bpy

from ..batch import jobs
from ..core import Params
from ..core.keys import KeyTolerance
from ..core.rotations import RotationSettings
from ..take.body import means_all_bones, reference_pose_frames, worst_first
from ..take.bvh import blender_import_problem, read_bvh, write_bvh
from ..take.ranges import BLEND_DEFAULT_S
from . import cleaning, compat, feet
from .bones import clean_bones, take_rotation_reports
from .keys import reduce_object_keys
from .rig import RigError


def _ensure_registered() -> None:
    if not hasattr(bpy.types.Object, "mocap_clean"):
        from . import register

        register()


def _reset() -> None:
    with _quiet_tracebacks():
        bpy.ops.wm.read_homefile(use_empty=True)
    _ensure_registered()


def _blender_reason(exc: RuntimeError) -> str:
    """What Blender's error says, without its traceback, "Error:" prefixes or the name of a
    temporary file (``.take.partial123.fbx`` is shown as ``take.fbx``)."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    lines = [
        ln
        for ln in lines
        if not ln.startswith(("Traceback", "File ", "Location:", "Error: Python: Traceback"))
    ]
    text = lines[-1] if lines else type(exc).__name__
    text = re.sub(r"^(Error:\s*)+", "", text)
    # a .blend that cannot be opened: its path is said once, by the take's message
    text = re.sub(r"^Loading \".*\" failed: ", "", text)
    text = re.sub(r"^Failed to read blend file '.*': ", "", text)
    # an OS error inside Blender's exporter: its reason, without the class and number
    text = re.sub(r"^\w*Error: \[Errno \d+\] ", "", text)
    return _PARTIAL_PATH.sub(lambda m: m.group(1) + m.group(2) + m.group(3), text)


_PARTIAL_PATH = re.compile(r"((?:[^\s'\"]*/)?)\.([^/\s'\"]+)\.partial\d+(\.\w+)")


#: Set to 1 to see what Blender prints while it imports and exports (it is held back).
LOG_ENV = "MOCAP_CLEAN_BLENDER_LOG"


@contextlib.contextmanager
def _quiet_tracebacks():
    """What Blender prints while its importers and exporters run, held back: its Python
    tracebacks, its log lines ("bpy.rna | ERROR Python script error ...", "Error: Loading
    ... Missing DNA block", "Info: Saved copy as" the temporary name) and the importers'
    chatter ("zero length node found"), printed from Python and from C (file descriptors 1
    and 2 are redirected too). The take's message says what went wrong, once.
    ``MOCAP_CLEAN_BLENDER_LOG=1`` lets it all through as Blender prints it."""
    if os.environ.get(LOG_ENV, "") not in ("", "0"):
        yield
        return
    err, out = io.StringIO(), io.StringIO()
    _flush_all()
    with tempfile.TemporaryFile() as held:
        saved = [os.dup(1), os.dup(2)]
        try:
            os.dup2(held.fileno(), 1)
            os.dup2(held.fileno(), 2)
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
                yield  # an error leaves here, without what was held
        finally:
            _flush_all()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)


def _flush_all() -> None:
    """Python's and C's buffered output written out (before file descriptors change)."""
    for stream in (sys.stdout, sys.stderr, sys.__stdout__, sys.__stderr__):
        with contextlib.suppress(AttributeError, ValueError, OSError):
            stream.flush()
    with contextlib.suppress(OSError, AttributeError, TypeError):
        ctypes.CDLL(None).fflush(None)


def _import(path: str) -> list[str]:
    """Import the take at ``path`` into the empty scene; returns the BVH reader's warnings
    (a BVH file is checked first and Blender reads a mended UTF-8 copy of it)."""
    ext = os.path.splitext(path)[1].lower()
    warnings: list[str] = []
    try:
        if ext == ".blend":
            with _quiet_tracebacks():
                bpy.ops.wm.open_mainfile(filepath=path)
            _ensure_registered()
        elif ext == ".fbx":
            with _quiet_tracebacks():
                bpy.ops.import_scene.fbx(filepath=path)
        elif ext == ".bvh":
            with _importable_bvh(path) as (readable, warnings), _quiet_tracebacks():
                bpy.ops.import_anim.bvh(
                    filepath=readable, update_scene_fps=True, update_scene_duration=True
                )
        else:
            raise RigError(f"cannot import {ext} files")
    except RuntimeError as exc:
        if ext == ".bvh":  # what the checks before it let through: one plain sentence
            raise RigError(
                f"Blender's BVH importer failed on this file ({_blender_reason(exc)}), "
                "though it reads as a BVH file: write it as BVH (--format bvh)"
            ) from None
        kind = {".blend": ".blend", ".fbx": "FBX"}[ext]
        raise RigError(
            f"Blender cannot read this {kind} file (cut short or damaged?): {_blender_reason(exc)}"
        ) from None
    return warnings


@contextlib.contextmanager
def _importable_bvh(path: str):
    """``(a copy of path Blender's importer can read, the reader's warnings)``: the file is
    read by :func:`take.bvh.read_bvh` first (what it refuses, or Blender's importer cannot
    take, is refused with the line and what is expected), then written to a temporary
    folder under the same name as UTF-8 (joint names in Latin-1, which the importer cannot
    decode), without a byte order mark, with only its complete rows and their count."""
    bvh = read_bvh(path)
    problem = blender_import_problem(bvh) or _bone_name_problem(bvh)
    if problem:
        raise RigError(problem)
    bvh.header = bvh.header.lstrip("\ufeff")
    bvh.encoding = "utf-8"
    with tempfile.TemporaryDirectory(prefix="mocap_clean_") as folder:
        copy = os.path.join(folder, os.path.basename(path))
        write_bvh(bvh, {}, copy)
        warnings = list(bvh.warnings) + _cut_name_warnings(bvh)
        del bvh  # (a big take: not held while Blender imports it)
        yield copy, warnings


#: The longest bone name Blender keeps, in bytes of UTF-8 (a longer one is cut).
BONE_NAME_MAX = 63


def _blender_name(name: str) -> str:
    """``name`` as Blender keeps it: cut to :data:`BONE_NAME_MAX` bytes, whole characters."""
    return name.encode("utf-8")[:BONE_NAME_MAX].decode("utf-8", errors="ignore")


def _bone_name_problem(bvh) -> str | None:
    """Why the take's joints cannot all become bones of their own names in Blender (two
    joints of one name, or names one once cut to 63 bytes): Blender renames all but one
    (``LeftHip.001``), so the FBX/.blend output would not hold the take's joints (the BVH
    path refuses two joints of one name as well), or None."""
    seen: dict[str, object] = {}
    for joint in bvh.joints:
        kept = _blender_name(joint.name)
        first = seen.get(kept)
        if first is None:
            seen[kept] = joint
            continue
        if first.name == joint.name:
            return (
                f"2 joints are named {joint.name} (lines {first.line}, {joint.line}): Blender's "
                f"importer would rename one ({joint.name}.001); rename all but one"
            )
        return (
            f"joints {first.name} (line {first.line}) and {joint.name} (line {joint.line}) "
            f"are both {kept} in Blender, which keeps {BONE_NAME_MAX} bytes of a bone name: "
            f"give them names that differ in their first {BONE_NAME_MAX} bytes"
        )
    return None


def _cut_name_warnings(bvh) -> list[str]:
    """One warning per joint whose name Blender cuts (longer than 63 bytes)."""
    return [
        f"joint {j.name} (line {j.line}): Blender keeps {BONE_NAME_MAX} bytes of a bone name: "
        f"written as {_blender_name(j.name)}"
        for j in bvh.joints
        if _blender_name(j.name) != j.name
    ]


def _export(path: str, fmt: str, armatures) -> None:
    if fmt == "blend":
        try:
            with _quiet_tracebacks():
                bpy.ops.wm.save_as_mainfile(filepath=path, copy=True, check_existing=False)
        except RuntimeError as exc:
            raise RigError(
                f"Blender could not write the .blend output: {_blender_reason(exc)}"
            ) from None
        return
    # FBX and BVH carry the cleaned take only: the raw copy the clean keeps for Revert was
    # written as a second take, and the scene's range (a .blend's 100-200 of a 1-994
    # action) cut the BVH short while the summary counted every frame
    start, end = None, None
    for obj in armatures:
        action = obj.animation_data.action
        lo, hi = action.frame_range
        start = lo if start is None else min(start, lo)
        end = hi if end is None else max(end, hi)
        cleaning.drop_kept_actions(obj)
    scene = bpy.context.scene
    # one frame per key (keys on half frames: as many frames as keys, not one more), and
    # given to the BVH exporter itself: the scene's range cannot start before frame 0 (an
    # action on -59..140 was written from frame 0, 59 frames short of the summary's count)
    first = int(math.floor(start + 1e-6))
    last = first + int(round(end - start))
    scene.frame_start, scene.frame_end = max(first, 0), max(last, 0)
    bpy.ops.object.select_all(action="DESELECT")
    for obj in armatures:
        obj.select_set(True)
    bpy.context.view_layer.objects.active = armatures[0]
    try:
        if fmt == "fbx":
            with _quiet_tracebacks():
                bpy.ops.export_scene.fbx(
                    filepath=path,
                    use_selection=True,
                    object_types={"ARMATURE"},
                    bake_anim_simplify_factor=0.0,
                    add_leaf_bones=False,
                )
        elif fmt == "bvh":
            with _quiet_tracebacks():
                bpy.ops.export_anim.bvh(filepath=path, frame_start=first, frame_end=last)
        else:
            raise RigError(f"cannot write {fmt} files")
    except RuntimeError as exc:
        shown = _PARTIAL_PATH.sub(lambda m: m.group(1) + m.group(2) + m.group(3), path)
        raise RigError(
            f"Blender could not write the {fmt.upper()} output {shown}: {_blender_reason(exc)}"
        ) from None


#: The warnings of the take :func:`clean_file` imported last, for its report: the BVH
#: reader's ("last motion row is cut short", a wrong 'Frames:' count) and what the clean
#: leaves out (an armature only in another scene, an FBX's other takes).
READ_WARNINGS: list[str] = []


def _animated(obj) -> bool:
    adt = obj.animation_data
    return adt is not None and (
        adt.action is not None or any(len(t.strips) for t in adt.nla_tracks)
    )


def _elsewhere(scene) -> list[tuple[str, str]]:
    """(armature, scene) of each animated armature of the file that is not in ``scene``
    (the file's scene, the one the batch cleans), with the first other scene it is in."""
    return [
        (o.name, o.users_scene[0].name)
        for o in bpy.data.objects
        if o.type == "ARMATURE" and _animated(o) and o.users_scene
        and scene not in o.users_scene
    ]  # fmt: skip


def _elsewhere_warnings(scene) -> list[str]:
    return [
        f"armature {name} is only in scene '{other}', not the file's scene '{scene.name}': "
        "not cleaned (make it the active scene to clean it)"
        for name, other in _elsewhere(scene)
    ]


def _take_name(obj, action) -> str:
    """An FBX take's name as its action is named (``131_01|131_01|takeA``: the armature's
    name, then the take's, which Blender's exporter starts with the armature's name)."""
    name = action.name
    for _ in range(2):
        if name.startswith(obj.name + "|"):
            name = name[len(obj.name) + 1 :]
    return name


def _other_take_warnings(armatures, fmt: str) -> list[str]:
    """One warning per armature of an FBX whose other takes were imported as actions the
    clean leaves as they were (Blender's importer names each take's action after the
    armature and assigns the first); read before the clean makes its raw copies."""
    out = []
    for obj in armatures:
        action = obj.animation_data.action
        prefix = obj.name + "|"
        others = [a for a in bpy.data.actions if a != action and a.name.startswith(prefix)]
        if not others:
            continue
        names = ", ".join(f"'{_take_name(obj, a)}'" for a in others)
        fate = (
            "not written (a BVH file holds one take)"
            if fmt == "bvh"
            else f"written as {'they were' if len(others) > 1 else 'it was'}"
        )
        out.append(
            f"the file holds {len(others) + 1} takes for armature {obj.name}: only "
            f"'{_take_name(obj, action)}' was cleaned; {names} "
            f"{'are' if len(others) > 1 else 'is'} {fate}"
        )
    return out


def _no_action_message(scene) -> str:
    """Why no armature of ``scene`` can be cleaned: none at all, none with an action, or
    armatures whose take sits only in NLA strips (torture run 19: "no armature with
    animation" for a take pushed down into a strip), or armatures only in another scene."""
    rigs = [o for o in scene.objects if o.type == "ARMATURE"]
    elsewhere = _elsewhere(scene)
    if elsewhere and not any(_animated(o) for o in rigs):
        which = ", ".join(f"{name} in scene '{other}'" for name, other in elsewhere)
        others = list(dict.fromkeys(other for _, other in elsewhere))
        return (
            f"the file's scene '{scene.name}' has no animated armature, but the file has "
            f"{'armatures' if len(elsewhere) > 1 else 'an armature'} in another scene "
            f"({which}): the batch cleans the file's active scene (open the file in Blender, "
            f"make '{others[0]}' the active scene, and save)"
        )
    if not rigs:
        return "no armature in the file: nothing to clean"
    in_strips = [
        o.name
        for o in rigs
        if o.animation_data is not None and any(len(t.strips) for t in o.animation_data.nla_tracks)
    ]
    if in_strips:
        return (
            f"the armature{'s' if len(in_strips) > 1 else ''} {', '.join(in_strips)} "
            f"{'have' if len(in_strips) > 1 else 'has'} its take only in NLA strips, with no "
            "action assigned: the batch cleans an armature's active action (assign the take "
            "as its action in the Action Editor, and save)"
        )
    return (
        f"no armature in the file has an action ({', '.join(o.name for o in rigs)}: no "
        "animation): nothing to clean"
    )


def clean_file(
    src: str,
    dst: str,
    fmt: str,
    params: Params,
    unit: str,
    bones,
    keys_tolerance: KeyTolerance | None = None,
    rotation: RotationSettings | None = None,
    lock_feet: bool = False,
    part: cleaning.PartRequest | None = None,
) -> list:
    """Clean every animated armature of ``src`` and write the take to ``dst`` as ``fmt``.

    ``bones``: empty for the hip default, ``["all"]`` or names for those bones' rotation and
    location curves (:func:`.bones.clean_bones`). ``keys_tolerance``: reduce the keys after
    the bake. ``rotation``: the rotation-cleaning settings (None: the defaults).
    ``lock_feet``: lock the planted feet after the clean (:func:`.feet.lock`). ``part``:
    only those frames (the batch's ``--frames``, Blender frame numbers of the keys).

    Returns per armature (name, hip :class:`cleaning.ObjectResult` or None,
    :class:`.bones.BonesResult` or None, :class:`.keys.KeysResult` or None,
    :class:`.feet.FeetResult` or None).
    """
    _reset()
    READ_WARNINGS[:] = _import(src)
    scene = bpy.context.scene
    armatures = [
        o
        for o in scene.objects
        if o.type == "ARMATURE" and o.animation_data is not None and o.animation_data.action
    ]
    if not armatures:
        raise RigError(_no_action_message(scene))
    if fmt == "bvh" and len(armatures) > 1:
        raise RigError("BVH holds one skeleton: this file has several armatures")
    READ_WARNINGS.extend(_elsewhere_warnings(scene))
    if src.lower().endswith(".fbx"):
        READ_WARNINGS.extend(_other_take_warnings(armatures, fmt))
    results = []
    for obj in armatures:
        # a .blend saved while the panel showed the raw take: the output is the cleaned take
        # (it exported the raw copy, "ok"), the raw view closed as Show Clean closes it
        shown = cleaning.show_raw(obj, False) if obj.mocap_clean.showing_raw else None
        if not bones:
            # the first-frame rule reads the take's rotations with the batch's settings
            rotations = lambda obj=obj: take_rotation_reports(obj, scene, 0.0, rotation)  # noqa: E731
            hip = cleaning.clean_armature(
                obj, scene, params, unit, bones, rotations=rotations, part=part
            )
            body = None
        else:
            everyone = means_all_bones(bones)
            names = [pb.name for pb in obj.pose.bones] if everyone else list(bones)
            body = clean_bones(obj, scene, params, unit, names, rotation=rotation, part=part)
            # a location problem (every hip axis locked) leaves the locations as they were
            # and the rotations cleaned, as the panel's Clean Bones does: a warning, not the
            # take failed (torture 20)
            hip = body.locations
        locked = None
        if lock_feet:
            rotated = [r for _, _, r in body.rotations.bones] if body.rotations else []
            locked = feet.lock(obj, scene, unit, 0.0, reference_pose_frames(rotated), names)
        reduced = None
        if keys_tolerance is not None:
            reduced = reduce_object_keys(obj, scene, keys_tolerance, unit)
        if shown is not None and hip is not None:
            hip.warnings.insert(0, f"the file showed the raw take: cleaned and written as "
                                f"the clean take ({shown})")  # fmt: skip
        results.append((obj.name, hip, body, reduced, locked))
    _export(dst, fmt, armatures)
    return results


def clean_take(
    src: str,
    tmp: str,
    fmt: str,
    params: Params,
    unit: str,
    bones,
    keys=None,
    rotation=None,
    lock_feet=False,
    frames=None,
    blend_s=BLEND_DEFAULT_S,
):
    """The batch command's Blender cleaner (registered below): clean ``src`` into ``tmp``
    (``frames``: (first, last) Blender frames, only that part, blended in over ``blend_s``).

    Returns the dict :mod:`mocap_clean.batch.jobs` expects; bones are named
    ``armature:bone`` when the file holds several armatures.
    """
    unit = {"auto": "AUTO"}.get(unit, unit.upper())
    part = None
    if frames is not None:
        part = cleaning.PartRequest(float(frames[0]), float(frames[1]), False, blend_s, True)
    with cleaning.one_clean():  # each curve's keys read about once (cleaning.one_clean)
        results = clean_file(src, tmp, fmt, params, unit, bones, keys, rotation, lock_feet, part)
    several = len(results) > 1
    out = {"bones": [], "reports": [], "rotations": [], "tracks": [], "keys": None, "feet": None}
    out["warnings"] = list(READ_WARNINGS)
    units, timings, frames, fps = [], [], None, None
    # the scene frame of the take's first frame (the frames the report names are scene frames)
    actions = [compat.assigned_action(bpy.data.objects[name]) for name, *_ in results]
    first = [a.frame_range[0] for a in actions if a is not None]
    out["first_frame"] = round(float(first[0]), 3) if first else None
    totals = {"curves": 0, "keys_before": 0, "keys_after": 0, "worst_mm": 0.0, "worst_deg": 0.0}
    for name, hip, body, reduced, locked in results:
        for warning in _object_warnings(name, hip, body):
            if fmt != "blend":  # no raw copy nor Revert in an FBX or BVH output
                warning = warning.replace(
                    "(Revert brings them back)",
                    f"(the input keeps them: a {fmt.upper()} output has no Revert)",
                )
            out["warnings"].append(warning)
        prefix = f"{name}:" if several else ""
        if locked is not None:
            summary = dict(locked.summary)
            summary["legs"] = [{**leg, "foot": prefix + leg["foot"]} for leg in summary["legs"]]
            if out["feet"] is None:
                out["feet"] = summary
            else:
                out["feet"]["legs"] += summary["legs"]
                out["feet"]["hip_lowered_mm"] = max(
                    out["feet"]["hip_lowered_mm"], summary["hip_lowered_mm"]
                )
        if hip is not None:
            units.append(hip.unit_note)
            timings.append(hip.timing_note)
            for b in hip.bones:
                out["bones"].append(prefix + b.bone)
                out["reports"].append(b.report)
                out["tracks"].append(
                    (b.bone, b.raw_world, b.clean_world, b.clean_acc, b.report.fps)
                )
        if body is not None and body.rotations is not None:
            out["rotations"] += [(prefix + b, m, r) for b, m, r in body.rotations.bones]
            frames = body.rotations.bones[0][2].frames if body.rotations.bones else frames
            fps = body.rotations.fps
        if reduced is not None:
            for key in ("curves", "keys_before", "keys_after"):
                totals[key] += getattr(reduced, key)
            totals["worst_mm"] = max(totals["worst_mm"], reduced.worst_mm)
            totals["worst_deg"] = max(totals["worst_deg"], reduced.worst_deg)
            out["keys"] = totals
    out["rotations"] = worst_first(out["rotations"])
    out["unit"] = "; ".join(dict.fromkeys(units)) or "not used (rotations only)"
    out["timing"] = "; ".join(dict.fromkeys(timings)) or None
    out["frames"], out["fps"] = frames, fps
    return out


def _object_warnings(name: str, hip, body) -> list[str]:
    """What the clean of armature ``name`` warned about beyond its bones' own reports (which
    the report gives per bone): hand edits it replaced ("Revert brings them back"), F-curve
    modifiers left on, notes on the action, as the panel says them."""
    out = []
    rotations = body.rotations if body is not None else None
    if body is not None and body.location_problem:
        out.append(f"locations left as they were: {body.location_problem}")
    if hip is not None:
        per_bone = {f"{name} {b.bone}: {w}" for b in hip.bones for w in b.report.warnings}
        out += [w for w in hip.warnings if w not in per_bone]
    if rotations is not None:
        per_bone = {f"{name} {b} rotation: {w}" for b, _, r in rotations.bones for w in r.warnings}
        out += [w for w in rotations.warnings if w not in per_bone and w not in out]
    return out


jobs.register_blender_cleaner(clean_take)
