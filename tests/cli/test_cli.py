"""The batch command through its real entry points."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mocap_clean.core import Params, clean_positions
from mocap_clean.take.bvh import read_bvh
from tests.scratch import user_resources

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "sample_bvh"
CMU = 0.0254 / 0.45


def run_cli(*args, cwd=None):
    env = dict(os.environ)
    env["BLENDER_USER_RESOURCES"] = user_resources()
    return subprocess.run(
        [sys.executable, "-m", "mocap_clean", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd or ROOT,
        env=env,
    )


def _broken_takes(folder: Path) -> dict[str, str]:
    """name -> expected error fragment."""
    good = (SAMPLES / "131_01.bvh").read_text()
    head, motion = good.split("MOTION", 1)
    rows = motion.strip().splitlines()[2:]
    cases = {
        "cut_hierarchy.bvh": (head[: len(head) // 2], "cut short"),
        "no_motion.bvh": (head, "no MOTION"),
        "text_value.bvh": (
            head
            + "MOTION\nFrames: 2\nFrame Time: 0.01\n"
            + rows[0].replace("5.2300", "abc", 1)
            + "\n"
            + rows[1]
            + "\n",
            "'abc' is not a number",
        ),
        "zero_time.bvh": (
            head + "MOTION\nFrames: 20\nFrame Time: 0\n" + "\n".join(rows[:20]) + "\n",
            "not a usable frame time",
        ),
        "too_short.bvh": (
            head + "MOTION\nFrames: 5\nFrame Time: 0.0083333\n" + "\n".join(rows[:5]) + "\n",
            "5 complete motion rows: cleaning needs at least 16 valid frames",
        ),
    }
    for name, (text, _) in cases.items():
        (folder / name).write_text(text)
    (folder / "binary.bvh").write_bytes(b"\xff\xfe\x00garbage")
    return {**{k: v[1] for k, v in cases.items()}, "binary.bvh": "binary data"}


def test_folder_with_good_and_broken_takes(tmp_path):
    takes = tmp_path / "takes"
    (takes / "sub").mkdir(parents=True)
    shutil.copy(SAMPLES / "131_01.bvh", takes / "sub" / "131_01.bvh")
    shutil.copy(SAMPLES / "05_20-mb.bvh", takes / "05_20-mb.bvh")
    expected_errors = _broken_takes(takes)
    out = tmp_path / "out"
    report = tmp_path / "report.json"
    res = run_cli(
        takes, "missing.bvh", "--out", out, "--recursive", "--report", report, "--jobs", "1"
    )
    assert res.returncode == 1, res.stderr
    assert (out / "sub" / "131_01.bvh").is_file() and (out / "05_20-mb.bvh").is_file()
    data = json.loads(report.read_text())
    by_name = {Path(t["input"]).name: t for t in data["takes"]}
    assert by_name["131_01.bvh"]["status"] == "ok" and by_name["05_20-mb.bvh"]["status"] == "ok"
    for name, fragment in expected_errors.items():
        assert by_name[name]["status"] == "failed"
        assert fragment in by_name[name]["error"], (name, by_name[name]["error"])
        assert not (out / name).exists()
    assert "no such file" in by_name["missing.bvh"]["error"]
    ok = by_name["05_20-mb.bvh"]
    for key in (
        "frames",
        "fps",
        "unit",
        "bones",
        "noise_mm",
        "frames_repaired",
        "largest_correction_mm",
        "jerk_before",
        "jerk_after",
        "seconds",
        "warnings",
    ):
        assert ok[key] is not None, key
    assert ok["bones"] == ["Hips"] and ok["unit"].startswith("auto: CMU")
    assert "7 of 2" not in res.stderr and "2 of 9 takes cleaned" in res.stderr
    assert not [p for p in out.rglob("*") if ".partial" in p.name]


def test_bvh_round_trip_changes_only_hip_positions(tmp_path):
    src = SAMPLES / "05_20-mb.bvh"
    res = run_cli(src, "--out", tmp_path, "--jobs", "1")
    assert res.returncode == 0, res.stderr
    a, b = src.read_text().splitlines(), (tmp_path / src.name).read_text().splitlines()
    assert len(a) == len(b)
    start = next(i for i, ln in enumerate(a) if ln.startswith("Frame Time")) + 1
    assert a[:start] == b[:start]  # hierarchy, names, channel order, frame time
    bvh = read_bvh(src)
    cols = bvh.root_position_columns()
    for ra, rb in zip(a[start:], b[start:], strict=True):
        ta, tb = ra.split(), rb.split()
        assert [t for i, t in enumerate(ta) if i not in cols] == [
            t for i, t in enumerate(tb) if i not in cols
        ]
        assert re.split(r"\S+", ra) == re.split(r"\S+", rb)  # same whitespace
    out = read_bvh(tmp_path / src.name)
    expected = clean_positions(bvh.data[:, cols] * CMU, bvh.fps).position / CMU
    assert np.abs(out.data[:, cols] - expected).max() < 1e-6


def test_frames_header_and_cut_row_are_warnings(tmp_path):
    text = (SAMPLES / "131_01.bvh").read_text()
    text = text.replace("Frames: 994", "Frames: 1000")
    text = text.rstrip("\r\n")
    text = text[: -len(text.splitlines()[-1]) // 2]  # last row cut in half
    (tmp_path / "odd.bvh").write_text(text)
    res = run_cli(
        tmp_path / "odd.bvh",
        "--out",
        tmp_path / "out",
        "--report",
        tmp_path / "r.json",
        "--jobs",
        "1",
    )
    assert res.returncode == 0, res.stderr
    warnings = json.loads((tmp_path / "r.json").read_text())["takes"][0]["warnings"]
    assert any("cut short" in w for w in warnings)
    assert any("Frames: 1000" in w for w in warnings)
    out = read_bvh(tmp_path / "out" / "odd.bvh")
    assert out.warnings == [] and len(out.rows) == 993
    assert "Frames: 993" in out.header


def test_no_overwrite_without_flag(tmp_path):
    src = SAMPLES / "131_01.bvh"
    assert run_cli(src, "--out", tmp_path, "--jobs", "1").returncode == 0
    (tmp_path / "131_01.bvh").write_text("keep me")
    res = run_cli(src, "--out", tmp_path, "--jobs", "1")
    assert res.returncode == 1 and "--overwrite" in res.stderr
    assert (tmp_path / "131_01.bvh").read_text() == "keep me"
    assert run_cli(src, "--out", tmp_path, "--overwrite", "--jobs", "1").returncode == 0
    assert (tmp_path / "131_01.bvh").read_text() != "keep me"
    # the input itself is never the output
    work = tmp_path / "w"
    work.mkdir()
    shutil.copy(src, work / "131_01.bvh")
    before = (work / "131_01.bvh").read_bytes()
    res = run_cli(work / "131_01.bvh", "--out", work, "--overwrite", "--jobs", "1")
    assert res.returncode == 2 and "is the input" in res.stderr
    assert (work / "131_01.bvh").read_bytes() == before


def test_jobs_2_equals_jobs_1(tmp_path):
    names = ["131_01.bvh", "05_20-mb.bvh", "eyesjapan_sample.bvh"]
    srcs = [SAMPLES / n for n in names]
    assert run_cli(*srcs, "--out", tmp_path / "a", "--jobs", "1").returncode == 0
    assert run_cli(*srcs, "--out", tmp_path / "b", "--jobs", "2").returncode == 0
    for n in names:
        assert (tmp_path / "a" / n).read_bytes() == (tmp_path / "b" / n).read_bytes()


def test_usage_errors_exit_2(tmp_path):
    assert run_cli(SAMPLES / "131_01.bvh").returncode == 2  # no --out
    res = run_cli(SAMPLES / "131_01.bvh", "--out", tmp_path, "--weak-tracking", "3")
    assert res.returncode == 2 and "--weak-tracking must be" in res.stderr, res.stderr
    assert "weak_tracking" not in res.stderr  # the flag the user typed, not the field
    res = run_cli(SAMPLES / "131_01.bvh", "--out", tmp_path, "--reduce-keys",
                  "--key-location-mm", "-1")  # fmt: skip
    assert res.returncode == 2 and "--key-location-mm must be in" in res.stderr, res.stderr
    assert run_cli("--help").returncode == 0


def test_flags_reach_the_core(tmp_path):
    src = SAMPLES / "131_01.bvh"
    res = run_cli(
        src,
        "--out",
        tmp_path,
        "--preset",
        "paper2016",
        "--velocity-limit-m-s",
        "3",
        "--unit",
        "cmu",
        "--jobs",
        "1",
    )
    assert res.returncode == 0, res.stderr
    bvh = read_bvh(src)
    cols = bvh.root_position_columns()
    p = Params.paper2016().replace(velocity_limit_m_s=3.0)
    expected = clean_positions(bvh.data[:, cols] * CMU, bvh.fps, p).position / CMU
    got = read_bvh(tmp_path / src.name).data[:, cols]
    assert np.abs(got - expected).max() < 1e-6


def test_an_out_folder_under_a_file_is_refused_up_front_and_named(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    res = run_cli(SAMPLES / "131_01.bvh", "--out", blocker / "out", "--jobs", "1")
    assert res.returncode == 2, res.stderr  # the README: refused before any take is cleaned
    assert f"{blocker} is a file, not a folder" in res.stderr and "File exists" not in res.stderr
    # a take's own sub-folder under --out that is a file: refused up front too, saying which
    (tmp_path / "in" / "sub").mkdir(parents=True)
    shutil.copy(SAMPLES / "131_01.bvh", tmp_path / "in" / "sub" / "t.bvh")
    shutil.copy(SAMPLES / "131_01.bvh", tmp_path / "in" / "u.bvh")
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "sub").write_text("x")
    res = run_cli(tmp_path / "in", "--recursive", "--out", tmp_path / "o", "--jobs", "1")
    assert res.returncode == 2 and not (tmp_path / "o" / "u.bvh").exists()
    assert f"{tmp_path / 'o' / 'sub'} is a file, not a folder" in res.stderr, res.stderr
    assert "File exists" not in res.stderr and "Errno" not in res.stderr


def test_plots(tmp_path):
    pytest.importorskip("matplotlib")
    res = run_cli(
        SAMPLES / "131_01.bvh", "--out", tmp_path, "--plot", tmp_path / "plots", "--jobs", "1"
    )
    assert res.returncode == 0, res.stderr
    png = tmp_path / "plots" / "131_01_Hips.png"
    assert png.is_file() and png.read_bytes()[:4] == b"\x89PNG"


def test_quiet_still_says_why_a_take_failed(tmp_path):
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n")
    res = run_cli(SAMPLES / "131_01.bvh", bad, "--out", tmp_path / "o", "--quiet", "--jobs", "1")
    assert res.returncode == 1
    assert f"FAILED  {bad}: the hierarchy is cut short" in res.stderr, res.stderr
    assert "ok  " not in res.stderr and "takes cleaned" not in res.stderr


def test_a_failed_plot_is_a_failure_not_ok(tmp_path):
    pytest.importorskip("matplotlib")
    long_name = "Hips" + "x" * 300  # the plot's file name is too long for the file system
    src = tmp_path / "take.bvh"
    src.write_text((SAMPLES / "131_01.bvh").read_text().replace("ROOT Hips", f"ROOT {long_name}"))
    report = tmp_path / "r.json"
    res = run_cli(src, "--out", tmp_path / "o", "--plot", tmp_path / "p", "--report", report,
                  "--jobs", "1")  # fmt: skip
    assert res.returncode == 1, res.stderr
    assert (tmp_path / "o" / "take.bvh").is_file()  # the cleaned take itself is written
    assert f"the output {tmp_path / 'o' / 'take.bvh'} was written, but its plot failed: " \
        f"cannot write {tmp_path / 'p' / 'take_'}{long_name}.png: File name too long" \
        in res.stderr  # fmt: skip
    assert ".partial" not in res.stderr  # no temporary name
    entry = json.loads(report.read_text())["takes"][0]
    assert entry["status"] == "failed" and "plot failed" in entry["error"]
    assert "ok  " not in res.stderr and "0 of 1 takes cleaned" in res.stderr
    assert not list((tmp_path / "p").iterdir())


def test_a_frames_count_with_a_space_before_its_colon_is_corrected(tmp_path):
    text = (SAMPLES / "131_01.bvh").read_text().replace("Frames: 994", "Frames : 1000")
    (tmp_path / "spaced.bvh").write_text(text)
    res = run_cli(tmp_path / "spaced.bvh", "--out", tmp_path / "o", "--jobs", "1")
    assert res.returncode == 0, res.stderr
    assert "'Frames: 1000' but the file has 994 complete rows" in res.stderr
    out = (tmp_path / "o" / "spaced.bvh").read_text()
    assert "Frames : 994\n" in out and "1000" not in out.split("MOTION")[1].split("\n")[1]
    again = read_bvh(tmp_path / "o" / "spaced.bvh").warnings  # the form is kept, the count not
    assert len(again) == 1 and "'Frames : 994' has a space before its colon" in again[0]


def test_a_file_cut_inside_its_last_number_is_warned_about(tmp_path):
    text = (SAMPLES / "131_01.bvh").read_text()
    assert text.endswith(" 19.734\n")  # the sample's last number, complete
    (tmp_path / "whole.bvh").write_text(text)
    (tmp_path / "no_break.bvh").write_text(text[: -len("19.734\n")] + "19.7340")
    (tmp_path / "cut.bvh").write_text(text[: -len("734\n")])  # "19.734" -> "19."
    res = run_cli(*(tmp_path / f"{n}.bvh" for n in ("whole", "no_break", "cut")),
                  "--out", tmp_path / "o", "--jobs", "1")  # fmt: skip
    assert res.returncode == 0, res.stderr
    warned = [ln for ln in res.stderr.splitlines() if "ends inside its last number" in ln]
    assert len(warned) == 1 and "line 1181: " in warned[0] and "'19.'" in warned[0], res.stderr
    assert res.stderr.index(warned[0]) > res.stderr.index("cut.bvh")


def test_one_corrupt_offset_that_decides_the_unit_is_warned_about(tmp_path):
    text = (SAMPLES / "131_01.bvh").read_text()
    src = tmp_path / "corrupt.bvh"
    src.write_text(text.replace("OFFSET 1.24777 -1.64261 0.71711", "OFFSET 1e8 0 0", 1))
    res = run_cli(src, SAMPLES / "131_01.bvh", "--out", tmp_path / "o", "--jobs", "1")
    assert res.returncode == 0, res.stderr
    warned = [ln for ln in res.stderr.splitlines() if "a corrupt value?" in ln]
    assert len(warned) == 1 and "OFFSET of joint LeftHip (line 10), 1e+08 units" in warned[0]
    assert "--unit" in warned[0]
    res = run_cli(src, "--out", tmp_path / "o2", "--unit", "cmu", "--jobs", "1")
    assert res.returncode == 0 and "a corrupt value?" not in res.stderr  # the user said the unit


def test_a_big_take_is_read_and_written_holding_it_few_times(tmp_path):
    head, motion = (SAMPLES / "131_01.bvh").read_text().split("MOTION", 1)
    rows = (motion.strip().splitlines()[2:] * 31)[:30000]
    src = tmp_path / "big.bvh"
    src.write_text(head + f"MOTION\nFrames: {len(rows)}\nFrame Time: 0.0083333\n" + "\n".join(rows))
    size = src.stat().st_size  # about 21 MB

    def peak_mb(code: str) -> float:
        script = (
            "import resource\nfrom mocap_clean.take.bvh import read_bvh, write_bvh\n"
            + code
            + "\nprint(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)"
        )
        res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                             cwd=ROOT, check=True)  # fmt: skip
        return int(res.stdout.split()[-1]) * 1024  # kB on Linux

    base = peak_mb("")
    used = peak_mb(f"b = read_bvh({str(src)!r})\nwrite_bvh(b, {{0: b.data[:, 0]}}, "
                   f"{str(tmp_path / 'out.bvh')!r})")  # fmt: skip
    assert np.array_equal(read_bvh(tmp_path / "out.bvh").data, read_bvh(src).data)
    # held once as its bytes and once as numbers (2.6 times here); it was 11, then 4.4
    assert used - base < 3 * size, (used - base) / size


def test_the_summary_is_printed_when_the_report_cannot_be_written(tmp_path, monkeypatch, capsys):
    from mocap_clean import cli

    monkeypatch.setattr(cli, "write_report", lambda *a: "No space left on device")
    code = cli.main([str(SAMPLES / "131_01.bvh"), "--out", str(tmp_path / "o"), "--jobs", "1",
                     "--report", str(tmp_path / "r.json")])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 1
    assert "ok      " in err and "1 of 1 takes cleaned" in err  # what was done is still said
    assert err.rstrip().endswith(f"cannot write the report {tmp_path / 'r.json'}: No space left "
                                 "on device")  # fmt: skip


def test_the_report_is_strict_json(tmp_path):
    from mocap_clean.cli import write_report

    def refuse(name):
        raise ValueError(f"{name} is no JSON")

    path = tmp_path / "r.json"
    report = {"takes": [{"noise_mm": {"Hips": [float("nan"), 1.5]}, "jerk": float("inf")}]}
    assert write_report(str(path), report, overwrite=False) is None
    data = json.loads(path.read_text(), parse_constant=refuse)
    assert data == {"takes": [{"noise_mm": {"Hips": [None, 1.5]}, "jerk": None}]}
