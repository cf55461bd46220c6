"""Reading BVH files without Blender, keeping the text for an exact round trip.

Only the numbers of the position channels a caller changes need rewriting; the hierarchy,
channel order, frame time and every other channel's text are kept as they were.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

#: Metres per file unit for the take units the product knows.
UNIT_METRES = {
    "m": 1.0,
    "cm": 0.01,
    "mm": 0.001,
    "inch": 0.0254,
    "cmu": 0.0254 / 0.45,  # CMU BVH conversions: 1 unit = 1/0.45 inch = 5.644 cm
}


class BVHError(ValueError):
    """A BVH file that cannot be used, with a message saying why."""


@dataclass
class Joint:
    name: str
    parent: int  # index into BVH.joints, -1 for the root
    offset: tuple[float, float, float]
    channels: list[str]
    first_column: int  # index of this joint's first channel in a motion row


@dataclass
class BVH:
    """A parsed BVH take.

    Attributes
    ----------
    joints : list of Joint
    frame_time : float
        Seconds per frame, as written.
    data : ndarray, shape (F, total_channels)
        Motion rows (complete rows only).
    header : str
        Everything up to and including the ``Frame Time:`` line's end.
    rows : list of str
        The motion rows' text, as read (line endings stripped).
    warnings : list of str
    """

    joints: list[Joint]
    frame_time: float
    data: np.ndarray
    header: str
    rows: list[str]
    newline: str = "\n"
    warnings: list[str] = field(default_factory=list)

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    def root_position_columns(self) -> list[int] | None:
        """Columns of the root's X/Y/Z position channels, or None if it has none."""
        root = self.joints[0]
        cols = []
        for axis in "XYZ":
            name = f"{axis}position"
            if name not in root.channels:
                return None
            cols.append(root.first_column + root.channels.index(name))
        return cols

    def skeleton_height(self) -> float:
        """Vertical (Y) extent of the rest skeleton from joint offsets, file units."""
        pos = np.zeros((len(self.joints), 3))
        for i, j in enumerate(self.joints):
            base = pos[j.parent] if j.parent >= 0 else np.zeros(3)
            pos[i] = base + np.asarray(j.offset)
        return float(pos[:, 1].max() - pos[:, 1].min())


def read_bvh(path: str | os.PathLike) -> BVH:
    """Parse a BVH file.

    Raises
    ------
    BVHError
        Unreadable file, a hierarchy cut short, no MOTION section, non-numeric values, a
        frame time that is not > 0, or no complete motion row. A ``Frames:`` count that
        disagrees with the rows, or a last row cut short, is a warning (complete rows kept).
    """
    try:
        with open(path, encoding="utf-8", errors="strict", newline="") as f:
            text = f.read()
    except (OSError, UnicodeDecodeError) as exc:
        raise BVHError(f"cannot read {os.fspath(path)!r}: {exc}") from exc
    newline = "\r\n" if "\r\n" in text else "\n"
    lines = text.splitlines()
    joints: list[Joint] = []
    stack: list[int] = []
    column = 0
    i = 0
    pending: Joint | None = None
    in_end_site = 0
    motion_at = None
    while i < len(lines):
        tok = lines[i].split()
        i += 1
        if not tok:
            continue
        key = tok[0].upper()
        if key == "MOTION":
            motion_at = i
            break
        if key in ("ROOT", "JOINT"):
            name = " ".join(tok[1:]) or f"joint{len(joints)}"
            pending = Joint(name, stack[-1] if stack else -1, (0.0, 0.0, 0.0), [], column)
            joints.append(pending)
        elif key == "END":
            in_end_site += 1
        elif key == "{":
            if in_end_site:
                stack.append(-2)
            else:
                if pending is None:
                    raise BVHError(f"line {i}: '{{' without a joint")
                stack.append(len(joints) - 1)
                pending = None
        elif key == "}":
            if not stack:
                raise BVHError(f"line {i}: unbalanced '}}'")
            if stack.pop() == -2:
                in_end_site -= 1
        elif key == "OFFSET":
            if in_end_site:
                continue
            try:
                off = tuple(float(v) for v in tok[1:4])
            except ValueError as exc:
                raise BVHError(f"line {i}: non-numeric OFFSET") from exc
            if len(off) != 3 or not joints:
                raise BVHError(f"line {i}: malformed OFFSET")
            joints[stack[-1] if stack else -1].offset = off  # type: ignore[assignment]
        elif key == "CHANNELS":
            if not joints or not stack:
                raise BVHError(f"line {i}: CHANNELS outside a joint")
            try:
                count = int(tok[1])
            except (IndexError, ValueError) as exc:
                raise BVHError(f"line {i}: malformed CHANNELS") from exc
            names = tok[2 : 2 + count]
            if len(names) != count:
                raise BVHError(f"line {i}: CHANNELS lists fewer names than {count}")
            j = joints[stack[-1]]
            j.channels = names
            j.first_column = column
            column += count
    if not joints:
        raise BVHError("no HIERARCHY with a ROOT joint")
    if motion_at is None:
        raise BVHError("the hierarchy is cut short or there is no MOTION section")
    if stack:
        raise BVHError("the hierarchy is cut short (unbalanced braces before MOTION)")
    frames_declared = None
    frame_time = None
    j = motion_at
    while j < len(lines) and (frames_declared is None or frame_time is None):
        s = lines[j].strip()
        j += 1
        if not s:
            continue
        low = s.lower()
        try:
            if low.startswith("frames:"):
                frames_declared = int(s.split(":", 1)[1])
            elif low.startswith("frame time:"):
                frame_time = float(s.split(":", 1)[1])
            else:
                raise BVHError(f"line {j}: expected 'Frames:' and 'Frame Time:' after MOTION")
        except ValueError as exc:
            raise BVHError(f"line {j}: non-numeric {s.split(':')[0]!r}") from exc
    if frames_declared is None or frame_time is None:
        raise BVHError("MOTION section without 'Frames:' and 'Frame Time:'")
    if not math.isfinite(frame_time) or frame_time <= 0:
        raise BVHError(f"frame time must be > 0 s, got {frame_time}")
    header = newline.join(lines[:j]) + newline
    rows = [ln for ln in lines[j:] if ln.strip()]
    warnings: list[str] = []
    values = []
    for k, row in enumerate(rows):
        parts = row.split()
        if len(parts) != column:
            if k == len(rows) - 1 and len(parts) < column:
                warnings.append(f"last motion row is cut short ({len(parts)} of {column} values)")
                rows = rows[:-1]
                break
            raise BVHError(f"motion row {k + 1} has {len(parts)} values, expected {column}")
        try:
            values.append([float(v) for v in parts])
        except ValueError as exc:
            raise BVHError(f"motion row {k + 1}: non-numeric value") from exc
    if not values:
        raise BVHError("no complete motion rows")
    if frames_declared != len(values):
        warnings.append(f"'Frames: {frames_declared}' but the file has {len(values)} complete rows")
    data = np.array(values, dtype=np.float64)
    if not np.isfinite(data).all():
        raise BVHError("motion data contains NaN or inf")
    return BVH(joints, frame_time, data, header, rows, newline, warnings)
