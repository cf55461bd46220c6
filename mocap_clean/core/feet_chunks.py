"""Lock Feet on a long take window by window: memory bounded by a window (issue 18's budget).

:func:`.feet.lock_feet` holds every joint's local and world rotation matrices and locations
for every frame, several times over (the input, its forward kinematics before and after, the
output): about 480 bytes a joint-frame, some 20 times a BVH file's text of it.
:func:`lock_feet_chunked` gets the motion from a callback, :data:`CHUNK_JOINT_FRAMES`
joint-frames at a time, and hands each window's locked rotations to another one; what it keeps
for the whole take is a few (N, 3) tracks per leg. No context or cross-fade is needed: apart
from the few whole-take numbers below, every step of the lock is frame by frame (forward
kinematics, the two-bone IK) or works on those per-leg tracks (the contacts, the targets, the
root's lowering), so a window's frames come out as the whole take's would. The whole-take
numbers:

- the legs and the up axis (:func:`.feet.find_legs`, medians and percentiles over the take)
  are found on an even subsample of at most one window of frames;
- a knee's usual hinge axis (the mean of its clearly bent frames') is summed window by window
  before any window is locked.

A take of at most one window is locked by :func:`.feet.lock_feet` itself: bit for bit as
before. A longer one differs by the legs' subsample (the same legs and up axis on a real
take: the hierarchy decides them) and the sums' rounding (``tests/core/test_feet_chunks.py``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .feet import (
    BLEND_S,
    MAX_HIP_DROP_M,
    Contacts,
    FootLock,
    _smooth_cover,
    _usual_axis_sums,
    detect_contacts,
    find_legs,
    leg_plan,
    leg_rotations,
    lock_feet,
    report_points,
    root_of,
)
from .skeleton import Pose, Skeleton, forward

#: Most joint-frames of the take's motion held at once: a window's local and world rotations
#: and locations, before and after the lock, are about 480 bytes a joint-frame (31 MB).
CHUNK_JOINT_FRAMES = 65_536
#: A window is never shorter than this, frames (a skeleton of hundreds of joints).
MIN_WINDOW_FRAMES = 256

#: ``motion(frames)``: the local rotations (n, J, 3, 3) and locations (n, J, 3) m of the
#: take's ``frames`` (a slice, or an index array).
Motion = Callable[[slice | np.ndarray], tuple[np.ndarray, np.ndarray]]
#: ``emit(lo, hi, rotation, location, changed)``: frames lo..hi-1 locked, their local
#: rotations (n, J, 3, 3), locations (n, J, 3) m and changed joints (n, J) bool.
Emit = Callable[[int, int, np.ndarray, np.ndarray, np.ndarray], None]


def window_frames(joints: int, chunk: int = CHUNK_JOINT_FRAMES) -> int:
    """Frames of a window for a skeleton of ``joints`` joints."""
    return max(MIN_WINDOW_FRAMES, chunk // max(joints, 1))


def lock_feet_chunked(
    skeleton: Skeleton,
    motion: Motion,
    n: int,
    fps: float,
    emit: Emit,
    keep_first: int = 0,
    lower_hip: bool = True,
    chunk: int = CHUNK_JOINT_FRAMES,
) -> FootLock:
    """:func:`.feet.lock_feet` on a take of ``n`` frames, at most ``chunk`` joint-frames of it
    at a time.

    Parameters
    ----------
    skeleton : Skeleton
    motion : callable
        ``motion(frames)`` -> local rotations (n, J, 3, 3) and locations (n, J, 3), m, of
        those frames (a slice or an index array) of the (cleaned) take.
    n : int
        Frames of the take.
    fps : float
        Frame rate, Hz.
    emit : callable
        ``emit(lo, hi, rotation, location, changed)`` receives every window's result in
        order: frames lo..hi-1's local rotations and locations (as :class:`.feet.FootLock`'s)
        and their changed joints (hi - lo, J) bool.
    keep_first, lower_hip
        As for :func:`.feet.lock_feet`.
    chunk : int
        Joint-frames per window (:data:`CHUNK_JOINT_FRAMES`).

    Returns
    -------
    FootLock
        As :func:`.feet.lock_feet`'s; ``rotation`` and ``location`` None for a take longer
        than one window (they were emitted).
    """
    jn = len(skeleton.names)
    size = window_frames(jn, chunk)
    if n <= size:  # one window: the whole-take lock itself, bit for bit
        rotation, location = motion(slice(0, n))
        lock = lock_feet(skeleton, rotation, location, fps, keep_first=keep_first,
                         lower_hip=lower_hip)  # fmt: skip
        emit(0, n, lock.rotation, lock.location, lock.changed)
        return lock
    spans = [(a, min(n, a + size)) for a in range(0, n, size)]

    # the legs and the up axis on an even subsample of one window's frames
    sample = np.arange(0, n, math.ceil(n / size))
    rot, loc = motion(sample)
    legs, up = find_legs(skeleton, forward(skeleton, rot, loc))
    del rot, loc
    if not legs:
        return FootLock(None, None, np.zeros((n, jn), bool), np.zeros(n, bool), [], [], [], up,
                        0, notes=["no legs found in the hierarchy: feet not locked"])  # fmt: skip

    # the capture's hip, ankle and toe tracks, window by window
    tracks = {k: np.empty((len(legs), n, 3)) for k in ("hip", "ankle", "toe")}
    for lo, hi in spans:
        pose = forward(skeleton, *motion(slice(lo, hi)))
        if not np.isfinite(pose.position).all():
            raise ValueError("the take has NaN or infinite joint positions: no legs to find")
        for i, g in enumerate(legs):
            tracks["hip"][i, lo:hi] = pose.position[:, g.hip]
            tracks["ankle"][i, lo:hi] = pose.position[:, g.ankle]
            tracks["toe"][i, lo:hi] = g.toe_position(pose)
        del pose
    contacts = [
        detect_contacts(tracks["ankle"][i], tracks["toe"][i] if g.toe >= 0 else None, up, fps)
        for i, g in enumerate(legs)
    ]
    if keep_first:
        lead = np.arange(n) < keep_first
        contacts = [Contacts(c.ankle & ~lead, c.toe & ~lead) for c in contacts]
    blend = max(2, int(round(BLEND_S * fps)))
    root = root_of(skeleton, legs[0].hip)

    # the targets, as lock_feet plans them (on the tracks: the same numbers)
    plans = []
    drop = np.zeros(n)
    for i, (leg, con) in enumerate(zip(legs, contacts, strict=True)):
        ankle, toe, hip = tracks["ankle"][i], tracks["toe"][i], tracks["hip"][i]
        w_a, w_t, toe_goal, target, active, need = leg_plan(
            leg, con, ankle, toe, hip, blend, up, keep_first
        )
        drop = np.maximum(drop, need)
        plans.append((leg, w_a, w_t, toe_goal, target, active))
    del tracks["hip"]
    drop = _smooth_cover(np.minimum(drop, MAX_HIP_DROP_M), blend)
    drop[:keep_first] = 0.0
    if not lower_hip:
        drop[:] = 0.0
    root_moved = drop > 0
    shift = (-drop[:, None] * up) @ skeleton.rest[root]  # world -> the root's rest frame

    def lowered(lo: int, hi: int):
        rot, loc = motion(slice(lo, hi))
        if root_moved.any():
            loc = loc.copy()
            loc[:, root] += shift[lo:hi]
        return rot, loc

    # each knee's usual hinge axis: summed over the whole take's active frames first
    sums = [[np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), False, True] for _ in legs]
    for lo, hi in spans:
        rot, loc = lowered(lo, hi)
        pose = forward(skeleton, rot, loc)
        for s, (leg, _w_a, _w_t, _goal, _target, active) in zip(sums, plans, strict=True):
            k = np.flatnonzero((active | root_moved)[lo:hi])
            if not len(k):
                continue
            p, w = pose.position[k], pose.rotation[k]
            hip, knee, ankle = p[:, leg.hip], p[:, leg.knee], p[:, leg.ankle]
            sideways = np.cross(knee - hip, np.tile(up, (len(k), 1)))
            toward = leg.toe_position(Pose(w, p)) - ankle if leg.toe >= 0 else sideways
            s[5] &= bool(leg.toe >= 0 and np.all(np.linalg.norm(toward, axis=1) > 0))
            bent, to_toe, clear = _usual_axis_sums(knee - hip, ankle - knee, w[:, leg.hip],
                                                   toward)  # fmt: skip
            s[0] += bent
            s[1] += to_toe
            s[2] += _usual_axis_sums(knee - hip, ankle - knee, w[:, leg.hip], sideways)[1]
            s[4] |= clear
        del pose, rot, loc
    usual = [s[0] if s[4] else (s[1] if s[5] else s[2]) for s in sums]

    # the lock, window by window
    out_ankle = np.empty((len(legs), n, 3))
    out_toe = np.empty((len(legs), n, 3))
    changed_all = np.zeros((n, jn), bool)
    for lo, hi in spans:
        rot, loc = lowered(lo, hi)
        pose = forward(skeleton, rot, loc)
        out_rot = rot.copy()
        changed = np.zeros((hi - lo, jn), bool)
        for (leg, w_a, w_t, toe_goal, target, active), s, axis0 in zip(
            plans, sums, usual, strict=True
        ):
            k = np.flatnonzero((active | root_moved)[lo:hi])
            if not len(k):
                continue
            kk = k + lo  # the take's frames
            p, w = pose.position[k], pose.rotation[k]
            hip, knee, ankle = p[:, leg.hip], p[:, leg.knee], p[:, leg.ankle]
            if s[5]:
                foot_dir = leg.toe_position(Pose(w, p)) - ankle
            else:
                foot_dir = np.cross(knee - hip, np.tile(up, (len(k), 1)))
            both = w_a[kk] * w_t[kk]
            for j, r in leg_rotations(
                skeleton, leg, p, w, target[kk], toe_goal[kk], both, foot_dir, axis0
            ):
                out_rot[k, j] = r
                changed[k, j] = True
        del pose
        after = forward(skeleton, out_rot, loc)
        for i, g in enumerate(legs):
            out_ankle[i, lo:hi] = after.position[:, g.ankle]
            out_toe[i, lo:hi] = g.toe_position(after)
        del after
        changed_all[lo:hi] = changed
        emit(lo, hi, out_rot, loc, changed)
        del out_rot, rot, loc
    reports = [
        report_points(
            skeleton.names[g.ankle],
            con,
            [
                (tracks["ankle"][i], tracks["toe"][i] if g.toe >= 0 else None),
                (out_ankle[i], out_toe[i] if g.toe >= 0 else None),
            ],
            up,
            fps,
        )
        for i, (g, con) in enumerate(zip(legs, contacts, strict=True))
    ]
    return FootLock(None, None, changed_all, root_moved, legs, contacts, reports, up, root,
                    hip_drop_m=float(drop.max()))  # fmt: skip
