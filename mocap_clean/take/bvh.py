"""Reading BVH files without Blender, keeping the text for an exact round trip.

Only the numbers of the position channels a caller changes need rewriting; the hierarchy,
channel order, frame time and every other channel's text are kept as they were.
"""

from __future__ import annotations

import array
import codecs
import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .frames import FPS_MAX, FPS_MIN
from .pipeline import TakeError


class BVHError(TakeError):
    """A BVH file that cannot be used, with a message saying why."""


@dataclass
class Joint:
    name: str
    parent: int  # index into BVH.joints, -1 for the root
    offset: tuple[float, float, float]
    channels: list[str]
    first_column: int  # index of this joint's first channel in a motion row
    line: int = 0  # the line of its ROOT or JOINT keyword (1-based), for messages


@dataclass
class EndSite:
    parent: int
    offset: tuple[float, float, float]


class _Lines:
    """A file's lines (split at CR LF, LF or CR), each decoded when asked for: a big take is
    held once, as the bytes read - or, once :meth:`release` is called, not at all: its lines
    are read back from the file a block at a time (a writer asks for them in order)."""

    def __init__(self, raw: bytes, encoding: str):
        self.raw, self.encoding = raw, encoding
        self.size = len(raw)
        starts, ends = array.array("q", [0]), array.array("q")  # (no tuple per line)
        for m in _BREAK.finditer(raw):
            ends.append(m.start())
            starts.append(m.end())
        ends.append(len(raw))
        self.starts = np.frombuffer(starts, dtype=np.int64)
        self.ends = np.frombuffer(ends, dtype=np.int64)
        if self.starts[-1] == len(raw) and len(self.starts) > 1:  # a break ends the file
            self.starts, self.ends = self.starts[:-1], self.ends[:-1]
        self._path: str | None = None
        self._identity: tuple | None = None
        self._block: tuple[int, bytes] = (0, b"")

    def release(self, path: str | os.PathLike, identity: tuple) -> None:
        """Drop the bytes; lines asked for later are read from ``path``, which must still be
        the file read (``identity``: :func:`_identity` when it was read), else BVHError."""
        self._path, self._identity, self.raw = os.fspath(path), identity, None

    def _bytes(self, a: int, b: int) -> bytes:
        if self.raw is not None:
            return self.raw[a:b]
        lo, buf = self._block
        if not (lo <= a and b <= lo + len(buf)):
            with open(self._path, "rb") as f:
                if _identity(f) != self._identity:
                    raise BVHError(
                        "the file changed while it was being cleaned (its size or time "
                        "differs from when it was read): nothing was written; clean it again"
                    )
                f.seek(a)
                buf, lo = f.read(max(b - a, _BLOCK_BYTES)), a
            self._block = (lo, buf)
        return buf[a - lo : b - lo]

    def __len__(self) -> int:
        return len(self.starts)

    def raw_line(self, k: int) -> bytes:
        return self._bytes(int(self.starts[k]), int(self.ends[k]))

    def __getitem__(self, k: int) -> str:
        return self.raw_line(k).decode(self.encoding)

    def ending(self, k: int) -> str:
        after = int(self.starts[k + 1]) if k + 1 < len(self.starts) else self.size
        return self._bytes(int(self.ends[k]), after).decode(self.encoding)

    def text_before(self, k: int) -> str:
        """The text of the lines before line ``k`` (0-based), line breaks included."""
        return self._bytes(0, int(self.starts[k]) if k < len(self.starts) else self.size).decode(
            self.encoding
        )

    def text_after(self, k: int) -> str:
        """The text after line ``k``'s line break."""
        after = int(self.starts[k + 1]) if k + 1 < len(self.starts) else self.size
        return self._bytes(after, self.size).decode(self.encoding)


#: The bytes read back at a time by a released :class:`_Lines` (a writer's block of rows).
_BLOCK_BYTES = 4 * 2**20


def _identity(f) -> tuple:
    """What tells an open file from another or a changed one: device, inode, size, mtime."""
    st = os.fstat(f.fileno())
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)


class _Rows(Sequence):
    """Motion rows' text (or, with ``endings``, their line breaks) read from :class:`_Lines`
    when asked for; slicing gives rows again."""

    def __init__(self, lines: _Lines, at: np.ndarray, endings: bool = False):
        self.lines, self.at, self.endings = lines, at, endings

    def __len__(self) -> int:
        return len(self.at)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return _Rows(self.lines, self.at[k], self.endings)
        k = int(self.at[k])
        return self.lines.ending(k) if self.endings else self.lines[k]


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
    rows : sequence of str
        The complete motion rows' text, as read (line endings stripped; decoded from the
        bytes read when asked for).
    endings : sequence of str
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
    rows: Sequence[str]
    endings: Sequence[str]
    tail: str = ""
    warnings: list[str] = field(default_factory=list)
    encoding: str = "utf-8"  # the file's text encoding, kept for writing it back

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    def position_columns(self, joint: int = 0) -> list[int] | None:
        """Columns of a joint's X/Y/Z position channels, or None if it lacks one."""
        j = self.joints[joint]
        lower = [c.lower() for c in j.channels]  # Blender's importer reads "xposition" too
        cols = []
        for axis in "xyz":
            name = f"{axis}position"
            if name not in lower:
                return None
            cols.append(j.first_column + lower.index(name))
        return cols

    def root_position_columns(self) -> list[int] | None:
        return self.position_columns(0)

    def lone_offset(self, factor: float = 10.0) -> str | None:
        """Which one OFFSET makes the rest skeleton more than ``factor`` times larger than
        all the others do (a corrupt value the unit guess would rest on), or None."""
        size = self.skeleton_size()
        items = [(float(np.linalg.norm(j.offset)), "joint", k) for k, j in enumerate(self.joints)]
        items += [(float(np.linalg.norm(e.offset)), "end", k) for k, e in enumerate(self.end_sites)]
        length, kind, k = max(items)
        if not length > 0:
            return None
        owner = self.joints[k] if kind == "joint" else self.end_sites[k]
        saved = owner.offset
        owner.offset = (0.0, 0.0, 0.0)
        try:
            rest = self.skeleton_size()
        finally:
            owner.offset = saved
        if not (rest > 0 and size > factor * rest):
            return None
        where = (
            f"joint {owner.name} (line {owner.line})"
            if kind == "joint"
            else f"the End Site of {self.joints[owner.parent].name}"
        )
        return (
            f"the OFFSET of {where}, {length:.4g} units, makes the skeleton {size / rest:.0f}"
            f" times the size all other joints give it ({rest:.4g} units)"
        )

    def skeleton_size(self) -> float:
        """Largest extent of the rest skeleton (joints and end sites), file units."""
        pos = np.zeros((len(self.joints), 3))
        for i, j in enumerate(self.joints):
            base = pos[j.parent] if j.parent >= 0 else np.zeros(3)
            pos[i] = base + np.asarray(j.offset)
        ends = [pos[e.parent] + np.asarray(e.offset) for e in self.end_sites]
        pts = np.vstack([pos, *ends]) if ends else pos
        return float(np.max(pts.max(axis=0) - pts.min(axis=0)))


def read_bvh(path: str | os.PathLike, keep_bytes: bool = True) -> BVH:
    """Parse a BVH file.

    ``keep_bytes=False``: the file's bytes are not kept once parsed (a big take is then held
    once, as its numbers); its rows' text is read back from the file when written, which must
    not change meanwhile (a :class:`BVHError` says so, and nothing is written).

    Raises
    ------
    BVHError
        Unreadable file, a hierarchy cut short, no MOTION section, non-numeric values, a
        frame time that is not > 0, or no complete motion row. A ``Frames:`` count that
        disagrees with the rows, or a last row cut short, is a warning (complete rows kept).
    """
    encoding = "utf-8"
    try:
        with open(path, "rb") as f:
            raw = f.read()
            identity = _identity(f)
    except OSError as exc:
        raise BVHError(f"cannot read the file: {exc.strerror}") from exc
    wide = _wide_text(raw[:4096])
    if wide:
        raise BVHError(
            f"a {wide} text file: BVH files are read as ASCII, UTF-8 or Latin-1 text (as "
            "Blender's importer reads them); save it as UTF-8"
        )
    if b"\x00" in raw[:4096]:
        raise BVHError("not a BVH text file: it holds binary data")
    if not raw.isascii():
        try:
            raw.decode("utf-8")  # (ASCII, the usual take, is UTF-8 without a copy)
        except UnicodeDecodeError:
            # joint names from older tools are often Latin-1; every byte decodes, and
            # writing back in the same encoding keeps the file byte for byte
            encoding = "latin-1"
    if not raw or raw.isspace():  # (no copy of a big take, as strip() makes)
        raise BVHError("the file is empty")
    # a big take is held once, as its bytes, with its lines decoded as they are needed (its
    # text and its list of lines held it three times over while they were made)
    lines = _Lines(raw, encoding)
    joints: list[Joint] = []
    end_sites: list[EndSite] = []
    stack: list[int] = []
    opened: list[int] = []  # the line of each '{' in stack (1-based), for messages
    misplaced: tuple[int, int] | None = None  # the first '}' indented unlike its '{'
    column = 0
    i = 0
    pending: Joint | None = None
    in_end_site = 0
    end_site_at = 0  # the line of the last End Site, for messages
    motion_at = None
    channel_notes: list[str] = []
    channel_lines: dict[int, int] = {}  # joint -> the line of its CHANNELS
    try:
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
                if in_end_site:
                    raise BVHError(
                        f"line {i}: {tok[0]} inside an End Site (line {end_site_at}): an End "
                        "Site ends a chain of joints; close it with '}' before this joint"
                    )
                name = " ".join(tok[1:]) or f"joint{len(joints)}"
                if len(tok) == 1:  # was called so silently (Blender's importer refuses it)
                    channel_notes.append(
                        f"line {i}: {tok[0]} without a name: expected '{tok[0]} <name>'; "
                        f"called {name} here (the cleaned take keeps it unnamed)"
                    )
                pending = Joint(name, stack[-1] if stack else -1, (0.0, 0.0, 0.0), [], column, i)
                joints.append(pending)
            elif key == "END":
                after = next((k for k in range(i, len(lines)) if lines[k].strip()), None)
                if after is None or lines[after].split()[0] != "{":
                    found = (
                        f"{lines[after].strip()[:40]!r} on line {after + 1}"
                        if after is not None
                        else "the end of the file"
                    )
                    raise BVHError(
                        f"line {i}: '{lines[i - 1].strip()}' must be followed by a '{{' line, "
                        f"found {found}"
                    )
                in_end_site += 1
                end_site_at = i
            elif key == "{":
                opened.append(i)
                if in_end_site:
                    stack.append(-2)
                else:
                    if pending is None:
                        raise BVHError(f"line {i}: '{{' without a joint")
                    stack.append(len(joints) - 1)
                    pending = None
            elif key == "}":
                if not stack:
                    raise BVHError(f"line {i}: unbalanced '}}': it closes no '{{'")
                start = opened.pop()
                if misplaced is None and _indent(lines[start - 1]) != _indent(lines[i - 1]):
                    misplaced = (start, i)
                if stack.pop() == -2:
                    in_end_site -= 1
            elif key == "OFFSET":
                try:
                    off = tuple(float(v) for v in tok[1:4])
                except ValueError as exc:
                    raise BVHError(f"line {i}: OFFSET needs 3 numbers, got {tok[1:4]}") from exc
                if not joints or not stack:
                    raise BVHError(
                        f"line {i}: OFFSET outside every joint (before a joint's '{{' or after "
                        "the last '}')"
                    )
                if not all(math.isfinite(v) and abs(v) < _MAX_VALUE for v in off):
                    raise BVHError(f"line {i}: OFFSET {' '.join(tok[1:4])} is not a finite length")
                if len(tok) != 4:
                    owner = next((k for k in reversed(stack) if k >= 0), None)
                    whose = (
                        ""
                        if owner is None
                        else f"the End Site of joint {joints[owner].name}: "
                        if in_end_site
                        else f"joint {joints[owner].name} (line {joints[owner].line}): "
                    )
                    # only the numbers are counted: "OFFSET 1 2 3 # hip" has 3, then text
                    numbers = len(tok) - 1
                    for k, t in enumerate(tok[1:]):
                        if not _is_number(t):
                            numbers = k
                            break
                    text = " ".join(tok[1 + numbers :])
                    raise BVHError(
                        f"line {i}: {whose}OFFSET has {_plural(numbers, 'number')}"
                        + (f" ({' '.join(tok[1 : 1 + numbers])[:60]})" if numbers else "")
                        + (f", then {text[:40]!r} (not a number)" if text else "")
                        + ": expected 3 numbers (X Y Z)"
                        + (" and nothing after them (a BVH file has no comments)" if text else "")
                    )
                if in_end_site:
                    owner = next((k for k in reversed(stack) if k >= 0), None)
                    if owner is None:
                        raise BVHError(f"line {i}: an End Site outside every joint")
                    end_sites.append(EndSite(owner, off))  # type: ignore[arg-type]
                    continue
                joints[stack[-1]].offset = off  # type: ignore[assignment]
            elif key == "CHANNELS":
                if not joints or not stack:
                    raise BVHError(f"line {i}: CHANNELS outside a joint")
                if in_end_site:
                    owner = next((k for k in reversed(stack) if k >= 0), None)
                    whose = f" of joint {joints[owner].name}" if owner is not None else ""
                    raise BVHError(
                        f"line {i}: CHANNELS inside the End Site{whose} (line {end_site_at}): an "
                        "End Site has no channels (its motion rows have no values for it)"
                    )
                if stack[-1] in channel_lines:
                    j = joints[stack[-1]]
                    raise BVHError(
                        f"line {i}: joint {j.name} (line {j.line}) has a second CHANNELS line "
                        f"(the first is line {channel_lines[stack[-1]]}): expected one"
                    )
                channel_lines[stack[-1]] = i
                try:
                    count = int(tok[1])
                except (IndexError, ValueError) as exc:
                    got = tok[1] if len(tok) > 1 else "nothing"
                    raise BVHError(
                        f"line {i}: CHANNELS needs a channel count, got {got!r}"
                    ) from exc
                if count < 0:
                    raise BVHError(f"line {i}: CHANNELS needs a count of 0 or more, got {count}")
                names = tok[2:]
                j = joints[stack[-1]]
                if len(names) != count:
                    raise BVHError(
                        f"line {i}: joint {j.name} (line {j.line}): CHANNELS says {count} "
                        f"channels but names {len(names)} ({' '.join(names) or 'none'})"
                    )
                j.channels = names
                j.first_column = column
                column += count
                unknown = [c for c in names if c.lower() not in _CHANNEL_NAMES]
                if unknown:
                    what = "is not a BVH channel" if len(unknown) == 1 else "are not BVH channels"
                    channel_notes.append(
                        f"line {i}: joint {j.name}: {', '.join(map(repr, unknown))} {what} "
                        "(Xposition ... Zrotation): their values are kept as they are"
                    )
    except BVHError as exc:
        _blame_a_cut(exc, lines, i)
        raise
    if not joints:
        raise BVHError("no HIERARCHY with a ROOT joint")
    if motion_at is None:
        raise BVHError("the hierarchy is cut short or there is no MOTION section")
    if stack:
        owner = "an End Site" if stack[-1] == -2 else f"joint {joints[stack[-1]].name}"
        hint = (
            f"; the '}}' on line {misplaced[1]} is indented unlike the '{{' it closes (line "
            f"{misplaced[0]}): is a '}}' missing before it?"
            if misplaced
            else ""
        )
        raise BVHError(
            f"line {motion_at}: MOTION, but the hierarchy's braces are unbalanced: the '{{' "
            f"on line {opened[-1]} ({owner}) is never closed{hint}"
        )
    frames_declared = None
    frames_said = (0, "")  # the line of 'Frames:' and its value as written
    frame_time = None
    lenient: list[str] = []
    j = motion_at
    while j < len(lines) and (frames_declared is None or frame_time is None):
        s = lines[j].strip()
        j += 1
        if not s:
            continue
        m = _HEADER_LINE.match(s)  # "Frames:", "Frame Time:", "Frame\tTime:" as Blender reads
        if m is None:
            missing = " and ".join(
                f"'{name}'"
                for name, have in (("Frames:", frames_declared), ("Frame Time:", frame_time))
                if have is None
            )
            exc = BVHError(f"line {j}: expected {missing} after MOTION, found {s[:40]!r}")
            _blame_a_cut(exc, lines, j, f"the rest of {missing}, then the motion rows")
            raise exc
        key, value = m.group(1).lower(), m.group(2)
        if _SPACED_COLON.match(s):  # "Frames : 305": read, but not in BVH's own form
            proper = " ".join(m.group(1).split()).title()
            lenient.append(
                f"line {j}: {s[:40]!r} has a space before its colon: read leniently as "
                f"'{proper}: {value}' (other BVH readers may not read it)"
            )
        if (frames_declared if key.startswith("frames") else frame_time) is not None:
            first = frames_said[0] if key.startswith("frames") else None
            raise BVHError(
                f"line {j}: a second {m.group(1)!r} line"
                + (f" (the first is line {first})" if first else "")
                + ": expected one 'Frames:' and one 'Frame Time:' after MOTION"
            )
        try:
            if key.startswith("frames"):
                frames_declared = int(float(value))
                frames_said = (j, value)
            else:
                frame_time = float(value)
        except (ValueError, OverflowError) as exc:
            err = BVHError(f"line {j}: {m.group(1)!r} needs a number, got {value!r}")
            _blame_a_cut(err, lines, j, "its number, then the motion rows")
            raise err from exc
    if frames_declared is None or frame_time is None:
        missing = " and ".join(
            f"'{name}'"
            for name, have in (("Frames:", frames_declared), ("Frame Time:", frame_time))
            if have is None
        )
        raise BVHError(
            f"the file ends after line {j} (MOTION is line {motion_at}): it is cut short; "
            f"expected {missing}, then the motion rows"
        )
    after = next((k for k in range(j, len(lines)) if lines[k].strip()), None)
    again = _HEADER_LINE.match(lines[after].strip()) if after is not None else None
    if again is not None:  # read as the first motion row: "has 3 values, ... declare 96"
        raise BVHError(
            f"line {after + 1}: a second {again.group(1)!r} line: expected one 'Frames:' and "
            "one 'Frame Time:' after MOTION, then the motion rows"
        )
    if not math.isfinite(frame_time) or not _MIN_FRAME_TIME <= frame_time <= _MAX_FRAME_TIME:
        raise BVHError(
            f"'Frame Time: {frame_time:g}' is not a usable frame time: expected seconds per "
            f"frame between {_MIN_FRAME_TIME:g} and {_MAX_FRAME_TIME:g} (0.0083333 is 120 fps)"
        )
    header = lines.text_before(j)
    row_at = np.array(
        [k for k in range(j, len(lines)) if lines.raw_line(k).strip()], dtype=np.int64
    )
    rows = _Rows(lines, row_at)
    endings = _Rows(lines, row_at, endings=True)
    tail = lines.text_after(int(row_at[-1])) if len(row_at) else ""
    warnings: list[str] = channel_notes + lenient
    data = np.empty((len(rows), column), dtype=np.float64)  # filled row by row
    count = 0
    for k in range(len(rows)):
        parts = lines[int(row_at[k])].split()
        if len(parts) != column:
            if k == len(rows) - 1 and not any(_is_number(v) for v in parts):
                # "END" after the rows: a text line, not a row cut short
                warnings.append(
                    f"line {row_at[k] + 1}: {rows[k].strip()[:40]!r} after the motion rows is "
                    "not a number (not a motion row): ignored, left out of the cleaned take"
                )
                rows, endings = rows[:-1], endings[:-1]
                break
            if k == len(rows) - 1 and len(parts) < column:
                warnings.append(f"last motion row is cut short ({len(parts)} of {column} values)")
                rows, endings = rows[:-1], endings[:-1]
                break
            if k:  # the rows before are right: this one is cut short or two rows joined
                raise BVHError(
                    f"line {row_at[k] + 1} (motion row {k + 1}) has {len(parts)} values where "
                    f"the rows before have {column}, as the CHANNELS lines declare"
                )
            raise BVHError(
                f"line {row_at[k] + 1} (motion row {k + 1}) has {len(parts)} values, but the "
                f"CHANNELS lines declare {column}: {_channel_layout(joints)}"
            )
        try:
            data[k] = [float(v) for v in parts]
            count += 1
        except ValueError as exc:
            bad = next(v for v in parts if not _is_number(v))
            if k == len(rows) - 1 and not endings[k] and not tail and bad == parts[-1]:
                # the file ends inside its last number ("-", "1.5e-"): a cut, not a value
                warnings.append(
                    f"line {row_at[k] + 1}: the last motion row is cut short (it ends in "
                    f"{bad!r} and no line break follows): the row is left out"
                )
                rows, endings = rows[:-1], endings[:-1]
                break
            raise BVHError(
                f"line {row_at[k] + 1} (motion row {k + 1}): {bad!r} is not a number"
            ) from exc
    if not count:
        raise BVHError("no complete motion rows")
    data = data[:count]
    cut = _cut_in_last_number(rows, endings, tail)
    if cut:
        warnings.append(f"line {row_at[len(rows) - 1] + 1}: {cut}")
    if not _is_count(frames_said[1]):  # "Frames: 1.5", quoted as the file says it
        warnings.append(
            f"line {frames_said[0]}: 'Frames: {frames_said[1]}' is not a whole number of frames: "
            f"the file has {count} complete rows, which are read (a BVH output says "
            f"'Frames: {count}')"
        )
    elif frames_declared != count:
        warnings.append(f"'Frames: {frames_said[1]}' but the file has {count} complete rows")
    for a in range(0, len(data), 4096):  # blocks: np.abs of all of it was the take again
        bad = ~(np.abs(data[a : a + 4096]) < _MAX_VALUE)  # NaN compares False
        if bad.any():
            break
    if len(data) and bad.any():
        r, c = (int(v) for v in np.argwhere(bad)[0])
        r += a
        owner = next(jt for jt in reversed(joints) if jt.first_column <= c)
        channel = owner.channels[c - owner.first_column]
        raise BVHError(
            f"line {row_at[r] + 1} (motion row {r + 1}): {owner.name} {channel} is "
            f"{data[r, c]:g}, not a usable value (finite, below {_MAX_VALUE:g})"
        )
    if not keep_bytes:
        lines.release(path, identity)
        del raw
    return BVH(joints, end_sites, frame_time, data, header, rows, endings, tail, warnings, encoding)


def _blame_a_cut(
    exc: BVHError,
    lines: _Lines,
    line: int,
    expected: str = "the rest of the hierarchy, "
    "MOTION, 'Frames:', 'Frame Time:' and the motion rows",
) -> None:
    """When the error is on the file's last line (``line``, 1-based) and no line break
    follows it, the file ends inside that line: ``exc`` then says so (a cut, not the line's
    content, is what is wrong)."""
    if line != len(lines) or not len(lines) or lines.ending(line - 1):
        return
    exc.args = (
        f"line {line}: the file ends inside this line ({lines[line - 1].strip()[:40]!r}, no "
        f"line break after it): it is cut short there; expected {expected}",
    )


def blender_import_problem(bvh: BVH) -> str | None:
    """Why Blender's BVH importer cannot take ``bvh`` (it raises IndexError, KeyError or
    "This is not a BVH file" on what this reader reads), as a message naming the line and
    what is expected, or None. Its hierarchy must begin with HIERARCHY; each ROOT or JOINT
    has a name and is followed by '{', OFFSET and CHANNELS lines; an End Site by '{' and
    OFFSET; channels are Xposition ... Zrotation, each at most once, with all three
    rotations or none. (A byte order mark, a 'Frames:' count that is wrong or not a whole
    number and a last row cut short are mended in the copy Blender reads.)"""
    lines = [
        (k + 1, line.split())
        for k, line in enumerate(re.split(r"\r\n|\r|\n", bvh.header.lstrip("\ufeff")))
    ]
    lines = [(n, tok) for n, tok in lines if tok]
    if not lines or lines[0][1][0].upper() != "HIERARCHY":
        found = " ".join(lines[0][1])[:40] if lines else "nothing"
        return (
            f"line {lines[0][0] if lines else 1}: expected 'HIERARCHY' first, found "
            f"{found!r}: Blender's importer reads only files that begin so"
        )
    for at, (n, tok) in enumerate(lines):
        key = tok[0].upper()
        if key in ("ROOT", "JOINT"):
            if len(tok) == 1:
                return (
                    f"line {n}: {tok[0]} without a name: expected '{tok[0]} <name>' (Blender's "
                    "importer needs every joint named)"
                )
            name = " ".join(tok[1:])
            follow = [t for _, t in lines[at + 1 : at + 4]]
            heads = [t[0].upper() for t in follow]
            if heads != ["{", "OFFSET", "CHANNELS"]:
                return (
                    f"line {n}: joint {name}: expected '{{', OFFSET and CHANNELS on the three "
                    f"lines after it (as Blender's importer reads them), found "
                    f"{' / '.join(' '.join(t)[:30] for t in follow) or 'nothing'}"
                )
            chan_line, channels = lines[at + 3][0], follow[2][2:]
            lower = [c.lower() for c in channels]
            unknown = [c for c in channels if c.lower() not in _CHANNEL_NAMES]
            if unknown:
                return (
                    f"line {chan_line}: joint {name}: {unknown[0]!r} is not a BVH channel: "
                    "expected Xposition, Yposition, Zposition, Xrotation, Yrotation or "
                    "Zrotation (Blender's importer reads no other)"
                )
            twice = next((c for c in channels if lower.count(c.lower()) > 1), None)
            if twice is not None:
                return (
                    f"line {chan_line}: joint {name} names {twice} twice: expected each "
                    "channel at most once (Blender's importer cannot read it)"
                )
            rotations = [c for c in lower if c.endswith("rotation")]
            if rotations and len(rotations) != 3:
                missing = [f"{a.upper()}rotation" for a in "xyz" if f"{a}rotation" not in lower]
                return (
                    f"line {chan_line}: joint {name} has {len(rotations)} rotation channels, "
                    f"no {' or '.join(missing)}: Blender's importer needs all three rotations "
                    "or none"
                )
        elif key == "END":
            follow = [t for _, t in lines[at + 1 : at + 3]]
            if [t[0].upper() for t in follow] != ["{", "OFFSET"] or len(tok) < 2:
                return (
                    f"line {n}: {' '.join(tok)[:30]!r}: expected 'End Site', then '{{' and "
                    "OFFSET on the two lines after it (as Blender's importer reads them)"
                )
    return None


def _wide_text(head: bytes) -> str | None:
    """ "UTF-16" or "UTF-32" for text in those encodings (with or without a byte order
    mark), else None."""
    n = len(head) // 4 * 4
    for kind, codecs_ in (
        ("UTF-32", ("utf-32",) if head.startswith((codecs.BOM_UTF32_LE, codecs.BOM_UTF32_BE))
         else ("utf-32-le", "utf-32-be")),
        ("UTF-16", ("utf-16",) if head.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE))
         else ("utf-16-le", "utf-16-be")),
    ):  # fmt: skip
        for codec in codecs_:
            text = head[:n].decode(codec, errors="replace")
            plain = sum(ch.isascii() and (ch.isprintable() or ch in "\t\r\n") for ch in text)
            if len(text) >= 4 and plain >= 0.9 * len(text):
                return kind
    return None


def _indent(line: str) -> str:
    return line[: len(line) - len(line.lstrip())]


def _decimals(token: str) -> int:
    mantissa = token.lower().split("e")[0]
    return len(mantissa.split(".")[1]) if "." in mantissa else 0


def _cut_in_last_number(rows: Sequence[str], endings: Sequence[str], tail: str) -> str | None:
    """Why the file seems to end inside its last number, or None.

    Only a file that ends without a line break after its last row is suspected. Its last
    number is taken for cut when it ends in a sign, point or exponent mark, when it is an
    integer (other than 0) in a column written with a decimal point in every row before, or
    when it has fewer decimals than 98 % of its own column's values in the 200 rows before, or
    than 98 % of the numbers of the 50 rows before (fixed-decimal exporters write the same
    count everywhere; ones that drop trailing zeros rarely write few).
    A cut that leaves a number as long as the file's usual ones cannot be told from a value.
    """
    if len(rows) < 2 or endings[-1] or tail:
        return None
    last = rows[-1].split()[-1]
    before = rows[-51:-1]
    column = [r.split()[-1] for r in before]
    if last[-1] in ".-+eE":
        why = "it ends in " + repr(last[-1])
    elif "." not in last and last.lstrip("+-") != "0" and all("." in t for t in column):
        why = "an integer where the rows before all have a decimal point"
    elif "e" in last.lower() or "." not in last:
        return None
    else:
        # its own column: an exporter that drops trailing zeros writes a column of 4
        # decimals with 3 one time in ten, 2 one in a hundred, 1 one in a thousand (131_01:
        # 11 % of all numbers are short, so the whole rows' share says nothing there)
        own = [r.split()[-1] for r in rows[-201:-1]]
        own = [t for t in own if "." in t and "e" not in t.lower()]
        short = sum(_decimals(t) <= _decimals(last) for t in own)
        dotted = [t for r in before for t in r.split() if "." in t and "e" not in t.lower()]
        few = sum(_decimals(t) <= _decimals(last) for t in dotted)
        if len(own) >= 20 and short < 0.02 * len(own):
            why = (
                f"{_plural(_decimals(last), 'decimal')}, as {short} of the {len(own)} values "
                "of its column in the rows before have"
            )
        elif not dotted or few >= 0.02 * len(dotted):
            return None
        else:
            why = (
                f"{_plural(_decimals(last), 'decimal')}, as {few} of the {len(dotted)} numbers "
                "of the rows before have"
            )
    return (
        f"the file ends inside its last number? {last!r}: {why}, and no line break follows: "
        "the file may be cut short (its last row is kept; check the take's end)"
    )


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def _channel_layout(joints: list[Joint]) -> str:
    """Which joint declares how many channels where, for a row whose count disagrees."""
    parts = [f"{j.name} {len(j.channels)} (line {j.line})" for j in joints]
    if len(parts) > 8:
        parts = parts[:4] + [f"... {len(parts) - 8} more ..."] + parts[-4:]
    return ", ".join(parts)


def _is_count(text: str) -> bool:
    """Whether ``text`` is a whole number as a frame count is written ("200", "+200")."""
    return text.lstrip("+").isdigit() and text.isascii()


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


_NUMBER = re.compile(r"\S+")
_BREAK = re.compile(rb"\r\n|\r|\n")
_CHANNEL_NAMES = {f"{axis}{kind}" for axis in "xyz" for kind in ("position", "rotation")}
_SPACED_COLON = re.compile(r"^(frames|frame\s+time)\s+:", re.IGNORECASE)
_HEADER_LINE = re.compile(r"^(frames|frame\s+time)\s*:\s*(\S*)", re.IGNORECASE)
#: Frame times a take can have, s (10 kHz to 0.1 Hz), and the largest value in a file: beyond
#: these a number is a corruption, not a take (1e300 overflows every later computation).
_MIN_FRAME_TIME, _MAX_FRAME_TIME = 1.0 / FPS_MAX, 1.0 / FPS_MIN
_MAX_VALUE = 1e9
_FRAMES_LINE = re.compile(r"^(\s*Frames\s*:\s*)(\S+)(.*)$", re.IGNORECASE | re.MULTILINE)


def format_value(v: float) -> str:
    """Six decimals: 1e-6 file units (1 micrometre in a metre take), like common exporters."""
    return f"{v:.6f}"


def write_bvh(
    bvh: BVH,
    columns: dict[int, np.ndarray],
    path: str | os.PathLike,
    rows: np.ndarray | None = None,
) -> None:
    """Write ``bvh`` with the values of ``columns`` ({column: (F,) values}) replaced, in the
    frames where ``rows`` (F,) bool is True (None: every frame).

    Every other character of the file is written as it was read, except a ``Frames:`` count
    that disagrees with the rows, which is set to the number of rows written.
    """
    header = bvh.header
    m = _FRAMES_LINE.search(header)
    if m is not None and m.group(2) != str(len(bvh.rows)):
        header = header[: m.start(2)] + str(len(bvh.rows)) + header[m.end(2) :]
    cols = sorted(columns)
    # written a block of rows at a time: a big take is not held twice more as text
    with open(path, "w", encoding=bvh.encoding, newline="") as f:
        f.write(header)
        block: list[str] = []
        for k, row in enumerate(bvh.rows):
            if len(block) == 4096:
                f.write("".join(block))
                block.clear()
            here = cols if rows is None or rows[k] else []
            spans = [mm.span() for mm in _NUMBER.finditer(row)] if here else []
            pieces = []
            last = 0
            for c in here:
                a, b = spans[c]
                pieces.append(row[last:a])
                pieces.append(format_value(float(columns[c][k])))
                last = b
            pieces.append(row[last:])
            block.append("".join(pieces) + (bvh.endings[k] or "\n"))
        f.write("".join(block) + bvh.tail)


def count_frames(path: str | os.PathLike) -> int | None:
    """The motion rows of a BVH file (non-blank lines after ``Frame Time``), without parsing
    them: for checks made before a run (``--frames``); None if the file has no such section
    or cannot be read (the take's own read then says why)."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError:
        return None
    m = re.search(rb"^\s*Frame\s*Time\s*:[^\n]*\n", data, re.IGNORECASE | re.MULTILINE)
    if m is None:
        return None
    return sum(1 for line in data[m.end() :].splitlines() if line.strip())
