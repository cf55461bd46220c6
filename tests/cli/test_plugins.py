"""The Blender side is a plug-in wired at the entry points (issue 19): the batch, the take
pipeline and the core never name it; the entry point hands the batch a loader."""

from __future__ import annotations

import ast
import pickle
from pathlib import Path

import pytest

from mocap_clean.batch import jobs
from mocap_clean.take.pipeline import TakeError

PACKAGE = Path(__file__).resolve().parents[2] / "mocap_clean"


def imported_names(path: Path) -> set[str]:
    """Every module a file imports or hands to importlib, by its text."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            out.add("." * node.level + (node.module or ""))
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            if "blender" in node.value and "." in node.value and " " not in node.value:
                out.add(node.value)
    return out


@pytest.mark.parametrize("package", ["batch", "take", "core"])
def test_the_lower_packages_never_name_the_blender_side(package):
    for path in sorted((PACKAGE / package).glob("*.py")):
        names = imported_names(path)
        assert not [n for n in names if "blender" in n.split(".")], (path.name, names)
        assert "importlib" not in names, path.name


@pytest.mark.parametrize("package", ["batch", "take", "core"])
def test_the_lower_packages_never_reach_bpy(package):
    # only mocap_clean/blender imports bpy: not by an import, nor through sys.modules
    for path in sorted((PACKAGE / package).glob("*.py")):
        names = imported_names(path)
        assert not [n for n in names if n.split(".")[0] == "bpy"], (path.name, names)
        text = path.read_text(encoding="utf-8")
        assert 'modules.get("bpy")' not in text and "modules['bpy']" not in text, path.name


def test_the_blender_command_tells_the_batch_its_binary(monkeypatch):
    from mocap_clean import cli

    monkeypatch.setattr(jobs, "_HOST_BLENDER", [])
    assert not jobs.in_blender_binary()  # python -m mocap_clean, the bpy module or not
    assert cli.blender_command(["--version"], "/opt/blender/blender") == 0
    assert jobs.in_blender_binary() and jobs.host_blender() == "/opt/blender/blender"


def test_without_a_loader_blender_takes_are_refused_with_a_message(monkeypatch):
    monkeypatch.setattr(jobs, "_BLENDER_CLEANER", [])
    monkeypatch.setattr(jobs, "_BLENDER_LOADER", [])
    with pytest.raises(TakeError, match="FBX and .blend takes need Blender"):
        jobs._blender_cleaner()


def test_the_entry_points_loader_goes_to_worker_processes():
    from mocap_clean import cli

    jobs.register_blender_loader(cli.load_blender_side)
    loader = jobs.blender_loader()
    assert pickle.loads(pickle.dumps(loader)) is cli.load_blender_side  # by reference
