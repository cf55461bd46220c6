"""Build the per-platform zips and install the Linux one where PyWavelets is absent."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools"))

pytest.importorskip("bpy")

import build_extension  # noqa: E402

#: per platform zip: the PyWavelets wheel for Python 3.11 (Blender 4.2-5.0) and for 3.13 (5.1+)
PLATFORM_WHEELS = {
    "linux_x64": {
        "cp311": "manylinux_2_28_x86_64",
        "cp313": "manylinux_2_28_x86_64",
    },
    "macos_arm64": {"cp311": "macosx_11_0_arm64", "cp313": "macosx_11_0_arm64"},
    "macos_x64": {"cp311": "macosx_10_9_x86_64", "cp313": "macosx_10_13_x86_64"},
    "windows_x64": {"cp311": "win_amd64", "cp313": "win_amd64"},
}
#: bpy without PyWavelets on the running Python (3.11: Blender 4.2-5.0; 3.13: Blender 5.1+), so
#: the zip's own wheel for that Python must load
NO_PYWT_PYTHON = (
    ROOT
    / {(3, 11): ".venv-ext", (3, 13): ".venv-ext53"}.get(sys.version_info[:2], ".venv-ext-none")
    / "bin"
    / "python"
)


@pytest.fixture(scope="module")
def zips(tmp_path_factory):
    return build_extension.build(tmp_path_factory.mktemp("dist"))


def test_one_valid_zip_per_platform_with_only_the_addon(zips):
    version = tomllib.loads((ROOT / "blender_manifest.toml").read_text())["version"]
    assert sorted(z.name for z in zips) == sorted(
        f"mocap_clean-{version}-{p}.zip" for p in PLATFORM_WHEELS
    )
    for z in zips:
        platform = z.stem.rsplit("-", 1)[1]
        names = zipfile.ZipFile(z).namelist()
        wheels = sorted(n for n in names if n.endswith(".whl"))
        want = PLATFORM_WHEELS[platform]
        assert len(wheels) == len(want), (z, wheels)
        for wheel, (py, tag) in zip(wheels, sorted(want.items()), strict=True):
            assert f"pywavelets-1.9.0-{py}-{py}-" in wheel and tag in wheel, (z, wheel)
        # Blender refuses a zip on a Python its wheels do not cover: both must be declared
        generated = tomllib.loads(zipfile.ZipFile(z).read("blender_manifest.toml").decode())
        pythons = generated.get("build", {}).get("generated", {}).get("python_versions")
        assert pythons is None or set(pythons) >= {"3.11", "3.13"}, pythons
        assert not [n for n in names if "numpy" in n.lower()]
        assert "__init__.py" in names and "blender_manifest.toml" in names
        for junk in ("tests/", "sample_bvh/", "bench/", ".ci/", "__pycache__", ".pyc", "tools/"):
            assert not [n for n in names if junk in n], (z, junk)


@pytest.mark.skipif(not NO_PYWT_PYTHON.exists(), reason="make venv-ext / venv-ext53 build it")
def test_install_where_pywavelets_is_absent(zips, tmp_path):
    linux = next(z for z in zips if z.name.endswith("linux_x64.zip"))
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["BLENDER_USER_RESOURCES"] = str(tmp_path / "user")
    res = subprocess.run(
        [
            str(NO_PYWT_PYTHON),
            str(ROOT / "tests" / "package" / "install_check.py"),
            str(linux),
            str(ROOT / "sample_bvh" / "131_01.bvh"),
            str(tmp_path / "out"),
        ],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
    )
    line = next((ln for ln in res.stdout.splitlines() if ln.startswith("FOUND ")), None)
    assert line, res.stdout[-3000:] + res.stderr[-3000:]
    found = json.loads(line[6:])
    assert found["pywt_before"] is False
    assert found["install"] == ["FINISHED"]
    assert "extensions" in found["pywt_file"] and ".local" in found["pywt_file"]
    # the compiled part of the wheel for this very Python (cp311 or cp313) was loaded
    tag = f"cpython-{sys.version_info.major}{sys.version_info.minor}"
    assert tag in found["pywt_binary"], found["pywt_binary"]
    assert found["clean"] == ["FINISHED"] and found["raw_action"] == "131_01.raw"
    assert found["report_bone"] == "Hips"
    assert found["cli_code"] == 0 and (tmp_path / "out" / "131_01.bvh").is_file()
    assert found["after_disable"] is False and found["after_enable"] is True
    assert found["uninstall"] == ["FINISHED"] and found["after_uninstall"] is False


def test_build_extension_help_prints_and_builds_nothing():
    tool = Path(__file__).resolve().parents[2] / "tools" / "build_extension.py"
    res = subprocess.run(
        [sys.executable, str(tool), "--help"], capture_output=True, text=True, timeout=60
    )
    assert res.returncode == 0 and "Build the installable extension" in res.stdout
    assert "building:" not in res.stdout + res.stderr
