"""Cleaning part of a take (a frame range, or the frames of selected keys), for BVH files and
Blender armatures alike: the part checked against the take, the context cleaned around it,
and the cleaned part blended into the untouched take (:mod:`mocap_clean.core.blend`).

Frame numbers are the take's own: Blender's scene frames of the keys for an armature, BVH
frames counted from 1 for a file (``--frames 1-120`` is the first second of a 120 fps take).
Frames outside the part come back exactly as they were; the report names the frames in the
take's numbering.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from ..core import MIN_FRAMES, Params, clean_many
from ..core.api import WARN_CORRECTION_MM
from ..core.blend import CONTEXT_S, blend_rotations, blend_values, blend_weights, context_slice
from ..core.params import ParamInfo
from ..core.rotations import (
    WARN_CORRECTION_DEG,
    RotationResult,
    RotationSettings,
    as_quaternions,
    quat_conj,
    quat_log,
    quat_mul,
)
from .body import clean_locations_first_frame, clean_rotation_tracks, rotation_representation
from .frames import SceneFrames
from .pipeline import TakeError

#: The one description of the blend (panel, redo panel, ``--blend``).
BLEND_INFO = ParamInfo(
    "Blend",
    "Frame range / selected keys: the cleaned part meets the untouched take over this long "
    "at each edge (a smooth ramp from the take as it is to the cleaned values), s",
    "s",
    lo=0.0,
    hi=10.0,
    soft_hi=1.0,
    step=1,
    precision=3,
)
BLEND_DEFAULT_S = 0.1


@dataclass(frozen=True)
class Part:
    """The frames of a take to clean.

    Attributes
    ----------
    inside : ndarray of bool, shape (N,)
        The take's frames (array indices) in the part.
    blend_frames : int
        Frames of ramp at each inner edge.
    context : slice
        The frames cleaned for it (the part and ``CONTEXT_S`` either side, within the take).
    label : str
        The part in the take's numbering, for reports ("frames 101-220").
    """

    inside: np.ndarray
    blend_frames: int
    context: slice
    label: str
    spans: str = ""  # the label's frames alone ("301-500"), for the report's note

    @property
    def weights(self) -> np.ndarray:
        """(N,) weight of the cleaned values (:func:`core.blend.blend_weights`)."""
        return blend_weights(self.inside, self.blend_frames)

    def summary(self, fps: float) -> dict:
        """The part as plain values (the JSON report's ``part``)."""
        return {
            "frames": self.label,
            "frames_cleaned": int(self.inside.sum()),
            "blend_frames": self.blend_frames,
            "blend_s": self.blend_frames / fps,
            "context": [self.context.start, self.context.stop],
        }

    def note(self, fps: float) -> str:
        # (no "frame N" in it: the report's frame numbers are turned into scene frames after)
        return (
            f"cleaned only the part {self.spans} of the take, blended in over "
            f"{self.blend_frames} frames ({self.blend_frames / fps:.3g} s) at each edge; the "
            "rest as it was"
        )


#: A range holds the keys this close (frames) outside its ends, and frame numbers are printed
#: to a hundredth of a frame: Blender's FBX importer puts a 120 fps take's keys on frames
#: 2 * 0.999996, ..., 199.9992 (the scene's frame rate 120 / 0.999996), which are frames 2 and
#: 200 to the user (printed "1-199.999", and --frames 150-200 "reached outside" the take).
#: That drift grows with the frame number (4e-6 of it: 0.05 at frame 12,500), so the
#: tolerance does too (:func:`frame_tol`), never past a quarter of a frame: keys on parts of
#: frames (1.5, 2.5, ...) are kept apart.
FRAME_TOL = 0.05
#: Growth of the tolerance with the frame number, and its cap, frames (twice the FBX drift
#: above; the cap is reached at frame 40,000, 5.6 min at 120 fps, where the drift is 0.16).
FRAME_TOL_SLOPE = 5e-6
FRAME_TOL_MAX = 0.25


def frame_tol(frame: float) -> float:
    """How close (frames) a key must be to ``frame`` to be that frame (:data:`FRAME_TOL`)."""
    return min(FRAME_TOL + FRAME_TOL_SLOPE * abs(float(frame)), FRAME_TOL_MAX)


def frame_text(frame: float) -> str:
    """A frame number as printed: "200" for 199.9992, "1.5", "-59", "20001" (never "2e+04")."""
    value = round(float(frame), 2) + 0.0  # + 0.0: -0.001 is "0", not "-0"
    return f"{value:.2f}".rstrip("0").rstrip(".")


def frame_span(first: float, last: float) -> str:
    """A frame range as printed: "301-500", or "-59 to 140" when a frame is negative ("-59-140"
    reads as a range from -59 to -140, or from 59)."""
    a, b = frame_text(first), frame_text(last)
    sep = " to " if a.startswith("-") or b.startswith("-") else "-"
    return f"{a}{sep}{b}"


def parse_frames(text: str) -> tuple[int, int]:
    """``"A-B"`` (frame numbers, A <= B, negative allowed: ``-10--1``) -> (A, B)."""
    m = re.fullmatch(r"\s*(-?\d+)\s*-\s*(-?\d+)\s*", text or "")
    if not m:
        raise TakeError(f"--frames {text!r}: give a frame range as A-B, e.g. 101-220")
    first, last = int(m.group(1)), int(m.group(2))
    if first > last:
        raise TakeError(f"--frames {text}: the first frame {first} is after the last {last}")
    return first, last


def part_of_range(
    frames: np.ndarray, first: float, last: float, fps: float, blend_s: float, owner: str
) -> Part:
    """The part of a take whose frame numbers ``frames`` (N,) lie in ``[first, last]``.

    Raises
    ------
    TakeError
        The range reaches outside the take, or holds fewer than ``MIN_FRAMES`` frames.
    """
    frames = np.asarray(frames, dtype=np.float64)
    lo, hi = float(frames[0]), float(frames[-1])
    if first < lo - frame_tol(first) or last > hi + frame_tol(last):
        raise TakeError(
            f"{owner}: frames {frame_span(first, last)} reach outside the take, which has "
            f"frames {frame_span(lo, hi)}"
        )
    inside = (frames >= first - frame_tol(first)) & (frames <= last + frame_tol(last))
    span = frame_span(first, last)
    return _part(inside, fps, blend_s, owner, f"frames {span}", span)


def part_of_frames(
    inside: np.ndarray, frames: np.ndarray, fps: float, blend_s: float, owner: str, what: str
) -> Part:
    """The part made of the frames ``inside`` (N,) bool (the selected keys' frames), named
    by its runs in the take's numbering ``frames``; ``what`` says what chose them."""
    inside = np.asarray(inside, bool)
    if not inside.any():
        raise TakeError(f"{owner}: no {what}: nothing to clean")
    frames = np.asarray(frames, dtype=np.float64)
    idx = np.flatnonzero(inside)
    cuts = np.flatnonzero(np.diff(idx) > 1)
    starts = np.concatenate([[idx[0]], idx[cuts + 1]])
    stops = np.concatenate([idx[cuts], [idx[-1]]])
    spans = [frame_span(frames[a], frames[b]) for a, b in zip(starts, stops, strict=True)]
    shown = ", ".join(spans[:4]) + (f" and {len(spans) - 4} more" if len(spans) > 4 else "")
    return _part(inside, fps, blend_s, owner, f"frames {shown} ({what})", f"{shown} ({what})")


def _part(
    inside: np.ndarray, fps: float, blend_s: float, owner: str, label: str, spans: str
) -> Part:
    count = int(inside.sum())
    if count < MIN_FRAMES:
        raise TakeError(
            f"{owner}: {label} holds {count} frames; cleaning needs at least {MIN_FRAMES}"
        )
    if not (BLEND_INFO.lo <= blend_s <= BLEND_INFO.hi):
        raise TakeError(
            f"the blend must be in [{BLEND_INFO.lo:g}, {BLEND_INFO.hi:g}] s, got {blend_s!r}"
        )
    blend = int(round(blend_s * fps))
    margin = int(round(CONTEXT_S * fps)) + blend
    return Part(inside, blend, context_slice(inside, margin), label, spans)


def clean_part_locations(
    world: np.ndarray,
    fps: float,
    params: Params,
    part: Part,
    bones: Sequence[str],
    rotations,
    partner: np.ndarray | None = None,
):
    """:func:`mocap_clean.take.body.clean_locations_first_frame` of ``world`` (C, N, 3) m
    (bones ``bones``, the take's ``rotations`` for the first-frame rule) on the part's
    context, blended into the take: the clean's result with full-length arrays (positions
    exactly ``partner`` outside the part) and reports in the take's frame indices.

    ``partner`` (C, N, 3) m: what the cleaned part meets at its edges, the take as it is now
    (None: ``world``, the raw take; in Blender the working action, which an earlier clean
    may have changed).
    """
    partner = world if partner is None else partner
    sl = part.context
    if sl.start == 0:  # the take's first frame in context: the one first-frame rule
        out = clean_locations_first_frame(world[:, sl], fps, params, bones, rotations)
    else:  # a reference pose is only ever at the take's start
        out = clean_many(world[:, sl], fps, params)
    w = part.weights
    position = partner.astype(np.float64, copy=True)
    for c in range(len(world)):
        position[c, sl] = blend_values(partner[c, sl], out.position[c], w[sl])
    velocity = np.zeros_like(position)
    acceleration = np.zeros_like(position)
    velocity[:, sl], acceleration[:, sl] = out.velocity, out.acceleration
    repaired = np.zeros(world.shape[:2], bool)
    repaired[:, sl] = out.repaired & part.inside[sl]
    reports = []
    rows = SceneFrames(sl.start, 1.0)  # the context's rows -> the take's rows
    for c, rep in enumerate(out.report):
        moved = np.linalg.norm(position[c] - partner[c], axis=-1)
        rep = rows.location_report(rep)
        at = int(np.nanargmax(moved)) if np.isfinite(moved).any() else -1
        largest = float(np.nanmax(moved)) * 1e3 if at >= 0 else 0.0
        # the context's largest correction is no part of what was written: the part's own
        warnings = [w for w in rep.warnings if not w.startswith("largest correction")]
        if largest > WARN_CORRECTION_MM:
            warnings.append(
                f"largest correction {largest:.1f} mm at frame {at} (over "
                f"{WARN_CORRECTION_MM:g} mm): check the take there"
            )
        reports.append(
            replace(
                rep,
                frames=world.shape[1],
                frames_repaired=int(repaired[c].sum()),
                largest_correction_mm=largest,
                largest_correction_frame=at,
                warnings=tuple(warnings),
                segments=tuple((a, b, off) for a, b, off in rep.segments if part.inside[a:b].any()),
                repairs=tuple(r for r in rep.repairs if part.inside[r[0] : r[1]].any()),
                notes=rep.notes + (part.note(fps),),
            )
        )
    return replace(
        out,
        position=position,
        velocity=velocity,
        acceleration=acceleration,
        repaired=repaired,
        report=reports,
    )


def clean_part_rotations(
    tracks: Sequence[tuple[np.ndarray, str]],
    fps: float,
    part: Part,
    settings: RotationSettings | None = None,
    smoothing: float = 1.0,
    progress=None,
    partners: Sequence[np.ndarray] | None = None,
) -> list[RotationResult]:
    """:func:`mocap_clean.take.body.clean_rotation_tracks` on the part's context, each track
    blended into the take by slerp in its own representation (exactly as it was outside);
    ``partners``: the tracks as they are now, which the part meets (None: ``tracks``)."""
    sl = part.context
    partners = [v for v, _ in tracks] if partners is None else list(partners)
    w = part.weights[sl]
    cut = [(values[sl], mode) for values, mode in tracks]
    cleaned = clean_rotation_tracks(cut, fps, settings, progress, smoothing=smoothing)
    out = []
    for (values, mode), res, now in zip(tracks, cleaned, partners, strict=True):
        representation, order = rotation_representation(mode)
        full = np.array(now, dtype=np.float64, copy=True)
        full[sl] = blend_rotations(now[sl], res.rotations, w, representation, order)
        rep = res.report
        repaired = np.zeros(len(values), bool)
        repaired[sl] = res.repaired & part.inside[sl]
        omega = np.zeros((len(values), 3))
        omega[sl] = res.angular_velocity
        q_raw = as_quaternions(np.asarray(now, dtype=np.float64)[sl], representation, order)
        q_out = as_quaternions(full[sl], representation, order)
        q_out = q_out * np.sign(np.sum(q_raw * q_out, axis=1, keepdims=True) + 1e-300)
        moved = np.linalg.norm(quat_log(quat_mul(quat_conj(q_raw), q_out)), axis=1)
        rep = SceneFrames(sl.start, 1.0).rotation_report(rep)  # the take's rows
        moved = np.degrees(moved)
        at = int(np.nanargmax(moved)) + sl.start
        # the context's largest correction is no part of what was written: the part's own
        warnings = [w for w in rep.warnings if not w.startswith("largest correction")]
        if np.nanmax(moved) > WARN_CORRECTION_DEG:
            warnings.append(
                f"largest correction {np.nanmax(moved):.1f} degrees at frame {at} (over "
                f"{WARN_CORRECTION_DEG:g} degrees): check the take there"
            )
        rep = replace(
            rep,
            frames=len(values),
            largest_correction_deg=float(np.nanmax(moved)),
            largest_correction_frame=at,
            warnings=tuple(warnings),
            frames_repaired=int(repaired.sum()),
            segments=tuple((a, b) for a, b in rep.segments if part.inside[a:b].any()),
            repairs=tuple(r for r in rep.repairs if part.inside[r[0] : r[1]].any()),
            first_frames_kept=rep.first_frames_kept if sl.start == 0 else 0,
            notes=rep.notes + (part.note(fps),),
        )
        out.append(RotationResult(full, omega, repaired, rep))
    return out
