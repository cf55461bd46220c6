"""What the torture run 18b found on the batch side: a long file name's temporary name, plots
of odd names (not UTF-8, dollar signs) and any failed plot, flags given without effect, a
hard link as the output, messages quoting what the file says, Ctrl-C's report."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import pytest

from mocap_clean.batch import jobs as batch_jobs
from mocap_clean.batch.files import NAME_MAX, is_partial_name, partial_name
from tests.cli.test_cli import SAMPLES, run_cli
from tests.cli.test_cli_safety import _many_takes, _start, _wait_for_an_output

TAKE = SAMPLES / "131_01.bvh"


def test_a_long_file_name_is_cleaned_and_the_rest_too(tmp_path):
    # a 250-byte name (legal) made '.<name>.partialNNN.bvh' too long: a traceback, the later
    # takes never cleaned, no report
    (tmp_path / "in").mkdir()
    long_name = "a" * 250 + ".bvh"
    (tmp_path / "in" / long_name).write_bytes(TAKE.read_bytes())
    (tmp_path / "in" / "zz_second.bvh").write_bytes(TAKE.read_bytes())
    report = tmp_path / "r.json"
    res = run_cli(tmp_path / "in", "--out", tmp_path / "o", "--report", report, "--jobs", "1")
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr and "2 of 2 takes cleaned" in res.stderr
    assert sorted(os.listdir(tmp_path / "o")) == sorted([long_name, "zz_second.bvh"])
    assert [t["status"] for t in json.loads(report.read_text())["takes"]] == ["ok", "ok"]


@pytest.mark.parametrize("name", ["a" * 251 + ".bvh", "é" * 125 + ".fbx", "x.blend"])
def test_temporary_names_always_fit(tmp_path, name):
    tmp = partial_name(str(tmp_path / name), 4194304)
    assert len(os.fsencode(os.path.basename(tmp))) <= NAME_MAX
    assert is_partial_name(tmp) and tmp.endswith(os.path.splitext(name)[1])
    assert os.path.dirname(tmp) == str(tmp_path)
    if len(name) < 100:
        assert os.path.basename(tmp) == f".x.partial4194304{os.path.splitext(name)[1]}"
    Path(tmp).write_bytes(b"")  # the file system takes it


def test_a_plot_of_a_name_not_utf8_is_made(tmp_path):
    pytest.importorskip("matplotlib")
    folder = os.fsencode(tmp_path / "in")
    os.mkdir(folder)
    with open(os.path.join(folder, b"take_\xe9\xff.bvh"), "wb") as f:
        f.write(TAKE.read_bytes())
    report = tmp_path / "r.json"
    res = run_cli(tmp_path / "in", "--out", tmp_path / "o", "--plot", tmp_path / "p",
                  "--report", report, "--jobs", "1")  # fmt: skip
    assert res.returncode == 0, res.stderr
    pngs = os.listdir(os.fsencode(tmp_path / "p"))
    assert pngs == [b"take_\xe9\xff_Hips.png"], res.stderr
    entry = json.loads(report.read_text())["takes"][0]
    assert entry["status"] == "ok" and entry["error"] is None and entry["warnings"] == []


def test_a_dollar_sign_in_a_name_is_drawn_as_it_is(tmp_path):
    pytest.importorskip("matplotlib")
    src = tmp_path / "cost_$5_and_$6.bvh"
    src.write_bytes(TAKE.read_bytes())
    res = run_cli(src, "--out", tmp_path / "o", "--plot", tmp_path / "p", "--jobs", "1")
    assert res.returncode == 0, res.stderr
    assert os.listdir(tmp_path / "p") == ["cost_$5_and_$6_Hips.png"]


def test_any_failed_plot_fails_the_take_in_one_plain_line(tmp_path, monkeypatch):
    # matplotlib's own errors (a TypeError) left the take "ok" beside an error and a trace
    def broken(*_args, **_kw):
        raise TypeError("set_text(): incompatible function arguments.\n    1. (self, str)")

    monkeypatch.setattr(batch_jobs, "plot_take", broken)
    dst = tmp_path / "o" / "t.bvh"
    job = {"input": str(TAKE), "output": str(dst), "overwrite": False, "params": {},
           "unit": "auto", "bones": None, "format": "bvh", "plot": str(tmp_path / "p"),
           "plot_name": "t"}  # fmt: skip
    entry = batch_jobs.process_take(job)
    assert entry["status"] == "failed" and dst.is_file()
    assert entry["error"] == (
        f"the output {dst} was written, but its plot failed: matplotlib could not draw it "
        "(TypeError: set_text(): incompatible function arguments.)"
    )
    assert entry["warnings"] == []


@pytest.mark.parametrize(
    ("flags", "said"),
    [
        (["--rotation-pop-min-deg", "45"], "--rotation-pop-min-deg sets how rotations are "
         "cleaned and nothing else: give --bones all (or bone names)"),
        (["--rotation-pop=45"], "--rotation-pop-min-deg sets how rotations"),  # abbreviated
        (["--key-location-mm", "5"], "--key-location-mm is a tolerance of --reduce-keys: "
         "give --reduce-keys"),
        (["--preset", "paper2016", "--swap-min-offset-m", "0.5"], "--swap-min-offset-m is a "
         "parameter of the robust method, and this run cleans with the wavelet_kalman method "
         "(--preset paper2016): leave it out, or give --method robust"),
        (["--velocity-limit-m-s", "3"], "--velocity-limit-m-s is a parameter of the "
         "wavelet_kalman method, and this run cleans with the robust method (--preset default)"),
    ],
)  # fmt: skip
def test_flags_without_effect_are_usage_errors(tmp_path, flags, said):
    res = run_cli(TAKE, "--out", tmp_path / "o", *flags)
    assert res.returncode == 2, res.stderr
    assert f"error: {said}" in res.stderr, res.stderr
    assert not (tmp_path / "o").exists()


def test_flags_with_effect_are_still_taken(tmp_path):
    for n, flags in enumerate(
        [["--bones", "Hips", "--rotation-pop-min-deg", "45"],
         ["--preset", "paper2016", "--velocity-limit-m-s", "3"],
         ["--preset", "paper2016", "--method", "robust", "--swap-min-offset-m", "0.5"]]
    ):  # fmt: skip
        res = run_cli(TAKE, "--out", tmp_path / str(n), "--jobs", "1", *flags)
        assert res.returncode == 0, res.stderr


def test_an_output_that_is_a_hard_link_of_the_input_is_refused_up_front(tmp_path):
    (tmp_path / "in").mkdir()
    (tmp_path / "out").mkdir()
    src, dst = tmp_path / "in" / "t.bvh", tmp_path / "out" / "t.bvh"
    src.write_bytes(TAKE.read_bytes())
    os.link(src, dst)
    res = run_cli(src, "--out", tmp_path / "out", "--overwrite")
    assert res.returncode == 2, res.stderr
    assert f"error: {src}: its output {dst} is a hard link of the input {src}" in res.stderr
    assert src.read_bytes() == TAKE.read_bytes()
    res = run_cli(src, "--out", tmp_path / "o2", "--report", dst, "--overwrite")
    assert res.returncode == 2 and f"--report {dst} is the input {src} (a hard link" in res.stderr
    assert src.read_bytes() == TAKE.read_bytes()


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_ctrl_c_writes_the_report_of_the_takes_that_finished(tmp_path, jobs):
    # the finished takes were named on stderr, but their report data was lost
    _many_takes(tmp_path / "in", 16)
    out, report = tmp_path / "o", tmp_path / "r.json"
    proc = _start(tmp_path / "in", "--out", out, "--report", report, "--jobs", jobs)
    _wait_for_an_output(proc, out)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and f"the report {report} holds the " in err, err
    data = json.loads(report.read_text())  # a complete file
    written = sorted(p.name for p in out.iterdir())
    assert not [n for n in written if ".partial" in n]
    takes = data["takes"]
    assert sorted(os.path.basename(t["output"]) for t in takes if t["status"] == "ok") == written
    assert all(t["noise_mm"] for t in takes if t["status"] == "ok")
    stop = data["interrupted"]
    assert stop["signal"] == "SIGINT" and len(stop["takes_written"]) == len(written)
    assert len(stop["takes_not_cleaned"]) == 16 - len(takes) > 0


@pytest.mark.parametrize("cut", [4, 3])  # -4.2019 -> -4.2, -4.20
def test_a_number_cut_short_in_a_column_of_longer_ones_is_warned_about(tmp_path, cut):
    # 131_01's last column drops trailing zeros (4 decimals, 3 one time in ten): 11 % of all
    # its numbers are short, so the whole rows' share never fired
    raw = b"".join((TAKE.read_bytes().splitlines(keepends=True))[:387])
    assert raw.endswith(b"-4.2019\n")
    src = tmp_path / "cut.bvh"
    src.write_bytes(raw[:-cut])
    res = run_cli(src, "--out", tmp_path / "o", "--jobs", "1")
    assert res.returncode == 0, res.stderr
    value = raw[:-cut].split()[-1].decode()
    assert (
        f"warning: line 387: the file ends inside its last number? '{value}': "
        f"{len(value) - 3} decimal" in res.stderr
    ), res.stderr
    assert "of its column in the rows before have" in res.stderr


def test_frames_not_a_whole_number_is_quoted_as_written(tmp_path):
    src = tmp_path / "f.bvh"
    src.write_text(TAKE.read_text().replace("Frames: 994", "Frames: 1.5"))
    res = run_cli(src, "--out", tmp_path / "o", "--jobs", "1")
    assert res.returncode == 0, res.stderr
    assert (
        "warning: line 186: 'Frames: 1.5' is not a whole number of frames: the file has 994 "
        "complete rows, which are read (a BVH output says 'Frames: 994')" in res.stderr
    ), res.stderr
    assert "'Frames: 1'" not in res.stderr
    assert "Frames: 994\n" in (tmp_path / "o" / "f.bvh").read_text()


@pytest.mark.parametrize(
    ("upto", "said"),
    [(b"OFFSET 0.00000 0.", "line 4: the file ends inside this line ('OFFSET 0.00000 0.'"),
     (b"CHANNELS 3 Zrotation Yro", "line 9: the file ends inside this line ('CHANNELS 3 "
      "Zrotation Yro'"),
     (b"Frame T", "line 187: the file ends inside this line ('Frame T', no line break after "
      "it): it is cut short there; expected the rest of 'Frame Time:', then the motion rows"),
     (b"Frames: 994", "the file ends after line 186 (MOTION is line 185): it is cut short; "
      "expected 'Frame Time:', then the motion rows")],
)  # fmt: skip
def test_a_file_cut_inside_a_header_line_is_said_to_be_cut(tmp_path, upto, said):
    # it was blamed on the line's content ("CHANNELS says 3 channels but names 2")
    raw = TAKE.read_bytes()
    src = tmp_path / "cut.bvh"
    src.write_bytes(raw[: raw.index(upto) + len(upto)])
    res = run_cli(src, "--out", tmp_path / "o", "--jobs", "1")
    assert res.returncode == 1
    assert f"FAILED  {src}: {said}" in res.stderr, res.stderr


@pytest.mark.parametrize("trial", range(3))
def test_sighup_to_the_group_of_a_blender_run_with_two_workers_exits_129(tmp_path, trial):
    # a worker that Blender held the signal for reported SIGTERM (the parent's own stop of
    # it) and the parent took it for its own: exit 143, "stopped by SIGTERM"
    pytest.importorskip("bpy")
    _many_takes(tmp_path / "in", 4, TAKE)
    out = tmp_path / "o"
    proc = _start(tmp_path / "in", "--out", out, "--format", "fbx", "--jobs", "2", group=True)
    _wait_for_an_output(proc, out)
    os.killpg(proc.pid, signal.SIGHUP)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGHUP, err
    assert "(stopped by SIGHUP)" in err and "Traceback" not in err, err
    assert not [p for p in out.iterdir() if ".partial" in p.name]
