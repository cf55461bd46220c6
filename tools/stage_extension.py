"""Stage the extension: the manifest and the package's files side by side in one folder.

    .venv/bin/python tools/stage_extension.py [DEST]     (default: build/extension)

Blender wants ``blender_manifest.toml`` next to the add-on's ``__init__.py``; in the repository
the manifest sits at the top and the package in ``mocap_clean/``. Only the package goes in:
no tests, samples, benchmarks or caches.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
IGNORE = shutil.ignore_patterns("__pycache__", "*.pyc", "*.pyo", ".DS_Store")


def stage(dest: Path) -> Path:
    if dest.exists():
        shutil.rmtree(dest)
    shutil.copytree(ROOT / "mocap_clean", dest, ignore=IGNORE)
    shutil.copy2(ROOT / "blender_manifest.toml", dest / "blender_manifest.toml")
    return dest


def blender_ext() -> Path:
    """Blender's extension tool, from the installed bpy wheel."""
    import importlib.util

    spec = importlib.util.find_spec("bpy")
    if spec is None or spec.origin is None:
        raise SystemExit("the bpy module is not installed: run `make venv`")
    found = sorted(Path(spec.origin).parent.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    if not found:
        raise SystemExit("blender_ext.py not found in the bpy wheel")
    return found[-1]


if __name__ == "__main__":
    out = stage(Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "build" / "extension")
    print(out)
