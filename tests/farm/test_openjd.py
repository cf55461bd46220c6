"""The batch as an Open Job Description job bundle, run by openjd-cli (``openjd check``,
``openjd summary``, ``openjd run``: the session library Deadline Cloud's worker agent uses)."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.cli.test_cli import _broken_takes

from .conftest import SAMPLES, comparable_report, env, run_cli, tree

# a parameter flag of the default method (one of the other method is a usage error: W12)
FLAGS = ["--recursive", "--swap-min-offset-m", "0.012"]


def _run_args(bundle: Path, *more) -> list:
    return [
        "run",
        bundle / "template.yaml",
        "-p",
        f"file://{bundle / 'openjd_params.json'}",
        *more,
    ]


@pytest.fixture(scope="module")
def batch(tmp_path_factory, openjd):
    """Good and broken takes cleaned locally, and through a job bundle run by openjd."""
    base = tmp_path_factory.mktemp("openjd")
    takes = base / "takes"
    (takes / "sub").mkdir(parents=True)
    shutil.copy(SAMPLES / "131_01.bvh", takes / "sub" / "131_01.bvh")
    shutil.copy(SAMPLES / "05_20-mb.bvh", takes / "05_20-mb.bvh")
    broken = _broken_takes(takes)
    local = run_cli(
        takes,
        *("--out", base / "local", "--report", base / "local.json", "--plot", base / "lplots"),
        *FLAGS,
    )
    assert local.returncode == 1, local.stderr
    bundle = base / "bundle"
    made = run_cli(
        takes,
        "--out",
        base / "farm",
        "--report",
        base / "farm.json",
        "--plot",
        base / "fplots",
        *FLAGS,
        "--job-bundle",
        bundle,
        "--chunk-size",
        "3",
    )
    written_before_run = (base / "farm").exists() and any((base / "farm").iterdir())
    ran = openjd(*_run_args(bundle))  # every step, as the bundle's message says
    return {
        "base": base,
        "bundle": bundle,
        "broken": broken,
        "made": made,
        "written_before_run": written_before_run,
        "ran": ran,
    }


def test_the_bundle_is_written_and_nothing_is_cleaned(batch, openjd):
    made, bundle = batch["made"], batch["bundle"]
    assert made.returncode == 0, made.stderr
    assert not batch["written_before_run"]
    assert sorted(os.listdir(bundle)) == [
        "asset_references.yaml",
        "manifest.json",
        "openjd_params.json",
        "parameter_values.yaml",
        "template.yaml",
    ]
    template = (bundle / "template.yaml").read_text()
    assert template.startswith("specificationVersion: 'jobtemplate-2023-09'")
    values = (bundle / "parameter_values.yaml").read_text()
    assert values.startswith("parameterValues:")
    for fragment in ("--swap-min-offset-m 0.012", str(batch["base"] / "farm"), "farm.json"):
        assert fragment in values
    assert "--recursive" not in values  # which takes: in the manifest
    refs = (bundle / "asset_references.yaml").read_text()
    assert str(batch["base"] / "takes" / "sub" / "131_01.bvh") in refs
    assert (
        f"openjd run {bundle / 'template.yaml'} -p file://{bundle / 'openjd_params.json'}\n"
        in made.stderr
    )
    assert f"deadline bundle submit {bundle}" in made.stderr
    check = openjd("check", bundle / "template.yaml")
    assert check.returncode == 0 and "passes validation" in check.stdout, check.stdout


def test_every_chunk_runs_and_the_report_step_names_the_broken_takes(batch):
    ran = batch["ran"]
    log = ran.stdout + ran.stderr
    assert "Running step 'Clean'" in log and "Running step 'Report'" in log, log
    chunks = [line.split("= ")[1] for line in log.splitlines() if "Take(CHUNK[INT]) = " in line]
    assert chunks == ["0-2", "3-5", "6-7"]  # 8 takes, 3 a chunk
    assert ran.returncode != 0
    last = log[log.index("Running step 'Report'") :]
    failed_line = next(line for line in last.splitlines() if "takes failed:" in line)
    assert f"{len(batch['broken'])} takes failed" in failed_line
    for name, why in batch["broken"].items():
        assert name in failed_line and why in failed_line
    assert "05_20-mb.bvh (" not in failed_line


def test_outputs_and_report_equal_a_local_run(batch):
    base = batch["base"]
    local, farm = tree(base / "local"), tree(base / "farm")
    state = {k: v for k, v in farm.items() if k.startswith(".mocap_clean_job/")}
    assert {k: v for k, v in farm.items() if k not in state} == local
    assert sorted(local) == ["05_20-mb.bvh", "sub/131_01.bvh"]
    # what is left beside the outputs: one entry list per chunk (no claims, no partial files)
    assert [Path(k).name for k in sorted(state)] == [
        "chunk-000000-000002.json",
        "chunk-000003-000005.json",
        "chunk-000006-000007.json",
    ]
    assert comparable_report(base / "farm.json", base / "farm") == comparable_report(
        base / "local.json", base / "local"
    )
    plots = tree(base / "fplots")
    assert sorted(plots) == ["05_20-mb_Hips.png", "sub/131_01_Hips.png"]
    assert plots == tree(base / "lplots")


def test_a_chunk_killed_midway_is_rerun_with_tasks(tmp_path, openjd):
    takes = tmp_path / "takes"
    takes.mkdir()
    for name, sample in (("a", "131_01"), ("b", "05_20-mb"), ("c", "131_03")):
        shutil.copy(SAMPLES / f"{sample}.bvh", takes / f"{name}.bvh")
    flags = ["--bones", "all"]  # a few seconds a take: time to kill the chunk in the middle
    local = run_cli(takes, "--out", tmp_path / "local", *flags, "--jobs", "2")
    assert local.returncode == 0, local.stderr
    bundle, out = tmp_path / "bundle", tmp_path / "farm"
    made = run_cli(takes, "--out", out, *flags, "--job-bundle", bundle, "--chunk-size", "3")
    assert made.returncode == 0, made.stderr
    p = json.loads((bundle / "openjd_params.json").read_text())
    # the Clean task's own command, killed (SIGKILL) once its first take is written
    chunk = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "mocap_clean.batch.openjd",
            "chunk",
            "--takes",
            "0-2",
            "--manifest",
            p["Manifest"],
            "--inputs",
            p["InputRoot"],
            "--out",
            p["OutputDir"],
            "--work",
            p["WorkDir"],
            f"--flags={p['CleaningFlags']}",
        ],
        env=env(),
        stdout=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 120
        while not (out / "a.bvh").exists() and time.monotonic() < deadline:
            time.sleep(0.02)
        chunk.send_signal(signal.SIGKILL)
    finally:
        chunk.wait(timeout=60)
    assert chunk.returncode == -signal.SIGKILL
    assert (out / "a.bvh").exists() and not (out / "c.bvh").exists()
    work = Path(p["WorkDir"])
    assert (work / "chunk-000000-000002.claims").exists()
    (out / ".b.partial4242.bvh").write_text("half")  # as a kill while writing b leaves it
    rerun = openjd(*_run_args(bundle, "--step", "Clean", "--tasks", '[{"Take": "0-2"}]'))
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    farm = tree(out)
    assert {k: v for k, v in farm.items() if not k.startswith(".mocap_clean_job/")} == tree(
        tmp_path / "local"
    )
    assert [Path(k).name for k in farm if k.startswith(".mocap_clean_job/")] == [
        "chunk-000000-000002.json"
    ]
    part = json.loads((work / "chunk-000000-000002.json").read_text())
    assert [e["status"] for e in part.values()] == ["ok"] * 3  # its own a.bvh is not refused
    # and once more, after it finished: the same outputs, byte for byte
    again = openjd(*_run_args(bundle, "--step", "Clean", "--tasks", '[{"Take": "0-2"}]'))
    assert again.returncode == 0
    assert {k: v for k, v in tree(out).items() if k.endswith(".bvh")} == {
        k: v for k, v in farm.items() if k.endswith(".bvh")
    }


def test_outputs_that_existed_before_the_job_are_refused_as_locally(tmp_path, openjd):
    takes = tmp_path / "takes"
    takes.mkdir()
    shutil.copy(SAMPLES / "131_01.bvh", takes / "a.bvh")
    shutil.copy(SAMPLES / "05_20-mb.bvh", takes / "b.bvh")
    out = tmp_path / "out"
    out.mkdir()
    (out / "a.bvh").write_text("someone else's")
    made = run_cli(takes, "--out", out, "--job-bundle", tmp_path / "bundle")
    assert made.returncode == 0, made.stderr
    ran = openjd(*_run_args(tmp_path / "bundle", "--step", "Report", "--run-dependencies"))
    assert ran.returncode != 0
    assert "1 takes failed" in ran.stdout and "exists (use --overwrite" in ran.stdout
    assert (out / "a.bvh").read_text() == "someone else's"
    assert (out / "b.bvh").exists()


def test_ten_thousand_takes_make_a_bundle_in_seconds(tmp_path, openjd):
    takes = tmp_path / "takes"
    takes.mkdir()
    src = takes / "t00000.bvh"
    shutil.copy(SAMPLES / "131_01.bvh", src)
    for i in range(1, 10_000):
        os.link(src, takes / f"t{i:05d}.bvh")
    t0 = time.perf_counter()
    made = run_cli(
        takes, "--out", tmp_path / "out", "--job-bundle", tmp_path / "b", "--chunk-size", "150"
    )
    seconds = time.perf_counter() - t0
    assert made.returncode == 0, made.stderr
    assert seconds < 60, seconds
    print(f"10,000-take bundle written in {seconds:.2f} s")
    assert "10000 takes in 67 tasks of up to 150" in made.stderr
    template = (tmp_path / "b" / "template.yaml").read_text()
    assert len(template) < 10_000 and 'range: "0-9999"' in template  # no 10,000-item list
    manifest = json.loads((tmp_path / "b" / "manifest.json").read_text())
    assert len(manifest["takes"]) == 10_000
    assert manifest["takes"][-1]["out"] == "t09999.bvh"
    summary = openjd(
        "summary",
        tmp_path / "b" / "template.yaml",
        "-p",
        f"file://{tmp_path / 'b' / 'openjd_params.json'}",
    )
    assert summary.returncode == 0, summary.stdout
    assert "'Clean' (10000 total Tasks)" in summary.stdout
    assert not (tmp_path / "out").exists()


def test_the_report_step_alone_names_the_takes_not_run(tmp_path, openjd):
    made = run_cli(
        SAMPLES / "131_01.bvh",
        SAMPLES / "131_03.bvh",
        *("--out", tmp_path / "out", "--job-bundle", tmp_path / "b", "--chunk-size", "1"),
    )
    assert made.returncode == 0, made.stderr
    ran = openjd(*_run_args(tmp_path / "b", "--step", "Report", "--no-run-dependencies"))
    assert ran.returncode != 0
    assert "2 of 2 takes were not run (their Clean tasks did not finish)" in ran.stdout
    assert str(SAMPLES / "131_03.bvh") in ran.stdout
    assert not (tmp_path / "out").exists()
