"""Frame numbers as people read them: the scene's (Blender's) frame numbers, not row indices.

The core numbers a take's frames 0..N-1 (rows). A report is read in Blender, where the take's
first key sits on the action's first frame (often 1, a trimmed take 101), so every frame a
report names - in its warnings and notes, segments, repairs and largest correction - is turned
into the scene frame ``first + row * step`` here, once, for the panel, the status bar and the
batch report alike. A BVH file cleaned outside Blender starts at frame :data:`BVH_FIRST_FRAME`,
where Blender's importer puts its first frame.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace

from ..core import CleanReport
from ..core.rotations import RotationReport

#: The scene frame of a BVH file's first frame (Blender's BVH importer starts the take there).
BVH_FIRST_FRAME = 1

#: The frame rates a take may have, Hz: a frame time of 10 s to 0.1 ms (a BVH file's Frame
#: Time, the panel's Frame Rate and the scene's alike).
FPS_MIN, FPS_MAX = 0.1, 10000.0


def fps_problem(fps: float) -> str | None:
    """Why ``fps`` (Hz) is not a usable frame rate, or None."""
    if not (FPS_MIN <= fps <= FPS_MAX):  # NaN too
        return (
            f"a frame rate of {fps:g} fps is outside {FPS_MIN:g}-{FPS_MAX:g} fps (a frame every "
            f"10 s to every 0.1 ms)"
        )
    return None


# "frame 12", "frames 0-3": how the core's messages name rows (counts read "12 frames")
_FRAMES = re.compile(r"\b(frames?) (\d+)(?:-(\d+))?\b")


@dataclass(frozen=True)
class SceneFrames:
    """Row index -> scene frame: ``first + row * step``.

    Attributes
    ----------
    first : float
        The scene frame of row 0 (the action's first key frame), frames.
    step : float
        Scene frames per row (1; less for a BVH imported with its frame rate scaled).
    """

    first: float = float(BVH_FIRST_FRAME)
    step: float = 1.0

    def __call__(self, row: int) -> int | float:
        """The scene frame of ``row``: an int when it is a whole frame."""
        f = self.first + row * self.step
        return int(round(f)) if abs(f - round(f)) < 1e-6 else round(f, 3)

    def text(self, message: str) -> str:
        """``message`` with every "frame i" / "frames i-j" (rows) as scene frames."""

        def sub(m: re.Match) -> str:
            out = f"{m.group(1)} {self(int(m.group(2)))}"
            return out + (f"-{self(int(m.group(3)))}" if m.group(3) else "")

        return _FRAMES.sub(sub, message)

    def location_report(self, rep: CleanReport) -> CleanReport:
        """A core location report with its frames as scene frames (segments and repairs
        stay start..stop exclusive)."""
        return replace(
            rep,
            segments=tuple((self(a), self(b), o) for a, b, o in rep.segments),
            warnings=tuple(map(self.text, rep.warnings)),
            notes=tuple(map(self.text, rep.notes)),
            **self._frames_of(rep),
        )

    def rotation_report(self, rep: RotationReport) -> RotationReport:
        """A core rotation report with its frames as scene frames."""
        return replace(
            rep,
            segments=tuple((self(a), self(b)) for a, b in rep.segments),
            warnings=tuple(map(self.text, rep.warnings)),
            notes=tuple(map(self.text, rep.notes)),
            **self._frames_of(rep),
        )

    def _frames_of(self, rep) -> dict:
        at = rep.largest_correction_frame
        return {
            "largest_correction_frame": self(at) if at >= 0 else at,
            "repairs": tuple((self(a), self(b), s) for a, b, s in rep.repairs),
        }
