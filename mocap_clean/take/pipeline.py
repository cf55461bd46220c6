"""The steps every take goes through, from a BVH file or a Blender armature alike.

Which bones to clean, what unit the take is in, the bone list a user typed, and the summary of
each cleaned bone are decided here once; the batch command (``mocap_clean.batch``) and the
Blender panel (``mocap_clean.blender``) only gather their take's names and numbers and call in.
"""

from __future__ import annotations

from collections.abc import Sequence

from ..core import CleanReport
from .naming import is_hip_name, missing_names
from .units import PLAUSIBLE_M, UNIT_LABELS, UNIT_METRES, guess_metres_per_unit


class TakeError(ValueError):
    """A take that cannot be cleaned; the message says why (BVH, armature or batch)."""


def parse_bones(text: str) -> list[str]:
    """The bones a user listed, comma-separated ("Hips, Root"), without blanks or repeats."""
    return list(dict.fromkeys(b.strip() for b in text.split(",") if b.strip()))


def choose_bones(
    names: Sequence[str],
    is_root: Sequence[bool],
    has_location: Sequence[bool],
    requested: Sequence[str],
    owner: str,
    kind: str = "bone",
    what: str = "location F-curves",
) -> list[str]:
    """The bones to clean: ``requested``, or every root bone and hip-named bone (``Hips``,
    ``pelvis``, ``mixamorig:Hips``...) with animated location.

    Parameters
    ----------
    names, is_root, has_location : sequences of equal length
        Every bone (or BVH joint) of the take, whether it has no parent, whether it has the
        location channels to clean.
    requested : sequence of str
        Bones named by the user (empty: choose).
    owner : str
        The armature or file, for messages.
    kind, what : str
        "bone" / "joint" and what a bone must have ("location F-curves", "X/Y/Z position
        channels"), for messages.
    """
    if requested:
        missing = [b for b in requested if b not in names]
        if missing:
            raise TakeError(missing_names(owner, kind, missing, names))
        bare = [b for b in requested if not has_location[list(names).index(b)]]
        if bare:
            raise TakeError(f"{owner}: {kind} {', '.join(bare)} has no {what}")
        return list(dict.fromkeys(requested))
    chosen = [
        n
        for n, root, loc in zip(names, is_root, has_location, strict=True)
        if loc and (root or is_hip_name(n))
    ]
    if not chosen:
        raise TakeError(
            f"{owner}: no hip {kind} with {what} (a root or a hip/pelvis-named {kind}); "
            f"name the {kind}s to clean"
        )
    return chosen


def resolve_unit(unit: str, skeleton_size: float, default_scale: float, default_name: str):
    """Metres per take unit, and a note saying how it was decided.

    Parameters
    ----------
    unit : str
        "auto", or a key of :data:`UNIT_METRES` (any case).
    skeleton_size : float
        Largest extent of the rest skeleton, in the take's units (for "auto").
    default_scale : float
        Metres per unit if nothing says otherwise (1 for a file; the scene's Unit Scale).
    default_name : str
        What the default units are called in the note ("m", "scene units").
    """
    key = unit.upper()
    if key in UNIT_METRES:
        f, label = UNIT_METRES[key], UNIT_LABELS[key]
        height = skeleton_size * f
        if skeleton_size > 0 and not (PLAUSIBLE_M[0] / 5 <= height <= PLAUSIBLE_M[1] * 5):
            # the unit the user gave makes no person (a probe after torture run 20: a mm
            # take cleaned as metres, 7 m "repairs"; a metre take as mm, nothing done), said
            # where the unit is named; auto would pick another
            auto, _ = guess_metres_per_unit(skeleton_size, default_scale)
            return f, (
                f"{label}: check the unit, the skeleton would be {_size_text(height)} across "
                f"({_size_text(skeleton_size * auto)} with the unit guessed: auto)"
            )
        return f, label
    if key != "AUTO":
        raise TakeError(f"unknown unit {unit!r}: auto, {', '.join(k.lower() for k in UNIT_METRES)}")
    f, note = guess_metres_per_unit(skeleton_size, default_scale)
    return f, note.replace("default units", default_name)


def _size_text(metres: float) -> str:
    """A length for a message: "1,370 m", "1.37 m", "1.37 mm"."""
    if metres >= 100:
        return f"{metres:,.0f} m"
    if metres >= 0.1:
        return f"{metres:.2f} m"
    return f"{metres * 1000:.3g} mm"


def bone_summary(report: CleanReport) -> dict:
    """What the report of one cleaned bone says, as plain values (for the JSON report and
    the panel alike)."""
    return {
        "noise_mm": list(report.noise_mm),
        "frames": report.frames,
        "fps": report.fps,
        "frames_repaired": report.frames_repaired,
        "largest_correction_mm": report.largest_correction_mm,
        "largest_correction_frame": report.largest_correction_frame,
        "repairs": [list(r) for r in report.repairs],
        "jerk_before": report.rms_jerk_before,
        "jerk_after": report.rms_jerk_after,
        "segments": [[a, b, list(off)] for a, b, off in report.segments],
        "frames_kept_raw": report.frames_kept_raw,
        "warnings": list(report.warnings),
        "notes": list(report.notes),
    }
