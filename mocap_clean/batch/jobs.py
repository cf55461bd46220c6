"""One take from start to finish (read, clean, write a temporary file, publish it), and many
takes in worker processes or one after another; nothing is left half written."""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import multiprocessing.connection
import os
import sys
import threading
import time
import traceback

from ..core import Params
from ..core.keys import KeyTolerance
from ..core.rotations import RotationSettings
from ..take.pipeline import TakeError
from .bvh_takes import clean_bvh_take
from .discover import check_take_file
from .plot import plot_take
from .report import fill_entry, fill_rotations, new_entry

#: The temporary file this process is writing (for the parent-death watchdog of workers).
_CURRENT_TMP: dict[str, str] = {}

#: The cleaner of takes that need Blender (FBX, .blend; BVH written as FBX or .blend),
#: registered by ``mocap_clean.blender.batch``: (src, tmp, fmt, params, unit, bones, keys,
#: rotation, lock_feet) ->
#: a dict: "bones", "reports" (locations), "rotations" ([(bone, mode, report)], worst
#: first), "keys" (the key reduction's numbers or None), "feet" (the lock's summary or None),
#: "tracks" (for plots), "unit", "timing".
_BLENDER_CLEANER: list = []
#: How to load the Blender side when a take needs it, registered by the entry point
#: (``python -m mocap_clean`` with the bpy module): a picklable function that imports it, so
#: that it registers its cleaner; worker processes get it too. This package never names it.
_BLENDER_LOADER: list = []


def register_blender_cleaner(fn) -> None:
    """Called by the Blender side when it is loaded (this package never imports it)."""
    _BLENDER_CLEANER[:] = [fn]


def register_blender_loader(load) -> None:
    """Called by the entry points: ``load()`` loads the Blender side (raising ImportError
    without ``bpy``), which registers its cleaner; called when a take first needs it."""
    _BLENDER_LOADER[:] = [load]


def blender_loader():
    """The registered loader of the Blender side, or None."""
    return _BLENDER_LOADER[0] if _BLENDER_LOADER else None


def _blender_cleaner():
    if not _BLENDER_CLEANER and _BLENDER_LOADER:
        try:
            _BLENDER_LOADER[0]()
        except ImportError as exc:
            raise TakeError(
                "FBX and .blend takes need Blender: run inside Blender or install the bpy "
                f"module ({exc})"
            ) from exc
    if not _BLENDER_CLEANER:
        raise TakeError("FBX and .blend takes need Blender: run inside Blender")
    return _BLENDER_CLEANER[0]


def _clean_blender(src, tmp, fmt, params, unit, bones, keys, rotation, entry, lock_feet=False):
    out = _blender_cleaner()(src, tmp, fmt, params, unit, bones, keys, rotation, lock_feet)
    entry["unit"] = out["unit"]
    entry["timing"] = out["timing"]
    if out["bones"]:
        fill_entry(entry, out["bones"], out["reports"])
    if out["rotations"]:
        fill_rotations(entry, out["rotations"], out["frames"], out["fps"])
    entry["keys"] = out["keys"]
    entry["feet"] = out.get("feet")
    return out["tracks"]


def process_take(job: dict) -> dict:
    """Clean one take (runs in a worker process with ``--jobs`` > 1)."""
    t0 = time.perf_counter()
    src, dst = job["input"], job["output"]
    entry = new_entry(src, dst)
    tmp = None
    try:
        if job.get("error"):
            raise TakeError(job["error"])
        if os.path.lexists(dst) and not job["overwrite"]:
            raise TakeError(f"output {dst} exists (use --overwrite to replace it)")
        if os.path.realpath(dst) == os.path.realpath(src) or (
            os.path.exists(dst) and os.path.samefile(dst, src)
        ):
            raise TakeError("the output would overwrite the input")
        os.makedirs(os.path.dirname(dst) or ".", exist_ok=True)
        root, ext = os.path.splitext(os.path.basename(dst))
        tmp = os.path.join(os.path.dirname(dst), f".{root}.partial{os.getpid()}{ext}")
        _CURRENT_TMP["path"] = tmp
        params = Params(**job["params"])
        rotation = RotationSettings(**job.get("rotation", {}))
        in_ext = os.path.splitext(src)[1].lower()
        check_take_file(src)
        if in_ext == ".bvh" and job["format"] == "bvh":
            tracks = clean_bvh_take(
                src, tmp, params, job["unit"], job["bones"], entry, rotation, job.get("lock_feet")
            )
        else:
            keys = KeyTolerance(**job["keys"]) if job.get("keys") else None
            tracks = _clean_blender(
                src,
                tmp,
                job["format"],
                params,
                job["unit"],
                job["bones"],
                keys,
                rotation,
                entry,
                job.get("lock_feet", False),
            )
        _publish(tmp, dst, job["overwrite"])  # complete outputs only
        tmp = None
        entry["status"] = "ok"
        if job.get("plot"):
            entry["warnings"] += plot_take(tracks, job["plot"], job["plot_name"])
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
        raise TakeError(f"output {dst} exists (use --overwrite to replace it)") from None
    except OSError:  # no hard links here (some network or FAT file systems): reserve it
        fd = os.open(dst, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        os.close(fd)
        os.replace(tmp, dst)
        return
    os.remove(tmp)


def in_blender_binary() -> bool:
    bpy = sys.modules.get("bpy")
    return bool(bpy is not None and getattr(bpy.app, "binary_path", ""))


def run_jobs(jobs: list[dict], n_jobs: int, quiet: bool, out: list[dict]) -> list[dict]:
    """Clean every job; ``out`` receives each entry as it finishes (what was done so far
    stays known when the run is interrupted). Returns the entries in the jobs' order."""
    results: list[dict | None] = [None] * len(jobs)
    bar = _Progress(len(jobs), enabled=not quiet and sys.stderr.isatty())

    # No pool inside Blender or from the installed extension: a fresh worker process cannot
    # import the extension's package (bl_ext.*), so takes run one after another there.
    sequential = (
        n_jobs == 1 or len(jobs) == 1 or in_blender_binary() or __name__.startswith("bl_ext.")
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
            max_workers=min(n_jobs, len(pooled)),
            mp_context=ctx,
            initializer=_start_worker,
            initargs=(blender_loader(),),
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


def _start_worker(loader) -> None:
    """A worker process: the parent's Blender loader, and death with the parent."""
    if loader is not None:
        register_blender_loader(loader)
    _die_with_parent()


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
