"""The batch command's command line: flags (the cleaning parameters from the core's one
parameter table), presets, and the checks of --out, --report and --plot made before anything
runs."""

from __future__ import annotations

import argparse
import dataclasses
import os
import re
import tempfile

from .. import __version__
from ..core import Params
from ..core.keys import TOLERANCE_INFO, KeyTolerance
from ..core.params import MIN_FRAMES, PRESETS, param_infos
from ..core.rotations import ROTATION_INFO, RotationSettings
from ..take.pipeline import TakeError
from ..take.ranges import BLEND_DEFAULT_S, BLEND_INFO, parse_frames
from .files import blocking_file, not_a_folder

FORMATS = ("bvh", "fbx", "blend")

UNIT_CHOICES = ("auto", "m", "cm", "mm", "inch", "cmu")


class UsageError(Exception):
    pass


def build_parser(prog: str = "python -m mocap_clean") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=prog,
        description="Clean the hip (root) trajectory of motion-capture takes (BVH, FBX, .blend).",
        epilog="Exit codes: 0 all takes cleaned, 1 some takes failed, 2 usage error, 130 "
        "interrupted (Ctrl-C; 143 SIGTERM, 129 SIGHUP).",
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
        default=None,
        help="parallel processes (default: one per CPU, as many as the free memory holds "
        "for the largest take; python -m mocap_clean; inside Blender takes run one after "
        "another)",
    )
    p.add_argument(
        "--preset",
        choices=tuple(PRESETS),
        default="default",
        help="base parameters; the flags below override them ("
        + "; ".join(f"{k}: {label}" for k, (label, _, _) in PRESETS.items())
        + ")",
    )
    p.add_argument(
        "--bones",
        default="",
        help="'all' (every bone's rotation and location channels) or comma-separated bones "
        "whose rotation and location channels to clean (default: the location of the root "
        "and hip bones)",
    )
    p.add_argument(
        "--unit",
        choices=UNIT_CHOICES,
        default="auto",
        help="take unit (auto: from the skeleton's size)",
    )
    p.add_argument("--quiet", action="store_true", help="no summary on stderr")
    p.add_argument("--version", action="version", version=f"mocap_clean {__version__}")
    r = p.add_argument_group("rotation cleaning (--bones)")
    _settings_flags(r, RotationSettings, ROTATION_INFO, "rotation")
    r.add_argument(
        "--lock-feet",
        action="store_true",
        help="after cleaning, keep planted feet planted: contacts found on each leg "
        "(from the hierarchy), the leg solved by two-bone IK, the hip lowered only where a "
        "foot is out of reach (with --bones all, or names that include the legs)",
    )
    f = p.add_argument_group("part of a take")
    f.add_argument(
        "--frames",
        metavar="A-B",
        default=None,
        help="clean only frames A to B (inclusive; BVH frames count from 1, FBX and .blend "
        "takes use Blender's frame numbers of their keys), blended into the untouched frames "
        f"at each edge (--blend); frames outside stay exactly as they were; at least "
        f"{MIN_FRAMES} frames (a negative frame: --frames=-10-40)",
    )
    f.add_argument(
        "--blend",
        type=float,
        default=BLEND_DEFAULT_S,
        help=f"{BLEND_INFO.help} (default {BLEND_DEFAULT_S:g})",
    )
    k = p.add_argument_group("key reduction (.blend outputs)")
    k.add_argument(
        "--reduce-keys",
        action="store_true",
        help="after the bake, reduce the cleaned curves to few Bezier keys within the "
        "tolerances below (Blender's FBX exporter samples every frame, and BVH has no keys: "
        ".blend outputs only)",
    )
    _settings_flags(k, KeyTolerance, TOLERANCE_INFO, "key")
    from .farm import add_farm_flags  # --job-bundle, --chunk-size, --dask

    add_farm_flags(p)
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
        raise UsageError(_with_flags(str(exc), Params, "")) from exc


def given_flags(parser: argparse.ArgumentParser, argv: list[str]) -> dict[str, str]:
    """The options ``argv`` gives (abbreviated or not, ``--flag=value`` too), as
    ``{dest: the flag's name}``: what the user typed, not what a default filled in."""
    saved = [(a, a.default) for a in parser._actions]
    try:
        for a in parser._actions:
            a.default = argparse.SUPPRESS
        ns, _ = parser.parse_known_args(argv)
    finally:
        for a, default in saved:
            a.default = default
    names = {a.dest: a.option_strings[-1] for a in parser._actions if a.option_strings}
    return {dest: names[dest] for dest in vars(ns) if dest in names}


def ignored_flags(parser: argparse.ArgumentParser, argv: list[str], args, params) -> list[str]:
    """Flags given that would change nothing, each with what it needs: the rotation
    settings without --bones, the key tolerances without --reduce-keys, a parameter of one
    method while the other one cleans (``--preset paper2016 --swap-min-offset-m 0.5`` wrote
    the same bytes as without it)."""
    given = given_flags(parser, argv)
    out = []
    rotation = {f"rotation_{f.name}" for f in dataclasses.fields(RotationSettings)}
    key = {f"key_{f.name}" for f in dataclasses.fields(KeyTolerance)}
    infos = {f.name: info for f, info in param_infos()}
    for dest, flag in given.items():
        if dest in rotation and not args.bones:
            out.append(
                f"{flag} sets how rotations are cleaned and nothing else: give --bones all "
                "(or bone names) to clean rotations, or leave it out"
            )
        elif dest in key and not args.reduce_keys:
            out.append(
                f"{flag} is a tolerance of --reduce-keys: give --reduce-keys, or leave it out"
            )
        elif dest in infos and infos[dest].method in ("robust", "wavelet_kalman"):
            wanted = infos[dest].method
            if wanted != params.method:
                out.append(
                    f"{flag} is a parameter of the {wanted} method, and this run cleans with "
                    f"the {params.method} method ({_method_source(given, args)}): leave it "
                    f"out, or give --method {wanted}"
                )
    return out


def _method_source(given: dict, args) -> str:
    return f"--method {args.method}" if "method" in given else f"--preset {args.preset}"


def frames_from_args(args: argparse.Namespace) -> tuple[int, int] | None:
    """``--frames`` as (first, last), None without it; checked up front: the form, the
    order, at least MIN_FRAMES frames, and ``--blend``'s range (whether the range lies in a
    take is checked against each take)."""
    if not (BLEND_INFO.lo <= args.blend <= BLEND_INFO.hi):
        raise UsageError(
            f"--blend must be in [{BLEND_INFO.lo:g}, {BLEND_INFO.hi:g}] s, got {args.blend!r}"
        )
    if args.frames is None:
        return None
    try:
        first, last = parse_frames(args.frames)
    except TakeError as exc:
        raise UsageError(str(exc)) from exc
    if last - first + 1 < MIN_FRAMES:
        raise UsageError(
            f"--frames {args.frames} holds {last - first + 1} frames; cleaning needs at "
            f"least {MIN_FRAMES}"
        )
    return first, last


def _settings_flags(group, cls, infos: dict, prefix: str) -> None:
    """``--<prefix>-<field>`` number flags of a settings dataclass, from its one table."""
    for f in dataclasses.fields(cls):
        info = infos[f.name]
        group.add_argument(
            f"--{prefix}-" + f.name.replace("_", "-"),
            type=float,
            default=f.default,
            help=f"{info.help}, {info.unit} (default {f.default:g})",
        )


def _settings_from_args(cls, args: argparse.Namespace, prefix: str):
    """A settings dataclass from its ``--<prefix>-<field>`` flags (:func:`_settings_flags`)."""
    try:
        return cls(**{f.name: getattr(args, f"{prefix}_{f.name}") for f in dataclasses.fields(cls)})
    except ValueError as exc:
        raise UsageError(_with_flags(str(exc), cls, prefix + "-")) from exc


def _with_flags(message: str, cls, prefix: str) -> str:
    """A settings class's message with its field names replaced by their flags
    (``location_mm must be in ...`` -> ``--key-location-mm must be in ...``): a name with an
    underscore anywhere, a plain word only before "must", "needs" or "cannot" ("wavelet
    must be a discrete PyWavelets wavelet name": the first only)."""
    names = sorted((f.name for f in dataclasses.fields(cls)), key=len, reverse=True)
    pattern = re.compile(r"(?<![\w-])(" + "|".join(map(re.escape, names)) + r")\b")
    verb = re.compile(r"\s+(must|needs|cannot)\b")

    def flag(m: re.Match) -> str:
        name = m.group(1)
        if "_" in name or verb.match(message, m.end()):
            return f"--{prefix}{name.replace('_', '-')}"
        return name

    return pattern.sub(flag, message)


def rotation_settings_from_args(args: argparse.Namespace) -> RotationSettings:
    """The rotation-cleaning settings (used with ``--bones``)."""
    return _settings_from_args(RotationSettings, args, "rotation")


def key_tolerance_from_args(args: argparse.Namespace) -> KeyTolerance | None:
    """The key-reduction tolerances, None without ``--reduce-keys``."""
    return _settings_from_args(KeyTolerance, args, "key") if args.reduce_keys else None


def _writable_folder(folder: str) -> str | None:
    """None if files can be created in ``folder`` (made if missing), else why not."""
    blocker = blocking_file(folder)
    if blocker is not None:
        return not_a_folder(blocker)
    try:
        os.makedirs(folder, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".mocap_clean_check_"):
            pass
    except OSError as exc:
        return exc.strerror or str(exc)
    return None


def check_out_folder(args) -> list[str]:
    """Whether files can be created in --out (made if missing): checked last, once nothing
    else refuses the run (a refused run leaves no new folder)."""
    why = _writable_folder(args.out)
    return [f"--out {args.out} cannot be written to: {why}"] if why else []


def _same_path(a: str, b: str) -> bool:
    return os.path.realpath(os.path.abspath(a)) == os.path.realpath(os.path.abspath(b))


def check_outputs(args) -> list[str]:
    """What makes --out, --report or --plot unusable, found before anything is cleaned."""
    problems = []
    for flag, value in (("--out", args.out), ("--report", args.report), ("--plot", args.plot)):
        if value is not None and not value.strip():
            problems.append(f"{flag} is empty: give a {'file' if flag == '--report' else 'folder'}")
    if problems:
        return problems
    blocker = blocking_file(args.out)
    if os.path.islink(args.out) and not os.path.exists(args.out):
        problems.append(
            f"--out {args.out} is a broken symbolic link (to {os.readlink(args.out)}): give a "
            "folder for the outputs"
        )
    elif os.path.lexists(args.out) and not os.path.isdir(args.out):
        problems.append(f"--out {args.out} is a file, not a folder: give a folder for the outputs")
    elif blocker is not None:
        problems.append(f"--out {args.out} cannot be made: {not_a_folder(blocker)}")
    if args.report and args.plot and _same_path(args.report, args.plot):
        problems.append(
            f"--report {args.report} and --plot {args.plot} name the same path: the report is "
            "a file, the plots go into a folder"
        )
        return problems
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


def dash_names(parser: argparse.ArgumentParser, argv: list[str]) -> list[str]:
    """Arguments before ``--`` that begin with '-', are no flag of ``parser`` and name an
    existing file or folder (or a take file): argparse takes them for unknown flags."""
    names = []
    for arg in argv[: argv.index("--")] if "--" in argv else argv:
        if arg == "-" or not arg.startswith("-"):
            continue
        flag = arg.split("=", 1)[0]
        if any(known.startswith(flag) for known in parser._option_string_actions):
            continue  # a flag, or an abbreviation argparse accepts
        if os.path.lexists(arg) or arg.lower().endswith((".bvh", ".fbx", ".blend")):
            names.append(arg)
    return names
