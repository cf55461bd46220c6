"""Lock Feet for a take: its skeleton and motion in metres for :func:`core.feet.lock_feet`,
the locked joints' rotations back in each bone's own rotation mode, and what the lock did as
plain values (the JSON report and the panel alike) - for BVH files here, for Blender
armatures in :mod:`mocap_clean.blender.feet`."""

from __future__ import annotations

import numpy as np

from ..core.feet import FootLock
from ..core.feet_chunks import CHUNK_JOINT_FRAMES, lock_feet_chunked
from ..core.rotations import (
    as_quaternions,
    euler_to_quat,
    quat_to_axis_angle,
    quat_to_euler,
    quat_to_matrix,
)
from ..core.skeleton import Skeleton, matrix_to_quat
from .body import bvh_rotation_mode, rotation_representation
from .pipeline import TakeError


def values_in_mode(matrices: np.ndarray, mode: str, near: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) as a bone's channel values in Blender rotation ``mode``
    (Euler radians, quaternion w x y z, axis-angle), each the equivalent nearest ``near``
    (the values they replace: same winding, same hemisphere, same Euler solution)."""
    q = matrix_to_quat(matrices)
    representation, order = rotation_representation(mode)
    if representation == "euler":
        return quat_to_euler(q, order, near=near)
    if representation == "axis_angle":
        return quat_to_axis_angle(q, near=near)
    return q * np.sign(np.sum(q * near, axis=1, keepdims=True) + 1e-300)


def matrices_in_mode(values: np.ndarray, mode: str) -> np.ndarray:
    """(N, 3, 3) rotation matrices of a bone's channel values in ``mode``."""
    representation, order = rotation_representation(mode)
    return quat_to_matrix(as_quaternions(values, representation, order))


def bvh_skeleton(bvh, m_per_unit: float) -> Skeleton:
    """The rest skeleton of a BVH take in metres (rest rotations are the identity; an End
    Site is its joint's tip)."""
    j = len(bvh.joints)
    tips = np.full((j, 3), np.nan)
    for e in bvh.end_sites:
        tips[e.parent] = np.asarray(e.offset) * m_per_unit
    return Skeleton(
        names=tuple(x.name for x in bvh.joints),
        parents=tuple(x.parent for x in bvh.joints),
        offsets=np.array([x.offset for x in bvh.joints], dtype=float) * m_per_unit,
        rest=np.broadcast_to(np.eye(3), (j, 3, 3)).copy(),
        tips=tips,
    )


def _rotation_columns(joint) -> list[int] | None:
    cols = [0, 0, 0]
    found = 0
    for k, c in enumerate(joint.channels):
        if c.lower().endswith("rotation"):
            cols["xyz".index(c[0].lower())] = joint.first_column + k
            found += 1
    return cols if found == 3 else None


def lock_bvh(
    bvh,
    data: np.ndarray,
    m_per_unit: float,
    position_columns,
    keep_first: int = 0,
    chunk: int = CHUNK_JOINT_FRAMES,
) -> tuple[dict, FootLock]:
    """Lock the feet of a BVH take's (cleaned) motion ``data`` (F, channels), file units and
    degrees. ``position_columns(j)`` gives joint j's X/Y/Z position columns or None;
    ``keep_first`` leading frames are never changed (a reference pose). The motion is locked
    ``chunk`` joint-frames at a time (:func:`.core.feet_chunks.lock_feet_chunked`: issue 18's
    memory budget; a take of one window bit for bit as :func:`.core.feet.lock_feet`).

    Returns the changed columns ``{column: values}`` (only frames the lock changed differ from
    ``data``) and the :class:`FootLock` (its ``rotation`` and ``location`` None for a take
    longer than one window).
    """
    skel = bvh_skeleton(bvh, m_per_unit)
    jn = len(bvh.joints)
    modes: dict[int, tuple[list[int], str]] = {}
    for j, joint in enumerate(bvh.joints):
        cols = _rotation_columns(joint)
        if cols is not None:
            modes[j] = (cols, bvh_rotation_mode(joint.channels))
    pcols_of = [position_columns(j) for j in range(jn)]

    def motion(frames):
        rows = data[frames]
        rot = np.broadcast_to(np.eye(3), (len(rows), jn, 3, 3)).copy()
        loc = np.zeros((len(rows), jn, 3))
        for j in range(jn):
            if j in modes:
                cols, mode = modes[j]
                rot[:, j] = quat_to_matrix(euler_to_quat(np.radians(rows[:, cols]), mode))
            if pcols_of[j] is not None:
                loc[:, j] = rows[:, pcols_of[j]] * m_per_unit
        return rot, loc

    columns: dict[int, np.ndarray] = {}
    root_rows: list[tuple[int, int, np.ndarray]] = []

    def emit(lo, hi, rotation, location, changed):
        for j in np.flatnonzero(changed.any(axis=0)):
            if j not in modes:
                raise TakeError(f"joint {bvh.joints[j].name} of a leg has no rotation channels")
            cols, mode = modes[j]
            rows = changed[:, j]
            old = np.radians(data[lo:hi, cols])
            new = old.copy()
            new[rows] = values_in_mode(rotation[rows, j], mode, old[rows])
            for a, c in enumerate(cols):
                if c not in columns:
                    columns[c] = data[:, c].copy()
                columns[c][lo:hi] = np.where(rows, np.degrees(new[:, a]), data[lo:hi, c])
        # the root's locations (a BVH file has one root, its first joint): lowered or not,
        # known only at the end
        root_rows.append((lo, hi, location[:, 0].copy()))

    lock = lock_feet_chunked(skel, motion, len(data), bvh.fps, emit, keep_first, chunk=chunk)
    if lock.root_moved.any():
        assert lock.root == 0, "a BVH take's root is its first joint"
        pcols = position_columns(lock.root)
        if pcols is None:
            raise TakeError(f"root {bvh.joints[lock.root].name} has no position channels")
        root_loc = np.concatenate([r[2] for r in root_rows])
        for a, c in enumerate(pcols):
            columns[c] = np.where(lock.root_moved, root_loc[:, a] / m_per_unit, data[:, c])
    return columns, lock


def feet_summary(lock: FootLock, fps: float, first_frame: int = 0) -> dict:
    """What the lock did, as plain values: per leg its contact spans (first and last frame,
    numbered from ``first_frame``, and seconds), the planted points' sliding before and after
    (cm/s) and the ankle's largest move (mm); the root's largest lowering (mm)."""
    legs = []
    for r in lock.reports:
        legs.append(
            {
                "foot": r.name,
                "ankle_contacts": [
                    [a + first_frame, b - 1 + first_frame] for a, b in r.ankle_spans
                ],
                "toe_contacts": [[a + first_frame, b - 1 + first_frame] for a, b in r.toe_spans],
                "planted_s": round(
                    sum(b - a for a, b in _union(r.ankle_spans, r.toe_spans)) / fps, 3
                ),
                "sliding_before_cm_s": _num(r.sliding_before_cm_s),
                "sliding_after_cm_s": _num(r.sliding_after_cm_s),
                "largest_move_mm": round(r.largest_move_mm, 2),
            }
        )
    return {
        "legs": legs,
        "hip_lowered_mm": round(lock.hip_drop_m * 1e3, 2),
        "notes": list(lock.notes),
    }


def feet_lines(summary: dict) -> list[str]:
    """One line per foot for messages and the panel."""
    out = []
    for leg in summary["legs"]:
        before, after = leg["sliding_before_cm_s"], leg["sliding_after_cm_s"]
        slide = (
            f"sliding {before:.1f} -> {after:.1f} cm/s"
            if before is not None and after is not None
            else "no contact"
        )
        out.append(
            f"{leg['foot']}: {len(leg['ankle_contacts'])} heel and {len(leg['toe_contacts'])} "
            f"toe contacts ({leg['planted_s']:.1f} s), {slide}, moved up to "
            f"{leg['largest_move_mm']:.0f} mm"
        )
    if summary["hip_lowered_mm"] > 0:
        out.append(f"hip lowered up to {summary['hip_lowered_mm']:.0f} mm to reach the feet")
    return out + summary["notes"]


def _num(x: float):
    return None if not np.isfinite(x) else round(float(x), 2)


def _union(a, b):
    marks = sorted(a + b)
    out: list[list[int]] = []
    for s, e in marks:
        if out and s <= out[-1][1]:
            out[-1][1] = max(out[-1][1], e)
        else:
            out.append([s, e])
    return out
