"""Every refusal says what is wrong, where, and what was expected; what Blender's own BVH
importer reads, the batch command reads too (issue 10)."""

from __future__ import annotations

import json
import os
import shutil

import numpy as np
import pytest

from mocap_clean.take.bvh import BVHError, read_bvh
from tests.cli.test_cli import SAMPLES, run_cli

GOOD = (SAMPLES / "131_01.bvh").read_text()
HEAD, _MOTION = GOOD.split("MOTION", 1)
ROWS = _MOTION.strip().splitlines()[2:]


def take(header: str = "Frames: 40\nFrame Time: 0.0083333\n", rows=None, head=HEAD) -> str:
    rows = ROWS[:40] if rows is None else rows
    return head + "MOTION\n" + header + "\n".join(rows) + "\n"


def _without_brace_after_end_site(text: str) -> str:
    at = text.index("{", text.index("End Site"))
    return text[:at] + text[at + 1 :]


BROKEN = {
    "no_frames_line": (take("Frame Time: 0.0083333\n"), "line 1", "expected 'Frames:'"),
    "no_frame_time_line": (take("Frames: 40\n"), "expected 'Frame Time:'", "after MOTION"),
    "huge_frame_time": (take("Frames: 40\nFrame Time: 1e300\n"), "not a usable frame time", ""),
    "text_frame_time": (take("Frames: 40\nFrame Time: fast\n"), "needs a number", "'fast'"),
    "huge_hip_value": (
        take(rows=[ROWS[0].replace(ROWS[0].split()[0], "1e300", 1), *ROWS[1:40]]),
        "Hips Xposition is 1e+300",
        "not a usable value",
    ),
    "negative_channels": (
        GOOD.replace("CHANNELS 6", "CHANNELS -1", 1),
        "CHANNELS needs a count of 0 or more, got -1",
        "line ",
    ),
    "nan_offset": (
        GOOD.replace("OFFSET", "OFFSET nan nan nan #", 1),
        "is not a finite length",
        "line ",
    ),
    "end_site_without_brace": (
        _without_brace_after_end_site(GOOD),
        "'End Site' must be followed by a '{' line, found 'OFFSET",
        "line 26: ",
    ),
    "channels_count_and_names_differ": (
        GOOD.replace("CHANNELS 6", "CHANNELS 3", 1),
        "joint Hips (line 2): CHANNELS says 3 channels but names 6",
        "line 5: ",
    ),
    "rows_longer_than_the_channels": (
        GOOD.replace("CHANNELS 3 Zrotation Yrotation Xrotation", "CHANNELS 0", 1),
        "has 96 values, but the CHANNELS lines declare 93",
        "LHipJoint 0 (line 6)",
    ),
    "offset_outside_every_joint": (
        GOOD.replace("HIERARCHY\n", "HIERARCHY\nOFFSET 0 0 0\n", 1),
        "OFFSET outside every joint",
        "line 2: ",
    ),
    "a_row_cut_in_the_middle": (
        take(rows=[ROWS[0], " ".join(ROWS[1].split()[:50]), *ROWS[2:40]]),
        "(motion row 2) has 50 values where the rows before have 96",
        "line ",
    ),
    "binary": (None, "binary data", ""),
    "empty": ("", "empty", ""),
}


@pytest.mark.parametrize("name", sorted(BROKEN))
def test_broken_bvh_is_refused_with_a_message_that_says_why(tmp_path, name):
    text, fragment, where = BROKEN[name]
    path = tmp_path / f"{name}.bvh"
    if text is None:
        path.write_bytes(b"HIERARCHY\x00\xff\xfe garbage")
    else:
        path.write_text(text)
    with pytest.raises(BVHError) as err:
        read_bvh(path)
    assert fragment in str(err.value) and where in str(err.value), str(err.value)
    res = run_cli(path, "--out", tmp_path / "o", "--jobs", "1", "--report", tmp_path / "r.json")
    assert res.returncode == 1
    assert f"FAILED  {path}: " in res.stderr and fragment in res.stderr
    assert "Traceback" not in res.stderr
    entry = json.loads((tmp_path / "r.json").read_text())["takes"][0]
    assert fragment in entry["error"] and not entry["warnings"]


@pytest.mark.parametrize(
    ("name", "edit"),
    [
        ("tab_frame_time", lambda t: t.replace("Frame Time:", "Frame\tTime:", 1)),
        ("spaced_frame_time", lambda t: t.replace("Frame Time:", "Frame   Time:", 1)),
        ("lower_case_channels", lambda t: t.replace("Xposition Yposition Zposition",
                                                    "xposition yposition zposition", 1)),
    ],
)  # fmt: skip
def test_what_blender_reads_is_read(tmp_path, name, edit):
    src = tmp_path / f"{name}.bvh"
    src.write_text(edit(GOOD))
    res = run_cli(src, "--out", tmp_path / "o", "--jobs", "1")
    assert res.returncode == 0, res.stderr
    raw, out = read_bvh(src), read_bvh(tmp_path / "o" / src.name)
    hip = raw.position_columns(0)
    assert hip is not None and raw.fps == pytest.approx(120, rel=1e-4)
    others = np.ones(raw.data.shape[1], bool)
    others[hip] = False
    assert np.array_equal(raw.data[:, others], out.data[:, others])


def test_latin1_joint_names_round_trip_byte_for_byte(tmp_path):
    src = tmp_path / "latin1.bvh"
    text = GOOD.replace("JOINT LHipJoint", "JOINT Cuisse_Gauche_\xe9", 1)
    src.write_bytes(text.encode("latin-1"))
    res = run_cli(src, "--out", tmp_path / "o", "--jobs", "1")
    assert res.returncode == 0, res.stderr
    out = (tmp_path / "o" / "latin1.bvh").read_bytes()
    assert b"Cuisse_Gauche_\xe9" in src.read_bytes()
    assert b"Cuisse_Gauche_\xe9" in out  # the same bytes, not re-encoded
    head_in = src.read_bytes().split(b"MOTION")[0]
    assert out.split(b"MOTION")[0] == head_in


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--out", "{file}"], "is a file, not a folder"),
        (["--out", "{tmp}/o", "--report", "{file}/r.json"], "cannot be written"),
        (["--out", "{tmp}/o", "--report", "{tmp}"], "is a folder"),
        (["--out", "{tmp}/o", "--plot", "{file}/plots"], "cannot be written to"),
        (["--out", "{tmp}/o", "--plot", "/dev/null"], "/dev/null is not a folder"),
        (["--out", "/proc/mocap_clean_out"], "--out /proc/mocap_clean_out cannot be written to"),
    ],
)
def test_unusable_outputs_are_refused_before_cleaning(tmp_path, args, fragment):
    if any(a.startswith(("/proc", "/dev")) for a in args) and not os.path.isdir("/proc/self"):
        pytest.skip("needs Linux's /proc and /dev")
    afile = tmp_path / "a_file.txt"
    afile.write_text("x")
    args = [a.format(file=afile, tmp=tmp_path) for a in args]
    res = run_cli(SAMPLES / "131_01.bvh", *args, "--jobs", "1")
    assert res.returncode == 2, res.stderr
    assert fragment in res.stderr and "nothing was cleaned" in res.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("content", "fragment"),
    [
        (b"", "the file is empty"),
        (b"; FBX 7.4.0 project file\nFBXHeaderExtension:  {\n", "an ASCII FBX file"),
        (b"garbage garbage", "'Kaydara FBX Binary' header"),
    ],
)
def test_fbx_that_blender_cannot_read_is_named(tmp_path, content, fragment):
    path = tmp_path / "take.fbx"
    path.write_bytes(content)
    res = run_cli(path, "--out", tmp_path / "o", "--jobs", "1")
    assert res.returncode == 1 and fragment in res.stderr, res.stderr


def test_plots_are_named_by_path_and_zoom_where_it_matters(tmp_path):
    pytest.importorskip("matplotlib")
    for sub in ("a", "b"):
        (tmp_path / "in" / sub).mkdir(parents=True)
        shutil.copy(SAMPLES / "131_01.bvh", tmp_path / "in" / sub / "take.bvh")
    res = run_cli(
        tmp_path / "in", "--recursive", "--out", tmp_path / "o", "--plot", tmp_path / "p",
        "--jobs", "1", "--report", tmp_path / "r.json",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "p" / "a" / "take_Hips.png").is_file()
    assert (tmp_path / "p" / "b" / "take_Hips.png").is_file()
    entry = json.loads((tmp_path / "r.json").read_text())["takes"][0]
    assert set(entry["segments"]) == {"Hips"} and "notes" in entry


def test_zoom_windows_show_the_ends_and_a_small_pop():
    from mocap_clean.batch.plot import zoom_windows

    corr = np.full(1200, 0.3)
    corr[700] = 20.0  # a 20 mm pop, invisible in a 10 s overview
    corr[702] = 12.0  # its neighbour: same window, not a second one
    corr[100] = 5.0
    wins = zoom_windows(corr, 120.0)
    assert [w[0] for w in wins[:2]] == ["start", "end"]
    assert wins[0][1:] == (0, 60) and wins[1][1:] == (1140, 1200)
    assert wins[2][1] <= 700 < wins[2][2] and "20.0 mm" in wins[2][0]
    assert wins[3][1] <= 100 < wins[3][2]


@pytest.mark.parametrize(
    ("codec", "kind"),
    [("utf-16", "UTF-16"), ("utf-16-le", "UTF-16"), ("utf-16-be", "UTF-16"),
     ("utf-32", "UTF-32"), ("utf-32-le", "UTF-32")],
)  # fmt: skip
def test_wide_text_encodings_are_named(tmp_path, codec, kind):
    path = tmp_path / "wide.bvh"
    path.write_bytes(take().encode(codec))
    res = run_cli(path, "--out", tmp_path / "o", "--jobs", "1")
    assert res.returncode == 1
    assert f"FAILED  {path}: a {kind} text file" in res.stderr and "save it as UTF-8" in res.stderr
    assert "binary" not in res.stderr


def test_torture_run_messages_say_what_is_wrong(tmp_path):
    # the second torture run of issue 18: a broken --out link called "a file", one take given
    # twice "would both be written", --report and --plot on one new path "exists", and an
    # empty --bones meant the default without a word
    take = tmp_path / "a.bvh"
    shutil.copy(SAMPLES / "131_01.bvh", take)
    (tmp_path / "bl").symlink_to("nowhere")
    cases = [
        (["--out", tmp_path / "bl"], "is a broken symbolic link (to nowhere)"),
        ([take, "--out", tmp_path / "o"], "is given twice: give each take once"),
        (["--out", tmp_path / "o", "--plot", tmp_path / "p", "--report", tmp_path / "p"],
         "name the same path"),
        (["--out", tmp_path / "o", "--bones", ","], "names no bone"),
    ]  # fmt: skip
    for args, message in cases:
        r = run_cli(take, *args)
        assert r.returncode == 2 and message in r.stderr, (args, r.stderr)
        assert not (tmp_path / "o").exists() and not (tmp_path / "p").exists()


def test_a_take_error_names_the_take_once(tmp_path):
    take = tmp_path / "a.bvh"
    shutil.copy(SAMPLES / "131_01.bvh", take)
    r = run_cli(take, "--out", tmp_path / "o", "--bones", "Nope")
    assert r.returncode == 1 and f"FAILED  {take}: no joint named 'Nope'" in r.stderr, r.stderr
