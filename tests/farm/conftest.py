"""Shared by the farm tests: the batch command, openjd-cli (from the .venv-farm that
``make venv-farm`` builds, or PATH), and comparing a farm run with a local one."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from tests.scratch import user_resources

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "sample_bvh"


def env() -> dict:
    e = dict(os.environ)
    e["BLENDER_USER_RESOURCES"] = user_resources()
    e["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [e.get("PYTHONPATH")])])
    return e


def run_cli(*args, timeout=600):
    return subprocess.run(
        [sys.executable, "-m", "mocap_clean", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env(),
        timeout=timeout,
    )


def openjd_path() -> str | None:
    own = ROOT / ".venv-farm" / "bin" / "openjd"
    return os.environ.get("MOCAP_CLEAN_OPENJD") or (
        str(own) if own.exists() else shutil.which("openjd")
    )


@pytest.fixture(scope="session")
def openjd():
    path = openjd_path()
    if not path:
        pytest.skip("openjd-cli is not installed: make venv-farm builds .venv-farm with it")

    def run(*args, timeout=900):
        return subprocess.run(
            [path, *map(str, args)],
            capture_output=True,
            text=True,
            cwd=tempfile.gettempdir(),
            env=env(),
            timeout=timeout,
        )

    return run


def comparable_report(path: Path, out: Path) -> dict:
    """A report without what differs between two runs of the same batch: the times, and the
    --out folder in the outputs' names."""
    report = json.loads(path.read_text())
    for e in report["takes"]:
        e.pop("seconds")
        e.pop("timing")
        if e["output"]:
            e["output"] = os.path.relpath(e["output"], out)
    return report


def tree(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (hidden ones too), by relative name."""
    return {
        str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }
