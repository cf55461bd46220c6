"""Batch cleaning of takes from a shell: one implementation for both entry points.

    python -m mocap_clean takes/*.bvh --out cleaned/ --report report.json
    blender --background --command mocap_clean takes/ --out cleaned/ --recursive

BVH takes are read and written directly (only the hip position columns change); FBX and
.blend takes (and BVH written as FBX/.blend) go through Blender's importers and exporters and
the same world-space cleaning as the panel. Exit codes: 0 all takes cleaned, 1 some failed
(the others are still written), 2 usage error.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import dataclasses
import errno
import glob
import json
import multiprocessing
import multiprocessing.connection
import os
import stat
import sys
import tempfile
import threading
import time
import traceback
from pathlib import Path

import numpy as np

from . import __version__
from .core import CleanReport, Params, clean_many
from .core.params import PRESETS, param_infos
from .take.bvh import BVHError, read_bvh, write_bvh
from .take.pipeline import TakeError, choose_bones, parse_bones, resolve_unit

TAKE_EXTS = (".bvh", ".fbx", ".blend")
FORMATS = ("bvh", "fbx", "blend")
UNIT_CHOICES = ("auto", "m", "cm", "mm", "inch", "cmu")


class UsageError(Exception):
    pass


#: The temporary file this process is writing (for the parent-death watchdog of workers).
_CURRENT_TMP: dict[str, str] = {}


def build_parser(prog: str = "python -m mocap_clean") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=prog,
        description="Clean the hip (root) trajectory of motion-capture takes (BVH, FBX, .blend).",
        epilog="Exit codes: 0 all takes cleaned, 1 some takes failed, 2 usage error.",
    )
    p.add_argument("inputs", nargs="+", help="take files, folders or glob patterns")
    p.add_argument("--out", required=True, help="output folder (inputs are never overwritten)")
    p.add_argument("--recursive", action="store_true", help="search folders recursively")
    p.add_argument("--format", choices=FORMATS, help="output format (default: the input's)")
    p.add_argument("--overwrite", action="store_true", help="replace existing outputs")
    p.add_argument("--report", metavar="FILE.json", help="write a JSON report of every take")
    p.add_argument("--plot", metavar="DIR", help="one PNG per take: raw vs cleaned hip")
    p.add_argument(
        "--jobs",
        type=int,
        default=os.cpu_count() or 1,
        help="parallel processes (python -m mocap_clean; inside Blender takes run "
        "one after another)",
    )
    p.add_argument(
        "--preset",
        choices=tuple(PRESETS),
        default="default",
        help="base parameters; the flags below override them ("
        + "; ".join(f"{k}: {label}" for k, (label, _, _) in PRESETS.items())
        + ")",
    )
    p.add_argument("--bones", default="", help="comma-separated bones (default: root and hips)")
    p.add_argument(
        "--unit",
        choices=UNIT_CHOICES,
        default="auto",
        help="take unit (auto: from the skeleton's size)",
    )
    p.add_argument("--quiet", action="store_true", help="no summary on stderr")
    p.add_argument("--version", action="version", version=f"mocap_clean {__version__}")
    g = p.add_argument_group("cleaning parameters (SI units; default: the preset's)")
    for f, info in param_infos():
        flag = "--" + f.name.replace("_", "-")
        used = {"both": "", "robust": "[robust] ", "wavelet_kalman": "[paper] "}[info.method]
        text = used + info.help + (f", {info.unit}" if info.unit else "")
        if isinstance(f.default, bool):
            g.add_argument(flag, action=argparse.BooleanOptionalAction, default=None, help=text)
        elif info.optional:
            g.add_argument(flag, default=None, metavar="VALUE|auto", help=text)
        elif isinstance(f.default, int):
            g.add_argument(flag, type=int, default=None, help=text)
        elif isinstance(f.default, float):
            g.add_argument(flag, type=float, default=None, help=text)
        else:
            g.add_argument(flag, default=None, help=text)
    return p


def params_from_args(args: argparse.Namespace) -> Params:
    base = PRESETS[args.preset][2]
    changes = {}
    for f, info in param_infos():
        v = getattr(args, f.name)
        if v is None:
            continue
        if info.optional:
            try:
                v = None if str(v).lower() == "auto" else float(v)
            except ValueError as exc:
                raise UsageError(f"--{f.name.replace('_', '-')} needs a number or auto") from exc
        changes[f.name] = v
    try:
        return dataclasses.replace(base, **changes)
    except ValueError as exc:
        raise UsageError(str(exc)) from exc


# --------------------------------------------------------------------------- finding takes
def find_takes(inputs: list[str], recursive: bool) -> list[tuple[str, str | None, str | None]]:
    """(path, relative output name or None, error or None) for every take named."""
    found: list[tuple[str, str | None, str | None]] = []
    for arg in inputs:
        if any(ch in arg for ch in "*?["):
            matches = sorted(glob.glob(arg, recursive=True))
            if not matches:
                found.append((arg, None, "no file matches this pattern"))
            for m in matches:
                if os.path.isfile(m):
                    found.append(_file_take(m))
            continue
        if os.path.isdir(arg):
            base = Path(arg)
            pattern = "**/*" if recursive else "*"
            files = sorted(
                p for p in base.glob(pattern) if p.is_file() and p.suffix.lower() in TAKE_EXTS
            )
            if not files:
                found.append((arg, None, "no .bvh, .fbx or .blend takes in this folder"))
            found += [(str(p), str(p.relative_to(base)), None) for p in files]
        elif os.path.lexists(arg):
            found.append(_file_take(arg))
        else:
            found.append((arg, None, "no such file or folder"))
    return found


def _file_take(path: str) -> tuple[str, str | None, str | None]:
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
    seen: dict[str, str] = {}
    for job in jobs:
        if job["output"] is None:
            continue
        real = os.path.realpath(job["output"])
        if real in inputs:
            problems.append(
                f"{job['input']}: its output {job['output']} is the input "
                f"{inputs[real]} (through --out {os.path.dirname(job['output']) or '.'}): "
                "choose an --out folder apart from the inputs"
            )
        elif real in seen:
            problems.append(
                f"{seen[real]} and {job['input']} would both be written to {job['output']}: "
                "give the takes different names, or pass their folder (the folder structure "
                "is kept under --out)"
            )
        else:
            seen[real] = job["input"]
    return problems


# --------------------------------------------------------------------------- one take
def _report_entry(src: str, dst: str | None) -> dict:
    return {
        "input": src,
        "output": dst,
        "status": "failed",
        "error": None,
        "warnings": [],
        "frames": None,
        "fps": None,
        "unit": None,
        "bones": [],
        "noise_mm": None,
        "frames_repaired": None,
        "largest_correction_mm": None,
        "jerk_before": None,
        "jerk_after": None,
        "segments": None,
        "frames_kept_raw": None,
        "notes": None,
        "timing": None,
        "seconds": None,
    }


def _fill(entry: dict, bones: list[str], reports: list[CleanReport]) -> None:
    entry["bones"] = bones
    entry["frames"] = reports[0].frames
    entry["fps"] = reports[0].fps
    entry["noise_mm"] = {b: list(r.noise_mm) for b, r in zip(bones, reports, strict=True)}
    entry["frames_repaired"] = {b: r.frames_repaired for b, r in zip(bones, reports, strict=True)}
    entry["largest_correction_mm"] = {
        b: r.largest_correction_mm for b, r in zip(bones, reports, strict=True)
    }
    entry["jerk_before"] = {b: r.rms_jerk_before for b, r in zip(bones, reports, strict=True)}
    entry["jerk_after"] = {b: r.rms_jerk_after for b, r in zip(bones, reports, strict=True)}
    entry["segments"] = {
        b: [[s0, s1, list(off)] for s0, s1, off in r.segments]
        for b, r in zip(bones, reports, strict=True)
    }
    entry["frames_kept_raw"] = {b: r.frames_kept_raw for b, r in zip(bones, reports, strict=True)}
    entry["notes"] = {b: list(r.notes) for b, r in zip(bones, reports, strict=True)}
    for b, r in zip(bones, reports, strict=True):
        entry["warnings"] += [f"{b}: {w}" for w in r.warnings]


def _hip_joints(bvh, requested: list[str], owner: str) -> list[int]:
    """Indices of the joints to clean (the rule: :func:`take.pipeline.choose_bones`)."""
    names = [j.name for j in bvh.joints]
    chosen = choose_bones(
        names,
        [j.parent < 0 for j in bvh.joints],
        [bvh.position_columns(i) is not None for i in range(len(names))],
        requested,
        owner,
        kind="joint",
        what="X/Y/Z position channels",
    )
    return [names.index(b) for b in chosen]


def _clean_bvh(src: str, tmp: str, params: Params, unit: str, bones: list[str], entry: dict):
    bvh = read_bvh(src)
    entry["warnings"] += bvh.warnings
    joints = _hip_joints(bvh, bones, os.path.basename(src))
    m_per_unit, note = resolve_unit(unit, bvh.skeleton_size(), 1.0, "m")
    entry["unit"] = note
    entry["timing"] = f"frame time {bvh.frame_time:g} s"
    cols = [bvh.position_columns(i) for i in joints]
    world = np.stack([bvh.data[:, c] * m_per_unit for c in cols])
    out = clean_many(world, bvh.fps, params)
    write_bvh(
        bvh,
        {
            c: out.position[k, :, a] / m_per_unit
            for k, cc in enumerate(cols)
            for a, c in enumerate(cc)
        },
        tmp,
    )
    _fill(entry, [bvh.joints[i].name for i in joints], out.report)
    return [
        (bvh.joints[i].name, world[k], out.position[k], out.acceleration[k], bvh.fps)
        for k, i in enumerate(joints)
    ]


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
        raise BVHError("the file is empty")
    if ext == ".fbx" and not head.startswith(_FBX_MAGIC):
        text = head.lstrip()
        if text.startswith((b";", b"FBXHeaderExtension")):
            raise BVHError(
                "an ASCII FBX file: Blender reads binary FBX only (export it as binary FBX)"
            )
        raise BVHError("not an FBX file: it does not start with the 'Kaydara FBX Binary' header")
    if ext == ".blend" and not head.startswith(_BLEND_MAGIC):
        raise BVHError("not a .blend file: it does not start with a Blender file header")


def _writable_folder(folder: str) -> str | None:
    """None if files can be created in ``folder`` (made if missing), else why not."""
    try:
        os.makedirs(folder, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".mocap_clean_check_"):
            pass
    except OSError as exc:
        return exc.strerror or str(exc)
    return None


def _check_outputs(args) -> list[str]:
    """What makes --out, --report or --plot unusable, found before anything is cleaned."""
    problems = []
    if os.path.lexists(args.out) and not os.path.isdir(args.out):
        problems.append(f"--out {args.out} is a file, not a folder: give a folder for the outputs")
    if args.report:
        if os.path.isdir(args.report):
            problems.append(f"--report {args.report} is a folder: give a file name (.json)")
        else:
            why = _writable_folder(os.path.dirname(os.path.abspath(args.report)))
            if why:
                problems.append(f"--report {args.report} cannot be written: {why}")
    if args.plot:
        why = _writable_folder(args.plot)
        if why:
            problems.append(f"--plot {args.plot} cannot be written to: {why}")
        else:
            try:
                import matplotlib  # noqa: F401
            except ImportError:
                problems.append("--plot needs matplotlib (pip install matplotlib)")
    return problems


def _clean_blender(src, tmp, fmt, params, unit, bones, entry):
    try:
        from .blender import batch
    except ImportError as exc:
        raise BVHError(
            "FBX and .blend takes need Blender: run inside Blender or install the bpy module "
            f"({exc})"
        ) from exc
    results = batch.clean_file(
        src, tmp, fmt, params, {"auto": "AUTO"}.get(unit, unit.upper()), bones
    )
    names, reports, tracks = [], [], []
    for res in results:
        for b in res.bones:
            names.append(f"{res.name}:{b.bone}" if len(results) > 1 else b.bone)
            reports.append(b.report)
            tracks.append((b.bone, b.raw_world, b.clean_world, b.clean_acc, b.report.fps))
    entry["unit"] = "; ".join(dict.fromkeys(r.unit_note for r in results))
    entry["timing"] = "; ".join(dict.fromkeys(r.timing_note for r in results))
    _fill(entry, names, reports)
    return tracks


def process_take(job: dict) -> dict:
    """Clean one take (runs in a worker process with ``--jobs`` > 1)."""
    t0 = time.perf_counter()
    src, dst = job["input"], job["output"]
    entry = _report_entry(src, dst)
    tmp = None
    try:
        if job.get("error"):
            raise BVHError(job["error"])
        if os.path.lexists(dst) and not job["overwrite"]:
            raise BVHError(f"output {dst} exists (use --overwrite to replace it)")
        if os.path.realpath(dst) == os.path.realpath(src) or (
            os.path.exists(dst) and os.path.samefile(dst, src)
        ):
            raise BVHError("the output would overwrite the input")
        os.makedirs(os.path.dirname(dst) or ".", exist_ok=True)
        root, ext = os.path.splitext(os.path.basename(dst))
        tmp = os.path.join(os.path.dirname(dst), f".{root}.partial{os.getpid()}{ext}")
        _CURRENT_TMP["path"] = tmp
        params = Params(**job["params"])
        in_ext = os.path.splitext(src)[1].lower()
        check_take_file(src)
        if in_ext == ".bvh" and job["format"] == "bvh":
            tracks = _clean_bvh(src, tmp, params, job["unit"], job["bones"], entry)
        else:
            tracks = _clean_blender(
                src, tmp, job["format"], params, job["unit"], job["bones"], entry
            )
        _publish(tmp, dst, job["overwrite"])  # complete outputs only
        tmp = None
        entry["status"] = "ok"
        if job.get("plot"):
            entry["warnings"] += _plot(tracks, job["plot"], job["plot_name"])
    except (TakeError, OSError, ValueError) as exc:
        entry["error"] = str(exc)
    except Exception as exc:  # a bug must not stop the batch: report it with its trace
        entry["error"] = f"{type(exc).__name__}: {exc}"
        entry["warnings"].append(traceback.format_exc(limit=3))
    finally:
        _CURRENT_TMP.pop("path", None)
        if tmp and os.path.exists(tmp):
            os.remove(tmp)
    entry["seconds"] = round(time.perf_counter() - t0, 4)
    return entry


def _publish(tmp: str, dst: str, overwrite: bool) -> None:
    """Move the finished temporary file to ``dst``; without ``overwrite``, only if ``dst``
    does not exist at that moment (a hard link is created exclusively: two runs writing the
    same output cannot both succeed)."""
    if overwrite:
        os.replace(tmp, dst)
        return
    try:
        os.link(tmp, dst)
    except FileExistsError:
        raise BVHError(f"output {dst} exists (use --overwrite to replace it)") from None
    except OSError:  # no hard links here (some network or FAT file systems): reserve it
        fd = os.open(dst, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        os.close(fd)
        os.replace(tmp, dst)
        return
    os.remove(tmp)


def zoom_windows(correction_mm: np.ndarray, fps: float, count: int = 2) -> list[tuple]:
    """Frame windows worth a close look: the take's start and end (0.5 s each) and around its
    ``count`` largest corrections (0.25 s each, apart from each other), as
    (title, first frame, stop frame)."""
    n = len(correction_mm)
    end = max(4, int(round(0.5 * fps)))
    half = max(2, int(round(0.125 * fps)))
    out = [("start", 0, min(n, end)), ("end", max(0, n - end), n)]
    order = np.argsort(-correction_mm, kind="stable")
    taken: list[int] = []
    for k in order:
        if len(taken) == count or correction_mm[k] <= 0:
            break
        if all(abs(int(k) - t) > 2 * half for t in taken):
            taken.append(int(k))
            lo = max(0, int(k) - half)
            out.append((f"frame {int(k)}: {correction_mm[k]:.1f} mm", lo, min(n, lo + 2 * half)))
    return out


def _plot(tracks, folder: str, name: str) -> list[str]:
    """One PNG per bone: the 3-D correction over the whole take, and zoomed raw-vs-clean
    panels at both ends and at the largest corrections (where a 20 mm pop or a bad first
    frame can be seen). ``name`` is the take's path under --out without its suffix."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return ["--plot: matplotlib is not installed, no plot written (pip install matplotlib)"]
    for bone, raw, clean, _acc, fps in tracks:
        corr = 1e3 * np.linalg.norm(clean - raw, axis=1)
        windows = zoom_windows(corr, fps)
        fig = plt.figure(figsize=(12, 6.5))
        top = fig.add_subplot(2, 1, 1)
        top.plot(np.arange(len(corr)) / fps, corr, color="k", lw=0.8)
        top.set_ylabel("|clean - raw| (mm)")
        top.set_xlabel("time (s)")
        top.set_title(f"{name}: {bone}, correction per frame; below: raw dots, clean lines")
        for i, (title, lo, hi) in enumerate(windows):
            ax = fig.add_subplot(2, len(windows), len(windows) + i + 1)
            frames = np.arange(lo, hi)
            for a, c in zip(range(3), ("tab:red", "tab:green", "tab:blue"), strict=True):
                # the clean curve's quadratic trend removed from both: the gross motion of
                # half a second would hide a pop of a few millimetres
                trend = np.polyval(np.polyfit(frames, clean[lo:hi, a], 2), frames)
                ax.plot(frames, 1e3 * (raw[lo:hi, a] - trend), ".", ms=3, color=c, alpha=0.6)
                ax.plot(frames, 1e3 * (clean[lo:hi, a] - trend), color=c, lw=1)
            ax.set_title(title, fontsize=9)
            ax.tick_params(labelsize=7)
            top.axvspan(lo / fps, hi / fps, color="0.9", zorder=0)
        fig.axes[1].set_ylabel("mm (quadratic trend removed)", fontsize=8)
        fig.subplots_adjust(left=0.06, right=0.99, top=0.93, bottom=0.06, hspace=0.35)
        path = os.path.join(folder, f"{name}_{bone.replace(':', '_').replace(os.sep, '_')}.png")
        os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
        fig.savefig(path, dpi=72)
        plt.close(fig)
    return []


# --------------------------------------------------------------------------- the batch
def _preferred_unit() -> str:
    """The add-on preference's take unit when the extension is enabled, else 'auto'."""
    if "bpy" not in sys.modules:
        return "auto"
    try:
        from .blender.preferences import preferences

        prefs = preferences()
    except Exception:  # not registered as an add-on (e.g. plain bpy module)
        return "auto"
    unit = prefs.default_unit.lower() if prefs is not None else "auto"
    return unit if unit in UNIT_CHOICES else "auto"


def _in_blender_binary() -> bool:
    bpy = sys.modules.get("bpy")
    return bool(bpy is not None and getattr(bpy.app, "binary_path", ""))


def main(argv: list[str] | None = None, prog: str = "python -m mocap_clean") -> int:
    parser = build_parser(prog)
    args = parser.parse_args(argv)
    try:
        params = params_from_args(args)
        if args.jobs < 1:
            raise UsageError("--jobs must be at least 1")
    except UsageError as exc:
        parser.print_usage(sys.stderr)
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    bones = parse_bones(args.bones)
    unit = args.unit or _preferred_unit()
    jobs = []
    for src, rel, err in find_takes(args.inputs, args.recursive):
        fmt = args.format or (Path(src).suffix.lower().lstrip(".") if rel else "bvh")
        fmt = fmt if fmt in FORMATS else "bvh"
        dst = os.path.join(args.out, str(Path(rel).with_suffix("." + fmt))) if rel else None
        jobs.append(
            {
                "input": src,
                "output": dst,
                "error": err,
                "format": fmt,
                "overwrite": args.overwrite,
                "params": dataclasses.asdict(params),
                "unit": unit,
                "bones": bones,
                "plot": args.plot,
                "plot_name": str(Path(rel).with_suffix("")) if rel else Path(src).stem,
            }
        )
    conflicts = _check_outputs(args) + output_conflicts(jobs)
    if conflicts:
        parser.print_usage(sys.stderr)
        for msg in conflicts:
            print(f"{parser.prog}: error: {msg}", file=sys.stderr)
        print(f"{parser.prog}: nothing was cleaned or written", file=sys.stderr)
        return 2
    entries: list[dict] = []
    try:
        _run_jobs(jobs, args.jobs, quiet=args.quiet, out=entries)
    except KeyboardInterrupt:
        done = [e for e in entries if e["status"] == "ok"]
        print(
            f"\ninterrupted: {len(done)} of {len(jobs)} takes were written "
            f"({', '.join(e['output'] for e in done) or 'none'}); the rest were not "
            "(no partial files are left)",
            file=sys.stderr,
        )
        return 130
    if args.report:
        try:
            os.makedirs(os.path.dirname(os.path.abspath(args.report)), exist_ok=True)
            with open(args.report, "w", encoding="utf-8") as f:
                json.dump(
                    {
                        "version": __version__,
                        "params": dataclasses.asdict(params),
                        "takes": entries,
                    },
                    f,
                    indent=2,
                )
        except OSError as exc:
            print(f"cannot write the report {args.report}: {exc}", file=sys.stderr)
            return 1
    if not args.quiet:
        _summary(entries)
    return 0 if all(e["status"] == "ok" for e in entries) else 1


def _run_jobs(jobs: list[dict], n_jobs: int, quiet: bool, out: list[dict]) -> list[dict]:
    """Clean every job; ``out`` receives each entry as it finishes (what was done so far
    stays known when the run is interrupted). Returns the entries in the jobs' order."""
    results: list[dict | None] = [None] * len(jobs)
    bar = _Progress(len(jobs), enabled=not quiet and sys.stderr.isatty())

    # No pool inside Blender or from the installed extension: a fresh worker process cannot
    # import the extension's package (bl_ext.*), so takes run one after another there.
    sequential = (
        n_jobs == 1 or len(jobs) == 1 or _in_blender_binary() or __name__.startswith("bl_ext.")
    )
    local = list(range(len(jobs))) if sequential else []
    pooled = [i for i in range(len(jobs)) if i not in set(local)]
    for i in local:
        results[i] = process_take(jobs[i])
        out.append(results[i])
        bar.step()
    if pooled:
        ctx = multiprocessing.get_context("spawn")
        ex = cf.ProcessPoolExecutor(
            max_workers=min(n_jobs, len(pooled)), mp_context=ctx, initializer=_die_with_parent
        )
        try:
            futures = {ex.submit(process_take, jobs[i]): i for i in pooled}
            for fut in cf.as_completed(futures):
                results[futures[fut]] = fut.result()
                out.append(results[futures[fut]])
                bar.step()
        except KeyboardInterrupt:
            ex.shutdown(wait=True, cancel_futures=True)  # workers finish or clean up their take
            raise
        ex.shutdown(wait=True)
    bar.done()
    out[:] = [r for r in results if r is not None]
    return out


def _die_with_parent() -> None:
    """In a worker: exit as soon as the parent process is gone (even killed with SIGKILL),
    removing the take being written, so no worker goes on writing outputs on its own."""
    parent = multiprocessing.parent_process()
    if parent is None:
        return

    def watch() -> None:
        multiprocessing.connection.wait([parent.sentinel])
        tmp = _CURRENT_TMP.get("path")
        if tmp and os.path.exists(tmp):
            os.remove(tmp)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


class _Progress:
    def __init__(self, total: int, enabled: bool):
        self.total, self.count, self.enabled = total, 0, enabled

    def step(self) -> None:
        self.count += 1
        if self.enabled:
            filled = int(30 * self.count / max(self.total, 1))
            sys.stderr.write(f"\r[{'#' * filled}{'.' * (30 - filled)}] {self.count}/{self.total}")
            sys.stderr.flush()

    def done(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")


def _summary(entries: list[dict]) -> None:
    ok = [e for e in entries if e["status"] == "ok"]
    for e in entries:
        if e["status"] == "ok":
            bones = ", ".join(e["bones"])
            rep = sum(e["frames_repaired"].values())
            big = max(e["largest_correction_mm"].values())
            noise = max(max(v) for v in e["noise_mm"].values())
            print(
                f"ok      {e['input']} -> {e['output']}: {bones}, {e['frames']} frames at "
                f"{e['fps']:.6g} fps, {e['unit']}, noise {noise:.2f} mm, {rep} frames repaired,"
                f" max correction {big:.1f} mm ({e['seconds']:.2f} s)",
                file=sys.stderr,
            )
        else:
            print(f"FAILED  {e['input']}: {e['error']}", file=sys.stderr)
        for w in e["warnings"]:
            if not w.startswith("Traceback"):
                print(f"        warning: {w}", file=sys.stderr)
    print(
        f"{len(ok)} of {len(entries)} takes cleaned, {len(entries) - len(ok)} failed",
        file=sys.stderr,
    )


def blender_command(argv: list[str]) -> int:
    """``blender --background --command mocap_clean ...`` (registered by the extension)."""
    try:
        return main(list(argv), prog="blender --background --command mocap_clean")
    except SystemExit as exc:  # argparse: --help (0) and usage errors (2)
        return int(exc.code or 0)
