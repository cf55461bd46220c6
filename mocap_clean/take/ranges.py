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

from ..core import MIN_FRAMES, Params
from ..core.blend import CONTEXT_S, blend_rotations, blend_values, blend_weights, context_slice
from ..core.params import ParamInfo
from ..core.rotations import (
    RotationResult,
    RotationSettings,
    as_quaternions,
    quat_conj,
    quat_log,
    quat_mul,
)
from .body import clean_locations, clean_rotation_tracks, rotation_representation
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
        return (
            f"cleaned {self.label} only, blended into the take over {self.blend_frames} "
            f"frames ({self.blend_frames / fps:.3g} s) at each edge; frames outside as they were"
        )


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
    if first < lo - 1e-6 or last > hi + 1e-6:
        raise TakeError(
            f"{owner}: frames {first:g}-{last:g} reach outside the take, which has frames "
            f"{lo:g}-{hi:g}"
        )
    inside = (frames >= first - 1e-6) & (frames <= last + 1e-6)
    return _part(inside, fps, blend_s, owner, f"frames {first:g}-{last:g}")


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
    spans = [f"{frames[a]:g}-{frames[b]:g}" for a, b in zip(starts, stops, strict=True)]
    shown = ", ".join(spans[:4]) + (f" and {len(spans) - 4} more" if len(spans) > 4 else "")
    return _part(inside, fps, blend_s, owner, f"frames {shown} ({what})")


def _part(inside: np.ndarray, fps: float, blend_s: float, owner: str, label: str) -> Part:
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
    return Part(inside, blend, context_slice(inside, margin), label)


_FRAME_TEXT = re.compile(r"\b(frames?) (\d+)(?:-(\d+))?")


def shift_text(text: str, offset: int) -> str:
    """A report line about the context's frames ("frame 12", "frames 3-5") with the frame
    numbers moved by ``offset`` (to the take's frame indices)."""
    if not offset:
        return text

    def move(m: re.Match) -> str:
        a = str(int(m.group(2)) + offset)
        b = f"-{int(m.group(3)) + offset}" if m.group(3) else ""
        return f"{m.group(1)} {a}{b}"

    return _FRAME_TEXT.sub(move, text)


def clean_part_locations(
    world: np.ndarray,
    fps: float,
    params: Params,
    part: Part,
    keep_first: int | Sequence[int] = 0,
    partner: np.ndarray | None = None,
):
    """:func:`mocap_clean.take.body.clean_locations` of ``world`` (C, N, 3) m on the part's
    context, blended into the take: the clean's result with full-length arrays (positions
    exactly ``partner`` outside the part) and reports in the take's frame indices.

    ``partner`` (C, N, 3) m: what the cleaned part meets at its edges, the take as it is now
    (None: ``world``, the raw take; in Blender the working action, which an earlier clean
    may have changed).
    """
    partner = world if partner is None else partner
    sl = part.context
    keep = np.broadcast_to(np.asarray(keep_first, dtype=int), (len(world),))
    keep = np.where(sl.start == 0, keep, 0)  # a reference pose is only ever at the take's start
    out = clean_locations(world[:, sl], fps, params, keep)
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
    for c, rep in enumerate(out.report):
        moved = np.linalg.norm(position[c] - partner[c], axis=-1)
        reports.append(
            replace(
                rep,
                frames=world.shape[1],
                frames_repaired=int(repaired[c].sum()),
                largest_correction_mm=float(np.nanmax(moved)) * 1e3,
                segments=tuple(
                    (a + sl.start, b + sl.start, off)
                    for a, b, off in rep.segments
                    if part.inside[a + sl.start : b + sl.start].any()
                ),
                warnings=tuple(shift_text(t, sl.start) for t in rep.warnings),
                notes=tuple(shift_text(t, sl.start) for t in rep.notes) + (part.note(fps),),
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
        rep = replace(
            rep,
            frames=len(values),
            largest_correction_deg=float(np.degrees(np.nanmax(moved))),
            frames_repaired=int(repaired.sum()),
            segments=tuple(
                (a + sl.start, b + sl.start)
                for a, b in rep.segments
                if part.inside[a + sl.start : b + sl.start].any()
            ),
            first_frames_kept=rep.first_frames_kept if sl.start == 0 else 0,
            warnings=tuple(shift_text(t, sl.start) for t in rep.warnings),
            notes=tuple(shift_text(t, sl.start) for t in rep.notes) + (part.note(fps),),
        )
        out.append(RotationResult(full, omega, repaired, rep))
    return out
