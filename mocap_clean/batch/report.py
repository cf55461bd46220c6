"""The JSON report's entry for one take (its bones' summaries from the take pipeline).

Every frame it names is a scene frame, as Blender numbers the take's frames: the row plus the
action's first frame for a take cleaned in Blender, the row plus 1 for a BVH file cleaned
without Blender (where Blender's importer would put it); ``first_frame`` says which."""

from __future__ import annotations

from ..core import CleanReport
from ..take.body import rotation_summary
from ..take.pipeline import bone_summary


def new_entry(src: str, dst: str | None) -> dict:
    return {
        "input": src,
        "output": dst,
        "status": "failed",
        "first_frame": None,
        "error": None,
        "warnings": [],
        "frames": None,
        "fps": None,
        "unit": None,
        "bones": [],
        "noise_mm": None,
        "frames_repaired": None,
        "largest_correction_mm": None,
        "largest_correction_frame": None,
        "repairs": None,
        "jerk_before": None,
        "jerk_after": None,
        "segments": None,
        "frames_kept_raw": None,
        "notes": None,
        "timing": None,
        "seconds": None,
        "rotations": None,
        "keys": None,
        "feet": None,
    }


def fill_entry(entry: dict, bones: list[str], reports: list[CleanReport]) -> None:
    """Put the cleaned bones' summaries (:func:`take.pipeline.bone_summary`) into ``entry``:
    one value per bone for each field, the warnings prefixed with their bone. The reports'
    frames are scene frames already (:mod:`mocap_clean.take.frames`; ``entry["first_frame"]``
    is the take's first)."""
    summaries = [bone_summary(r) for r in reports]
    entry["bones"] = bones
    entry["frames"] = reports[0].frames
    entry["fps"] = reports[0].fps
    for key in (
        "noise_mm",
        "frames_repaired",
        "largest_correction_mm",
        "largest_correction_frame",
        "repairs",
        "jerk_before",
        "jerk_after",
        "segments",
        "frames_kept_raw",
        "notes",
    ):
        entry[key] = {b: s[key] for b, s in zip(bones, summaries, strict=True)}
    for b, s in zip(bones, summaries, strict=True):
        entry["warnings"] += [f"{b}: {w}" for w in s["warnings"]]


def fill_rotations(entry: dict, cleaned: list[tuple], frames: int, fps: float) -> None:
    """Put the cleaned rotations, ``[(bone, mode, RotationReport)]`` worst first, into
    ``entry["rotations"]`` (``{bone: summary}``, in that order); warnings get the bone."""
    entry["rotations"] = {
        bone: {"mode": mode, **rotation_summary(rep)} for bone, mode, rep in cleaned
    }
    if entry["frames"] is None:
        entry["frames"], entry["fps"] = frames, fps
    for bone, _, rep in cleaned:
        entry["warnings"] += [f"{bone} rotation: {w}" for w in rep.warnings]
