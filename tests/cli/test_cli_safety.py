"""The batch command never loses data: inputs are never overwritten (symbolic links followed),
two takes never share an output, outputs are created exclusively, workers die with their
parent, special files are refused, and Ctrl-C stops cleanly (issue 10)."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mocap_clean.batch.files import publish
from mocap_clean.take.pipeline import TakeError
from tests.cli.test_cli import ROOT, SAMPLES, run_cli
from tests.scratch import user_resources

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX process control")


def _start(*args, group: bool = False) -> subprocess.Popen:
    """The command in a process of its own (``group``: in a session of its own, as a shell
    runs it, so that a signal can be sent to its whole process group)."""
    env = dict(os.environ)
    env["BLENDER_USER_RESOURCES"] = user_resources()
    return subprocess.Popen(
        [sys.executable, "-m", "mocap_clean", *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        env=env,
        start_new_session=group,
    )


def _many_takes(folder: Path, count: int, src: Path = SAMPLES / "05_20-mb.bvh") -> list[Path]:
    folder.mkdir()
    out = []
    for i in range(count):
        p = folder / f"take_{i:02d}.bvh"
        shutil.copy(src, p)
        out.append(p)
    return out


def test_out_through_a_symlink_to_the_inputs_never_replaces_them(tmp_path):
    takes = tmp_path / "takes"
    takes.mkdir()
    shutil.copy(SAMPLES / "131_01.bvh", takes / "131_01.bvh")
    before = (takes / "131_01.bvh").read_bytes()
    (tmp_path / "link").symlink_to(takes, target_is_directory=True)
    res = run_cli(takes, "--out", tmp_path / "link", "--overwrite", "--jobs", "1")
    assert res.returncode == 2, res.stderr
    assert "is the input" in res.stderr and "nothing was cleaned" in res.stderr
    assert (takes / "131_01.bvh").read_bytes() == before


@pytest.mark.parametrize("extra", [[], ["--overwrite", "--jobs", "1"]])
def test_two_inputs_with_one_name_are_refused_before_anything_is_written(tmp_path, extra):
    for sub in ("a", "b"):
        (tmp_path / sub).mkdir()
    shutil.copy(SAMPLES / "131_01.bvh", tmp_path / "a" / "take.bvh")
    shutil.copy(SAMPLES / "05_20-mb.bvh", tmp_path / "b" / "take.bvh")
    out = tmp_path / "o"
    res = run_cli(tmp_path / "a" / "take.bvh", tmp_path / "b" / "take.bvh", "--out", out, *extra)
    assert res.returncode == 2, res.stderr
    assert "would both be written to" in res.stderr
    assert not out.exists() or not list(out.iterdir())
    # their folders keep the structure under --out: no collision
    res = run_cli(tmp_path / "a", tmp_path / "b", "--out", out, "--jobs", "1")
    assert res.returncode == 2  # both folders hold take.bvh at the top: still the same output
    res = run_cli(tmp_path, "--recursive", "--out", out, "--jobs", "1")
    assert res.returncode == 0, res.stderr
    assert (out / "a" / "take.bvh").is_file() and (out / "b" / "take.bvh").is_file()


def test_outputs_are_created_exclusively(tmp_path):
    tmp = tmp_path / ".t.partial.bvh"
    dst = tmp_path / "t.bvh"
    dst.write_text("the other run's result")
    tmp.write_text("ours")
    with pytest.raises(TakeError, match="exists"):
        publish(str(tmp), str(dst), overwrite=False)
    assert dst.read_text() == "the other run's result"
    assert not (tmp_path / "new.bvh").exists()  # nothing else written
    publish(str(tmp), str(tmp_path / "new.bvh"), overwrite=False)
    assert (tmp_path / "new.bvh").read_text() == "ours" and not tmp.exists()


def test_two_runs_on_one_output_cannot_both_succeed(tmp_path):
    src = SAMPLES / "94_01.bvh" if (SAMPLES / "94_01.bvh").exists() else SAMPLES / "05_20-mb.bvh"
    runs = [_start(src, "--out", tmp_path / "o", "--jobs", "1") for _ in range(2)]
    codes = sorted(p.wait(timeout=120) for p in runs)
    assert codes == [0, 1]
    assert len(list((tmp_path / "o").iterdir())) == 1  # no partial file left behind


def _children(pid: int) -> list[int]:
    kids = []
    for status in Path("/proc").glob("[0-9]*/status"):
        try:
            text = status.read_text()
        except OSError:
            continue
        ppid = next((ln.split()[1] for ln in text.splitlines() if ln.startswith("PPid:")), "")
        if ppid == str(pid):
            kids.append(int(status.parent.name))
    return kids


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs /proc")
def test_workers_die_with_their_parent(tmp_path):
    _many_takes(tmp_path / "in", 16)
    out = tmp_path / "o"
    proc = _start(tmp_path / "in", "--out", out, "--jobs", "2")
    deadline = time.time() + 60
    workers: list[int] = []
    while time.time() < deadline and len(workers) < 2:
        workers = [k for k in _children(proc.pid) if "spawn_main" in _cmdline(k)]
        time.sleep(0.1)
    assert len(workers) == 2, "no workers seen"
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    deadline = time.time() + 15
    while time.time() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.1)
    assert not any(_alive(w) for w in workers)
    written = sorted(p.name for p in out.iterdir()) if out.exists() else []
    time.sleep(1.0)
    assert (sorted(p.name for p in out.iterdir()) if out.exists() else []) == written
    assert not [n for n in written if ".partial" in n]


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_text().replace("\0", " ")
    except OSError:
        return ""


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    return "State:\tZ" not in state


def test_special_files_and_symlink_loops_are_refused(tmp_path):
    fifo = tmp_path / "pipe.bvh"
    os.mkfifo(fifo)
    loop = tmp_path / "loop.bvh"
    loop.symlink_to(loop)
    res = subprocess.run(
        [sys.executable, "-m", "mocap_clean", str(fifo), str(loop), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=60,  # a FIFO used to hang forever
        cwd=ROOT,
    )
    assert res.returncode == 1
    assert "not a regular file (a FIFO)" in res.stderr
    assert "symbolic link loop" in res.stderr


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_ctrl_c_stops_cleanly(tmp_path, jobs):
    _many_takes(tmp_path / "in", 24)
    out = tmp_path / "o"
    proc = _start(tmp_path / "in", "--out", out, "--jobs", jobs)
    _wait_for_an_output(proc, out)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted:" in err and "Traceback" not in err
    assert not [p for p in out.iterdir() if ".partial" in p.name]


def _in_and_out(tmp_path: Path) -> tuple[Path, Path, Path]:
    """in/take.bvh (the run's input), in/other.bvh (not in the run), out/take.bvh (an
    output of an earlier run)."""
    (tmp_path / "in").mkdir()
    (tmp_path / "out").mkdir()
    shutil.copy(SAMPLES / "131_01.bvh", tmp_path / "in" / "take.bvh")
    shutil.copy(SAMPLES / "05_20-mb.bvh", tmp_path / "in" / "other.bvh")
    (tmp_path / "out" / "take.bvh").write_text("an earlier run's output")
    (tmp_path / "link.bvh").symlink_to(tmp_path / "in" / "take.bvh")
    return tmp_path / "in" / "take.bvh", tmp_path / "in" / "other.bvh", tmp_path / "out"


@pytest.mark.parametrize(
    ("report", "extra", "fragment"),
    [
        ("in/take.bvh", ["--overwrite"], "is the input"),
        ("link.bvh", ["--overwrite"], "is the input"),  # through a symbolic link
        ("out/take.bvh", ["--overwrite"], "is the output"),
        ("in/other.bvh", [], "exists (use --overwrite"),
        ("plots/take_Hips.png", ["--overwrite", "--plot", "plots"], "name of a --plot picture"),
    ],
)
def test_the_report_never_replaces_a_take_or_an_existing_file(tmp_path, report, extra, fragment):
    src, _, out = _in_and_out(tmp_path)
    files = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    extra = [str(tmp_path / e) if e == "plots" else e for e in extra]
    res = run_cli(src, "--out", out, "--report", tmp_path / report, "--jobs", "1", *extra)
    assert res.returncode == 2, res.stderr
    assert fragment in res.stderr and "nothing was cleaned" in res.stderr
    assert {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()} == files


def test_existing_plots_are_refused_up_front_without_overwrite(tmp_path):
    pytest.importorskip("matplotlib")
    src, _, out = _in_and_out(tmp_path)
    (out / "take.bvh").unlink()
    plots = tmp_path / "plots"
    plots.mkdir()
    (plots / "take_Hips.png").write_bytes(b"an earlier plot")
    res = run_cli(src, "--out", out, "--plot", plots, "--jobs", "1")
    assert res.returncode == 2, res.stderr
    assert f"--plot: {plots / 'take_Hips.png'} exists" in res.stderr
    assert (plots / "take_Hips.png").read_bytes() == b"an earlier plot"
    assert not (out / "take.bvh").exists()
    res = run_cli(src, "--out", out, "--plot", plots, "--jobs", "1", "--overwrite")
    assert res.returncode == 0, res.stderr
    assert (plots / "take_Hips.png").read_bytes()[:4] == b"\x89PNG"
    assert sorted(p.name for p in plots.iterdir()) == ["take_Hips.png"]


def test_a_plot_through_a_symbolic_link_replaces_the_link_not_its_target(tmp_path):
    pytest.importorskip("matplotlib")
    src, other, out = _in_and_out(tmp_path)
    (out / "take.bvh").unlink()
    plots = tmp_path / "plots"
    plots.mkdir()
    (plots / "take_Hips.png").symlink_to(other)
    before = other.read_bytes()
    res = run_cli(src, "--out", out, "--plot", plots, "--jobs", "1", "--overwrite")
    assert res.returncode == 0, res.stderr
    assert other.read_bytes() == before
    assert not (plots / "take_Hips.png").is_symlink()


@pytest.mark.parametrize("flag", ["--out", "--report", "--plot"])
def test_empty_file_and_folder_names_are_usage_errors(tmp_path, flag):
    args = {"--out": tmp_path / "o"}
    args[flag] = ""
    flat = [str(a) for kv in args.items() for a in kv]
    res = run_cli(SAMPLES / "131_01.bvh", *flat, "--jobs", "1", cwd=tmp_path)
    assert res.returncode == 2, res.stderr
    assert f"{flag} is empty" in res.stderr
    assert list(tmp_path.iterdir()) == [] or not any(tmp_path.rglob("*.bvh"))


def _in_session(sid: int) -> list[int]:
    """The live (not zombie) processes of session ``sid``."""
    alive = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if fields[0] != "Z" and fields[3] == str(sid):
            alive.append(int(stat.parent.name))
    return alive


def _wait_for_an_output(proc, out: Path) -> None:
    """Until a take's file (partial or whole) is in ``out``: the run has started. (The
    check that --out can be written to leaves a short-lived ``.mocap_clean_check_`` file
    there before the run installs its signal handlers: not a sign of the run.)"""

    def started() -> bool:
        names = [p.name for p in out.iterdir()] if out.exists() else []
        return any(not n.startswith(".mocap_clean_check_") for n in names)

    deadline = time.time() + 60
    while time.time() < deadline and not started():
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.02)


def _check_stopped(proc, err: str, out: Path, code: int, reference: bytes) -> None:
    """Exit ``code``, no traceback, no partial file, every output complete and counted, and
    no process of the run left."""
    assert proc.returncode == code, err
    assert "Traceback" not in err and "Error" not in err, err
    files = sorted(out.iterdir()) if out.exists() else []
    assert not [p for p in files if ".partial" in p.name], files
    assert all(p.read_bytes() == reference for p in files)
    said = int(err.split("interrupted: ")[1].split(" of ")[0])
    assert said == len(files), err
    deadline = time.time() + 15
    while time.time() < deadline and _in_session(proc.pid):
        time.sleep(0.1)
    assert not _in_session(proc.pid)


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
@pytest.mark.parametrize(
    ("name", "jobs", "to_group"),
    [("SIGTERM", "1", False), ("SIGTERM", "2", False), ("SIGTERM", "2", True),
     ("SIGHUP", "2", True)],
)  # fmt: skip
def test_sigterm_and_sighup_leave_only_complete_files(
    tmp_path, reference_output, name, jobs, to_group
):
    _many_takes(tmp_path / "in", 16)
    out = tmp_path / "o"
    proc = _start(tmp_path / "in", "--out", out, "--jobs", jobs, group=True)
    _wait_for_an_output(proc, out)
    sig = getattr(signal, name)
    os.killpg(proc.pid, sig) if to_group else proc.send_signal(sig)  # a closed terminal: group
    _, err = proc.communicate(timeout=60)
    _check_stopped(proc, err, out, 128 + sig, reference_output)
    # and a later folder run over --out picks up nothing but complete takes
    again = run_cli(out, "--out", tmp_path / "again", "--jobs", "1")
    assert "partial" not in again.stderr


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
@pytest.mark.parametrize("repeat", [1, 12])  # 12: the second Ctrl-C while takes are cleaned
def test_ctrl_c_twice_stops_the_workers_at_once(tmp_path, repeat):
    head, motion = (SAMPLES / "05_20-mb.bvh").read_text().split("MOTION", 1)
    rows = motion.strip("\n").split("\n")[2:] * repeat
    long = tmp_path / "long.bvh"
    long.write_text(
        head + f"MOTION\nFrames: {len(rows)}\nFrame Time: 0.0083333\n" + "\n".join(rows)
    )
    assert run_cli(long, "--out", tmp_path / "ref", "--jobs", "1").returncode == 0
    _many_takes(tmp_path / "in", 16, long)
    out = tmp_path / "o"
    proc = _start(tmp_path / "in", "--out", out, "--jobs", "2", group=True)
    _wait_for_an_output(proc, out)
    os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C in a terminal: the whole foreground group
    time.sleep(0.3)
    os.killpg(proc.pid, signal.SIGINT)
    t0 = time.time()
    _, err = proc.communicate(timeout=30)  # it used to hang after "interrupted"
    assert time.time() - t0 < 10
    _check_stopped(proc, err, out, 130, (tmp_path / "ref" / "long.bvh").read_bytes())
    if repeat > 1:  # the first Ctrl-C said what it waits for
        assert "stopping: finishing the 2 takes being cleaned (Ctrl-C again" in err, err


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
@pytest.mark.parametrize("delay", [0.05, 0.2])
def test_ctrl_c_while_the_workers_start_prints_no_traceback(tmp_path, reference_output, delay):
    _many_takes(tmp_path / "in", 16)
    out = tmp_path / "o"
    proc = _start(tmp_path / "in", "--out", out, "--jobs", "2", group=True)
    deadline = time.time() + 60
    while time.time() < deadline and not [
        k for k in _children(proc.pid) if "spawn_main" in _cmdline(k)
    ]:
        time.sleep(0.005)
    time.sleep(delay)
    os.killpg(proc.pid, signal.SIGINT)  # the workers are still importing
    _, err = proc.communicate(timeout=60)
    _check_stopped(proc, err, out, 130, reference_output)


def test_what_a_folder_or_a_pattern_holds_besides_takes_is_reported(tmp_path):
    takes = tmp_path / "in"
    takes.mkdir()
    shutil.copy(SAMPLES / "131_01.bvh", takes / "good.bvh")
    (takes / ".good.partial4242.bvh").write_text("half a take of an interrupted run")
    (takes / "broken.bvh").symlink_to(tmp_path / "gone.bvh")
    (takes / "loop.bvh").symlink_to(takes / "loop.bvh")
    os.mkfifo(takes / "pipe.bvh")
    (takes / "notes.txt").write_text("not a take by its name: passed over")
    expected = {
        ".good.partial4242.bvh": "a temporary file left by an interrupted run",
        "broken.bvh": "a broken symbolic link",
        "loop.bvh": "a symbolic link loop",
        "pipe.bvh": "not a regular file (a FIFO)",
    }
    for inputs in ([takes], [takes / "*.bvh"], [takes / "*"]):
        out = tmp_path / f"o{len(list(tmp_path.iterdir()))}"
        res = subprocess.run(
            [sys.executable, "-m", "mocap_clean", *map(str, inputs), "--out", str(out),
             "--jobs", "1"],
            capture_output=True, text=True, timeout=60, cwd=ROOT,
        )  # fmt: skip
        assert res.returncode == 1, res.stderr
        assert sorted(p.name for p in out.iterdir()) == ["good.bvh"]
        # a pattern's '*' passes over hidden files, as the shell's does
        shown = {k: v for k, v in expected.items() if inputs == [takes] or k[0] != "."}
        for name, why in shown.items():
            assert f"FAILED  {takes / name}: {why}" in res.stderr, (inputs, res.stderr)
        assert "partial" not in res.stderr or inputs == [takes]
        assert "notes.txt" not in res.stderr
        assert f"1 of {len(shown) + 1} takes cleaned" in res.stderr


def test_a_pattern_that_matches_no_take_file_is_not_a_success(tmp_path):
    (tmp_path / "takes_a").mkdir()
    os.mkfifo(tmp_path / "pipe")
    for pattern, why in (
        ("takes_*", "matches only folders"),
        ("pip?", "matches no .bvh, .fbx or .blend file"),
    ):
        res = run_cli(tmp_path / pattern, "--out", tmp_path / "o", "--jobs", "1")
        assert res.returncode != 0, res.stderr
        assert why in res.stderr and "0 of 0" not in res.stderr, res.stderr


def test_an_existing_name_with_glob_characters_is_that_file(tmp_path):
    shutil.copy(SAMPLES / "131_01.bvh", tmp_path / "take[1].bvh")
    shutil.copy(SAMPLES / "05_20-mb.bvh", tmp_path / "take1.bvh")  # what the pattern matches
    res = run_cli(tmp_path / "take[1].bvh", "--out", tmp_path / "o", "--jobs", "1")
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["take[1].bvh"]


def test_a_full_disk_while_writing_the_report_leaves_the_old_report_whole(
    tmp_path, monkeypatch, capsys
):
    import errno
    import json

    from mocap_clean import cli

    report = tmp_path / "r.json"
    report.write_text('{"takes": []}')
    real_dump = json.dump

    def dump_then_fill_the_disk(obj, f, **kw):
        real_dump(obj, f, **kw)
        f.flush()
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(cli.json, "dump", dump_then_fill_the_disk)
    args = [str(SAMPLES / "131_01.bvh"), "--out", str(tmp_path / "o"), "--jobs", "1"]
    code = cli.main([*args, "--report", str(report), "--overwrite"])
    err = capsys.readouterr().err
    assert code == 1
    assert f"cannot write the report {report}: No space left on device\n" in err
    assert ".partial" not in err  # the temporary name is no business of the user's
    assert json.loads(report.read_text()) == {"takes": []}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o", "r.json"]


@pytest.mark.parametrize("named", [False, True])
def test_os_errors_name_the_output_never_its_temporary_file(tmp_path, monkeypatch, capsys, named):
    import errno

    from mocap_clean import cli
    from mocap_clean.batch import bvh_takes

    def full_disk(bvh, columns, path, *_rows):
        with open(path, "w") as f:
            f.write("half a take")
        # a failed write names no file; a failed open names the one it opened
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), *([str(path)] if named else []))

    monkeypatch.setattr(bvh_takes, "write_bvh", full_disk)
    out = tmp_path / "o"
    code = cli.main([str(SAMPLES / "131_01.bvh"), "--out", str(out), "--jobs", "1"])
    err = capsys.readouterr().err
    assert code == 1
    assert f"{out / '131_01.bvh'}: No space left on device" in err, err
    assert ".partial" not in err and list(out.iterdir()) == []


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_a_worker_killed_alone_fails_its_take_and_the_run_goes_on(tmp_path, reference_output):
    _many_takes(tmp_path / "in", 12)
    out = tmp_path / "o"
    proc = _start(tmp_path / "in", "--out", out, "--jobs", "2", group=True)
    _wait_for_an_output(proc, out)
    workers = [k for k in _children(proc.pid) if "spawn_main" in _cmdline(k)]
    assert workers
    os.kill(workers[0], signal.SIGKILL)  # the out-of-memory killer's way
    _, err = proc.communicate(timeout=120)
    assert "Traceback" not in err, err
    files = sorted(out.iterdir())
    assert not [p for p in files if ".partial" in p.name], files
    assert all(p.read_bytes() == reference_output for p in files)
    # its own take fails (none if it was killed between two: the others are cleaned again;
    # test_cli_round3 kills one while it writes a take)
    failed = err.count("FAILED")
    assert failed <= 1 and len(files) == 12 - failed, err
    assert proc.returncode == (1 if failed else 0), err
    assert ("a worker process died" in err) == bool(failed), err


def test_the_default_jobs_fit_the_free_memory(tmp_path, monkeypatch):
    from mocap_clean.batch import jobs
    from mocap_clean.batch.jobs import available_memory, default_jobs

    big = []
    for name in ("a.bvh", "b.bvh", "c.bvh"):
        with open(tmp_path / name, "wb") as f:
            f.truncate(10**9)  # 1 GB each (sparse): up to 3 GB to clean one (issue 18's budget)
        big.append({"input": str(tmp_path / name)})
    gb = 10**9
    one = jobs.MEMORY_PER_FILE_BYTE * gb + jobs.WORKER_BASE_BYTES  # a worker's budget
    assert jobs.MEMORY_PER_FILE_BYTE <= 3
    assert default_jobs(big, cpus=8, memory=2 * one - 1) == 1
    assert default_jobs(big, cpus=8, memory=2 * one) == 2
    assert default_jobs(big, cpus=8, memory=3 * one - 1) == 2
    assert default_jobs(big, cpus=8, memory=64 * gb) == 3  # no more than there are takes
    assert default_jobs(big, cpus=2, memory=64 * gb) == 2
    assert default_jobs(big, cpus=8, memory=1 * gb) == 1  # always one
    # --lock-feet's lock works in windows too (core.feet_chunks): the same 3x budget
    locked = [{**j, "lock_feet": True} for j in big]
    lock_one = jobs.MEMORY_PER_FILE_BYTE_LOCK * gb + jobs.WORKER_BASE_BYTES
    assert jobs.MEMORY_PER_FILE_BYTE_LOCK <= 3
    assert default_jobs(locked, cpus=8, memory=2 * lock_one - 1) == 1
    assert default_jobs(locked, cpus=8, memory=2 * lock_one) == 2
    monkeypatch.setattr(jobs, "available_memory", lambda: None)
    assert default_jobs(big, cpus=4) == 3  # unknown memory: the CPUs
    monkeypatch.setattr(jobs, "available_memory", lambda: 2 * one - 1)
    assert default_jobs(big, cpus=4) == 1  # the system's free memory when none is given
    monkeypatch.undo()
    small = [{"input": str(SAMPLES / "131_01.bvh")}] * 6
    assert default_jobs(small, cpus=4, memory=8 * gb) == 4
    assert available_memory() is None or available_memory() > 0
