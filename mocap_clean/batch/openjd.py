"""The batch as an Open Job Description job bundle (AWS Deadline Cloud).

``python -m mocap_clean TAKES --out OUT --job-bundle DIR [--chunk-size N]`` cleans nothing: it
writes DIR/template.yaml (a chunked ``Clean`` step over the takes of DIR/manifest.json, then a
``Report`` step), DIR/parameter_values.yaml, DIR/asset_references.yaml and the manifest. On a
worker the steps run this module:

    python -m mocap_clean.batch.openjd chunk --manifest M --takes 0-24 --out OUT --work W ...
    python -m mocap_clean.batch.openjd merge --manifest M --out OUT --work W [--report R]

A chunk cleans its takes with :func:`.jobs.process_take` (BVH takes in this process, the
takes that need Blender in ``blender --background --command mocap_clean --farm-task``), and
writes its entries to W/chunk-<first>-<last>.json. A take that cannot be cleaned is an entry,
not a failed chunk; the ``Report`` step merges the entries in the manifest's order into the
report and exits 1 naming every failed take.

Tasks are idempotent: before cleaning a take whose output does not exist yet, the chunk
claims it (W/chunk-<first>-<last>.claims); a retried chunk replaces the outputs it claimed or
reported written (byte for byte the same: the cleaning is deterministic) and removes the
temporary files a killed attempt left. An output that existed before the job is refused as
in a local run (unless --overwrite).
"""

from __future__ import annotations

import argparse
import dataclasses
import glob
import json
import os
import shlex
import shutil
import subprocess
import sys
import uuid

from .. import __version__
from .farm import DEFAULT_CHUNK, parse_cleaning_flags, settings, write_atomic
from .jobs import host_blender, in_blender_binary, process_take
from .plan import job_for

TEMPLATE = "template.yaml"
MANIFEST = "manifest.json"
#: openjd run's -p file:// takes {name: value}, Deadline's parameter_values.yaml a list
OPENJD_PARAMS = "openjd_params.json"
_BUNDLE_FILES = (
    TEMPLATE,
    MANIFEST,
    "parameter_values.yaml",
    "asset_references.yaml",
    OPENJD_PARAMS,
)


# --- writing the bundle -------------------------------------------------------------------


def bundle_problems(args) -> list[str]:
    """What makes ``--job-bundle DIR`` unusable, found before anything is written."""
    d = args.job_bundle
    if os.path.lexists(d) and not os.path.isdir(d):
        return [f"--job-bundle {d} is a file, not a folder: give a folder for the job bundle"]
    if os.path.isdir(d):
        names = set(os.listdir(d))
        if names and not (TEMPLATE in names and names <= set(_BUNDLE_FILES)):
            return [f"--job-bundle {d} is not empty: give a new or empty folder"]
        if names and not args.overwrite:
            return [f"--job-bundle {d} holds a job bundle (use --overwrite to replace it)"]
        from .args import _writable_folder

        why = _writable_folder(d)
        return [f"--job-bundle {d} cannot be written: {why}"] if why else []
    parent = os.path.dirname(os.path.abspath(d))
    while not os.path.lexists(parent):  # made only when the bundle is written
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        return [f"--job-bundle {d} cannot be made: {parent} is not a folder"]
    if not os.access(parent, os.W_OK | os.X_OK):
        return [f"--job-bundle {d} cannot be made: {parent} is not writable"]
    return []


def _q(value) -> str:
    """A YAML scalar (JSON's strings and numbers are YAML)."""
    return json.dumps(value)


def _path_param(name, kind, flow, desc, default=None) -> list[str]:
    """A PATH parameter (OpenJD allows only defaults relative to the template's folder: the
    values are in parameter_values.yaml)."""
    return [
        f"- name: {name}",
        "  type: PATH",
        f"  objectType: {kind}",
        f"  dataFlow: {flow}",
        *([f"  default: {_q(default)}"] if default else []),
        f"  description: {_q(desc)}",
    ]


def _str_param(name, default, desc) -> list[str]:
    return [
        f"- name: {name}",
        "  type: STRING",
        f"  default: {_q(default)}",
        f"  description: {_q(desc)}",
    ]


def _args(items: list[str], indent: str) -> list[str]:
    return [f"{indent}- {_q(a)}" for a in items]


#: The job environment's action: OpenJD sets the variables a line "openjd_env: NAME=VALUE"
#: on its output names for every task after it.
_ENV_CODE = (
    "import os, sys; p = sys.argv[1]; "
    "p and print('openjd_env: PYTHONPATH=' + os.pathsep.join(filter(None, "
    "[p, os.environ.get('PYTHONPATH')])))"
)


def template_text(values: dict, n_takes: int, chunk: int) -> str:
    """The job template; ``values``: the job parameters' values (their defaults here, so
    ``openjd run DIR/template.yaml`` runs this batch as it is)."""
    common = [
        "--manifest",
        "{{Param.Manifest}}",
        "--inputs",
        "{{Param.InputRoot}}",
        "--out",
        "{{Param.OutputDir}}",
        "--work",
        "{{Param.WorkDir}}",
        "--flags={{Param.CleaningFlags}}",
    ]
    plot = ["--plot", "{{Param.PlotDir}}"] if "PlotDir" in values else []
    report = ["--report", "{{Param.Report}}"] if "Report" in values else []
    chunk_args = [
        "-m",
        "mocap_clean.batch.openjd",
        "chunk",
        "--takes",
        "{{Task.Param.Take}}",
        *common,
        *plot,
        "--blender",
        "{{Param.Blender}}",
        "--package={{Param.PackagePath}}",
    ]
    merge_args = ["-m", "mocap_clean.batch.openjd", "merge", *common, *report]
    lines = [
        "specificationVersion: 'jobtemplate-2023-09'",
        "extensions:",
        "- TASK_CHUNKING",
        f"name: {_q(f'mocap_clean: {n_takes} takes')}",
        "description: >-",
        "  Clean motion-capture takes with mocap_clean (the batch command's own cleaning,",
        "  outputs and report), in chunks of takes; the Report step merges the chunks'",
        "  reports and fails naming the takes that could not be cleaned.",
        "parameterDefinitions:",
        *_path_param("Manifest", "FILE", "IN", "the takes (JSON)", MANIFEST),
        *_path_param("InputRoot", "DIRECTORY", "IN", "the folder holding the takes"),
        *_path_param("OutputDir", "DIRECTORY", "OUT", "--out"),
        *_path_param(
            "WorkDir",
            "DIRECTORY",
            "OUT",
            "the chunks' reports and claims (what makes a retried chunk idempotent)",
        ),
    ]
    if "Report" in values:
        lines += _path_param("Report", "FILE", "OUT", "--report")
    if "PlotDir" in values:
        lines += _path_param("PlotDir", "DIRECTORY", "OUT", "--plot")
    lines += [
        *_str_param("CleaningFlags", values["CleaningFlags"], "the batch command's cleaning flags"),
        "  minLength: 0",
        *_str_param(
            "Python",
            values["Python"],
            "the Python (3.11+, with numpy and PyWavelets) that runs mocap_clean on a worker",
        ),
        *_str_param(
            "Blender",
            values["Blender"],
            "the Blender executable for FBX and .blend takes (mocap_clean installed in it as "
            "an extension, or see PackagePath)",
        ),
        *_str_param(
            "PackagePath",
            values["PackagePath"],
            "a folder holding the mocap_clean package, put on PYTHONPATH (empty: mocap_clean "
            "is installed for the worker's Python)",
        ),
        "  minLength: 0",
        "- name: ChunkSize",
        "  type: INT",
        f"  default: {chunk}",
        "  minValue: 1",
        "  maxValue: 150",
        "  description: takes per task (Deadline Cloud runs at most 150 in one chunk)",
        "jobEnvironments:",
        "- name: MocapCleanPackage",
        "  description: puts PackagePath (if any) first on the worker's PYTHONPATH",
        "  script:",
        "    actions:",
        "      onEnter:",
        "        command: '{{Param.Python}}'",
        "        args:",
        *_args(["-c", _ENV_CODE, "{{Param.PackagePath}}"], "        "),
        "steps:",
        "- name: Clean",
        "  parameterSpace:",
        "    taskParameterDefinitions:",
        "    - name: Take",
        "      type: CHUNK[INT]",
        f"      range: {_q(f'0-{n_takes - 1}' if n_takes > 1 else '0')}",
        "      chunks:",
        "        defaultTaskCount: '{{Param.ChunkSize}}'",
        "        rangeConstraint: CONTIGUOUS",
        "  script:",
        "    actions:",
        "      onRun:",
        "        command: '{{Param.Python}}'",
        "        args:",
        *_args(chunk_args, "        "),
        "- name: Report",
        "  dependencies:",
        "  - dependsOn: Clean",
        "  script:",
        "    actions:",
        "      onRun:",
        "        command: '{{Param.Python}}'",
        "        args:",
        *_args(merge_args, "        "),
    ]
    return "\n".join(lines) + "\n"


def _rel(path: str, root: str) -> str:
    return os.path.relpath(os.path.abspath(path), root)


def _package_path() -> str:
    """The folder this mocap_clean is imported from, when it is not an installed package
    (a source checkout on PYTHONPATH): the workers need it too."""
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    parent = os.path.dirname(here)
    if os.path.basename(here) != "mocap_clean" or "site-packages" in parent.split(os.sep):
        return ""
    return parent


def write_bundle(parser, args, jobs: list[dict], flags: list[str]) -> int:
    """Write the job bundle of ``jobs`` to ``args.job_bundle``; returns the exit code."""
    d = os.path.abspath(args.job_bundle)
    out = os.path.abspath(args.out)
    readable = [j for j in jobs if j["output"]]
    root = (
        os.path.commonpath([os.path.dirname(os.path.abspath(j["input"])) for j in readable])
        if readable
        else os.getcwd()
    )
    takes = []
    for j in jobs:
        t = {"input": j["input"], "output": j["output"], "format": j["format"]}
        if j["output"]:
            t["in"] = _rel(j["input"], root)
            t["out"] = os.path.relpath(os.path.abspath(j["output"]), out)
            t["plot_name"] = j["plot_name"]
        else:
            t["error"] = j["error"]
        takes.append(t)
    chunk = args.chunk_size or DEFAULT_CHUNK
    manifest = os.path.join(d, MANIFEST)
    values = {
        "Manifest": manifest,
        "InputRoot": root,
        "OutputDir": out,
        "WorkDir": os.path.join(out, ".mocap_clean_job", uuid.uuid4().hex[:12]),
    }
    if args.report:
        values["Report"] = os.path.abspath(args.report)
    if args.plot:
        values["PlotDir"] = os.path.abspath(args.plot)
    values["CleaningFlags"] = shlex.join(flags)
    if in_blender_binary() or __name__.startswith("bl_ext."):
        # made by blender --command mocap_clean: this Blender for the FBX/.blend takes; its
        # own Python cannot import the extension as mocap_clean
        values["Python"], values["PackagePath"] = "python3", ""
        values["Blender"] = host_blender() or "blender"
    else:
        values["Python"] = sys.executable or "python3"
        values["Blender"] = os.environ.get("MOCAP_CLEAN_BLENDER", "blender")
        values["PackagePath"] = _package_path()
    made = not os.path.exists(d)
    try:
        _write_files(d, manifest, takes, values, chunk, out, readable)
    except OSError as exc:
        if made:  # nothing half-written left behind (each file is written whole)
            shutil.rmtree(d, ignore_errors=True)
        where = exc.filename or d
        print(
            f"--job-bundle {args.job_bundle}: cannot write {where}: {exc.strerror or exc}",
            file=sys.stderr,
        )
        print("nothing was cleaned; no bundle was written", file=sys.stderr)
        return 2
    return _after_bundle(parser, args, d, values, len(takes), chunk)


def _write_files(d, manifest, takes, values, chunk, out, readable) -> None:
    """The bundle's files (each written whole)."""
    os.makedirs(d, exist_ok=True)
    write_atomic(
        manifest,
        json.dumps({"mocap_clean": __version__, "takes": takes}, separators=(",", ":")) + "\n",
    )
    write_atomic(os.path.join(d, TEMPLATE), template_text(values, len(takes), chunk))
    pv = ["parameterValues:"]
    for k, v in [*values.items(), ("ChunkSize", chunk)]:
        pv += [f"- name: {k}", f"  value: {_q(v)}"]
    write_atomic(os.path.join(d, "parameter_values.yaml"), "\n".join(pv) + "\n")
    local = {**values, "ChunkSize": chunk}
    write_atomic(os.path.join(d, OPENJD_PARAMS), json.dumps(local, indent=1) + "\n")
    outputs = [out]
    if "Report" in values:
        outputs.append(os.path.dirname(values["Report"]))
    if "PlotDir" in values:
        outputs.append(values["PlotDir"])
    refs = ["assetReferences:", "  inputs:", "    filenames:"]
    refs += [f"    - {_q(os.path.abspath(j['input']))}" for j in readable]
    refs += [f"    - {_q(manifest)}", "    directories: []", "  outputs:", "    directories:"]
    refs += [f"    - {_q(p)}" for p in dict.fromkeys(outputs)]
    refs += ["  referencedPaths: []"]
    write_atomic(os.path.join(d, "asset_references.yaml"), "\n".join(refs) + "\n")


def _after_bundle(parser, args, d, values, n_takes, chunk) -> int:
    """Say how to run and submit the bundle written to ``d``."""
    n_chunks = -(-n_takes // chunk)
    if not args.quiet:
        print(
            f"wrote the job bundle {args.job_bundle}: {n_takes} takes in {n_chunks} "
            f"tasks of up to {chunk} (nothing was cleaned)\n"
            f"  run it here:  openjd run {os.path.join(d, TEMPLATE)} "
            f"-p file://{os.path.join(d, OPENJD_PARAMS)}\n"
            f"  submit it:    deadline bundle submit {d}\n"
            "  (on the farm, set Python, Blender and PackagePath in parameter_values.yaml "
            "for the workers)",
            file=sys.stderr,
        )
    return 0


# --- on the worker --------------------------------------------------------------------------


def parse_range(text: str) -> list[int]:
    """The integers of an OpenJD range expression ("3", "0-24", "1,3,7-20:2")."""
    values: list[int] = []
    for part in text.replace(" ", "").split(","):
        rng, _, step = part.partition(":")
        a, sep, b = rng.partition("-")
        first, last = int(a), int(b) if sep else int(a)
        values += range(first, last + 1, int(step) if step else 1)
    return values


def _load_manifest(path: str) -> list[dict]:
    with open(path, encoding="utf-8") as f:
        return json.load(f)["takes"]


def _remove_partials(dst: str) -> None:
    """The temporary files an attempt killed while writing ``dst`` left (two chunks never
    write one output, so they are this take's)."""
    root, ext = os.path.splitext(os.path.basename(dst))
    for p in glob.glob(os.path.join(glob.escape(os.path.dirname(dst)), f".{root}.partial*{ext}")):
        os.remove(p)


def _needs_blender(job: dict) -> bool:
    return not (os.path.splitext(job["input"])[1].lower() == ".bvh" and job["format"] == "bvh")


def _blender_command(blender: str, package: str, jobs_file: str, results_file: str) -> list:
    if package:
        code = (
            f"import sys; sys.path.insert(0, {package!r}); from mocap_clean.cli import main; "
            f"main(['--farm-task', {jobs_file!r}, {results_file!r}])"
        )
        return [blender, "--background", "--python-expr", code]
    return [
        blender,
        "--background",
        "--command",
        "mocap_clean",
        "--farm-task",
        jobs_file,
        results_file,
    ]


def run_task_file(jobs_file: str, results_file: str) -> int:
    """``mocap_clean --farm-task JOBS RESULTS`` (in Blender): clean the jobs of a JSON file,
    their entries to another."""
    from .jobs import run_jobs

    with open(jobs_file, encoding="utf-8") as f:
        jobs = json.load(f)
    entries: list[dict] = []
    run_jobs(jobs, 1, quiet=True, out=entries)
    write_atomic(results_file, json.dumps(entries))
    return 0


def _chunk_name(indices: list[int]) -> str:
    return f"chunk-{indices[0]:06d}-{indices[-1]:06d}"


def _line(e: dict) -> str:
    if e["status"] == "ok":
        return f"ok      {e['input']} -> {e['output']} ({e['seconds']:.2f} s)"
    return f"FAILED  {e['input']}: {e['error']}"


def chunk_main(opts) -> int:
    takes = _load_manifest(opts.manifest)
    indices = parse_range(opts.takes)
    _, args = parse_cleaning_flags(opts.flags, opts.out)
    args.plot = opts.plot
    params, tolerance, rotation = settings(args)
    os.makedirs(opts.work, exist_ok=True)
    name = os.path.join(opts.work, _chunk_name(indices))
    for p in glob.glob(glob.escape(name) + ".*.partial*"):
        os.remove(p)  # a killed attempt's half-written part or Blender list
    claims_file, part_file = name + ".claims", name + ".json"
    claimed: set[int] = set()
    if os.path.exists(claims_file):
        with open(claims_file, encoding="utf-8") as f:
            claimed |= {int(x) for x in f.read().split()}
    if os.path.exists(part_file):
        with open(part_file, encoding="utf-8") as f:
            claimed |= {int(i) for i, e in json.load(f).items() if e["status"] == "ok"}
    jobs: dict[int, dict] = {}
    with open(claims_file, "a", encoding="utf-8") as claims:
        for i in indices:
            t = takes[i]
            if not t["output"]:
                job = job_for(args, params, tolerance, rotation, t["input"], None, t["error"])
            else:
                job = job_for(
                    args, params, tolerance, rotation, os.path.join(opts.inputs, t["in"]), "x", None
                )
                job["format"], job["plot_name"] = t["format"], t["plot_name"]
                job["output"] = os.path.join(opts.out, t["out"])
                _remove_partials(job["output"])
                if i in claimed:
                    job["overwrite"] = True  # this job's own output, from an earlier attempt
                elif not os.path.lexists(job["output"]):
                    claims.write(f"{i}\n")
                    claims.flush()
                    os.fsync(claims.fileno())
            jobs[i] = job
    entries: dict[int, dict] = {}
    local = [i for i in indices if not (jobs[i]["output"] and _needs_blender(jobs[i]))]
    for i in local:
        entries[i] = process_take(jobs[i])
    in_blender = [i for i in indices if i not in set(local)]
    if in_blender:
        jobs_file = f"{name}.blender-jobs.json"
        results_file = f"{name}.blender-results.json"
        write_atomic(jobs_file, json.dumps([jobs[i] for i in in_blender]))
        cmd = _blender_command(opts.blender, opts.package, jobs_file, results_file)
        print(f"{len(in_blender)} takes through Blender: {shlex.join(cmd)}", flush=True)
        try:
            subprocess.run(cmd, check=False)
            with open(results_file, encoding="utf-8") as f:
                results = json.load(f)
        except (OSError, ValueError) as exc:
            print(
                f"Blender ({opts.blender}) did not clean the FBX/.blend takes: {exc}",
                file=sys.stderr,
            )
            return 1
        finally:
            for p in (jobs_file, results_file):
                if os.path.exists(p):
                    os.remove(p)
        entries.update(zip(in_blender, results, strict=True))
    for i in indices:
        entries[i]["input"], entries[i]["output"] = takes[i]["input"], takes[i]["output"]
        print(_line(entries[i]), flush=True)
    write_atomic(part_file, json.dumps({str(i): entries[i] for i in indices}))
    os.remove(claims_file)
    failed = sum(e["status"] != "ok" for e in entries.values())
    print(
        f"{len(indices) - failed} of {len(indices)} takes cleaned, {failed} failed "
        "(reported by the Report step)"
    )
    return 0


def merge_main(opts) -> int:
    takes = _load_manifest(opts.manifest)
    entries: dict[int, dict] = {}
    for p in sorted(glob.glob(os.path.join(glob.escape(opts.work), "chunk-*.json"))):
        with open(p, encoding="utf-8") as f:
            entries.update((int(i), e) for i, e in json.load(f).items())
    missing = [i for i in range(len(takes)) if i not in entries]
    if missing:
        print(
            f"{len(missing)} of {len(takes)} takes were not run (their Clean tasks did not "
            f"finish): {', '.join(takes[i]['input'] for i in missing[:20])}"
            + (" ..." if len(missing) > 20 else ""),
            file=sys.stderr,
        )
        return 1
    ordered = [entries[i] for i in range(len(takes))]
    _, args = parse_cleaning_flags(opts.flags, opts.out)
    params, _, _ = settings(args)
    if opts.report:
        os.makedirs(os.path.dirname(os.path.abspath(opts.report)), exist_ok=True)
        report = {"version": __version__, "params": dataclasses.asdict(params), "takes": ordered}
        write_atomic(opts.report, json.dumps(report, indent=2))
    from ..cli import _summary

    _summary(ordered)
    failed = [e for e in ordered if e["status"] != "ok"]
    if failed:
        print(
            f"{len(failed)} takes failed: "
            + "; ".join(f"{e['input']} ({e['error']})" for e in failed),
            file=sys.stderr,
        )
        return 1
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m mocap_clean.batch.openjd")
    sub = p.add_subparsers(dest="cmd", required=True)
    for cmd in ("chunk", "merge"):
        s = sub.add_parser(cmd)
        s.add_argument("--manifest", required=True)
        s.add_argument("--inputs", required=True)
        s.add_argument("--out", required=True)
        s.add_argument("--work", required=True)
        s.add_argument("--flags", default="")
        if cmd == "chunk":
            s.add_argument("--takes", required=True)
            s.add_argument("--plot")
            s.add_argument("--blender", default="blender")
            s.add_argument("--package", default="")
        else:
            s.add_argument("--report")
    opts = p.parse_args(argv)
    return chunk_main(opts) if opts.cmd == "chunk" else merge_main(opts)


if __name__ == "__main__":
    raise SystemExit(main())
