"""Scratch folders the tests hand to Blender (``BLENDER_USER_RESOURCES``): one root per test
process, removed when it exits, so that thousands of runs leave nothing behind in /tmp."""

from __future__ import annotations

import atexit
import shutil
import tempfile

_ROOT: list[str] = []


def user_resources() -> str:
    """A new empty folder for one Blender's user resources (its extensions, its config)."""
    if not _ROOT:
        _ROOT.append(tempfile.mkdtemp(prefix="mocap_clean_tests_"))
        atexit.register(shutil.rmtree, _ROOT[0], True)
    return tempfile.mkdtemp(prefix="bur_", dir=_ROOT[0])
