"""Shared by the farm tests: the batch command, openjd-cli (from the .venv-farm that
``make venv-farm`` builds, or PATH), and comparing a farm run with a local one."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from tests.scratch import user_resources

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "sample_bvh"


def env() -> dict:
    e = dict(os.environ)
    e["BLENDER_USER_RESOURCES"] = user_resources()
    e["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [e.get("PYTHONPATH")])])
    return e


def run_cli(*args, timeout=600):
    return subprocess.run(
        [sys.executable, "-m", "mocap_clean", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env(),
        timeout=timeout,
    )


def openjd_path() -> str | None:
    own = ROOT / ".venv-farm" / "bin" / "openjd"
    return os.environ.get("MOCAP_CLEAN_OPENJD") or (
        str(own) if own.exists() else shutil.which("openjd")
    )


@pytest.fixture(scope="session")
def openjd():
    path = openjd_path()
    if not path:
        pytest.skip("openjd-cli is not installed: make venv-farm builds .venv-farm with it")

    def run(*args, timeout=900):
        return subprocess.run(
            [path, *map(str, args)],
            capture_output=True,
            text=True,
            cwd=tempfile.gettempdir(),
            env=env(),
            timeout=timeout,
        )

    return run


def comparable_report(path: Path, out: Path) -> dict:
    """A report without what differs between two runs of the same batch: the times, and the
    --out folder in the outputs' names."""
    report = json.loads(path.read_text())
    for e in report["takes"]:
        e.pop("seconds")
        e.pop("timing")
        if e["output"]:
            e["output"] = os.path.relpath(e["output"], out)
    return report


def tree(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (hidden ones too), by relative name."""
    return {
        str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }


def _start(args, log):
    return subprocess.Popen(
        [sys.executable, "-m", *args],
        stdout=log,
        stderr=subprocess.STDOUT,
        env=env(),
        start_new_session=True,
    )


def _stop(proc) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=30)


@pytest.fixture
def cluster(tmp_path):
    """A scheduler file; the scheduler and its two workers (each stops by itself when the
    other side has been gone for a while)."""
    sched_file = tmp_path / "scheduler.json"
    logs = tmp_path / "logs"
    logs.mkdir()
    procs = {}
    try:
        with open(logs / "scheduler.log", "w") as log:
            procs["scheduler"] = _start(
                [
                    "distributed.cli.dask_scheduler",
                    "--host",
                    "127.0.0.1",
                    "--port",
                    "0",
                    "--no-dashboard",
                    "--scheduler-file",
                    str(sched_file),
                    "--idle-timeout",
                    "600",
                ],
                log,
            )
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert sched_file.exists(), (logs / "scheduler.log").read_text()
        for name in ("w0", "w1"):
            with open(logs / f"{name}.log", "w") as log:
                procs[name] = _start(
                    [
                        "distributed.cli.dask_worker",
                        "--scheduler-file",
                        str(sched_file),
                        "--host",
                        "127.0.0.1",
                        "--nthreads",
                        "1",
                        "--no-nanny",
                        "--no-dashboard",
                        "--death-timeout",
                        "60",
                        "--name",
                        name,
                    ],
                    log,
                )
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            text = (logs / "scheduler.log").read_text()
            if text.count("Register worker") >= 2:
                break
            time.sleep(0.1)
        else:
            pytest.fail("the workers did not register: " + (logs / "scheduler.log").read_text())
        yield {"file": sched_file, "procs": procs, "logs": logs}
    finally:
        for proc in procs.values():
            _stop(proc)
