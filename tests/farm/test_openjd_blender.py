"""FBX takes in a job bundle go to the Blender executable parameter: here a stand-in that runs
``blender --background --command mocap_clean ARGS`` as ``python -m mocap_clean ARGS`` with the
bpy module (the same command-line entry point; the real binary's batch command is tested in
tests/real_blender)."""

from __future__ import annotations

import importlib.util
import json
import shutil
import sys

import pytest

from .conftest import SAMPLES, comparable_report, run_cli

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("bpy") is None,
    reason="FBX takes need Blender: the bpy module is not installed (make venv installs it)",
)


@pytest.mark.parametrize("package", ["extension", "path"])
def test_fbx_takes_run_through_the_blender_parameter(tmp_path, openjd, monkeypatch, package):
    """``extension``: mocap_clean installed in Blender (``--command mocap_clean``); ``path``:
    the PackagePath parameter (Blender imports it from there)."""
    takes = tmp_path / "takes"
    takes.mkdir()
    shutil.copy(SAMPLES / "07_01_cmu.fbx", takes / "07_01_cmu.fbx")
    (takes / "ascii.fbx").write_text("; FBX 7.4.0 project file\n")
    shutil.copy(SAMPLES / "131_01.bvh", takes / "131_01.bvh")
    calls = tmp_path / "blender_calls.txt"
    blender = tmp_path / "blender"
    blender.write_text(
        "#!/bin/sh\n"
        f'echo "$@" >> "{calls}"\n'
        '[ "$1" = --background ] || exit 3\n'
        'if [ "$2 $3" = "--command mocap_clean" ]; then\n'
        "  shift 3\n"
        f'  exec "{sys.executable}" -m mocap_clean "$@"\n'
        "fi\n"
        '[ "$2" = --python-expr ] || exit 4\n'
        f'exec "{sys.executable}" -c "$3"\n'
    )
    blender.chmod(0o755)
    local = run_cli(takes, "--out", tmp_path / "local", "--report", tmp_path / "local.json")
    assert local.returncode == 1, local.stderr  # ascii.fbx
    monkeypatch.setenv("MOCAP_CLEAN_BLENDER", str(blender))
    made = run_cli(
        takes,
        "--out",
        tmp_path / "farm",
        "--report",
        tmp_path / "farm.json",
        "--job-bundle",
        tmp_path / "b",
    )
    assert made.returncode == 0, made.stderr
    params = json.loads((tmp_path / "b" / "openjd_params.json").read_text())
    assert params["Blender"] == str(blender)
    if package == "extension":
        params["PackagePath"] = ""  # (this test's environment makes it importable anyway)
        (tmp_path / "b" / "openjd_params.json").write_text(json.dumps(params))
    else:
        assert params["PackagePath"]  # a source checkout: the workers are told where it is
    ran = openjd(
        "run",
        tmp_path / "b" / "template.yaml",
        "-p",
        f"file://{tmp_path / 'b' / 'openjd_params.json'}",
        "--step",
        "Report",
        "--run-dependencies",
    )
    assert ran.returncode != 0
    assert "1 takes failed" in ran.stdout and "ascii.fbx (an ASCII FBX file" in ran.stdout
    # one Blender for the chunk's two FBX takes; the BVH take ran in the chunk's Python
    lines = calls.read_text().splitlines()
    assert len(lines) == 1 and "--farm-task" in lines[0]
    assert lines[0].split()[1] == {"extension": "--command", "path": "--python-expr"}[package]
    assert (tmp_path / "farm" / "131_01.bvh").read_bytes() == (
        tmp_path / "local" / "131_01.bvh"
    ).read_bytes()
    # Blender's FBX exporter stamps the time and fresh ids into every file: the same cleaning
    # is the report's numbers, and an FBX of the same size
    fbx = (tmp_path / "farm" / "07_01_cmu.fbx").read_bytes()
    assert fbx.startswith(b"Kaydara FBX Binary")
    assert len(fbx) == (tmp_path / "local" / "07_01_cmu.fbx").stat().st_size
    assert comparable_report(tmp_path / "farm.json", tmp_path / "farm") == comparable_report(
        tmp_path / "local.json", tmp_path / "local"
    )
    leftovers = [p.name for p in (tmp_path / "farm").rglob("*") if "partial" in p.name]
    assert leftovers == [] and not list((tmp_path / "farm").rglob("*.blender-*"))
