"""The batch on a real Dask cluster: a scheduler and two worker processes on the loopback
interface, one of them killed while the batch runs."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time

import pytest

from tests.cli.test_cli import _broken_takes

from .conftest import SAMPLES, comparable_report, env, tree

pytest.importorskip(
    "distributed",
    reason="the dask extra is not installed (make venv installs it: pip install -e '.[dask]')",
)


def test_a_killed_worker_loses_nothing(tmp_path, cluster):
    takes = tmp_path / "takes"
    takes.mkdir()
    for name in ("131_01", "05_20-mb", "131_03", "eyesjapan_sample", "scaled_131_01"):
        shutil.copy(SAMPLES / f"{name}.bvh", takes / f"{name}.bvh")
    broken = _broken_takes(takes)
    flags = ["--bones", "all"]  # a few seconds a take: time to kill a worker in the middle
    base = [sys.executable, "-m", "mocap_clean", str(takes), *flags]
    local = subprocess.run(
        [*base, "--out", tmp_path / "local", "--report", tmp_path / "local.json", "--jobs", "1"],
        capture_output=True,
        text=True,
        env=env(),
        timeout=600,
    )
    assert local.returncode == 1, local.stderr
    out = tmp_path / "dask"
    batch = subprocess.Popen(
        [*base, "--out", out, "--report", tmp_path / "dask.json", "--dask", cluster["file"]],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env(),
    )
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and not (
            out.exists() and any(p.suffix == ".bvh" for p in out.iterdir())
        ):
            time.sleep(0.02)
        killed = cluster["procs"]["w0"]
        assert killed.poll() is None
        killed.send_signal(signal.SIGKILL)  # while both workers are cleaning a take
        _, stderr = batch.communicate(timeout=600)
    finally:
        if batch.poll() is None:
            batch.kill()
            batch.wait()
    assert killed.wait(timeout=30) == -signal.SIGKILL
    assert batch.returncode == 1, stderr  # the broken takes, as locally
    # every output byte for byte a local run's, nothing half-written or left over
    assert tree(out) == tree(tmp_path / "local")
    assert comparable_report(tmp_path / "dask.json", out) == comparable_report(
        tmp_path / "local.json", tmp_path / "local"
    )
    # the takes were cleaned in the workers, and the progress said so
    progress = [line for line in stderr.splitlines() if line.startswith("[")]
    n = 5 + len(broken)
    assert len(progress) == n and progress[-1].startswith(f"[{n}/{n}]")
    workers = {line.rsplit("(on ", 1)[1].rstrip(")") for line in progress}
    assert workers and all(w.startswith("tcp://127.0.0.1:") for w in workers)
    assert f"{n} takes sent to the Dask cluster" in stderr and "(2 workers)" in stderr
    sched_log = (cluster["logs"] / "scheduler.log").read_text()
    assert "name: w0 (stimulus_id='handle-worker-cleanup" in sched_log  # it saw w0 die


def test_an_unreachable_scheduler_is_a_clear_error(tmp_path):
    import socket

    with socket.socket() as s:  # a loopback port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.monotonic()
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "mocap_clean",
            str(SAMPLES / "131_01.bvh"),
            "--out",
            str(tmp_path / "out"),
            "--dask",
            f"tcp://127.0.0.1:{port}",
        ],
        capture_output=True,
        text=True,
        env=env(),
        timeout=120,
    )
    assert res.returncode == 2, res.stderr
    assert "cannot reach the Dask scheduler" in res.stderr and time.monotonic() - t0 < 60
    assert not (tmp_path / "out").exists() or not os.listdir(tmp_path / "out")
