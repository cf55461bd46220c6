"""A long rotation track cleaned in overlapping windows: memory bounded by a window.

:func:`.rotations.clean_rotations` holds about 800 bytes per frame of a track at its peak
(its references, the deviation's two cleans, the conversions back), 0.8 GB for 1,000,000
frames: more than the BVH columns it came from. :func:`clean_rotations_chunked` gives it at
most :data:`.chunks.CHUNK_FRAMES` frames at a time, in the windows of :func:`.chunks.windows`
(each window's middle kept, cross-faded with its neighbour's over a quarter of the margin at
the seam), and puts the report together over the whole track.

A track of at most one window is cleaned whole: bit for bit what ``clean_rotations`` gives.
A window's rotations are put on its neighbour's winding (Euler angles) or hemisphere
(quaternions) at the seam; where they still differ there by more than
:data:`SEAM_TOLERANCE_DEG` (another Euler solution, a window too short to tell), or a window
has too few measured frames, the track is cleaned whole instead.
"""

from __future__ import annotations

import math

import numpy as np

from .api import repair_runs
from .chunks import CHUNK_FRAMES, margin_frames, windows
from .params import MIN_FRAMES, Params
from .rotations import (
    WARN_CORRECTION_DEG,
    RotationReport,
    RotationResult,
    as_quaternions,
    clean_rotations,
    quat_conj,
    quat_log,
    quat_mul,
)

#: Two windows' cleaned rotations at their seam agree to a fraction of the noise; further
#: apart than this, degrees, they took different paths and the track is cleaned whole.
SEAM_TOLERANCE_DEG = 1.0


def clean_rotations_chunked(
    values: np.ndarray,
    fps: float,
    params: Params,
    representation: str = "quaternion",
    order: str = "XYZ",
    chunk: int = CHUNK_FRAMES,
) -> RotationResult:
    """:func:`.rotations.clean_rotations` with at most ``chunk`` frames at once.

    Parameters
    ----------
    values : ndarray, shape (N, 4) or (N, 3)
        As for ``clean_rotations`` (radians; NaN rows missing).
    fps : float
        Hz.
    params : Params
        The rotation parameters (:func:`.rotations.rotation_params`).
    representation, order : str
        As for ``clean_rotations``.
    chunk : int
        Frames per window.

    Returns
    -------
    RotationResult
        rotations (N, D) in the input's representation, angular_velocity (N, 3) rad/s,
        repaired (N,) bool and a report over the whole track.
    """
    arr = np.asarray(values, dtype=np.float64)
    n = len(arr)
    spans = windows(n, margin_frames(fps, params), chunk)

    def whole() -> RotationResult:
        return clean_rotations(arr, fps, params, representation=representation, order=order)

    valid = np.isfinite(arr).all(axis=1) if arr.ndim == 2 else np.zeros(0, bool)
    if len(spans) == 1 or arr.ndim != 2:
        return whole()
    if any(valid[lo:hi].sum() < MIN_FRAMES for lo, hi, _, _ in spans):
        return whole()
    rot = np.empty_like(arr)
    omega = np.empty((n, 3))
    repaired = np.zeros(n, bool)
    fade = max(1, margin_frames(fps, params) // 4)
    noise_sq = 0.0
    segments: list[tuple[int, int]] = []
    notes: dict[str, None] = {}
    warnings: dict[str, None] = {}
    first_kept = 0
    prev = None
    for k, (lo, hi, a, b) in enumerate(spans):
        res = clean_rotations(arr[lo:hi], fps, params, representation=representation, order=order)
        r = res.rotations
        if prev is not None:
            r = _on_neighbour(r, prev[1], lo, prev[0], a, representation)
            if r is None:
                return whole()
        rot[a:b] = r[a - lo : b - lo]
        omega[a:b] = res.angular_velocity[a - lo : b - lo]
        repaired[a:b] = res.repaired[a - lo : b - lo]
        if prev is not None:
            _cross_fade(rot, omega, prev, (lo, r, res.angular_velocity), a, fade, representation)
        rep = res.report
        if k == 0:
            first_kept = rep.first_frames_kept
        segments += [(s + lo, e + lo) for s, e in rep.segments if a <= s + lo < b]
        noise_sq += rep.noise_deg**2 * (b - a)
        notes.update(dict.fromkeys(rep.notes))
        warnings.update(dict.fromkeys(w for w in rep.warnings if "largest correction" not in w))
        prev = (lo, r, res.angular_velocity)
        del res
    corr = _corrections(arr, rot, representation, order)
    largest = float(np.where(valid, corr, 0.0).max())
    frame = int(np.argmax(np.where(valid, corr, -1.0)))
    found = list(warnings)
    if largest > WARN_CORRECTION_DEG:
        found.append(
            f"largest correction {largest:.1f} degrees at frame {frame} (over "
            f"{WARN_CORRECTION_DEG:g} degrees): check the take there"
        )
    report = RotationReport(
        frames=n,
        noise_deg=math.sqrt(noise_sq / n),
        frames_repaired=int(repaired.sum()),
        largest_correction_deg=largest,
        segments=tuple(segments),
        first_frames_kept=first_kept,
        largest_correction_frame=frame,
        repairs=repair_runs(repaired, np.where(valid, corr, np.nan)),
        notes=tuple(notes),
        warnings=tuple(found),
    )
    return RotationResult(rot, omega, repaired, report)


def _on_neighbour(r, theirs, lo, their_lo, seam, representation) -> np.ndarray | None:
    """Window rotations ``r`` (from frame ``lo``) on the winding / hemisphere of the previous
    window's ``theirs`` (from ``their_lo``) at ``seam``; None if they then differ there by
    more than :data:`SEAM_TOLERANCE_DEG`."""
    mine, other = r[seam - lo], theirs[seam - their_lo]
    if representation == "euler":
        r = r - 2 * math.pi * np.round((mine - other) / (2 * math.pi))
        gap = float(np.abs(r[seam - lo] - other).max())
    elif representation == "quaternion":
        if float(mine @ other) < 0:
            r = -r
        gap = 2 * float(np.linalg.norm(r[seam - lo] - other))  # ~ the angle, radians
    else:  # axis-angle: (angle, x, y, z); the same rotation, the same numbers
        gap = float(np.abs(mine - other).max())
    return r if math.degrees(gap) <= SEAM_TOLERANCE_DEG else None


def _cross_fade(rot, omega, prev, mine, seam, fade, representation) -> None:
    """Blend the previous window's rotations and angular velocity into this one's over
    ``seam - fade`` .. ``seam + fade - 1`` (linear weights; quaternions normalised)."""
    p_lo, p_rot, p_omega = prev
    lo, r, w = mine
    a = max(seam - fade, lo)
    b = min(seam + fade, p_lo + len(p_rot), lo + len(r))
    if b <= a:
        return
    t = ((np.arange(a, b) - a + 0.5) / (b - a))[:, None]  # 0 -> 1: this window's
    rot[a:b] = (1 - t) * p_rot[a - p_lo : b - p_lo] + t * r[a - lo : b - lo]
    if representation == "quaternion":
        rot[a:b] /= np.linalg.norm(rot[a:b], axis=1, keepdims=True)
    elif representation == "axis_angle":  # a unit axis
        rot[a:b, 1:] /= np.linalg.norm(rot[a:b, 1:], axis=1, keepdims=True)
    omega[a:b] = (1 - t) * p_omega[a - p_lo : b - p_lo] + t * w[a - lo : b - lo]


def _corrections(arr, rot, representation, order, block: int = CHUNK_FRAMES) -> np.ndarray:
    """Angle between each input frame's rotation and its cleaned one, degrees (N,), NaN on
    missing frames; in blocks (the conversions' arrays are a block's)."""
    out = np.empty(len(arr))
    for a in range(0, len(arr), block):
        q_raw = as_quaternions(arr[a : a + block], representation, order)
        q = as_quaternions(rot[a : a + block], representation, order)
        out[a : a + block] = np.degrees(
            np.linalg.norm(quat_log(quat_mul(quat_conj(q_raw), q)), axis=1)
        )
    return out
