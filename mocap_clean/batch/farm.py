"""What the batch's farm runners share: their flags (``--job-bundle``, ``--chunk-size``,
``--dask``), the checks made on them before anything runs, and the cleaning flags of a
command line as a string a farm task parses again (:mod:`.openjd`, :mod:`.dask`)."""

from __future__ import annotations

import argparse
import os
import shlex

from .args import UsageError

#: Deadline Cloud's largest chunk (CHUNK[INT]'s chunks.defaultTaskCount)
MAX_CHUNK = 150
DEFAULT_CHUNK = 25

#: Options that say which takes and where their outputs go, or how this command runs: the
#: farm carries them in its manifest and job parameters, not in the cleaning flags.
_NOT_CLEANING = {
    "help",
    "version",
    "inputs",
    "out",
    "recursive",
    "format",
    "report",
    "plot",
    "jobs",
    "quiet",
    "job_bundle",
    "chunk_size",
    "dask",
}


def add_farm_flags(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("past one machine (see README: Past one machine)")
    g.add_argument(
        "--job-bundle",
        metavar="DIR",
        help="clean nothing: write an Open Job Description job bundle (AWS Deadline Cloud) "
        "for these takes to DIR (run it with openjd run, submit it with deadline bundle "
        "submit)",
    )
    g.add_argument(
        "--chunk-size",
        type=int,
        default=None,
        help=f"takes per task of the job bundle (default {DEFAULT_CHUNK}, at most "
        f"{MAX_CHUNK}: Deadline Cloud's limit)",
    )
    g.add_argument(
        "--dask",
        metavar="ADDRESS",
        help="clean the takes on a Dask cluster: a scheduler address (tcp://host:8786) or a "
        "scheduler file (needs the distributed package: pip install 'mocap_clean[dask]')",
    )


def check_farm_args(args: argparse.Namespace) -> None:
    """Usage errors of the farm flags (raised before anything runs)."""
    if args.job_bundle and args.dask:
        raise UsageError(
            "--job-bundle writes a job for a farm and --dask runs on a cluster: give one of them"
        )
    if args.job_bundle and getattr(args, "report", None):
        bundle, report = (os.path.realpath(p) for p in (args.job_bundle, args.report))
        if report == bundle or report.startswith(bundle.rstrip(os.sep) + os.sep):
            raise UsageError(
                f"--report {args.report} is the --job-bundle folder {args.job_bundle} or in it: "
                "the bundle's report step writes the report there; give it a file name of its "
                "own (.json), outside the bundle"
            )
    if args.chunk_size is not None:
        if not args.job_bundle:
            raise UsageError(
                "--chunk-size is the size of a --job-bundle's tasks: give --job-bundle DIR too"
            )
        if args.chunk_size < 1:
            raise UsageError("--chunk-size must be at least 1")
        if args.chunk_size > MAX_CHUNK:
            raise UsageError(
                f"--chunk-size must be at most {MAX_CHUNK} (Deadline Cloud "
                "runs at most 150 tasks in one chunk)"
            )
    if args.dask:
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise UsageError(
                "--dask needs the distributed package: pip install 'mocap_clean[dask]' "
                "(or pip install distributed)"
            ) from None


def cleaning_flags(parser: argparse.ArgumentParser, args: argparse.Namespace) -> list[str]:
    """The cleaning flags of a parsed command line, as arguments that give the same
    settings when parsed again (only those that differ from their defaults)."""
    out: list[str] = []
    for action in parser._actions:  # noqa: SLF001 (argparse has no public list)
        if not action.option_strings or action.dest in _NOT_CLEANING:
            continue
        value = getattr(args, action.dest)
        if value == action.default:
            continue
        flag = action.option_strings[0]
        if isinstance(action, argparse.BooleanOptionalAction):
            out.append(flag if value else "--no-" + flag[2:])
        elif action.nargs == 0:  # store_true
            out.append(flag)
        else:
            out += [flag, repr(value) if isinstance(value, float) else str(value)]
    return out


def parse_cleaning_flags(flags: str, out: str):
    """``(parser, args)`` of the cleaning flags :func:`cleaning_flags` wrote (joined by
    :func:`shlex.join`), with ``--out`` set."""
    from .args import build_parser

    parser = build_parser()
    args = parser.parse_args(["-", "--out", out, *shlex.split(flags)])
    return parser, args


def settings(args: argparse.Namespace):
    """``(params, key tolerance, rotation settings)`` of parsed flags."""
    from .args import key_tolerance_from_args, params_from_args, rotation_settings_from_args

    return params_from_args(args), key_tolerance_from_args(args), rotation_settings_from_args(args)


def write_atomic(path: str, text: str) -> None:
    """Write ``path`` whole or not at all (a temporary file beside it, then renamed)."""
    tmp = f"{path}.partial{os.getpid()}"
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
