"""A signal while Blender loads or cleans a take (torture run of issue 18): Blender's own
code catches KeyboardInterrupt, so SIGTERM was lost (exit 0), blamed a good take, or crashed
Blender. Now the take is finished and published, then the run stops as asked."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys

import pytest

from .test_cli import SAMPLES

pytest.importorskip("bpy")

ROOT = SAMPLES.parent


@pytest.mark.parametrize("moment", ["parsing bvh", "FBX export starting"])
def test_sigterm_during_blender_work_stops_the_run_cleanly(tmp_path, moment):
    # the signal sent when Blender prints that it is importing (or exporting) the first take
    for name in ("a", "b", "c"):
        shutil.copy(SAMPLES / "131_01.bvh", tmp_path / f"{name}.bvh")
    out = tmp_path / "out"
    # Blender's own lines let through (they are held back otherwise): they mark the moments
    env = dict(os.environ, PYTHONPATH=str(ROOT), MOCAP_CLEAN_BLENDER_LOG="1")
    cmd = [sys.executable, "-m", "mocap_clean", *(str(tmp_path / f"{n}.bvh") for n in "abc"),
           "--out", str(out), "--format", "fbx", "--jobs", "1"]  # fmt: skip
    p = subprocess.Popen(
        cmd, env=env, stderr=subprocess.STDOUT, stdout=subprocess.PIPE, text=True, bufsize=1
    )
    lines = []
    for line in p.stdout:
        lines.append(line)
        if moment in line:
            p.send_signal(signal.SIGTERM)
            break
    lines += p.stdout.readlines()
    p.wait(timeout=120)
    text = "".join(lines)
    assert p.returncode == 128 + signal.SIGTERM, text[-2000:]
    assert "Traceback" not in text and "Interrupted" not in text and "FAILED" not in text
    written = sorted(os.listdir(out)) if out.exists() else []
    assert all(n.endswith(".fbx") and not n.startswith(".") for n in written), written
    assert len(written) == 1  # the take Blender was working on is finished, then the run stops
    assert "interrupted: 1 of 3 takes were written" in text
