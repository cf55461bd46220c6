"""What the torture run 20 (the second rerun of issue 18) found on the batch side."""

from __future__ import annotations

import subprocess
import sys

from tests.cli.test_cli import SAMPLES
from tests.cli.test_cli_safety import ROOT, _many_takes

TAKE = SAMPLES / "131_01.bvh"

# the CLI with multiprocessing's resource tracker killed (SIGKILL) once the pool's takes run:
# its semaphores are registered with the tracker that dies
_TRACKER_KILLED = """
import concurrent.futures as cf, os, runpy, signal, sys, time
from multiprocessing import resource_tracker as rt
real = cf.wait
def wait(*a, **k):
    pid = rt._resource_tracker._pid
    if pid and not getattr(wait, "done", False):
        wait.done = True
        os.kill(pid, signal.SIGKILL)
        for _ in range(1000):  # until it is dead (a zombie: the run has not reaped it)
            if open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0] == "Z":
                break
            time.sleep(0.01)
        print("tracker killed", file=sys.stderr, flush=True)
    return real(*a, **k)
cf.wait = wait
sys.argv[0] = "mocap_clean"
runpy.run_module("mocap_clean", run_name="__main__", alter_sys=True)
"""


def test_a_killed_resource_tracker_is_restarted_without_tracebacks(tmp_path):
    # torture 19 I2: "UserWarning: resource_tracker: process died unexpectedly, relaunching"
    # during the run, and after "4 of 4 takes cleaned" one "Traceback ... KeyError: '/mp-...'"
    # per semaphore of the pool (the restarted tracker was never told of them)
    _many_takes(tmp_path / "in", 4, TAKE)
    out = tmp_path / "o"
    res = subprocess.run(
        [sys.executable, "-c", _TRACKER_KILLED, str(tmp_path / "in"), "--out", str(out),
         "--jobs", "2"],
        capture_output=True, text=True, cwd=ROOT, timeout=300,
    )  # fmt: skip
    assert "tracker killed" in res.stderr, res.stderr  # the hook reached the pool
    assert res.returncode == 0, res.stderr
    assert "4 of 4 takes cleaned, 0 failed" in res.stderr + res.stdout
    for said in ("Traceback", "KeyError", "Warning", "relaunching", "leak"):
        assert said not in res.stderr, res.stderr
    assert sorted(p.name for p in out.iterdir()) == [f"take_{i:02d}.bvh" for i in range(4)]
