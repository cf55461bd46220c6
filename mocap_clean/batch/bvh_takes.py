"""BVH in, BVH out, without Blender: only the cleaned channels' numbers change (the hip's
position by default; with ``--bones all`` or named bones, those joints' rotation and position
channels)."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Sequence

import numpy as np

from ..core import Params
from ..core.params import MIN_FRAMES
from ..core.rotations import RotationSettings
from ..take.body import (
    BATCH_MAX_FRAMES,
    bvh_rotation_mode,
    choose_body_bones,
    clean_locations_first_frame,
    clean_rotation_tracks,
    means_all_bones,
    reference_pose_frames,
    worst_first,
)
from ..take.bvh import read_bvh, write_bvh
from ..take.feet import feet_summary, lock_bvh
from ..take.frames import BVH_FIRST_FRAME, SceneFrames
from ..take.pipeline import TakeError, choose_bones, resolve_unit
from ..take.ranges import (
    BLEND_DEFAULT_S,
    clean_part_locations,
    clean_part_rotations,
    part_of_range,
)
from .report import fill_entry, fill_rotations


def _unique(bvh, chosen: list[str], owner: str) -> None:
    """Refuse cleaning a joint whose name another joint has too: the channels cleaned and
    the report (by name) could only ever be the first one's."""
    for name in dict.fromkeys(chosen):
        lines = [str(j.line) for j in bvh.joints if j.name == name]
        if len(lines) > 1:
            raise TakeError(
                f"{owner}: {len(lines)} joints are named {name} (lines {', '.join(lines)}): "
                "they cannot be told apart to be cleaned; rename all but one"
            )


def _hip_joints(bvh, requested: list[str], owner: str) -> list[int]:
    """Indices of the joints to clean (the rule: :func:`take.pipeline.choose_bones`)."""
    names = [j.name for j in bvh.joints]
    chosen = choose_bones(
        names,
        [j.parent < 0 for j in bvh.joints],
        [bvh.position_columns(i) is not None for i in range(len(names))],
        requested,
        owner,
        kind="joint",
        what="X/Y/Z position channels",
    )
    _unique(bvh, chosen, owner)
    return [names.index(b) for b in chosen]


def _body_joints(bvh, requested: list[str], owner: str) -> tuple[list[int], list[int]]:
    """(joints whose rotation, joints whose position to clean) for ``--bones all|NAMES``."""
    names = [j.name for j in bvh.joints]
    rot, loc = choose_body_bones(
        names,
        [bvh_rotation_mode(j.channels) is not None for j in bvh.joints],
        [bvh.position_columns(i) is not None for i in range(len(names))],
        requested,
        owner,
        kind="joint",
    )
    _unique(bvh, [*rot, *loc], owner)
    return [names.index(b) for b in rot], [names.index(b) for b in loc]


def _partial_rotations(bvh, requested: list[str]) -> list[str]:
    """Notes for the joints asked for whose rotation channels are not a set of three (left
    as captured: one or two angles are no rotation to clean)."""
    notes = []
    for j in bvh.joints:
        rot = [c for c in j.channels if c.lower().endswith("rotation")]
        if (
            rot
            and bvh_rotation_mode(j.channels) is None
            and (means_all_bones(requested) or j.name in requested)
        ):
            notes.append(
                f"joint {j.name} (line {j.line}): its rotation channels ({' '.join(rot)}) are "
                "not one each of X, Y and Z: its rotation is left as captured"
            )
    return notes


def _rotation_columns(bvh, joint: int) -> tuple[list[int], str]:
    """A joint's rotation columns in x, y, z order and its Blender Euler order."""
    j = bvh.joints[joint]
    cols = [0, 0, 0]
    for k, c in enumerate(j.channels):
        if c.lower().endswith("rotation"):
            cols["xyz".index(c[0].lower())] = j.first_column + k
    return cols, bvh_rotation_mode(j.channels)


def _lock_feet(bvh, m_per_unit, cleaned_joints, keep_first, entry) -> dict:
    """Lock Feet on the cleaned motion: the changed columns; the summary into ``entry``."""
    # the cleaned motion: bvh.data, the cleaned columns written into it (clean_bvh_take)
    changed, lock = lock_bvh(bvh, bvh.data, m_per_unit, bvh.position_columns, keep_first)
    if not lock.legs:
        raise TakeError(
            "--lock-feet found no legs (a chain of hip, knee and ankle joints hanging from "
            "the root)"
        )
    names = {bvh.joints[i].name for i in cleaned_joints}
    outside = sorted(
        {bvh.joints[j].name for g in lock.legs for j in (g.hip, g.knee, g.ankle)} - names
    )
    if outside:
        raise TakeError(
            f"--lock-feet moves the legs, but {', '.join(outside)} "
            "are not among --bones: add them, or use --bones all"
        )
    entry["feet"] = feet_summary(lock, bvh.fps)
    return changed


def clean_bvh_take(
    src: str,
    tmp: str,
    params: Params,
    unit: str,
    bones: list[str],
    entry: dict,
    rotation: RotationSettings | None = None,
    lock: bool = False,
    frames: Sequence[int] | None = None,
    blend_s: float = BLEND_DEFAULT_S,
    finish=None,
):
    """Clean one BVH take into ``tmp`` (the report into ``entry``); ``frames`` (first,
    last), BVH frames counted from 1: only that part, blended in over ``blend_s`` s at each
    edge (:mod:`mocap_clean.take.ranges`), every other frame written as it was read.
    ``finish``, if given, is a context manager ``tmp`` is written inside (the caller
    publishes it there: a Dask run stopping meanwhile writes nothing, batch.dask)."""
    bvh = read_bvh(src, keep_bytes=False)  # its rows' text read back when written
    entry["warnings"] += bvh.warnings
    if len(bvh.data) < MIN_FRAMES:
        raise TakeError(
            f"{len(bvh.data)} complete motion rows: cleaning needs at least {MIN_FRAMES} valid "
            "frames"
        )
    owner = os.path.basename(src)
    if bones:
        rot_joints, joints = _body_joints(bvh, bones, owner)
        entry["warnings"] += _partial_rotations(bvh, bones)
    else:
        rot_joints, joints = [], _hip_joints(bvh, bones, owner)
    m_per_unit, note = resolve_unit(unit, bvh.skeleton_size(), 1.0, "m")
    entry["unit"] = note
    lone = bvh.lone_offset() if unit.lower() == "auto" else None
    if lone:
        entry["warnings"].append(
            f"{lone}: a corrupt value? The unit guess ({note}) rests on it: check the file, "
            "or give the unit (--unit)"
        )
    entry["timing"] = f"frame time {bvh.frame_time:g} s"
    columns: dict[int, np.ndarray] = {}
    tracks = []
    # rotations first: a reference pose they keep on the first frame keeps its positions too
    rot_cols = [_rotation_columns(bvh, i) for i in rot_joints]
    part = None
    if frames is not None:
        numbers = np.arange(1, len(bvh.data) + 1)  # BVH frames count from 1
        part = part_of_range(numbers, frames[0], frames[1], bvh.fps, blend_s, owner)
        entry["part"] = part.summary(bvh.fps)
    # one joint at a time, its cleaned angles written over the ones read (bvh.data) at once:
    # a take is held as read, once as numbers, and one joint's clean (issue 18's memory
    # budget: every joint's results and their copies in degrees held it four times over)
    reports = []
    together = None
    if part is None and len(bvh.data) <= BATCH_MAX_FRAMES:
        # a short take: every joint at once (their cleans' fixed cost paid once, the same
        # bits; issue 18's 1,000-joint chain), its few numbers held twice at most
        every = [(np.radians(bvh.data[:, cols]), order) for cols, order in rot_cols]
        together = iter(clean_rotation_tracks(every, bvh.fps, rotation, smoothing=params.smoothing))
        del every
    for cols, order in rot_cols:
        track = [(np.radians(bvh.data[:, cols]), order)]
        if together is not None:
            res = next(together)
        elif part is None:
            (res,) = clean_rotation_tracks(track, bvh.fps, rotation, smoothing=params.smoothing)
        else:
            (res,) = clean_part_rotations(track, bvh.fps, part, rotation, params.smoothing)
        for a, c in enumerate(cols):
            # outside a part: the numbers as read (radians and back would round them)
            deg = np.degrees(res.rotations[:, a])
            bvh.data[:, c] = deg if part is None else np.where(part.inside, deg, bvh.data[:, c])
            columns[c] = bvh.data[:, c]
        reports.append(res.report)
        del res, track
    rotated = {bvh.joints[i].name: r for i, r in zip(rot_joints, reports, strict=True)}
    take_pose = reference_pose_frames(list(rotated.values()))

    def take_rotations() -> dict:
        """The hip alone: every joint's rotation, cleaned only to read the first-frame rule."""
        idx = [i for i, j in enumerate(bvh.joints) if bvh_rotation_mode(j.channels)]
        cols = [_rotation_columns(bvh, i) for i in idx]
        res = clean_rotation_tracks(
            [(np.radians(bvh.data[:, c]), order) for c, order in cols], bvh.fps, rotation
        )
        return {bvh.joints[i].name: r.report for i, r in zip(idx, res, strict=True)}

    # the report names Blender's frames: the importer puts the first frame on frame 1
    scene = SceneFrames(BVH_FIRST_FRAME)
    entry["first_frame"] = BVH_FIRST_FRAME
    if joints:
        cols = [bvh.position_columns(i) for i in joints]
        world = np.stack([bvh.data[:, c] * m_per_unit for c in cols])
        names = [bvh.joints[i].name for i in joints]
        if part is None:
            out = clean_locations_first_frame(
                world, bvh.fps, params, names, rotated if rot_joints else take_rotations
            )
        else:
            out = clean_part_locations(
                world, bvh.fps, params, part, names, rotated if rot_joints else take_rotations
            )
        for k, cc in enumerate(cols):
            for a, c in enumerate(cc):
                value = out.position[k, :, a] / m_per_unit
                if part is not None:
                    value = np.where(part.inside, value, bvh.data[:, c])
                bvh.data[:, c] = value
                columns[c] = bvh.data[:, c]
        fill_entry(entry, names, [scene.location_report(r) for r in out.report])
        tracks = [
            (bvh.joints[i].name, world[k], out.position[k], out.acceleration[k], bvh.fps)
            for k, i in enumerate(joints)
        ]
    cleaned = [
        (bvh.joints[i].name, order, scene.rotation_report(rep))
        for i, (_, order), rep in zip(rot_joints, rot_cols, reports, strict=True)
    ]
    if cleaned:
        fill_rotations(entry, worst_first(cleaned), len(bvh.data), bvh.fps)
    if lock:
        columns.update(_lock_feet(bvh, m_per_unit, rot_joints, take_pose, entry))
    with finish if finish is not None else contextlib.nullcontext():
        write_bvh(bvh, columns, tmp, None if part is None else part.inside)
    return tracks
