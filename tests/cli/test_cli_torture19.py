"""What the torture run 19 (the rerun of issue 18) found on the batch side: signals to the
whole group reported as workers that died, a signal while Python imports numpy, --report
naming a take or the job bundle."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from mocap_clean.take.pipeline import TakeError
from mocap_clean.take.ranges import part_of_frames, part_of_range
from tests.cli.test_cli import SAMPLES, run_cli
from tests.cli.test_cli_safety import ROOT, _many_takes, _start, _wait_for_an_output

TAKE = SAMPLES / "131_01.bvh"


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_a_signal_to_the_group_reports_the_takes_it_stopped_as_not_cleaned(tmp_path, sig):
    # the takes being cleaned were "failed: a worker process died ... (out of memory?)", left
    # out of takes_not_cleaned, and "the report holds the 2 takes that finished" (none had)
    _many_takes(tmp_path / "in", 8, TAKE)
    out, report = tmp_path / "o", tmp_path / "r.json"
    proc = _start(tmp_path / "in", "--out", out, "--report", report, "--jobs", "2", group=True)
    _wait_for_an_output(proc, out)
    os.killpg(proc.pid, sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + sig, err
    assert "Traceback" not in err and "worker process died" not in err, err
    data = json.loads(report.read_text())
    takes, stop = data["takes"], data["interrupted"]
    assert all(t["status"] == "ok" for t in takes), takes
    assert f"the report {report} holds the {len(takes)} takes that finished" in err, err
    written = sorted(str(p) for p in out.iterdir())
    assert sorted(stop["takes_written"]) == written
    assert sorted(stop["takes_not_cleaned"] + [t["input"] for t in takes]) == sorted(
        str(p) for p in (tmp_path / "in").iterdir()
    )


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_a_run_started_with_sighup_ignored_outlives_its_terminal(tmp_path, jobs):
    # nohup: the run put its own SIGHUP handler over the ignored one and stopped (exit 129)
    _many_takes(tmp_path / "in", 4, TAKE)
    out = tmp_path / "o"
    proc = subprocess.Popen(
        ["nohup", sys.executable, "-m", "mocap_clean", str(tmp_path / "in"), "--out", str(out),
         "--jobs", jobs],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
        start_new_session=True,
    )  # fmt: skip
    _wait_for_an_output(proc, out)
    os.killpg(proc.pid, signal.SIGHUP)
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err
    assert "interrupted" not in err and "FAILED" not in err, err
    assert len(list(out.iterdir())) == 4


_SIGNAL_DURING_NUMPY_IMPORT = """
import importlib.abc, os, signal, sys, runpy
class Hook(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == "datetime" and "numpy" in sys.modules:  # numpy's C extension asks for it
            sys.meta_path.remove(self)
            print("signal sent", file=sys.stderr, flush=True)
            os.kill(os.getpid(), getattr(signal, sys.argv.pop(1)))
        return None
sys.meta_path.insert(0, Hook())
sys.modules.pop("datetime", None)
sys.argv[0] = "mocap_clean"
runpy.run_module("mocap_clean", run_name="__main__", alter_sys=True)
"""


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM", "SIGHUP"])
def test_a_signal_while_numpy_is_imported_ends_the_command_plainly(tmp_path, sig):
    # numpy turned the KeyboardInterrupt (SystemExit for SIGTERM, SIGHUP) into "ImportError:
    # Error importing numpy: you should not try to import numpy from its source directory"
    # with three tracebacks, exit 1
    res = subprocess.run(
        [sys.executable, "-c", _SIGNAL_DURING_NUMPY_IMPORT, sig, str(TAKE), "--out",
         str(tmp_path / "o")],
        capture_output=True, text=True, cwd=ROOT, timeout=120,
    )  # fmt: skip
    assert "signal sent" in res.stderr, res.stderr  # the hook saw numpy's import
    assert res.returncode == 128 + getattr(signal, sig), res.stderr
    assert "Traceback" not in res.stderr and "Error" not in res.stderr, res.stderr
    assert "interrupted: nothing was cleaned or written" in res.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("through_a_link", [False, True])
def test_a_report_named_as_a_take_is_refused_even_with_overwrite(tmp_path, through_a_link):
    # --report in/b.bvh --overwrite (b.bvh a take not in the run) turned the capture into JSON
    (tmp_path / "in").mkdir()
    for name in ("a.bvh", "b.bvh"):
        (tmp_path / "in" / name).write_bytes(TAKE.read_bytes())
    (tmp_path / "li").symlink_to(tmp_path / "in", target_is_directory=True)
    report = tmp_path / ("li" if through_a_link else "in") / "b.bvh"
    res = run_cli(tmp_path / "in" / "a.bvh", "--out", tmp_path / "o", "--report", report,
                  "--overwrite")  # fmt: skip
    assert res.returncode == 2, res.stderr
    assert f"--report {report} is named as a take (.bvh): the report is JSON" in res.stderr
    assert (tmp_path / "in" / "b.bvh").read_bytes() == TAKE.read_bytes()
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("where", ["b", "b/r.json"])
def test_a_report_in_the_job_bundle_folder_is_refused(tmp_path, where):
    # accepted: the bundle's report step would have written its report onto the bundle
    res = run_cli(TAKE, "--out", tmp_path / "o", "--report", tmp_path / where,
                  "--job-bundle", tmp_path / "b")  # fmt: skip
    assert res.returncode == 2, res.stderr
    assert f"--report {tmp_path / where} is the --job-bundle folder {tmp_path / 'b'}" in res.stderr
    assert not (tmp_path / "b").exists()


def _mutated(tmp_path, old: str, new: str) -> str:
    text = TAKE.read_text()
    assert old in text
    (tmp_path / "take.bvh").write_text(text.replace(old, new, 1))
    res = run_cli(tmp_path / "take.bvh", "--out", tmp_path / "o", "--jobs", "1")
    assert res.returncode == 1 and "Traceback" not in res.stderr, res.stderr
    return res.stderr


ROT = "\t\tCHANNELS 3 Zrotation Yrotation Xrotation\n"
END = "End Site\n\t\t\t\t\t\t{\n"


@pytest.mark.parametrize(
    ("old", "new", "said"),
    [
        # each was "line N (motion row 1) has 96 values, but the CHANNELS lines declare 99:
        # Hips 6 (line 2), ..." (the list not showing the extra channels), or 3 values
        (ROT, ROT + ROT, "line 10: joint LHipJoint (line 6) has a second CHANNELS line (the "
         "first is line 9): expected one"),
        (END, END + "\t\t\t\t\t\t\tCHANNELS 1 Xrotation\n", "line 28: CHANNELS inside the End "
         "Site of joint LeftToe (line 26): an End Site has no channels"),
        (END + "\t\t\t\t\t\t\tOFFSET", END + "JOINT X\n{\nOFFSET 0 0 0\n}\nOFFSET",
         "line 28: JOINT inside an End Site (line 26): an End Site ends a chain of joints"),
        ("Frame Time: .0083333", "Frame Time: .0083333\nFrame Time: .01",
         "line 188: a second 'Frame Time' line: expected one 'Frames:' and one 'Frame Time:'"),
        ("Frames: 994", "Frames: 994\nFrames: 994", "line 187: a second 'Frames' line (the "
         "first is line 186)"),
        # accepted silently (the 4th number dropped); 1 number was "needs 3 numbers, got ['1']"
        ("OFFSET 1.24777 -1.64261 0.71711", "OFFSET 1.24777 -1.64261 0.71711 3", "line 12: "
         "joint LeftHip (line 10): OFFSET has 4 numbers (1.24777 -1.64261 0.71711 3): expected 3"
         " numbers"),
        ("OFFSET 1.24777 -1.64261 0.71711", "OFFSET 1.24777", "line 12: joint LeftHip (line "
         "10): OFFSET has 1 number (1.24777): expected 3 numbers"),
    ],
)  # fmt: skip
def test_bvh_header_mistakes_are_named_where_they_are(tmp_path, old, new, said):
    err = _mutated(tmp_path, old, new)
    assert said in err, err
    assert "(motion row" not in err and "declare" not in err, err


def test_bones_all_with_names_is_a_usage_error(tmp_path):
    # was "FAILED ...: no joint named all"
    res = run_cli(TAKE, "--out", tmp_path / "o", "--bones", "all,Hips")
    assert res.returncode == 2, res.stderr
    assert "--bones 'all,Hips': 'all' cleans every joint and is given alone" in res.stderr


def test_a_text_line_after_the_motion_rows_is_named_as_such(tmp_path):
    # was "warning: last motion row is cut short (1 of 96 values)"
    text = TAKE.read_text()
    n = len(text.splitlines()) + 1
    (tmp_path / "take.bvh").write_text(text.rstrip("\n") + "\nEND\n")
    res = run_cli(tmp_path / "take.bvh", "--out", tmp_path / "o", "--jobs", "1")
    assert res.returncode == 0, res.stderr
    assert f"line {n}: 'END' after the motion rows is not a number" in res.stderr, res.stderr
    assert "ignored" in res.stderr and "cut short" not in res.stderr, res.stderr
    assert "END" not in (tmp_path / "o" / "take.bvh").read_text().splitlines()[-1]


@pytest.mark.parametrize(
    ("old", "new", "said"),
    [
        ("ROOT Hips", "ROOT", "line 2: ROOT without a name: expected 'ROOT <name>'; called joint0"),
        ("JOINT LHipJoint", "JOINT", "line 6: JOINT without a name: expected 'JOINT <name>'; "
         "called joint1"),
    ],
)  # fmt: skip
def test_a_joint_without_a_name_is_a_warning_with_its_line(tmp_path, old, new, said):
    # was read silently as joint0 / joint1
    (tmp_path / "take.bvh").write_text(TAKE.read_text().replace(old, new, 1))
    res = run_cli(tmp_path / "take.bvh", "--out", tmp_path / "o", "--jobs", "1")
    assert res.returncode == 0, res.stderr
    assert said in res.stderr, res.stderr


def test_a_range_with_a_negative_frame_is_printed_unambiguously(tmp_path):
    # "--frames -10-40 reaches outside"; a .blend take's "which has frames -59-140"
    res = run_cli(TAKE, "--out", tmp_path / "o", "--frames=-10-40")
    assert res.returncode == 2, res.stderr
    assert "--frames -10 to 40 reaches outside" in res.stderr, res.stderr
    assert "which has frames 1-994 (BVH frames count from 1)" in res.stderr, res.stderr
    frames = np.arange(-59.0, 141.0)
    with pytest.raises(TakeError) as exc:
        part_of_range(frames, -60, -20, 120.0, 0.25, "base200 Hips")
    assert str(exc.value) == (
        "base200 Hips: frames -60 to -20 reach outside the take, which has frames -59 to 140"
    )
    part = part_of_range(frames, -50, 0, 120.0, 0.25, "Hips")
    assert part.label == "frames -50 to 0" and part.spans == "-50 to 0"
    inside = (frames >= -30) & (frames <= -10)
    assert part_of_frames(inside, frames, 120.0, 0.25, "Hips", "keys").label == (
        "frames -30 to -10 (keys)"
    )


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_messages_that_cannot_be_written_do_not_fail_the_run(tmp_path, jobs):
    # standard error on a full disk or a closed pipe: every take was written and the command
    # exited 1, "some takes failed" (W7); the messages are lost, not the run's outcome
    _many_takes(tmp_path / "in", 2, TAKE)
    with open("/dev/full", "w") as full:
        rc = subprocess.run(
            [sys.executable, "-m", "mocap_clean", str(tmp_path / "in"), "--out",
             str(tmp_path / "o1"), "--jobs", jobs, "--report", str(tmp_path / "r.json")],
            stdout=full, stderr=full, cwd=ROOT,
        ).returncode  # fmt: skip
    assert rc == 0
    assert len(list((tmp_path / "o1").iterdir())) == 2
    assert [t["status"] for t in json.loads((tmp_path / "r.json").read_text())["takes"]] == [
        "ok",
        "ok",
    ]
    read, write = os.pipe()
    os.close(read)  # a reader gone before the first message (2>&1 | head -0)
    rc = subprocess.run(
        [sys.executable, "-m", "mocap_clean", str(tmp_path / "in"), "--out",
         str(tmp_path / "o2"), "--jobs", jobs],
        stdout=write, stderr=write, cwd=ROOT,
    ).returncode  # fmt: skip
    os.close(write)
    assert rc == 0
    assert len(list((tmp_path / "o2").iterdir())) == 2
    # a failed take still fails the run when nobody can read why
    with open("/dev/full", "w") as full:
        rc = subprocess.run(
            [sys.executable, "-m", "mocap_clean", str(tmp_path / "missing.bvh"), "--out",
             str(tmp_path / "o3")],
            stdout=full, stderr=full, cwd=ROOT,
        ).returncode  # fmt: skip
    assert rc == 1
