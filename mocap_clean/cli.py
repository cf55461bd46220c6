"""Batch cleaning of takes from a shell: one implementation for both entry points.

    python -m mocap_clean takes/*.bvh --out cleaned/ --report report.json
    blender --background --command mocap_clean takes/ --out cleaned/ --recursive

BVH takes are read and written directly (only the hip position columns change); FBX and
.blend takes (and BVH written as FBX/.blend) go through Blender's importers and exporters and
the same world-space cleaning as the panel. Exit codes: 0 all takes cleaned, 1 some failed
(the others are still written), 2 usage error (nothing is cleaned), 130 interrupted (Ctrl-C;
143 SIGTERM, 129 SIGHUP).

The work is done by :mod:`mocap_clean.batch` (args, discover, bvh_takes, plot, jobs); this
module puts it together and prints the summary.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import signal
import sys

from . import __version__
from .batch.args import (
    UsageError,
    build_parser,
    check_out_folder,
    check_outputs,
    dash_names,
    frames_from_args,
    ignored_flags,
    key_tolerance_from_args,
    params_from_args,
    rotation_settings_from_args,
)
from .batch.dask import run_dask
from .batch.discover import output_conflicts, written_conflicts
from .batch.farm import check_farm_args, cleaning_flags
from .batch.files import CURRENT_TMP, os_error_text, partial_name, publish
from .batch.jobs import (
    default_jobs,
    raise_interrupted,
    register_blender_loader,
    register_host_blender,
    run_jobs,
)
from .batch.names import messages_cannot_fail, report_names, show_names_in_messages, shown_all
from .batch.openjd import bundle_problems, write_bundle
from .batch.plan import plan_jobs
from .take.bvh import count_frames
from .take.feet import feet_lines
from .take.pipeline import TakeError, parse_bones
from .take.ranges import frame_span


def load_blender_side() -> None:
    """Load the Blender side (it registers its FBX/.blend cleaner with the batch); raises
    ImportError without the bpy module. The entry points hand this to the batch, which
    never names the Blender package (module level, so worker processes can get it)."""
    from .blender import batch  # noqa: F401


def main(argv: list[str] | None = None, prog: str = "python -m mocap_clean") -> int:
    """The batch command; returns its exit code (README: Exit codes)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    register_blender_loader(load_blender_side)
    show_names_in_messages()
    with messages_cannot_fail():
        return _main(argv, prog)


def _main(argv: list[str], prog: str) -> int:
    if argv[:1] == ["--farm-task"]:  # a farm chunk's FBX/.blend takes (batch/openjd.py)
        from .batch.openjd import run_task_file

        return run_task_file(*argv[1:3])
    parser = build_parser(prog)
    dashed = dash_names(parser, argv)
    if dashed:  # argparse would call them unknown flags, or say "inputs are required"
        parser.print_usage(sys.stderr)
        for name in dashed:
            print(
                f"{parser.prog}: error: {name} begins with '-' and would be read as a flag: "
                f"give it after -- (... -- {name}) or as ./{name}",
                file=sys.stderr,
            )
        return 2
    args = parser.parse_args(argv)
    try:
        params = params_from_args(args)
        tolerance = key_tolerance_from_args(args)
        rotation = rotation_settings_from_args(args)
        frames_from_args(args)  # --frames and --blend (checked again per take)
        if args.jobs is not None and args.jobs < 1:
            raise UsageError("--jobs must be at least 1")
        check_farm_args(args)
        given = any(a == "--bones" or a.startswith("--bones=") for a in argv)
        if given and not parse_bones(args.bones):
            raise UsageError(
                f"--bones {args.bones!r} names no bone: give 'all', or bone names separated "
                "by commas (leave --bones out for the root and hip bones)"
            )
        named = parse_bones(args.bones) if given else []
        if len(named) > 1 and "all" in [b.lower() for b in named]:
            raise UsageError(
                f"--bones {args.bones!r}: 'all' cleans every joint and is given alone; give "
                "'all', or bone names separated by commas (a joint named all: rename it)"
            )
        if args.lock_feet and args.frames is not None:
            raise UsageError(
                "--lock-feet cleans the whole take's legs and --frames only part of it: use "
                "one of them (Lock Feet needs the whole take cleaned)"
            )
        if args.reduce_keys and args.frames is not None:
            # a probe after torture run 20: the keys outside the range were reduced too,
            # where --frames promises them exactly as they were
            raise UsageError(
                "--reduce-keys reduces whole curves and --frames cleans only part of the take "
                "(the keys outside it are kept exactly): use one of them (reduce the keys "
                "afterwards in a second run, or in the panel)"
            )
        ignored = ignored_flags(parser, argv, args, params)
        if ignored:
            raise UsageError("; ".join(ignored))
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
    conflicts = check_outputs(args) + frames_outside(jobs)
    if not conflicts:
        conflicts = output_conflicts(jobs) + written_conflicts(
            jobs, args.report, args.plot, args.overwrite
        )
    if tolerance is not None:
        conflicts += [
            f"--reduce-keys: {j['input']} would be written as {j['format'].upper()}, which "
            "keeps no reduced keys (use --format blend)"
            for j in jobs
            if j["output"] and j["format"] != "blend"
        ]
    if args.job_bundle:
        conflicts += bundle_problems(args)
    elif not conflicts:  # last: it makes the folder
        conflicts = check_out_folder(args)
    if conflicts:
        parser.print_usage(sys.stderr)
        for msg in conflicts:
            print(f"{parser.prog}: error: {msg}", file=sys.stderr)
        print(f"{parser.prog}: nothing was cleaned or written", file=sys.stderr)
        return 2
    if args.job_bundle:
        return write_bundle(parser, args, jobs, cleaning_flags(parser, args))
    entries: list[dict] = []
    before = {j["output"]: _stat(j["output"]) for j in jobs if j["output"]}
    handlers = _stop_on_signals()
    STARTED[:] = [True]
    try:
        if args.dask:
            run_dask(jobs, args.dask, quiet=args.quiet, out=entries)
        else:
            n_jobs = args.jobs if args.jobs is not None else default_jobs(jobs)
            run_jobs(jobs, n_jobs, quiet=args.quiet, out=entries)
        if not args.quiet:
            _summary(entries)
        else:
            _summary([e for e in entries if e["status"] != "ok"], failures_only=True)
        if args.report:
            why = write_report(args.report, _report(params, entries), args.overwrite)
            if why:
                print(f"cannot write the report {args.report}: {why}", file=sys.stderr)
                return 1
    except KeyboardInterrupt as exc:
        _ignore_signals(handlers)  # a second Ctrl-C while this is said changes nothing
        signum = getattr(exc, "signum", signal.SIGINT)
        # a take published while the run stopped is complete (outputs appear whole): counted
        done = {e["output"] for e in entries if e["status"] == "ok"}
        done |= {dst for dst, st in before.items() if _stat(dst) not in (None, st)}
        written = [j["output"] for j in jobs if j["output"] in done]
        by = "" if signum == signal.SIGINT else f" (stopped by {signal.Signals(signum).name})"
        print(
            f"\ninterrupted: {len(written)} of {len(jobs)} takes were written "
            f"({', '.join(written) or 'none'}); the rest were not (no partial files are left)" + by,
            file=sys.stderr,
        )
        if args.report:  # what the finished takes' cleaning found is kept
            finished = {e["input"] for e in entries}
            stopped = {
                "signal": signal.Signals(signum).name,
                "takes_written": written,
                "takes_not_cleaned": [j["input"] for j in jobs if j["input"] not in finished],
            }
            why = write_report(args.report, _report(params, entries, stopped), args.overwrite)
            if why:
                print(f"cannot write the report {args.report}: {why}", file=sys.stderr)
            else:
                print(
                    f"the report {args.report} holds the {len(entries)} takes that finished "
                    "and says the run was interrupted",
                    file=sys.stderr,
                )
        return 128 + signum
    finally:
        _restore_signals(handlers)
    return 0 if all(e["status"] == "ok" for e in entries) else 1


def frames_outside(jobs: list[dict]) -> list[str]:
    """``--frames`` reaching outside a BVH take (its rows counted up front; FBX and .blend
    takes are checked when Blender has read them)."""
    out = []
    for j in jobs:
        if not j.get("frames") or j.get("error") or not j["input"].lower().endswith(".bvh"):
            continue
        count = count_frames(j["input"])
        first, last = j["frames"]
        if count and (first < 1 or last > count):
            out.append(
                f"--frames {frame_span(first, last)} reaches outside {j['input']}, which has "
                f"frames 1-{count} (BVH frames count from 1)"
            )
    return out


#: Whether a run began (``python -m mocap_clean``: a Ctrl-C after it says what it did itself).
STARTED: list[bool] = []


def _stat(path: str):
    """What tells a file published during the run from the one there before (or None)."""
    try:
        st = os.lstat(path)
    except OSError:
        return None
    return (st.st_ino, st.st_dev, st.st_mtime_ns, st.st_size)


def _stop_on_signals() -> dict:
    """SIGTERM and SIGHUP (a closed terminal) stop the run as Ctrl-C does: temporary files
    removed, the takes written listed, exit 128 + the signal's number (unless the command
    was started with them ignored, as nohup starts it)."""
    handlers = {}
    for name in ("SIGTERM", "SIGHUP"):
        # one ignored stays ignored (nohup: the run outlives its terminal)
        if hasattr(signal, name) and signal.getsignal(getattr(signal, name)) != signal.SIG_IGN:
            try:
                handlers[name] = signal.signal(getattr(signal, name), raise_interrupted)
            except ValueError:  # not the main thread (inside another program): left as is
                pass
    return handlers


def _ignore_signals(handlers: dict) -> None:
    """Ctrl-C and the signals of :func:`_stop_on_signals` ignored (the run is stopping); the
    previous handlers kept in ``handlers`` for :func:`_restore_signals`."""
    for name in ("SIGINT", "SIGTERM", "SIGHUP"):
        if hasattr(signal, name):
            try:
                old = signal.signal(getattr(signal, name), signal.SIG_IGN)
            except ValueError:
                continue
            handlers.setdefault(name, old)


def _restore_signals(handlers: dict) -> None:
    for name, old in handlers.items():
        signal.signal(getattr(signal, name), old)


def _strict_json(value):
    """``value`` with NaN and infinite numbers as None: JSON has no NaN, and readers other
    than Python's refuse a report that holds one."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _strict_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_strict_json(v) for v in value]
    return value


def _report(params, entries: list[dict], interrupted: dict | None = None) -> dict:
    """The JSON report: the version, the parameters, every take finished; ``interrupted``
    (the signal, the takes written and those never cleaned) when a signal stopped the run."""
    report = {"version": __version__, "params": dataclasses.asdict(params), "takes": entries}
    if interrupted is not None:
        report["interrupted"] = interrupted
    return report


def write_report(path: str, report: dict, overwrite: bool) -> str | None:
    """Write the JSON report whole or not at all (a temporary file beside it, published when
    complete); None, or why it could not be written."""
    folder = os.path.dirname(path)
    tmp = partial_name(path)
    try:
        if folder:
            os.makedirs(folder, exist_ok=True)
        CURRENT_TMP["report"] = tmp
        with open(tmp, "w", encoding="utf-8") as f:
            # names that are not UTF-8 as letters, their bytes beside them (names.report_names)
            text = shown_all({**report, "takes": []})
            text["takes"] = [report_names(e) for e in report.get("takes", [])]
            json.dump(_strict_json(text), f, indent=2, allow_nan=False)
        publish(tmp, path, overwrite)
    except OSError as exc:
        if exc.filename in (None, tmp, path):
            return exc.strerror or str(exc)  # the message names the report already
        return os_error_text(exc)
    except TakeError as exc:
        return str(exc)
    finally:
        CURRENT_TMP.pop("report", None)
        if os.path.lexists(tmp):
            os.remove(tmp)
    return None


def _summary(entries: list[dict], failures_only: bool = False) -> None:
    """A line per take and the totals (``failures_only``, for --quiet: the failed takes'
    lines, which say why, and nothing else)."""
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
    if not failures_only:
        print(
            f"{len(ok)} of {len(entries)} takes cleaned, {len(entries) - len(ok)} failed",
            file=sys.stderr,
        )


def blender_command(argv: list[str], binary_path: str = "") -> int:
    """``blender --background --command mocap_clean ...`` (registered by the extension, which
    passes the Blender binary it runs in: ``bpy.app.binary_path``)."""
    register_host_blender(binary_path)
    try:
        return main(list(argv), prog="blender --background --command mocap_clean")
    except SystemExit as exc:  # argparse: --help (0) and usage errors (2)
        return int(exc.code or 0)
