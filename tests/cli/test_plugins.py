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
