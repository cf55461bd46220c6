"""A process that registered the add-on exits cleanly (exit code 0, not a crash at teardown):
batch pipelines read the exit code."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from tests.blender.conftest import SAMPLES
from tests.scratch import user_resources


@pytest.mark.parametrize("unregister", [False, True])
def test_registered_process_exits_with_zero(unregister):
    code = (
        "import bpy, mocap_clean\n"
        "mocap_clean.register()\n"
        f"bpy.ops.import_anim.bvh(filepath={str(SAMPLES / '131_01.bvh')!r})\n"
        "bpy.context.scene.mocap_clean.pop_min_offset_m = 0.006\n"
        "assert bpy.ops.mocap_clean.clean() == {'FINISHED'}\n"
        + ("mocap_clean.unregister()\n" if unregister else "")
    )
    env = dict(os.environ, BLENDER_USER_RESOURCES=user_resources())
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert res.returncode == 0, res.stderr[-2000:]
