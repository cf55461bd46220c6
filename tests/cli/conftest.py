"""Fixtures shared by the batch command's tests."""

from __future__ import annotations

import pytest

from tests.cli.test_cli import SAMPLES, run_cli


@pytest.fixture
def reference_output(tmp_path) -> bytes:
    """05_20-mb cleaned alone: what every complete output of _many_takes must be."""
    res = run_cli(SAMPLES / "05_20-mb.bvh", "--out", tmp_path / "ref", "--jobs", "1")
    assert res.returncode == 0, res.stderr
    return (tmp_path / "ref" / "05_20-mb.bvh").read_bytes()


@pytest.fixture(scope="module")
def registered():
    """The Blender command's entry (``cli.blender_command``) in this process's bpy, on a
    factory-fresh file with the extension registered."""
    bpy = pytest.importorskip("bpy")
    import mocap_clean
    from mocap_clean import cli

    bpy.ops.wm.read_factory_settings(use_empty=True)
    if not hasattr(bpy.types.Scene, "mocap_clean"):
        mocap_clean.register()
    yield cli.blender_command
