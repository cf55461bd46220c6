"""Names that are not UTF-8: bone names typed in a Latin-1 or Windows-1252 terminal and file
names in those encodings reach Python as surrogate escapes ('\\udce9' for the byte 0xE9).
Messages show them as the characters they most likely are; paths are kept as they are (the
system needs their bytes), and a bone name given so matches the joint a Latin-1 BVH file
names (the reader decodes such files as Latin-1)."""

from __future__ import annotations

import codecs
import contextlib
import io
import os
import re
import sys
from collections.abc import Iterator

_ESCAPED = re.compile("[\udc80-\udcff]")
ERRORS = "mocap_clean.names"


def _byte_text(byte: int) -> str:
    """A byte of a non-UTF-8 name as Windows-1252 text (what 0x80-0x9F mean there), else
    Latin-1 (every byte is a character there)."""
    try:
        return bytes([byte]).decode("cp1252")
    except UnicodeDecodeError:
        return chr(byte)


def shown(text: str) -> str:
    """``text`` with each surrogate escape replaced by the character its byte stands for."""
    return _ESCAPED.sub(lambda m: _byte_text(ord(m.group()) - 0xDC00), text)


def from_argv(text: str) -> str:
    """A name given on the command line, decoded as Latin-1 where it is not UTF-8 (as the
    BVH reader decodes such files), so that it matches the file's joint names."""
    return _ESCAPED.sub(lambda m: chr(ord(m.group()) - 0xDC00), text)


def _show_escapes(exc: UnicodeError):
    """The error handler of :func:`show_names_in_messages`: surrogate escapes as the
    characters of :func:`shown` (where the stream can write them), anything else the stream
    cannot write as backslash escapes, as Python writes them by default."""
    if not isinstance(exc, UnicodeEncodeError):
        raise exc
    out = b""
    for ch in exc.object[exc.start : exc.end]:
        try:
            out += shown(ch).encode(exc.encoding)
        except (UnicodeEncodeError, LookupError):
            out += ch.encode("ascii", "backslashreplace")
    # bytes: the UTF-8 encoder takes no replacement text beyond ASCII
    return out, exc.end


def show_names_in_messages() -> None:
    """Make standard output and error write non-UTF-8 names readably ('é', not '\\udce9')."""
    try:
        codecs.lookup_error(ERRORS)
    except LookupError:
        codecs.register_error(ERRORS, _show_escapes)
    for stream in (sys.stdout, sys.stderr):
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is not None:
            try:
                reconfigure(errors=ERRORS)
            except (ValueError, OSError, TypeError):  # a stream that cannot change it
                pass


class LossyStream:
    """A text stream whose write errors lose the messages, not the run: with standard error
    on a full disk (``2>/dev/full``) or a closed pipe (``2>&1 | head -1``) every take was
    written and the command still exited 1, "some takes failed" (torture run 19, W7).
    After the first error the stream writes nothing more; the takes' results, the report
    and the exit code stay what they are."""

    def __init__(self, stream) -> None:
        self._stream = stream
        self.lost = False

    def write(self, text: str) -> int:
        if not self.lost:
            try:
                return self._stream.write(text)
            except (OSError, ValueError):  # ValueError: the stream was closed
                self.lost = True
        return len(text)

    def flush(self) -> None:
        if not self.lost:
            try:
                self._stream.flush()
            except (OSError, ValueError):
                self.lost = True

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


class _Nowhere(io.TextIOBase):
    """A stream where a closed descriptor was: what is written to it is lost."""

    def write(self, text: str) -> int:
        return len(text)

    def isatty(self) -> bool:
        return False


@contextlib.contextmanager
def messages_cannot_fail() -> Iterator[None]:
    """Standard output and error as :class:`LossyStream` while the block runs (the streams
    before it put back after: the command also runs inside Blender and in tests)."""
    before = sys.stdout, sys.stderr
    # None: the descriptor was closed when the command started (``2>&-``): Python has no
    # stream, and the run stopped at its first look at it (sys.stderr.isatty(): an
    # AttributeError, nothing written, exit 1; torture run 20)
    sys.stdout, sys.stderr = (
        s if isinstance(s, LossyStream) else LossyStream(s if s is not None else _Nowhere())
        for s in before
    )
    try:
        yield
    finally:
        sys.stdout, sys.stderr = before


#: The fields of a report entry that are paths (:func:`report_names`).
PATH_FIELDS = ("input", "output")


def report_names(entry: dict) -> dict:
    """A JSON report entry whose every text is valid Unicode: a name that is not UTF-8 (its
    bytes reached Python as surrogate escapes, which JSON writes as ``"\\udce9"``, a lone
    surrogate most readers refuse or garble) is written as the letters its bytes stand for
    (:func:`shown`: Windows-1252, else Latin-1, as the messages show it); each such path
    field also gets ``<field>_bytes``, the path's exact bytes in hex, to open the file
    (``bytes.fromhex``). Other fields' text (errors, warnings naming the file) is shown so."""
    out = {}
    for key, value in entry.items():
        out[key] = shown_all(value)
        if key in PATH_FIELDS and isinstance(value, str) and _ESCAPED.search(value):
            out[f"{key}_bytes"] = os.fsencode(value).hex()
    return out


def shown_all(value):
    """``value`` (JSON-ready: dicts, lists, text) with every text :func:`shown`."""
    if isinstance(value, str):
        return shown(value) if _ESCAPED.search(value) else value
    if isinstance(value, dict):
        return {shown_all(k): shown_all(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [shown_all(v) for v in value]
    return value
