"""Reading BVH files without Blender, keeping the text for an exact round trip.

Only the numbers of the position channels a caller changes need rewriting; the hierarchy,
channel order, frame time and every other channel's text are kept as they were.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field

import numpy as np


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
class EndSite:
    parent: int
    offset: tuple[float, float, float]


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
        Everything up to and including the ``Frame Time:`` line's end, as read.
    rows : list of str
        The complete motion rows' text, as read (line endings stripped).
    endings : list of str
        Each row's line ending, as read (files mix CRLF and LF).
    tail : str
        Blank lines after the last row.
    warnings : list of str
    """

    joints: list[Joint]
    end_sites: list[EndSite]
    frame_time: float
    data: np.ndarray
    header: str
    rows: list[str]
    endings: list[str]
    tail: str = ""
    warnings: list[str] = field(default_factory=list)

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    def position_columns(self, joint: int = 0) -> list[int] | None:
        """Columns of a joint's X/Y/Z position channels, or None if it lacks one."""
        j = self.joints[joint]
        cols = []
        for axis in "XYZ":
            name = f"{axis}position"
            if name not in j.channels:
                return None
            cols.append(j.first_column + j.channels.index(name))
        return cols

    def root_position_columns(self) -> list[int] | None:
        return self.position_columns(0)

    def skeleton_size(self) -> float:
        """Largest extent of the rest skeleton (joints and end sites), file units."""
        pos = np.zeros((len(self.joints), 3))
        for i, j in enumerate(self.joints):
            base = pos[j.parent] if j.parent >= 0 else np.zeros(3)
            pos[i] = base + np.asarray(j.offset)
        ends = [pos[e.parent] + np.asarray(e.offset) for e in self.end_sites]
        pts = np.vstack([pos, *ends]) if ends else pos
        return float(np.max(pts.max(axis=0) - pts.min(axis=0)))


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
    with_ends = text.splitlines(keepends=True)
    lines = [ln.rstrip("\r\n") for ln in with_ends]
    joints: list[Joint] = []
    end_sites: list[EndSite] = []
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
            try:
                off = tuple(float(v) for v in tok[1:4])
            except ValueError as exc:
                raise BVHError(f"line {i}: non-numeric OFFSET") from exc
            if len(off) != 3 or not joints or not stack:
                raise BVHError(f"line {i}: malformed OFFSET")
            if in_end_site:
                owner = next(k for k in reversed(stack) if k >= 0)
                end_sites.append(EndSite(owner, off))  # type: ignore[arg-type]
                continue
            joints[stack[-1]].offset = off  # type: ignore[assignment]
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
    header = "".join(with_ends[:j])
    row_at = [k for k in range(j, len(lines)) if lines[k].strip()]
    rows = [lines[k] for k in row_at]
    endings = [with_ends[k][len(lines[k]) :] for k in row_at]
    tail = "".join(with_ends[row_at[-1] + 1 :]) if row_at else ""
    warnings: list[str] = []
    values = []
    for k, row in enumerate(rows):
        parts = row.split()
        if len(parts) != column:
            if k == len(rows) - 1 and len(parts) < column:
                warnings.append(f"last motion row is cut short ({len(parts)} of {column} values)")
                rows, endings = rows[:-1], endings[:-1]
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
    return BVH(joints, end_sites, frame_time, data, header, rows, endings, tail, warnings)


_NUMBER = re.compile(r"\S+")
_FRAMES_LINE = re.compile(r"^(\s*Frames:\s*)(\S+)(.*)$", re.IGNORECASE | re.MULTILINE)


def format_value(v: float) -> str:
    """Six decimals: 1e-6 file units (1 micrometre in a metre take), like common exporters."""
    return f"{v:.6f}"


def write_bvh(bvh: BVH, columns: dict[int, np.ndarray], path: str | os.PathLike) -> None:
    """Write ``bvh`` with the values of ``columns`` ({column: (F,) values}) replaced.

    Every other character of the file is written as it was read, except a ``Frames:`` count
    that disagrees with the rows, which is set to the number of rows written.
    """
    header = bvh.header
    m = _FRAMES_LINE.search(header)
    if m is not None and m.group(2) != str(len(bvh.rows)):
        header = header[: m.start(2)] + str(len(bvh.rows)) + header[m.end(2) :]
    cols = sorted(columns)
    out = [header]
    for k, row in enumerate(bvh.rows):
        spans = [mm.span() for mm in _NUMBER.finditer(row)]
        pieces = []
        last = 0
        for c in cols:
            a, b = spans[c]
            pieces.append(row[last:a])
            pieces.append(format_value(float(columns[c][k])))
            last = b
        pieces.append(row[last:])
        out.append("".join(pieces) + (bvh.endings[k] or "\n"))
    out.append(bvh.tail)
    with open(path, "w", encoding="utf-8", newline="") as f:
        f.write("".join(out))
