"""The manifest is valid for Blender's own validator and agrees with the package."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools"))

import stage_extension  # noqa: E402


def test_manifest_fields_and_versions():
    import mocap_clean

    m = tomllib.loads((ROOT / "blender_manifest.toml").read_text())
    py = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert m["id"] == "mocap_clean" and m["type"] == "add-on"
    assert m["blender_version_min"] == "4.2.0"
    assert m["version"] == mocap_clean.__version__ == py["project"]["version"]
    assert all(lic.startswith("SPDX:") for lic in m["license"])
    assert set(m["platforms"]) == {"linux-x64", "macos-arm64", "macos-x64", "windows-x64"}
    assert "files" in m["permissions"]


def test_staged_extension_validates(tmp_path):
    pytest.importorskip("bpy")
    staged = stage_extension.stage(tmp_path / "ext")
    assert (staged / "__init__.py").is_file() and (staged / "blender_manifest.toml").is_file()
    assert not list(staged.rglob("__pycache__"))
    assert not (staged / "tests").exists()
    res = subprocess.run(
        [sys.executable, str(stage_extension.blender_ext()), "validate", str(staged)],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    assert "Success" in res.stdout
