"""Which takes a command line names, where their outputs go, and what is refused before any
take is cleaned (special files, symbolic link loops, an output that is an input, two takes
written to one output, files Blender cannot read)."""

from __future__ import annotations

import errno
import glob
import os
import stat
from pathlib import Path

from ..take.pipeline import TakeError
from .files import blocking_file, is_partial_name, not_a_folder

TAKE_EXTS = (".bvh", ".fbx", ".blend")


def find_takes(inputs: list[str], recursive: bool) -> list[tuple[str, str | None, str | None]]:
    """(path, relative output name or None, error or None) for every take named. A name
    that exists is taken as it is (``take[1].bvh``), otherwise as a glob pattern. Inside a
    folder or a pattern's matches, every entry with a take's suffix that cannot be read as
    a take (a FIFO, a broken link, a link loop, a leftover temporary file) is reported."""
    found: list[tuple[str, str | None, str | None]] = []
    for arg in inputs:
        if os.path.lexists(arg) and os.path.isdir(arg):
            base = Path(arg)
            pattern = "**/*" if recursive else "*"
            takes = [
                t
                for p in sorted(base.glob(pattern))
                if not p.is_dir()
                and (t := _listed_take(str(p), str(p.relative_to(base)))) is not None
            ]
            if not takes:
                takes = [(arg, None, "no .bvh, .fbx or .blend takes in this folder")]
            found += takes
        elif os.path.lexists(arg):
            found.append(_file_take(arg))
        elif any(ch in arg for ch in "*?["):
            matches = sorted(glob.glob(arg, recursive=True))
            takes = [
                t
                for m in matches
                if not os.path.isdir(m) and (t := _listed_take(m, Path(m).name)) is not None
            ]
            if not takes:
                folders = [m for m in matches if os.path.isdir(m)]
                why = "no file matches this pattern"
                if folders:
                    why = (
                        f"this pattern matches only folders ({', '.join(folders[:3])}"
                        f"{', ...' if len(folders) > 3 else ''}), no take files: name the "
                        "folders themselves, or a pattern of files (folder/*.bvh)"
                    )
                elif matches:
                    why = "this pattern matches no .bvh, .fbx or .blend file"
                takes = [(arg, None, why)]
            found += takes
        else:
            found.append((arg, None, "no such file or folder"))
    return found


def _listed_take(path: str, rel: str) -> tuple[str, str | None, str | None] | None:
    """A folder's or a pattern's entry as a take (with its output name ``rel``), as a
    refusal saying why it is not one, or None for a file that is no take by its name."""
    if Path(path).suffix.lower() not in TAKE_EXTS:
        return None
    src, name, err = _file_take(path)
    return (src, rel if err is None else None, err)


def _file_take(path: str) -> tuple[str, str | None, str | None]:
    if is_partial_name(path):
        return path, None, "a temporary file left by an interrupted run, not a take: delete it"
    try:
        mode = os.stat(path).st_mode
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return path, None, "a symbolic link loop: it points back to itself"
        if os.path.islink(path):
            return path, None, "a broken symbolic link: its target does not exist"
        return path, None, f"cannot read it: {exc.strerror}"
    if not stat.S_ISREG(mode):
        kind = (
            "a FIFO"
            if stat.S_ISFIFO(mode)
            else "a socket"
            if stat.S_ISSOCK(mode)
            else ("a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "not a file")
        )
        return path, None, f"not a regular file ({kind}): only take files are read"
    if Path(path).suffix.lower() not in TAKE_EXTS:
        return path, None, "not a .bvh, .fbx or .blend file"
    return path, Path(path).name, None


def output_conflicts(jobs: list[dict]) -> list[str]:
    """What is wrong with the outputs before anything is cleaned: an output that is an input
    (after following symbolic links), or two inputs written to the same output."""
    problems = []
    inputs = {}
    for job in jobs:
        if job["output"] is not None:
            inputs[os.path.realpath(job["input"])] = job["input"]
    same_files = {_file_id(j["input"]): j["input"] for j in jobs if j["output"] is not None}
    same_files.pop(None, None)
    seen: dict[str, str] = {}
    for job in jobs:
        if job["output"] is None:
            continue
        real = os.path.realpath(job["output"])
        linked = same_files.get(_file_id(job["output"]))
        blocker = blocking_file(os.path.dirname(job["output"]))
        if blocker is not None:
            problems.append(
                f"{job['input']}: its output {job['output']} cannot be written: "
                f"{not_a_folder(blocker)}"
            )
        elif os.path.isdir(job["output"]) and not os.path.islink(job["output"]):
            problems.append(
                f"{job['input']}: its output {job['output']} is a folder: a take cannot "
                "replace it (not even with --overwrite); move the folder or choose another "
                "--out"
            )
        elif real in inputs:
            problems.append(
                f"{job['input']}: its output {job['output']} is the input "
                f"{inputs[real]} (through --out {os.path.dirname(job['output']) or '.'}): "
                "choose an --out folder apart from the inputs"
            )
        elif linked is not None:
            problems.append(
                f"{job['input']}: its output {job['output']} is a hard link of the input "
                f"{linked} (one file under two names): writing it would replace the input's "
                "data; remove that link or choose another --out"
            )
        elif real in seen and os.path.realpath(job["input"]) == os.path.realpath(seen[real]):
            problems.append(f"{job['input']} is given twice: give each take once")
        elif real in seen:
            problems.append(
                f"{seen[real]} and {job['input']} would both be written to {job['output']}: "
                "give the takes different names, or pass their folder (the folder structure "
                "is kept under --out)"
            )
        else:
            seen[real] = job["input"]
    return problems


def _file_id(path: str) -> tuple[int, int] | None:
    """Which file ``path`` is (device and inode, after links), None if there is none: two
    names of one file (a hard link) are the same file."""
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    return st.st_dev, st.st_ino


def written_conflicts(
    jobs: list[dict], report: str | None, plot: str | None, overwrite: bool
) -> list[str]:
    """What is wrong with the other files the command writes (``--report``, the ``--plot``
    pictures), found before anything runs: the report is never an input or an output (after
    following symbolic links), and without ``overwrite`` neither replaces an existing file."""
    problems = []
    if report:
        real = os.path.realpath(report)
        inputs = {os.path.realpath(j["input"]): j["input"] for j in jobs}
        outputs = {os.path.realpath(j["output"]): j["output"] for j in jobs if j["output"]}
        linked = {_file_id(j["input"]): j["input"] for j in jobs}.get(_file_id(report) or 0)
        if real in inputs or linked is not None:
            problems.append(
                f"--report {report} is the input {inputs.get(real, linked)}"
                + ("" if real in inputs else " (a hard link of it)")
                + ": give the report a file name of its own (.json)"
            )
        elif real in outputs:
            problems.append(
                f"--report {report} is the output {outputs[real]}: give the report a file "
                "name of its own, outside --out"
            )
        elif plot and _is_plot_of(report, plot, jobs):
            problems.append(
                f"--report {report} is the name of a --plot picture: give the report a file "
                "name of its own (.json)"
            )
        elif os.path.lexists(report) and not overwrite:
            problems.append(f"--report {report} exists (use --overwrite to replace it)")
        elif os.path.splitext(report.rstrip("/" + os.sep))[1].lower() in TAKE_EXTS:
            # with --overwrite (meant for the outputs) it replaced a take not in the run
            problems.append(
                f"--report {report} is named as a take ({os.path.splitext(report)[1]}): the "
                "report is JSON; give it a file name of its own (.json)"
            )
        elif os.path.exists(report) and not os.path.isfile(report):
            problems.append(f"--report {report} is not a regular file: give a file name (.json)")
    if plot and not overwrite:
        for job in jobs:
            if job["output"] is None:
                continue
            prefix = os.path.join(plot, job["plot_name"])
            folder, stem = os.path.split(prefix)
            try:
                names = os.listdir(folder or ".")
            except OSError:
                continue  # a folder still to be made: nothing in it
            for name in sorted(names):
                if name.startswith(stem + "_") and name.endswith(".png"):
                    problems.append(
                        f"--plot: {os.path.join(folder, name)} exists (a plot of "
                        f"{job['input']}; use --overwrite to replace it)"
                    )
    return problems


def _is_plot_of(path: str, plot: str, jobs: list[dict]) -> bool:
    """Whether ``path`` is named like a --plot picture of one of ``jobs``."""
    folder, name = os.path.split(os.path.realpath(path))
    for job in jobs:
        if job["output"] is None:
            continue
        pfolder, stem = os.path.split(os.path.join(plot, job["plot_name"]))
        same = os.path.realpath(pfolder or ".") == folder
        if same and name.startswith(stem + "_") and name.endswith(".png"):
            return True
    return False


#: How the files Blender reads begin (a .blend may be gzip- or zstd-compressed).
_BLEND_MAGIC = (b"BLENDER", b"\x1f\x8b", b"\x28\xb5\x2f\xfd")

_FBX_MAGIC = b"Kaydara FBX Binary"


def check_take_file(path: str) -> None:
    """Refuse, with a message saying why, FBX and .blend files that Blender cannot read
    (BVH files are checked by the reader itself)."""
    ext = os.path.splitext(path)[1].lower()
    if ext not in (".fbx", ".blend"):
        return
    with open(path, "rb") as f:
        head = f.read(64)
    if not head:
        raise TakeError("the file is empty")
    if ext == ".fbx" and not head.startswith(_FBX_MAGIC):
        text = head.lstrip()
        if text.startswith((b";", b"FBXHeaderExtension")):
            raise TakeError(
                "an ASCII FBX file: Blender reads binary FBX only (export it as binary FBX)"
            )
        raise TakeError("not an FBX file: it does not start with the 'Kaydara FBX Binary' header")
    if ext == ".blend" and not head.startswith(_BLEND_MAGIC):
        raise TakeError("not a .blend file: it does not start with a Blender file header")
