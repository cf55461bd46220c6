"""What the third torture run of issue 18 found still open on the batch side: a file cut
inside its last number, a leading-dash input name, an output path that is a folder, a
leniently read header, non-UTF-8 names in messages, a killed worker's blame, unbalanced
braces without a line, and a take's name said twice."""

from __future__ import annotations

import glob
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mocap_clean.take.bvh import read_bvh
from tests.cli.test_cli import ROOT, SAMPLES, run_cli
from tests.cli.test_cli_safety import _children, _cmdline, _many_takes, _start
from tests.scratch import user_resources

REAL = sorted(
    {*map(str, SAMPLES.glob("*.bvh")), *glob.glob("/work/shared/mocap/**/*.bvh", recursive=True)}
)


def test_clean_files_are_not_taken_for_cut_ones(tmp_path):
    # every real capture, as it is and without its final line break, reads without a warning
    assert len(REAL) >= 5
    for path in REAL:
        assert read_bvh(path).warnings == [], path
        raw = Path(path).read_bytes()
        bare = tmp_path / "bare.bvh"
        bare.write_bytes(raw.rstrip(b"\r\n"))
        assert read_bvh(bare).warnings == [], path


@pytest.mark.parametrize(
    ("cut", "fragment", "rows"),
    [("19.", "it ends in '.'", 994), ("19", "an integer where", 994),
     ("1", "an integer where", 994), ("-", "the last motion row is cut short", 993)],
)  # fmt: skip
def test_a_file_cut_inside_its_last_number_is_warned_about(tmp_path, cut, fragment, rows):
    # 131_01 drops trailing zeros (1 to 4 decimals): the old rule (one decimal count in the
    # last ten rows) never fired there, and a cut to "-" failed the take
    text = (SAMPLES / "131_01.bvh").read_text()
    src = tmp_path / "cut.bvh"
    src.write_text(text[: -len("19.734\n")] + cut)
    res = run_cli(src, "--out", tmp_path / "o", "--jobs", "1")
    assert res.returncode == 0, res.stderr
    warned = [ln for ln in res.stderr.splitlines() if "warning: line 1181: " in ln]
    assert len(warned) == 1 and fragment in warned[0], res.stderr
    assert len(read_bvh(tmp_path / "o" / "cut.bvh").data) == rows


def test_a_header_read_leniently_is_warned_about(tmp_path):
    # "Frames : 994" with the right count was read without a word
    text = (SAMPLES / "131_01.bvh").read_text()
    src = tmp_path / "spaced.bvh"
    src.write_text(
        text.replace("Frames: 994", "Frames : 994").replace("Frame Time:", "Frame Time :")
    )
    res = run_cli(src, "--out", tmp_path / "o", "--jobs", "1")
    assert res.returncode == 0, res.stderr
    warned = [ln for ln in res.stderr.splitlines() if "space before its colon" in ln]
    assert len(warned) == 2, res.stderr
    assert (
        "line 186: 'Frames : 994' has a space before its colon: read leniently as 'Frames: 994'"
        in warned[0]
    )
    assert (
        "line 187: 'Frame Time : .0083333' " in warned[1]
        and "as 'Frame Time: .0083333'" in warned[1]
    )
    out = (tmp_path / "o" / "spaced.bvh").read_text()
    assert out.split("MOTION")[0] == text.split("MOTION")[0]  # the hierarchy as it was


def _without(text: str, what: str, nth: int) -> str:
    """``text`` with its ``nth`` (0-based) occurrence of the character ``what`` removed."""
    at = -1
    for _ in range(nth + 1):
        at = text.index(what, at + 1)
    return text[:at] + text[at + 1 :]


def test_unbalanced_braces_are_named_by_line(tmp_path):
    text = (SAMPLES / "131_01.bvh").read_text()
    lines = text.splitlines()
    assert lines[28].strip() == "}" and lines[26].strip() == "{"  # LeftToe's End Site
    (tmp_path / "missing.bvh").write_text(_without(text, "}", 0))  # line 29's '}' gone
    (tmp_path / "extra.bvh").write_text(text.replace("MOTION", "}\nMOTION", 1))
    res = run_cli(tmp_path / "missing.bvh", tmp_path / "extra.bvh", "--out", tmp_path / "o")
    assert res.returncode == 1, res.stderr
    assert (
        f"FAILED  {tmp_path / 'missing.bvh'}: line 185: MOTION, but the hierarchy's braces are "
        "unbalanced: the '{' on line 3 (joint Hips) is never closed; the '}' on line 30 is "
        "indented unlike the '{' it closes (line 27): is a '}' missing before it?"
    ) in res.stderr, res.stderr
    assert f"FAILED  {tmp_path / 'extra.bvh'}: line 185: unbalanced '}}': it closes no '{{'" in (
        res.stderr
    )


def test_an_input_name_beginning_with_a_dash_says_how_to_give_it(tmp_path):
    shutil.copy(SAMPLES / "131_01.bvh", tmp_path / "-take.bvh")
    res = run_cli("-take.bvh", "--out", "o", cwd=tmp_path)
    assert res.returncode == 2
    assert (
        "-take.bvh begins with '-' and would be read as a flag: give it after -- "
        "(... -- -take.bvh) or as ./-take.bvh"
    ) in res.stderr, res.stderr
    assert not (tmp_path / "o").exists()
    for args in (["--out", "o", "--", "-take.bvh"], ["./-take.bvh", "--out", "o2"]):
        res = run_cli(*args, cwd=tmp_path)  # both ways the message gives work
        assert res.returncode == 0, res.stderr
    assert (tmp_path / "o" / "-take.bvh").exists() and (tmp_path / "o2" / "-take.bvh").exists()


@pytest.mark.parametrize("overwrite", [[], ["--overwrite"]])
def test_an_output_path_that_is_a_folder_is_refused_up_front(tmp_path, overwrite):
    # was a per-take "exists" (or, with --overwrite, an OS error) after the others ran
    for name in ("a.bvh", "b.bvh"):
        shutil.copy(SAMPLES / "131_01.bvh", tmp_path / name)
    (tmp_path / "o" / "b.bvh").mkdir(parents=True)
    res = run_cli(tmp_path / "a.bvh", tmp_path / "b.bvh", "--out", tmp_path / "o", *overwrite)
    assert res.returncode == 2, res.stderr
    assert (
        f"error: {tmp_path / 'b.bvh'}: its output {tmp_path / 'o' / 'b.bvh'} is a folder: a "
        "take cannot replace it (not even with --overwrite)"
    ) in res.stderr, res.stderr
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["b.bvh"]  # nothing written


def test_a_take_error_through_blender_names_the_take_once(tmp_path):
    pytest.importorskip("bpy")
    take = tmp_path / "a.bvh"
    shutil.copy(SAMPLES / "131_01.bvh", take)
    args = ["--out", tmp_path / "o", "--format", "fbx", "--jobs", "1"]
    res = run_cli(take, *args, "--bones", "Nope")  # was "a.bvh: a: no bone named Nope"
    assert res.returncode == 1, res.stderr
    assert f"FAILED  {take}: no bone named 'Nope'; " in res.stderr, res.stderr
    res = run_cli(take, *args, "--bones", "Hips", "--lock-feet")
    assert res.returncode == 1 and f"FAILED  {take}: Lock Feet moves the legs" in res.stderr


def _run_bytes(*args: bytes, cwd: Path) -> tuple[int, str]:
    """The command with arguments as a Latin-1 terminal passes them; stderr as UTF-8."""
    env = dict(os.environ, BLENDER_USER_RESOURCES=user_resources())  # removed at exit
    env["PYTHONIOENCODING"] = "utf-8"
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    res = subprocess.run(
        [os.fsencode(sys.executable), b"-m", b"mocap_clean", *args],
        capture_output=True,
        cwd=cwd,
        env=env,
    )
    return res.returncode, res.stderr.decode("utf-8")


def test_latin1_names_are_shown_as_letters_and_kept_as_bytes(tmp_path):
    # a joint and a file named in Latin-1 (0xE9: é): messages printed '\udce9', and the
    # joint given as --bones from such a terminal was not found
    text = (SAMPLES / "131_01.bvh").read_text().replace("JOINT LeftHip", "JOINT Hanch\xe9", 1)
    name = b"prise_\xe9t\xe9.bvh"
    (tmp_path / os.fsdecode(name)).write_bytes(text.encode("latin-1"))
    code, err = _run_bytes(
        name, b"--out", b"o", b"--bones", b"Hanch\xe9", b"--jobs", b"1", cwd=tmp_path
    )
    assert code == 0, err
    assert "ok      prise_été.bvh -> o/prise_été.bvh:" in err and "(Hanché)" in err, err
    assert "\\udc" not in err
    out = tmp_path / "o" / os.fsdecode(name)  # the output keeps the input's name, byte for byte
    assert os.fsencode(out.name) == name and b"JOINT Hanch\xe9\n" in out.read_bytes()
    code, err = _run_bytes(b"\xe9.bvh", name, b"--out", b"o2", b"--bones", b"N\xe9", cwd=tmp_path)
    assert code == 1 and "FAILED  é.bvh: no such file or folder" in err, err
    assert "FAILED  prise_été.bvh: no joint named 'Né'" in err and "\\udc" not in err, err


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_a_killed_worker_fails_only_the_take_it_was_cleaning(tmp_path, reference_output, sig):
    # both running takes were failed; the other worker's take is now cleaned again. SIGTERM
    # (issue 18): the worker exits as the pool then stops the other, and both takes failed
    _many_takes(tmp_path / "in", 12)
    out = tmp_path / "o"
    proc = _start(tmp_path / "in", "--out", out, "--jobs", "2", group=True)
    deadline = time.time() + 120
    victim = None
    while victim is None and time.time() < deadline:
        assert proc.poll() is None, proc.communicate()
        workers = [k for k in _children(proc.pid) if "spawn_main" in _cmdline(k)]
        names = os.listdir(out) if out.exists() else []
        # a worker's temporary file: that worker is cleaning that take now
        victim = next(((pid, n) for n in names for pid in workers if f".partial{pid}." in n), None)
        time.sleep(0.002)
    assert victim is not None, "no take seen being written"
    pid, partial = victim
    take = partial[1:].split(".partial")[0] + ".bvh"
    os.kill(pid, sig)
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 1, err
    failed = [ln for ln in err.splitlines() if ln.startswith("FAILED")]
    assert len(failed) == 1, err
    assert failed[0].startswith(f"FAILED  {tmp_path / 'in' / take}: a worker process died"), err
    files = sorted(out.iterdir())
    assert sorted(p.name for p in files) == sorted(
        f"take_{i:02d}.bvh" for i in range(12) if f"take_{i:02d}.bvh" != take
    )
    assert all(p.read_bytes() == reference_output for p in files)


def test_report_writes_non_utf8_names_as_letters_and_bytes(tmp_path):
    # issue 18: the report wrote '\udce9' (a lone surrogate: other readers refuse or garble
    # it); now the letters the bytes stand for, and the exact bytes in hex to open the file
    name = b"prise_\xe9t\xe9.bvh"
    (tmp_path / os.fsdecode(name)).write_bytes((SAMPLES / "131_01.bvh").read_bytes())
    code, err = _run_bytes(
        name, b"\xe9.bvh", b"--out", b"o", b"--report", b"r.json", b"--jobs", b"1", cwd=tmp_path
    )
    assert code == 1, err  # the second take does not exist
    raw = (tmp_path / "r.json").read_bytes()
    assert b"\\udc" not in raw
    ok, missing = json.loads(raw.decode("utf-8"))["takes"]
    assert ok["input"] == "prise_été.bvh" and ok["output"] == os.path.join("o", "prise_été.bvh")
    assert bytes.fromhex(ok["input_bytes"]) == name
    assert bytes.fromhex(ok["output_bytes"]) == os.path.join(b"o", name)
    assert (tmp_path / os.fsdecode(bytes.fromhex(ok["output_bytes"]))).is_file()
    assert missing["input"] == "é.bvh" and bytes.fromhex(missing["input_bytes"]) == b"\xe9.bvh"
    assert "é.bvh" in missing["error"] or "no such file" in missing["error"]
    # a UTF-8 name is written as it is, without a bytes field
    (tmp_path / "plain.bvh").write_bytes((SAMPLES / "131_01.bvh").read_bytes())
    code, err = _run_bytes(b"plain.bvh", b"--out", b"o3", b"--report", b"r3.json", cwd=tmp_path)
    (entry,) = json.loads((tmp_path / "r3.json").read_text("utf-8"))["takes"]
    assert code == 0 and entry["input"] == "plain.bvh" and "input_bytes" not in entry
