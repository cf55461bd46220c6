"""One take from start to finish (read, clean, write a temporary file, publish it), and many
takes in worker processes or one after another; nothing is left half written."""

from __future__ import annotations

import concurrent.futures as cf
import importlib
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
from .files import (
    CURRENT_TMP,
    make_folder,
    os_error_text,
    partial_name,
    publish,
    remove_current_tmp,
)
from .plot import plot_take
from .report import fill_entry, fill_rotations, new_entry

#: The cleaner of takes that need Blender (FBX, .blend; BVH written as FBX or .blend),
#: registered by ``mocap_clean.blender.batch``: (src, tmp, fmt, params, unit, bones, keys,
#: rotation) ->
#: a dict: "bones", "reports" (locations), "rotations" ([(bone, mode, report)], worst
#: first), "keys" (the key reduction's numbers or None), "tracks" (for plots), "unit",
#: "timing".
_BLENDER_CLEANER: list = []


def register_blender_cleaner(fn) -> None:
    """Called by the Blender side when it is loaded (this package never imports it)."""
    _BLENDER_CLEANER[:] = [fn]


def _blender_cleaner():
    if not _BLENDER_CLEANER:
        # outside Blender (python -m mocap_clean with the bpy module), the Blender side is
        # loaded as a plug-in, by name, when a take needs it
        plugin = __package__.rsplit(".", 1)[0] + ".blender.batch"
        try:
            importlib.import_module(plugin)
        except ImportError as exc:
            raise TakeError(
                "FBX and .blend takes need Blender: run inside Blender or install the bpy "
                f"module ({exc})"
            ) from exc
    return _BLENDER_CLEANER[0]


def _clean_blender(src, tmp, fmt, params, unit, bones, keys, rotation, entry):
    out = _blender_cleaner()(src, tmp, fmt, params, unit, bones, keys, rotation)
    entry["unit"] = out["unit"]
    entry["timing"] = out["timing"]
    if out["bones"]:
        fill_entry(entry, out["bones"], out["reports"])
    if out["rotations"]:
        fill_rotations(entry, out["rotations"], out["frames"], out["fps"])
    entry["keys"] = out["keys"]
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
        make_folder(os.path.dirname(dst))
        tmp = partial_name(dst)
        CURRENT_TMP["output"] = tmp
        params = Params(**job["params"])
        rotation = RotationSettings(**job.get("rotation", {}))
        in_ext = os.path.splitext(src)[1].lower()
        check_take_file(src)
        if in_ext == ".bvh" and job["format"] == "bvh":
            tracks = clean_bvh_take(src, tmp, params, job["unit"], job["bones"], entry, rotation)
        else:
            keys = KeyTolerance(**job["keys"]) if job.get("keys") else None
            tracks = _clean_blender(
                src, tmp, job["format"], params, job["unit"], job["bones"], keys, rotation, entry
            )
        publish(tmp, dst, job["overwrite"])  # complete outputs only
        tmp = None
        entry["status"] = "ok"
        if job.get("plot"):
            try:
                entry["warnings"] += plot_take(
                    tracks, job["plot"], job["plot_name"], job["overwrite"]
                )
            except (TakeError, OSError, ValueError) as exc:
                raise _PlotFailed(exc) from exc
    except _PlotFailed as exc:
        cause = exc.__cause__
        why = os_error_text(cause) if isinstance(cause, OSError) else str(cause)
        entry["status"] = "failed"
        entry["error"] = f"the output {dst} was written, but its plot failed: {why}"
    except OSError as exc:
        entry["error"] = os_error_text(exc, tmp, dst)
    except (TakeError, ValueError) as exc:
        entry["error"] = str(exc)
    except Exception as exc:  # a bug must not stop the batch: report it with its trace
        entry["error"] = f"{type(exc).__name__}: {exc}"
        entry["warnings"].append(traceback.format_exc(limit=3))
    finally:
        CURRENT_TMP.pop("output", None)
        if tmp and os.path.lexists(tmp):
            os.remove(tmp)
    entry["seconds"] = round(time.perf_counter() - t0, 4)
    return entry


class _PlotFailed(Exception):
    """A take's plot could not be written (its output was)."""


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
        remove_current_tmp()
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
