"""Cleaning an armature's hip curves: gather, one core call, write back; revert; A/B swap.

Non-destructive design: the first Clean copies the object's action to ``<name>.raw`` (fake
user, so it survives saving) and remembers both actions on the object. Every Clean reads the
raw copy and bakes into the working action, so cleaning twice gives identical keys. Nothing is
changed until every check has passed.

Every curve a clean changes goes through :class:`Changes`: the first time since the last
Revert it keeps the curve as it was in ``<name>.before`` (fake user), with a digest of what it
wrote. Revert puts back exactly those curves, bit for bit, and nothing else. Once the animator
edits a curve a clean wrote, the next clean keeps the take as it is then (hand edits and all)
for Revert, and says when it replaces hand edits. The raw copy and ``<name>.before`` carry
:data:`KEPT_MARK`: no clean, Reduce Keys or Revert ever writes into them (Show Raw shows a
copy of the raw take). An armature sharing its action with others gets its own copy at its
first clean, so their take and the raw copy stay as they were.
"""

from __future__ import annotations

import contextlib
import json
import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import bpy
import numpy as np

from ..core import MIN_FRAMES, CleanReport, Params
from ..take.body import clean_locations_first_frame
from ..take.frames import SceneFrames, fps_problem
from ..take.pipeline import TakeError, bone_summary
from ..take.ranges import (
    BLEND_DEFAULT_S,
    Part,
    clean_part_locations,
    frame_span,
    part_of_frames,
    part_of_range,
)
from . import compat, fcurve_io, rig
from .rig import RigError

_GRID_TOL = 1e-3  # frames: keys closer than this to a uniform grid are on it


@dataclass(frozen=True)
class PartRequest:
    """The part of the take a clean works on (issue 17 §8): the scene's preview range
    (``first``-``last``, scene frames) or, with ``selected_keys``, the frames of each bone's
    selected keys; blended in over ``blend_s`` s at each edge (:mod:`mocap_clean.take.ranges`).
    """

    first: float | None = None
    last: float | None = None
    selected_keys: bool = False
    blend_s: float = BLEND_DEFAULT_S
    #: a range reaching past the take's keys is an error (the batch's --frames), not cut
    strict: bool = False


def part_request(scene, selected_keys: bool, blend_s: float) -> PartRequest | None:
    """What the panel asks for: the selected keys (the option on), else the preview range
    (the scene's Use Preview Range on), else None (the whole take)."""
    if selected_keys:
        return PartRequest(selected_keys=True, blend_s=blend_s)
    if scene.use_preview_range:
        return PartRequest(
            float(scene.frame_preview_start), float(scene.frame_preview_end), False, blend_s
        )
    return None


def part_for(request, frames: np.ndarray, fps: float, owner: str, curves) -> Part | None:
    """The :class:`Part` of a bone's frame grid ``frames`` (scene frames) for ``request``;
    None when it asks for selected keys and ``curves`` have none. A preview range reaching
    past the take's keys is cut to them.

    Raises
    ------
    CleanError
        The preview range misses the take, or the part holds too few frames.
    """
    try:
        if request.selected_keys:
            inside = fcurve_io.selected_frames(curves, frames)
            if not inside.any():
                return None
            return part_of_frames(inside, frames, fps, request.blend_s, owner, "selected keys")
        if request.strict:
            return part_of_range(frames, request.first, request.last, fps, request.blend_s, owner)
        first = max(request.first, float(frames[0]))
        last = min(request.last, float(frames[-1]))
        if first > last:
            raise CleanError(
                f"{owner}: the preview range {frame_span(request.first, request.last)} lies "
                f"outside the take (keys on frames {frame_span(frames[0], frames[-1])}): set it "
                "on the take, "
                "or turn Use Preview Range off to clean the whole take"
            )
        return part_of_range(frames, first, last, fps, request.blend_s, owner)
    except TakeError as exc:
        raise CleanError(str(exc)) from exc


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
                f"max correction {r.largest_correction_mm:.1f} mm{_frame_of(r)}, jerk "
                f"{r.jerk_reduction:.1f}x lower"
            )
        return f"{self.name}: " + "; ".join(parts)


def _frame_of(report) -> str:
    """Where a report's largest correction is (" at frame 401", scene frames); "" without
    one."""
    at = report.largest_correction_frame
    return f" at frame {at:g}" if report.largest_correction_mm > 0 else ""


def _state(obj):
    return obj.mocap_clean


#: ID property on the actions Mocap Clean keeps (the raw copy, the curves before the cleans),
#: saying what it is: nothing is ever cleaned or reverted into them.
KEPT_MARK = "mocap_clean_kept"


def kept_role(action) -> str | None:
    """What a kept action is ("the raw take of ...") or None for an ordinary action."""
    if action is None:
        return None
    role = action.get(KEPT_MARK)
    if role:
        return str(role)
    for other in bpy.data.objects:  # raw copies made before the mark
        st = getattr(other, "mocap_clean", None)
        if st is not None and st.raw_action == action:
            return f"the raw take {other.name} keeps"
    return None


def _mark(action, role: str) -> None:
    action[KEPT_MARK] = role
    action.use_fake_user = True


def working_action(obj):
    """The action Clean writes to: the assigned one, or the clean one while raw is shown.

    Raises
    ------
    CleanError
        The assigned action is one Mocap Clean keeps (the raw copy picked in the Action
        Editor): writing into it would lose the capture.
    """
    st = _state(obj)
    if st.showing_raw and st.clean_action is not None:
        action = st.clean_action
    else:
        action = compat.assigned_action(obj)
    role = kept_role(action)
    if role is not None:
        clean = st.clean_action.name if st.clean_action is not None else "the take"
        raise CleanError(
            f"{obj.name}: its action {action.name} is {role}, kept as it is so that nothing "
            f"is lost: it is never cleaned, reduced or reverted. Assign {clean} in the Action "
            f"Editor (Show Raw shows the raw take safely; a copy of it you mean to clean: "
            f"delete its custom property {KEPT_MARK})"
        )
    return action


def take_fps(scene, fps: float = 0.0) -> float:
    """The take's frame rate, Hz: ``fps`` (the panel's Frame Rate) or, for 0, the scene's.

    Raises
    ------
    CleanError
        Outside :data:`~mocap_clean.take.frames.FPS_MIN` - ``FPS_MAX`` (0.001 fps was
        cleaned, "contacts 5000 s"; the batch refuses such a Frame Time).
    """
    rate = float(fps) if fps else scene.render.fps / scene.render.fps_base
    why = fps_problem(rate)
    if why:
        where = "the Frame Rate set for the clean" if fps else "the scene's frame rate"
        raise CleanError(
            f"{why}: {where} - set the take's frame rate (0 = the scene's, Output Properties "
            "> Frame Rate)"
        )
    return rate


def copied_from(obj) -> str | None:
    """The object whose clean history ``obj`` holds a copy of (None: its own): duplicating
    an armature (Shift+D, Alt+D, ``Object.copy``) copies its state with the same raw copy and
    Revert's copy, which two objects must not share (a probe after torture run 20: Revert of a
    linked duplicate left the take cleaned). The history belongs to the object it names as
    its owner (a state from before owners were kept: to the first object that claims it).
    Read only: usable in a poll."""
    st = _state(obj)
    if st.raw_action is None or st.owner == obj.name:
        return None
    if st.owner:
        named = bpy.data.objects.get(st.owner)
        candidates = [named] if named is not None else []
    else:
        candidates = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    for other in candidates:
        theirs = getattr(other, "mocap_clean", None)
        if other == obj or theirs is None or theirs.owner != other.name:
            continue
        if theirs.raw_action == st.raw_action or (
            st.before_action is not None and theirs.before_action == st.before_action
        ):
            return other.name
    return None  # renamed, or the first to claim it: its own


class ForgottenTake(str):
    """The name of the raw copy :func:`_forget_other_take` let go of; ``copied_from``: the
    object whose history it was, when the state was a duplicate's copy."""

    copied_from: str | None = None


def _forget_other_take(obj) -> str | None:
    """A different action was assigned since the last clean (or the state is a copy of
    another object's, :func:`copied_from`): it is a new take, with no raw copy yet. (The old
    raw copy stays in the file, with its fake user.) Returns the name of the old raw copy
    when that happened (a :class:`ForgottenTake`)."""
    st = _state(obj)
    current = compat.assigned_action(obj)
    ours = [a for a in (st.raw_action, st.clean_action, st.raw_view) if a is not None]
    source = copied_from(obj)
    if st.raw_action is not None and st.owner != obj.name and source is None:
        st.owner = obj.name  # renamed, or a state from before owners were kept: its own
    if st.raw_action is not None and (
        source is not None or (current is not None and current not in ours)
    ):
        old = ForgottenTake(st.raw_action.name)
        old.copied_from = source
        st.owner = obj.name
        st.raw_action = None
        st.clean_action = None
        st.showing_raw = False
        st.raw_view = None
        st.raw_digest = ""
        # the earlier take's curves kept for Revert stay in the file (<take>.before)
        st.changed.clear()
        st.before_action = None
        st.before_state = ""
        st.reports.clear()
        st.rotation_reports.clear()
        st.repairs.clear()
        st.summary = ""
        return old
    return None


def _not_cleaned(obj, forgotten: str | None, what: str) -> CleanError:
    current = compat.assigned_action(obj)
    source = getattr(forgotten, "copied_from", None)
    if source is not None:
        return CleanError(
            f"{obj.name} is a copy of {source}, whose cleans (its raw copy {forgotten}, "
            f"Revert) stay with {source}; {obj.name} has not been cleaned itself: {what}"
        )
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


def _read_bone(
    obj, curves: list, keys: list, frames: np.ndarray, bone: str, snaps: list
) -> np.ndarray:
    """(N, 3) location values; an axis without a curve keeps the pose bone's value."""
    loc = np.empty((len(frames), 3))
    pose = obj.pose.bones[bone]
    for i, (fc, k, snap) in enumerate(zip(curves, keys, snaps, strict=True)):
        if fc is None:
            loc[:, i] = pose.location[i]
            continue
        loc[:, i] = fcurve_io.sample(fc, frames, k, snap)  # (a locked curve is only read)
    if not np.isfinite(loc).all():
        raise CleanError(f"{obj.name}: bone {bone} has NaN or infinite location keys")
    return loc


def _current(obj, curves: list, frames: np.ndarray, raw: np.ndarray, bone: str) -> np.ndarray:
    """(N, 3) the bone's location in the working action now (what a part meets at its
    edges); an axis without keys there: ``raw``'s."""
    now = raw.copy()
    for i, fc in enumerate(curves):
        if fc is not None and len(fc.keyframe_points):
            now[:, i] = fcurve_io.sample(fc, frames)
    if not np.isfinite(now).all():
        raise CleanError(f"{obj.name}: bone {bone} has NaN or infinite location keys")
    return now


def clean_armature(
    obj,
    scene,
    params: Params,
    unit: str = "AUTO",
    bones=(),
    fps: float = 0.0,
    rotations=None,
    part: PartRequest | None = None,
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
    rotations : dict or callable, optional
        The take's cleaned rotations ``{bone: RotationReport}`` (Clean Bones gives those it
        cleaned), or a function returning them; None: the armature's rotations, cleaned when
        a first frame would be repaired. They decide the one first-frame rule
        (:func:`mocap_clean.take.body.clean_locations_first_frame`): a bad first frame is
        repaired, a reference pose kept.
    part : PartRequest, optional
        Only that part of the take (the preview range, or each bone's selected keys): the
        keys outside it keep every attribute bit for bit; inside, the cleaned values are
        blended into the working action's at each edge. None: the whole take.

    Every frame the result names (warnings, notes, segments, repairs) is a scene frame
    (:mod:`mocap_clean.take.frames`).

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
    fps_note = "the scene's" if not fps else "set for the clean"
    fps = take_fps(scene, fps)
    m_per_bu, unit_note = rig.metres_per_unit(obj, scene, unit)
    skipped: dict[str, list[str]] = {}
    for bone in names:
        pb = obj.pose.bones[bone]
        written = target_curves.get(bone, [None] * 3)
        for i, fc in enumerate(curves[bone]):
            if pb.lock_location[i]:
                skipped.setdefault(bone, []).append(f"{'XYZ'[i]} (locked)")
            elif written[i] is not None and written[i].lock:
                # a locked F-curve is one the animator froze: left as it is, like a locked
                # axis (torture run 19, W8: the whole clean was refused)
                skipped.setdefault(bone, []).append(f"{'XYZ'[i]} (locked curve)")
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
        keyed = [fc if fc is not None and len(fc.keyframe_points) else None for fc in curves[bone]]
        if not any(keyed):
            raise CleanError(
                f"{obj.name}: bone {bone}'s location curves have no keys: nothing to clean"
            )
        # the raw copy's curves read once, for the clean and for the raw copy's check
        read = [source_keys(obj, source, fc) if fc else (None, None) for fc in keyed]
        keys, snaps = [r[0] for r in read], [r[1] for r in read]
        frames, step, timing = sample_grid([k[0] for k in keys if k is not None])
        if len(frames) < MIN_FRAMES:
            raise CleanError(
                f"{obj.name}: bone {bone} has {len(frames)} frames; at least {MIN_FRAMES} needed"
            )
        loc = _read_bone(obj, keyed, keys, frames, bone, snaps)
        space = rig.bone_space(obj, bone, m_per_bu)
        cut, now = None, None
        if part is not None:
            shown = target_curves.get(bone, [None, None, None])
            cut = part_for(part, frames, fps / step, f"{obj.name} {bone}", shown)
            if cut is None:
                skipped.setdefault(bone, []).append("XYZ (no selected keys)")
                continue
            now = space.to_world(_current(obj, shown, frames, loc, bone))
        gathered.append((bone, frames, step, timing, space, space.to_world(loc), cut, now))
    if not gathered:
        raise CleanError(
            f"{obj.name}: no selected keys on the location curves of {', '.join(names)}: "
            "select keys in the Graph Editor or Dope Sheet (or turn Selected Keys Only off)"
        )

    results: list[BoneResult] = []
    baked = []
    # bones sharing a grid are cleaned in one vectorised core call
    groups: dict[tuple, list[int]] = {}
    # (and the same part)
    for i, (_, frames, step, _, _, _, cut, _) in enumerate(gathered):
        mask = None if cut is None else cut.inside.tobytes()
        groups.setdefault((len(frames), float(frames[0]), step, mask), []).append(i)
    if rotations is None:
        cached: list[dict] = []

        def rotations() -> dict:
            if not cached:  # (bones imports this module: imported here, where it is needed)
                from .bones import take_rotation_reports

                cached.append(take_rotation_reports(obj, scene, fps))
            return cached[0]

    for (_, first, step, _), idx in groups.items():
        world = np.stack([gathered[i][5] for i in idx])
        bones_here = [gathered[i][0] for i in idx]
        cut = gathered[idx[0]][6]
        if cut is None:
            out = clean_locations_first_frame(world, fps / step, params, bones_here, rotations)
        else:
            now = np.stack([gathered[i][7] for i in idx])
            out = clean_part_locations(world, fps / step, params, cut, bones_here, rotations, now)
        scene_frames = SceneFrames(first, step)
        for j, i in enumerate(idx):
            bone, frames, _, _, space, _, _, _ = gathered[i]
            inside = None if cut is None else cut.inside
            baked.append((bone, frames, space.to_local(out.position[j]), inside))
            report = scene_frames.location_report(out.report[j])
            results.append(BoneResult(bone, report, world[j], out.position[j], out.acceleration[j]))

    target, notes = prepare_write(obj)
    changes = Changes(obj, target)
    edited = []
    for bone, frames, local, inside in baked:
        keep = {s.split()[0] for s in skipped.get(bone, ())}
        for i in range(3):
            if "XYZ"[i] in keep:
                continue
            path = rig.location_path(bone)
            if inside is None:
                args = (fcurve_io.write_baked, frames, local[:, i])
            else:  # only the part: every key outside it stays as it is
                args = (fcurve_io.write_part, frames, local[:, i], inside)
            if changes.write(path, i, bone, *args):
                edited.append(f"{bone} location {'XYZ'[i]}")
    timing = "; ".join(dict.fromkeys(g[3] for g in gathered))
    warnings = [f"{obj.name}: {n}" for n in notes]
    warnings += replaced_edits(obj, edited)
    written = rig.location_curves(target)
    warnings += modifier_notes(
        obj,
        {
            f"{bone} location {'XYZ'[i]}": fc
            for bone, *_ in baked
            for i, fc in enumerate(written.get(bone, ()))
        },
    )
    results.sort(key=lambda b: -b.report.largest_correction_mm)  # the worst first
    warnings += [f"{obj.name} {b.bone}: {w}" for b in results for w in b.report.warnings]
    warnings += [
        f"{obj.name} {bone}: location {', '.join(axes)} left as it was"
        for bone, axes in skipped.items()
    ]
    result = ObjectResult(obj.name, results, unit_note, timing, warnings)
    _store_report(obj, result, fps, fps_note, skipped)
    return result


@dataclass
class _OneClean:
    """Digests already known within one operator call (:func:`one_clean`), so that a Whole
    Body - its rotations, locations and Lock Feet, each writing through :class:`Changes` -
    reads every curve's keys about once instead of seven times (4-6 s of a 4,500-frame
    take's 31 bones went to reading keys for digests)."""

    #: the raw copy's {(path, index): digest}, by its F-curve container (nothing writes it)
    raw: dict[int, dict[tuple[str, int], str]] = field(default_factory=dict)
    #: digests of curves read in this call from a container that may be the raw copy
    raw_read: dict[int, dict[tuple[str, int], str]] = field(default_factory=dict)
    #: {(container, path, index): (digest, KeySnapshot)} of the curves written in this call,
    #: as written
    written: dict[tuple[int, str, int], tuple] = field(default_factory=dict)


_one_clean: _OneClean | None = None


@contextlib.contextmanager
def one_clean() -> Iterator[None]:
    """One operator call's writes: digests of what it read or wrote are kept for the call
    (within it nothing but :class:`Changes` writes the curves it tracks). Nests."""
    global _one_clean
    outer = _one_clean
    if outer is None:
        _one_clean = _OneClean()
    try:
        yield
    finally:
        _one_clean = outer


def _raw_digests(raw) -> dict[tuple[str, int], str]:
    """The raw copy's per-curve digests (read once per :func:`one_clean`; the curves a clean
    read already from :func:`_source_snapshot`)."""
    if _one_clean is None:
        return fcurve_io.curve_digests(raw)
    key = raw.as_pointer()
    if key not in _one_clean.raw:
        known = _one_clean.raw_read.get(key, {})
        _one_clean.raw[key] = {
            (fc.data_path, fc.array_index): known.get((fc.data_path, fc.array_index))
            or fcurve_io.digest(fc)
            for fc in raw.fcurves
        }
    return _one_clean.raw[key]


def source_keys(obj, source, fc) -> tuple[tuple, fcurve_io.KeySnapshot | None]:
    """The keys (:func:`fcurve_io.key_frames_values`) of a curve a clean reads from the
    F-curve container ``source``, and its snapshot when that was read with them: within
    :func:`one_clean`, a raw copy's curve is read once for the clean and for the raw copy's
    check (the first clean reads its target: only the keys, :class:`Changes` the rest)."""
    st = _state(obj)
    if _one_clean is not None and st.raw_action is not None:
        raw = compat.fcurve_container(obj, st.raw_action)
        if raw is not None and raw.as_pointer() == source.as_pointer():
            snap = _source_snapshot(source, fc)
            return fcurve_io.snapshot_keys(snap), snap
    return fcurve_io.key_frames_values(fc), None


def written_snapshot(container, fc) -> fcurve_io.KeySnapshot | None:
    """The snapshot of ``container``'s curve ``fc`` as :class:`Changes` wrote it in this
    :func:`one_clean` call (None: not written in it): its keys without reading them again."""
    if _one_clean is None:
        return None
    known = _one_clean.written.get((container.as_pointer(), fc.data_path, fc.array_index))
    return known[1] if known is not None else None


def _source_snapshot(container, fc) -> fcurve_io.KeySnapshot:
    """The snapshot of a raw copy's curve a clean reads its keys from; its digest is kept for
    the call's raw-copy check (nothing writes the raw copy), so that the curve is read once
    for both."""
    snap = fcurve_io.snapshot(fc)
    if _one_clean is not None and container.as_pointer() not in _one_clean.raw:
        known = _one_clean.raw_read.setdefault(container.as_pointer(), {})
        known[fc.data_path, fc.array_index] = fcurve_io.snapshot_digest(snap)
    return snap


def prepare_write(obj) -> tuple[object, list[str]]:
    """Before a clean changes anything: the raw copy made (the first time), and an action of
    the object's own when it shares its action with other armatures (their take stays as it
    is). Returns the working action's F-curve container and notes for the report."""
    st = _state(obj)
    action = working_action(obj)
    notes = []
    # shared at the first clean, or since (a linked duplicate made after it)
    others = compat.other_users(obj, action)
    if others and obj.animation_data.use_tweak_mode:
        raise CleanError(
            f"{obj.name} shares its action {action.name} with {', '.join(others)} and is "
            "in NLA tweak mode: leave tweak mode (Tab in the NLA Editor) so that it can "
            "get its own copy to clean"
        )
    if st.raw_action is None:
        if st.clean_action is not None and st.clean_action == action:
            # the raw copy was deleted after a clean (torture run 18b: remade from the cleaned
            # keys without a word): say so; the user's deletion stands
            notes.append(
                "its raw copy was deleted: this clean started from the take as it is now "
                f"(already cleaned), kept as its new raw copy {action.name}.raw; Revert still "
                "restores the take as it was before the cleans"
            )
        raw = action.copy()
        raw.name = action.name + ".raw"
        _mark(raw, f"the raw take of {action.name}")
        st.raw_action = raw
        st.clean_action = action
        st.owner = obj.name
        raw_cont = compat.fcurve_container(obj, raw)
        st.raw_digest = fcurve_io.container_digest(raw_cont, _raw_digests(raw_cont))
    else:
        raw = compat.fcurve_container(obj, st.raw_action)
        now = (
            fcurve_io.container_digest(raw, _raw_digests(raw))
            if st.raw_digest and raw is not None
            else ""
        )
        if now and now != st.raw_digest:
            notes.append(
                f"the raw copy {st.raw_action.name} was edited since the first clean made it; "
                "this clean started from it as it is now"
            )
            st.raw_digest = now  # told once
    if others:  # this object gets its own copy, theirs stays as it is
        own = action.copy()
        own.name = f"{action.name} {obj.name}"
        if not st.showing_raw:  # (shown raw: Show Clean assigns it)
            compat.assign_action(obj, own)
        notes.append(
            f"its action {action.name} is shared with {', '.join(others)}: {obj.name} now "
            f"has its own copy {own.name} (cleaned), theirs is left as it was"
        )
        action = st.clean_action = own
    return compat.fcurve_container(obj, action), notes


def modifier_notes(obj, curves: dict[str, object]) -> list[str]:
    """What a clean did with the F-curve modifiers of the curves it wrote ({label: curve}):
    baked the keys without them and left them on (:func:`fcurve_io.sample`)."""
    out = []
    for label, fc in curves.items():
        mods = fcurve_io.active_modifiers(fc) if fc is not None else []
        if mods:
            one = len(mods) == 1
            out.append(
                f"{obj.name} {label}: its F-curve modifier{'' if one else 's'} "
                f"{', '.join(mods)} {'was' if one else 'were'} left on and not baked: the clean "
                f"read and wrote the keys without {'it' if one else 'them'}, so "
                f"{'it applies' if one else 'they apply'} once, on top of the cleaned keys"
            )
    return out


def replaced_edits(obj, curves: list[str]) -> list[str]:
    """The warning for curves a clean rewrote over hand edits (none: no warning)."""
    if not curves:
        return []
    shown = ", ".join(curves[:6]) + (f" and {len(curves) - 6} more" if len(curves) > 6 else "")
    return [
        f"{obj.name}: this clean replaced hand edits made since the last clean on {shown} "
        "(Revert brings them back)"
    ]


class Changes:
    """The writes of one clean into the working action's container ``target``, kept for
    Revert (the module docstring)."""

    def __init__(self, obj, target):
        self.obj = obj
        self.st = _state(obj)
        self.target = target
        # indices, not items: adding to a collection may move its items in memory
        self.index = {(c.data_path, c.index): i for i, c in enumerate(self.st.changed)}
        raw = self.st.raw_action
        self.raw = compat.fcurve_container(obj, raw) if raw is not None else None
        if not self.index:  # the first clean since the last Revert: the state before it
            self._keep_state({})
        current = {key: target.fcurves.find(key[0], index=key[1]) for key in self.index}
        #: {(path, index): KeySnapshot} of tracked curves as they are now, each read once: for
        #: the hand-edit check, for Revert's copy and for the snapshot after a write
        self.now = {key: self._snapshot_now(key, fc) for key, fc in current.items()}
        digests = {
            key: fcurve_io.snapshot_digest(snap) if snap is not None else ""
            for key, snap in self.now.items()
        }
        #: the tracked curves the animator edited since the clean that wrote them, kept for
        #: Revert at this clean's first write (:meth:`_settle`): a clean that writes nothing
        #: (a refused Reduce Keys) leaves Revert's copy as it was (torture run 19, D3)
        # (not the contact keys, which Revert keeps when edited anyway: Detect Contacts
        # rewriting them between Clean Bones and Reduce Keys made Revert go back to the
        # cleaned take while it said "as they were before the cleans", torture run 20)
        self._edited_since = [
            key
            for key, i in self.index.items()
            if digests[key] != self.st.changed[i].digest and not self.st.changed[i].keep_edited
        ]
        self._digests_now = digests
        self._current = current

    def _settle(self) -> None:
        """Before this clean's first change: if the animator edited what an earlier clean
        wrote, Revert now goes back to the take as it is, hand edits and all (the raw take
        stays in its copy), its custom properties and contact fingerprints too (issue 18
        W11: the contact curves were lost)."""
        if not self._edited_since:
            return
        self._edited_since = []
        for key, i in self.index.items():
            item = self.st.changed[i]
            digest = self._digests_now[key]
            item.edited = item.edited or digest != item.digest
            self._keep(item, self._current[key], self.now[key])
            item.digest = digest
        self._keep_state(_before_state(self.st)["props"])

    def _keep_state(self, props: dict) -> None:
        """Keep, for Revert, the contact fingerprints and the custom properties ``props``
        (names) as they are now."""
        obj = self.obj
        now = {name: _property_now(obj, name) for name in props}
        state = {"contacts_written": self.st.contacts_written, "props": now}
        self.st.before_state = json.dumps(state)

    def keep_property(self, name: str) -> None:
        """Before a clean sets the object's custom property ``name``: its value kept (or
        that it did not exist) the first time since the last Revert, for Revert."""
        self._settle()
        state = _before_state(self.st)
        if name not in state["props"]:
            state["props"][name] = _property_now(self.obj, name)
            self.st.before_state = json.dumps(state)

    def write(
        self, path: str, index: int, group: str, fn, *args, keep_edited: bool = False
    ) -> bool:
        """``fn(fcurve, *args)`` on the curve ``path[index]`` (created, in ``group``, if
        missing), its state before kept. True: it replaced hand edits. ``keep_edited``: a
        hand edit of it made after this clean is kept by Revert (the contact keys: the
        animator's work, which the next clean reads)."""
        self._settle()
        fc = self.target.fcurves.find(path, index=index)
        i = self.index.get((path, index))
        if i is None:
            item = self.st.changed.add()
            item.data_path, item.index, item.group = path, index, group
            item.keep_edited = keep_edited
            i = self.index[path, index] = len(self.st.changed) - 1
            snap = fcurve_io.snapshot(fc) if fc is not None else None  # read once for all
            edited = self._differs_from_raw(path, index, snap)
            self._keep(item, fc, snap)
        else:
            item = self.st.changed[i]
            edited, item.edited = item.edited, False
            snap = self.now.get((path, index))
        if fc is None:
            fc = compat.new_fcurve(self.target, path, index, group)
        after = None
        if fn is fcurve_io.write_baked:  # the keys after it, read only where it changed them
            after = fn(fc, *args, before=snap)
        else:
            fn(fc, *args)
        if after is None:
            after = fcurve_io.snapshot(fc)
        self.now[path, index] = after
        written = self.st.changed[i].digest = fcurve_io.snapshot_digest(after)
        if _one_clean is not None:
            _one_clean.written[self.target.as_pointer(), path, index] = (written, after)
        return edited

    def _snapshot_now(self, key: tuple[str, int], fc) -> fcurve_io.KeySnapshot | None:
        """The tracked curve ``fc`` as it is now (None: missing): known without reading it
        when this operator call wrote it (nothing else writes it within the call)."""
        if fc is None:
            return None
        if _one_clean is not None:
            known = _one_clean.written.get((self.target.as_pointer(), *key))
            if known is not None and known[0] == self.st.changed[self.index[key]].digest:
                return known[1]
        return fcurve_io.snapshot(fc)

    def _differs_from_raw(self, path: str, index: int, snap) -> bool:
        """Whether the curve (its snapshot, None: missing) differs from the raw take's."""
        raw = self.raw.fcurves.find(path, index=index) if self.raw is not None else None
        if raw is None or snap is None:
            return (raw is None) != (snap is None)
        if _one_clean is None:
            before = fcurve_io.digest(raw)
        else:
            before = _raw_digests(self.raw)[path, index]
        return before != fcurve_io.snapshot_digest(snap)

    def _keep(self, item, fc, snap=None) -> None:
        item.existed = fc is not None
        _put_curve(_before_container(self.obj), item, fc, snap)


def _before_state(st) -> dict:
    """The object's state before the cleans since the last Revert (:class:`Changes`)."""
    try:
        state = json.loads(st.before_state or "{}")
    except ValueError:
        state = {}
    state.setdefault("contacts_written", st.contacts_written)
    state.setdefault("props", {})
    return state


def _property_now(obj, name: str) -> list:
    """[existed, value] of the object's custom property ``name`` (a float, as the contact
    properties are)."""
    if name not in obj.keys():
        return [False, 0.0]
    return [True, float(obj[name])]


def _put_curve(container, item, src, snap: fcurve_io.KeySnapshot | None = None) -> None:
    """Make ``container``'s curve ``item.data_path[item.index]`` a copy of the F-curve ``src``
    (keys, handles, interpolation; ``snap``: its snapshot, when already read), made if
    missing; removed when ``src`` is None."""
    dst = container.fcurves.find(item.data_path, index=item.index)
    if src is None:
        if dst is not None:
            container.fcurves.remove(dst)
        return
    if dst is None:
        dst = compat.new_fcurve(container, item.data_path, item.index, item.group)
    fcurve_io.restore(dst, snap if snap is not None else fcurve_io.snapshot(src))


def _before_container(obj):
    """The F-curve container of ``<take>.before`` (made empty the first time)."""
    st = _state(obj)
    if st.before_action is None:
        action = working_action(obj)
        before = action.copy()  # the object's slot with it (4.4+)
        before.name = action.name + ".before"
        _mark(before, f"where Revert keeps the curves of {action.name} the cleans changed")
        cont = compat.fcurve_container(obj, before)
        for fc in list(cont.fcurves):
            cont.fcurves.remove(fc)
        st.before_action = before
    return compat.fcurve_container(obj, st.before_action)


def describe_curves(paths) -> str:
    """'the rotation and location curves of 31 bones' for the data paths ``paths``."""
    kinds: dict[str, set[str]] = {}
    for path in paths:
        bone = rig.bone_of_path(path)
        if path.startswith('["') and path.endswith('"]'):  # a custom property's curve
            kind = bpy.utils.unescape_identifier(path[2:-2])
        elif path.endswith(".location"):
            kind = "location"
        elif rig.is_rotation_path(path):
            kind = "rotation"
        else:
            kind = path.rsplit(".", 1)[-1] if bone is not None else path
        kinds.setdefault(bone if bone is not None else "the armature", set()).add(kind)
    order = {"rotation": 0, "location": 1}
    groups: dict[tuple, list[str]] = {}
    for bone, ks in kinds.items():
        groups.setdefault(tuple(sorted(ks, key=lambda k: (order.get(k, 2), k))), []).append(bone)
    phrases = []
    for ks, bones in groups.items():
        who = ", ".join(bones) if len(bones) <= 3 else f"{len(bones)} bones"
        phrases.append(f"the {' and '.join(ks)} curves of {who}")
    return " and ".join(phrases)


def _store_report(obj, result: ObjectResult, fps: float, fps_note: str, skipped: dict) -> None:
    st = _state(obj)
    st.reports.clear()
    for b in result.bones:
        item = st.reports.add()
        summary = bone_summary(b.report)  # the same summary the batch report gives
        item.bone = b.bone
        for key in ("noise_mm", "frames", "frames_repaired", "largest_correction_mm"):
            setattr(item, key, summary[key])
        item.largest_frame = float(summary["largest_correction_frame"])
        item.jerk_before, item.jerk_after = summary["jerk_before"], summary["jerk_after"]
        item.segments = len(summary["segments"])
        item.frames_kept_raw = summary["frames_kept_raw"]
        item.warnings = "\n".join(summary["warnings"])
        item.notes = "\n".join(
            [*summary["notes"], *(f"location {a} left as it was" for a in skipped.get(b.bone, ()))]
        )
    store_repairs(obj, "location", [(b.bone, b.report.repairs) for b in result.bones], "mm")
    st.unit_note = result.unit_note
    st.timing_note = f"{result.timing_note}; cleaned at {fps:g} fps ({fps_note})"
    st.summary = result.summary()


def store_repairs(obj, kind: str, repairs, unit: str) -> None:
    """Keep the repairs of the last clean of ``kind`` ("location" or "rotation") on the
    take's state, for the previous / next repair buttons (:mod:`.repairs`): ``repairs`` is
    ``[(bone, ((start, stop, size), ...))]`` in scene frames, sizes in ``unit``."""
    st = _state(obj)
    for i in reversed(range(len(st.repairs))):
        if st.repairs[i].kind == kind:
            st.repairs.remove(i)
    for bone, runs in repairs:
        for start, stop, size in runs:
            item = st.repairs.add()
            item.bone, item.kind, item.unit = bone, kind, unit
            item.frame, item.stop, item.size = float(start), float(stop), float(size)


class NothingToRevert(CleanError):
    """Nothing was cleaned since the last Revert; nothing changed."""


def revert(obj) -> str:
    """Put back exactly the curves the cleans since the last Revert changed, bit for bit, as
    they were before (hand edits made between cleans included). Returns what was restored.

    Raises
    ------
    NothingToRevert
        Nothing cleaned since the last Revert.
    CleanError
        Not cleaned, or the working action cannot be edited; nothing changed.
    """
    if obj is None or obj.type != "ARMATURE":
        raise CleanError("select an armature that was cleaned")
    target_action = working_action(obj) if obj.animation_data is not None else None
    forgotten = _forget_other_take(obj)
    st = _state(obj)
    if target_action is None and (st.raw_action is not None or len(st.changed)):
        clean = st.clean_action.name if st.clean_action is not None else "the cleaned take"
        raise CleanError(f"{obj.name} has no action assigned: assign {clean} to revert it")
    if st.raw_action is None and not len(st.changed):  # (a deleted raw copy: Revert still can)
        raise _not_cleaned(obj, forgotten, "nothing to revert")
    if not len(st.changed):
        raise NothingToRevert(
            f"{obj.name}: nothing was cleaned since the last Revert, so nothing was changed"
        )
    if not compat.action_is_editable(target_action):
        raise CleanError(f"action {target_action.name} is linked and cannot be edited")
    target = compat.fcurve_container(obj, target_action)
    before = compat.fcurve_container(obj, st.before_action) if st.before_action else None
    kept = {}
    for item in st.changed:
        src = before.fcurves.find(item.data_path, index=item.index) if before else None
        if item.existed and src is None:
            raise CleanError(
                f"{obj.name}: the curves kept for Revert (the action "
                f"{st.before_action.name if st.before_action else '<take>.before'}) miss "
                f"{item.data_path}[{item.index}]: nothing was changed"
            )
        kept[item.data_path, item.index] = src
    state = _before_state(st)
    edited, kept_edits, paths, made = 0, [], [], []
    for item in st.changed:
        fc = target.fcurves.find(item.data_path, index=item.index)
        if fc is not None and fcurve_io.digest(fc) != item.digest:
            if item.keep_edited:  # the animator's contact keys stay (the next clean reads them)
                kept_edits.append(item.data_path)
                continue
            edited += 1
        # None: a curve the cleans created, removed
        _put_curve(target, item, kept[item.data_path, item.index])
        (paths if item.existed else made).append(item.data_path)
    # the custom properties the cleans set (the contacts'), as they were: removed when a
    # clean made them, unless a kept curve animates them
    removed = []
    for name, (existed, value) in state["props"].items():
        if f'["{bpy.utils.escape_identifier(name)}"]' in kept_edits:
            continue
        if existed:
            obj[name] = value
        elif name in obj.keys():
            del obj[name]
            removed.append(name)
    st.contacts_written = state["contacts_written"]
    said = [f"restored {describe_curves(paths)} as they were before the cleans"] if paths else []
    if made or removed:
        what = [describe_curves(made)] if made else []
        what += [f"the properties {', '.join(removed)}"] if removed else []
        said.append(f"removed {' and '.join(what)}, which the cleans added")
    message = f"{obj.name}: " + "; ".join(said or ["nothing to restore"])
    if edited:
        message += f" (replacing hand edits made since on {edited} curves; Undo brings them back)"
    if kept_edits:
        message += f"; the contact keys edited since are kept ({describe_curves(kept_edits)})"
    st.changed.clear()
    st.before_state = ""
    if st.before_action is not None:
        bpy.data.actions.remove(st.before_action)
        st.before_action = None
    st.reports.clear()
    st.rotation_reports.clear()
    st.repairs.clear()
    st.summary = ""
    st.rotation_note = st.feet_note = st.keys_note = ""
    return message


def drop_kept_actions(obj) -> None:
    """Remove the actions Mocap Clean keeps for ``obj`` (the raw copy, the curves Revert
    needs, the raw take on show) and forget them: for a take written out as FBX or BVH,
    which would carry each of them as one more take."""
    st = _state(obj)
    current = compat.assigned_action(obj)
    for name in ("raw_action", "before_action", "raw_view"):
        action = getattr(st, name)
        setattr(st, name, None)
        if action is not None and action != current:
            bpy.data.actions.remove(action)
    st.changed.clear()
    st.before_state = ""
    st.showing_raw = False
    st.raw_digest = ""


def check_assignable(obj) -> None:
    """Show Raw and Ghost assign actions: not possible in NLA tweak mode."""
    adt = obj.animation_data
    if adt is not None and adt.use_tweak_mode:  # the tweaked strip's action is read-only
        raise CleanError(
            f"{obj.name} is in NLA tweak mode (editing a strip's action): leave tweak mode "
            "(Tab in the NLA Editor) to show the raw or the clean take"
        )


def show_raw(obj, raw: bool) -> str:
    """Show a copy of the raw take (``raw=True``: edits there never reach the raw copy) or
    the cleaned action, for an A/B look. Returns what was done."""
    forgotten = _forget_other_take(obj)
    st = _state(obj)
    if st.raw_action is None or st.clean_action is None:
        raise _not_cleaned(obj, forgotten, "there is no raw copy to show")
    check_assignable(obj)
    if raw:
        if st.raw_view is None:
            view = st.raw_action.copy()
            del view[KEPT_MARK]
            view.use_fake_user = False
            view.name = st.raw_action.name + " shown"
            st.raw_view = view
        compat.assign_action(obj, st.raw_view)
        st.showing_raw = True
        return (
            f"{obj.name}: showing the raw take (a copy: edits there never reach "
            f"{st.raw_action.name})"
        )
    compat.assign_action(obj, st.clean_action)
    st.showing_raw = False
    view, st.raw_view = st.raw_view, None
    message = f"{obj.name}: showing the clean take"
    if view is not None:
        raw_cont = compat.fcurve_container(obj, st.raw_action)
        view_cont = compat.fcurve_container(obj, view)
        if view_cont is not None and fcurve_io.container_digest(
            view_cont
        ) != fcurve_io.container_digest(raw_cont):
            view.name = st.raw_action.name + " edited"
            view.use_fake_user = True
            message += (
                f"; the edits made while the raw take was shown are kept in {view.name} "
                f"({st.raw_action.name} is as captured)"
            )
        else:
            bpy.data.actions.remove(view)
    return message
