"""The batch's jobs: one dict per take (input, output, format, the cleaning settings), made
from the parsed command line. The same dicts are cleaned locally (:mod:`.jobs`), in an Open
Job Description chunk (:mod:`.openjd`) or on a Dask worker (:mod:`.dask`)."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

from ..take.pipeline import parse_bones
from .args import FORMATS, frames_from_args
from .discover import find_takes
from .names import from_argv


def job_for(args, params, tolerance, rotation, src: str, rel: str | None, err: str | None) -> dict:
    """The job of one take found by :func:`find_takes` (``rel``: its output name under
    ``--out``, None for a take that cannot be read, with ``err`` saying why)."""
    fmt = args.format or (Path(src).suffix.lower().lstrip(".") if rel else "bvh")
    fmt = fmt if fmt in FORMATS else "bvh"
    dst = os.path.join(args.out, str(Path(rel).with_suffix("." + fmt))) if rel else None
    return {
        "input": src,
        "output": dst,
        "error": err,
        "format": fmt,
        "overwrite": args.overwrite,
        "params": dataclasses.asdict(params),
        "unit": args.unit,
        "bones": parse_bones(from_argv(args.bones)),
        "keys": dataclasses.asdict(tolerance) if tolerance else None,
        "rotation": dataclasses.asdict(rotation),
        "lock_feet": args.lock_feet,
        "frames": list(frames_from_args(args) or ()) or None,
        "blend_s": args.blend,
        "plot": args.plot,
        "plot_name": str(Path(rel).with_suffix("")) if rel else Path(src).stem,
    }


def plan_jobs(args, params, tolerance, rotation) -> list[dict]:
    """Every take the command line names, in order."""
    return [
        job_for(args, params, tolerance, rotation, src, rel, err)
        for src, rel, err in find_takes(args.inputs, args.recursive)
    ]
