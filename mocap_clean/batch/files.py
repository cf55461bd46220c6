"""Every file the batch command writes (outputs, plots, the report) is written to a hidden
temporary name beside it and published when complete, never replacing an existing file
without ``--overwrite``; the temporary file being written is known, so that a signal or the
parent's death removes it."""

from __future__ import annotations

import hashlib
import os
import re

from ..take.pipeline import TakeError

#: The temporary files this process is writing now (removed on SIGTERM/SIGHUP, on the
#: parent's death, on Ctrl-C).
CURRENT_TMP: dict[str, str] = {}

#: The longest file name most file systems take, in bytes.
NAME_MAX = 255

_PARTIAL = re.compile(r"^\..+\.partial\d*(\.[^.]*)?$")


def partial_name(dst: str, pid: int | None = None) -> str:
    """The hidden temporary name ``dst`` is written to first by process ``pid`` (None: this
    one): ``.<name>.partial<pid><ext>``, a long name shortened with a hash of it so that the
    temporary name is never longer than :data:`NAME_MAX` bytes."""
    root, ext = os.path.splitext(os.path.basename(dst))
    pid = os.getpid() if pid is None else pid
    name = f".{root}.partial{pid}{ext}"
    if len(os.fsencode(name)) > NAME_MAX:
        # a long (legal) name: its start and a hash of the whole, so that it still fits
        digest = hashlib.sha1(os.fsencode(os.path.basename(dst))).hexdigest()[:12]
        tail = os.fsencode(f"~{digest}.partial{pid}{ext}")
        head = os.fsencode(root)[: max(1, NAME_MAX - 1 - len(tail))]
        name = "." + os.fsdecode(head) + os.fsdecode(tail)
    return os.path.join(os.path.dirname(dst), name)


def is_partial_name(path: str) -> bool:
    """Whether ``path`` is named like a temporary file of :func:`partial_name`."""
    return bool(_PARTIAL.match(os.path.basename(path)))


def remove_current_tmp() -> None:
    """Remove the temporary files being written (from a signal handler or a watchdog)."""
    for key in list(CURRENT_TMP):
        path = CURRENT_TMP.pop(key, None)
        try:
            if path and os.path.lexists(path):
                os.remove(path)
        except OSError:
            pass


def publish(tmp: str, dst: str, overwrite: bool) -> None:
    """Move the finished temporary file to ``dst``; without ``overwrite``, only if ``dst``
    does not exist at that moment (a hard link is created exclusively: two runs writing the
    same output cannot both succeed). ``dst`` itself is replaced, never a file a symbolic
    link at ``dst`` points to."""
    if overwrite:
        os.replace(tmp, dst)
        return
    try:
        os.link(tmp, dst)
    except FileExistsError:
        raise TakeError(f"{dst} exists (use --overwrite to replace it)") from None
    except OSError:  # no hard links here (some network or FAT file systems): reserve it
        fd = os.open(dst, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        os.close(fd)
        os.replace(tmp, dst)
        return
    os.remove(tmp)


def os_error_text(exc: OSError, tmp: str | None = None, dst: str | None = None) -> str:
    """An OS error as a message with its path (the temporary name replaced by ``dst``)."""
    path = exc.filename if exc.filename is not None else dst
    if tmp and dst and path == tmp:
        path = dst
    why = exc.strerror or str(exc)
    return f"{path}: {why}" if path else why


def make_folder(folder: str) -> None:
    """``os.makedirs(folder)``, with a message naming the part of the path that is a file."""
    if not folder:
        return
    try:
        os.makedirs(folder, exist_ok=True)
    except (FileExistsError, NotADirectoryError) as exc:
        blocker = blocking_file(folder)
        if blocker is None:
            raise TakeError(f"cannot create the folder {folder}: {exc.strerror}") from None
        raise TakeError(f"cannot create the folder {folder}: {not_a_folder(blocker)}") from None


def blocking_file(folder: str) -> str | None:
    """The first part of ``folder`` (a parent or itself) that exists and is not a folder."""
    path = os.path.normpath(folder)
    chain: list[str] = []
    while path and path not in chain:
        chain.append(path)
        path = os.path.dirname(path)
    for p in reversed(chain):
        if not os.path.exists(p):
            return None if not os.path.lexists(p) else p
        if not os.path.isdir(p):
            return p
    return None


def not_a_folder(path: str) -> str:
    """``<path> is a file, not a folder`` (or ``is not a folder``: a device, a FIFO)."""
    return f"{path} is a file, not a folder" if os.path.isfile(path) else f"{path} is not a folder"
