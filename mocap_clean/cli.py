"""Batch cleaning of takes from a shell: one implementation for both entry points.

    python -m mocap_clean takes/*.bvh --out cleaned/ --report report.json
    blender --background --command mocap_clean takes/ --out cleaned/ --recursive

BVH takes are read and written directly (only the hip position columns change); FBX and
.blend takes (and BVH written as FBX/.blend) go through Blender's importers and exporters and
the same world-space cleaning as the panel. Exit codes: 0 all takes cleaned, 1 some failed
(the others are still written), 2 usage error (nothing is cleaned), 130 interrupted.

The work is done by :mod:`mocap_clean.batch` (args, discover, bvh_takes, plot, jobs); this
module puts it together and prints the summary.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys

from . import __version__
from .batch.args import (
    UsageError,
    build_parser,
    check_outputs,
    key_tolerance_from_args,
    params_from_args,
    rotation_settings_from_args,
)
from .batch.dask import run_dask
from .batch.discover import output_conflicts
from .batch.farm import check_farm_args, cleaning_flags
from .batch.jobs import register_blender_loader, run_jobs
from .batch.openjd import bundle_problems, write_bundle
from .batch.plan import plan_jobs
from .take.feet import feet_lines
from .take.pipeline import parse_bones


def load_blender_side() -> None:
    """Load the Blender side (it registers its FBX/.blend cleaner with the batch); raises
    ImportError without the bpy module. The entry points hand this to the batch, which
    never names the Blender package (module level, so worker processes can get it)."""
    from .blender import batch  # noqa: F401


def main(argv: list[str] | None = None, prog: str = "python -m mocap_clean") -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    register_blender_loader(load_blender_side)
    if argv[:1] == ["--farm-task"]:  # a farm chunk's FBX/.blend takes (batch/openjd.py)
        from .batch.openjd import run_task_file

        return run_task_file(*argv[1:3])
    parser = build_parser(prog)
    args = parser.parse_args(argv)
    try:
        params = params_from_args(args)
        tolerance = key_tolerance_from_args(args)
        rotation = rotation_settings_from_args(args)
        if args.jobs < 1:
            raise UsageError("--jobs must be at least 1")
        check_farm_args(args)
        if args.lock_feet and not parse_bones(args.bones):
            raise UsageError(
                "--lock-feet works on the cleaned legs: give --bones all (or names that "
                "include the legs' hip, knee and ankle bones)"
            )
    except UsageError as exc:
        parser.print_usage(sys.stderr)
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2
    jobs = plan_jobs(args, params, tolerance, rotation)
    conflicts = check_outputs(args) + output_conflicts(jobs)
    if tolerance is not None:
        conflicts += [
            f"--reduce-keys: {j['input']} would be written as {j['format'].upper()}, which "
            "keeps no reduced keys (use --format blend)"
            for j in jobs
            if j["output"] and j["format"] != "blend"
        ]
    if args.job_bundle:
        conflicts += bundle_problems(args)
    if conflicts:
        parser.print_usage(sys.stderr)
        for msg in conflicts:
            print(f"{parser.prog}: error: {msg}", file=sys.stderr)
        print(f"{parser.prog}: nothing was cleaned or written", file=sys.stderr)
        return 2
    if args.job_bundle:
        return write_bundle(parser, args, jobs, cleaning_flags(parser, args))
    entries: list[dict] = []
    try:
        if args.dask:
            run_dask(jobs, args.dask, quiet=args.quiet, out=entries)
        else:
            run_jobs(jobs, args.jobs, quiet=args.quiet, out=entries)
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


def _summary(entries: list[dict]) -> None:
    ok = [e for e in entries if e["status"] == "ok"]
    for e in entries:
        if e["status"] == "ok":
            parts = []
            if e["bones"]:
                rep = sum(e["frames_repaired"].values())
                big = max(e["largest_correction_mm"].values())
                noise = max(max(v) for v in e["noise_mm"].values())
                parts.append(
                    f"{', '.join(e['bones'])}: noise {noise:.2f} mm, {rep} frames repaired, "
                    f"max correction {big:.1f} mm"
                )
            if e.get("rotations"):
                rots = e["rotations"]
                worst = next(iter(rots))  # worst first
                parts.append(
                    f"{len(rots)} rotations: {sum(r['frames_repaired'] for r in rots.values())}"
                    f" frames repaired, max correction "
                    f"{rots[worst]['largest_correction_deg']:.1f} deg ({worst})"
                )
            if e.get("feet"):
                parts += feet_lines(e["feet"])
            print(
                f"ok      {e['input']} -> {e['output']}: {e['frames']} frames at "
                f"{e['fps']:.6g} fps, {e['unit']}; {'; '.join(parts)} ({e['seconds']:.2f} s)",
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
