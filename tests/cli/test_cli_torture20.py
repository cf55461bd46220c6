"""What the torture run 20 (the second rerun of issue 18) found on the batch side."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from mocap_clean.take.pipeline import TakeError, resolve_unit
from mocap_clean.take.ranges import frame_span, frame_text, part_of_range
from tests.cli.test_cli import SAMPLES, run_cli
from tests.cli.test_cli_safety import ROOT, _many_takes
from tests.cli.test_cli_torture19 import _mutated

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


@pytest.mark.parametrize(
    "frame, shown",
    [(199.99920654296875, "200"), (1.9999959468841553, "2"), (1.5, "1.5"), (-59.0, "-59"),
     (-0.001, "0"), (20001.0, "20001"), (1234567.0, "1234567"), (12.345, "12.35")],
)  # fmt: skip
def test_a_frame_number_is_printed_to_a_hundredth_of_a_frame(frame, shown):
    # FBX key times were printed "199.999"; %g also wrote 1234567 as "1.23457e+06"
    assert frame_text(frame) == shown


def test_a_range_of_drifted_fbx_keys_is_named_and_held_by_whole_frames():
    # Blender's FBX import puts key k on frame k * 0.999996 (scene fps 120 / 0.999996): the
    # take was "frames 1-199.999" and --frames 150-200 reached outside it
    frames = 1.0 + np.arange(200) * 0.9999960064888
    with pytest.raises(
        TakeError, match=r"frames -50 to 0 reach outside the take, which has frames 1-200$"
    ):
        part_of_range(frames, -50, 0, 120.0, 0.1, "t Hips")
    part = part_of_range(frames, 150, 200, 120.0, 0.1, "t Hips")
    assert part.label == "frames 150-200"
    assert np.flatnonzero(part.inside).tolist() == list(range(149, 200))
    # keys on half frames stay apart: 150-200 holds 150.5 ... 199.5, not 149.5 or 200.5
    half = np.arange(200) + 1.5
    assert np.flatnonzero(part_of_range(half, 150, 200, 120.0, 0.1, "t").inside).tolist() == list(
        range(149, 199)
    )
    assert frame_span(-59, 140) == "-59 to 140" and frame_span(1, 199.9992) == "1-200"


def test_a_long_drifted_fbx_take_holds_its_last_frames():
    # the drift is 4e-6 of the frame number: 0.05 at frame 12,500, where a fixed 0.05-frame
    # tolerance refused --frames ...-<last frame> (torture 20)
    frames = 1.0 + np.arange(40000) * 0.9999960064888
    assert frames[-1] < 40000 - 0.15  # the last key, frame 40000 to the user
    part = part_of_range(frames, 39001, 40000, 120.0, 0.1, "t Hips")
    assert np.flatnonzero(part.inside).tolist() == list(range(39000, 40000))
    with pytest.raises(TakeError, match="reach outside the take"):
        part_of_range(frames, 39001, 40001, 120.0, 0.1, "t Hips")
    # keys on half frames late in a take stay apart
    half = np.arange(40000) + 1.5
    inside = part_of_range(half, 39001, 40000, 120.0, 0.1, "t").inside
    assert np.flatnonzero(inside).tolist() == list(range(39000, 39999))


def test_an_fbx_take_s_frames_are_printed_as_whole_frames(tmp_path):
    # "frames -50-0 reach outside the take, which has frames 1-993.996" (torture 19)
    res = run_cli(TAKE, "--out", tmp_path / "f", "--format", "fbx")
    assert res.returncode == 0, res.stderr
    fbx = tmp_path / "f" / "131_01.fbx"
    res = run_cli(fbx, "--out", tmp_path / "o", "--frames=-50-0")
    assert res.returncode == 1
    assert "frames -50 to 0 reach outside the take, which has frames 1-994\n" in res.stderr, (
        res.stderr
    )
    res = run_cli(fbx, "--out", tmp_path / "o", "--frames", "900-994")
    assert res.returncode == 0, res.stderr


OFF = "OFFSET 1.24777 -1.64261 0.71711"


@pytest.mark.parametrize(
    ("new", "said"),
    [
        # was "OFFSET has 5 numbers (1.24777 -1.64261 0.71711 # hip): expected 3 numbers"
        (OFF + " # hip", "line 12: joint LeftHip (line 10): OFFSET has 3 numbers (1.24777 "
         "-1.64261 0.71711), then '# hip' (not a number): expected 3 numbers (X Y Z) and nothing "
         "after them (a BVH file has no comments)"),
        (OFF + " 3 //x", "OFFSET has 4 numbers (1.24777 -1.64261 0.71711 3), then '//x' (not a "
         "number): expected 3 numbers"),
        (OFF + " 3", "OFFSET has 4 numbers (1.24777 -1.64261 0.71711 3): expected 3 numbers "
         "(X Y Z)\n"),
    ],
)  # fmt: skip
def test_an_offset_followed_by_text_counts_only_its_numbers(tmp_path, new, said):
    err = _mutated(tmp_path, OFF, new)
    assert said in err, err


@pytest.mark.parametrize("jobs", ["1", "2"])
@pytest.mark.parametrize("closed", ["2>&-", ">&- 2>&-"])
def test_a_run_started_with_standard_error_closed_writes_its_takes(tmp_path, jobs, closed):
    # `2>&-` (a daemon, cron without a descriptor 2): Python has no sys.stderr, and the run
    # stopped at sys.stderr.isatty() (AttributeError, nothing written, exit 1)
    _many_takes(tmp_path / "in", 3, TAKE)
    out = tmp_path / "o"
    cmd = f"'{sys.executable}' -m mocap_clean '{tmp_path / 'in'}' --out '{out}' --jobs {jobs}"
    cmd += f" {closed}"
    res = subprocess.run(["bash", "-c", cmd], cwd=ROOT, timeout=300)
    assert res.returncode == 0
    assert sorted(p.name for p in out.iterdir()) == [f"take_{i:02d}.bvh" for i in range(3)]


@pytest.mark.parametrize(
    ("unit", "said"),
    [
        ("m", "m: check the unit, the skeleton would be 1,370 m across (1.37 m with the unit "
              "guessed: auto)"),
        ("mm", "mm: check the unit, the skeleton would be 1.37 mm across (1.37 m with the unit "
               "guessed: auto)"),
    ],
)  # fmt: skip
def test_a_unit_that_makes_no_person_is_questioned(unit, said):
    # a probe after torture run 20: a mm take cleaned with --unit m "repaired" 260 frames by
    # up to 7 m, a metre take with --unit mm did nothing, neither said a word
    size = 1370.0 if unit == "m" else 1.37  # the skeleton in the take's own units
    f, note = resolve_unit(unit, size, 1.0, "m")
    assert note == said
    assert resolve_unit("cm", 137.0, 1.0, "m") == (0.01, "cm")  # a person: no remark
