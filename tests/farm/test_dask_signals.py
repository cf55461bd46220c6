"""Signals on the Dask path (issue 18): Ctrl-C once or twice, SIGTERM and SIGHUP to the batch
process or its group leave only complete outputs (each byte for byte a local run's), a
whole JSON report, a clear message and the local path's exit code; nothing hangs, no
traceback is shown, and no take the run said was not written appears later (a task still
running on a worker when the run stopped publishes nothing)."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest

from .conftest import SAMPLES, env, tree

distributed = pytest.importorskip(
    "distributed",
    reason="the dask extra is not installed (make venv installs it: pip install -e '.[dask]')",
)

TAKES = ("a", "b", "c", "d", "e", "f")


@pytest.fixture(scope="module")
def local_outputs(tmp_path_factory) -> dict[str, bytes]:
    """Each take cleaned locally: what a complete output is, byte for byte."""
    tmp = tmp_path_factory.mktemp("local")
    shutil.copy(SAMPLES / "131_03.bvh", tmp / "take.bvh")
    res = subprocess.run(
        [sys.executable, "-m", "mocap_clean", str(tmp / "take.bvh"), "--out", str(tmp / "o"),
         "--bones", "all", "--jobs", "1"],
        capture_output=True, text=True, env=env(), timeout=600,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    return tree(tmp / "o")["take.bvh"]


def _idle(address: str) -> None:
    """Wait until no worker runs a task (a cancelled take's thread runs to its end)."""
    with distributed.Client(scheduler_file=address, timeout="60s") as client:
        while True:
            busy = client.run(lambda dask_worker: dask_worker.state.executing_count)
            if not any(busy.values()):
                return
            time.sleep(0.1)


CASES = {
    "sigint-once": ([signal.SIGINT], False, 130),
    "sigint-twice": ([signal.SIGINT, signal.SIGINT], False, 130),
    "sigterm": ([signal.SIGTERM], False, 143),
    "sigterm-group": ([signal.SIGTERM], True, 143),
    "sighup-group": ([signal.SIGHUP], True, 129),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_signal_on_the_dask_path_leaves_only_complete_files(
    tmp_path, cluster, local_outputs, case
):
    sigs, group, code = CASES[case]
    takes = tmp_path / "takes"
    takes.mkdir()
    for name in TAKES:
        shutil.copy(SAMPLES / "131_03.bvh", takes / f"{name}.bvh")
    out, report = tmp_path / "out", tmp_path / "report.json"
    p = subprocess.Popen(
        [sys.executable, "-m", "mocap_clean", str(takes), "--out", str(out), "--report",
         str(report), "--bones", "all", "--dask", str(cluster["file"])],
        stderr=subprocess.PIPE, text=True, env=env(), start_new_session=True, bufsize=1,
    )  # fmt: skip
    lines = []
    try:
        # the marker: the first take back from the cluster (the others are being cleaned)
        for line in p.stderr:
            lines.append(line)
            if line.startswith("[1/"):
                break
        for k, sig in enumerate(sigs):
            if group:
                os.killpg(p.pid, sig)
            else:
                p.send_signal(sig)
            if k + 1 < len(sigs):  # the second Ctrl-C once the first was acted on
                for line in p.stderr:
                    lines.append(line)
                    if line.startswith("stopping:"):
                        break
        lines += p.stderr.readlines()
        p.wait(timeout=600)  # a hang guard only
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    text = "".join(lines)
    assert p.returncode == code, text[-3000:]
    assert "Traceback" not in text and "ERROR" not in text, text[-3000:]
    assert "interrupted:" in text and "no partial files are left" in text, text[-3000:]
    written = sorted(os.listdir(out))
    said = text.split("interrupted: ", 1)[1].split(" of ", 1)[0]
    assert int(said) == len(written), (said, written)
    assert 1 <= len(written) < len(TAKES)
    # the report is whole JSON and says the same
    data = json.loads(report.read_text())
    assert data["interrupted"]["signal"] == signal.Signals(sigs[-1]).name
    assert sorted(os.path.basename(t) for t in data["interrupted"]["takes_written"]) == written
    # the workers' tasks have ended: nothing was published after the run stopped, and
    # nothing is left beside the outputs
    _idle(str(cluster["file"]))
    assert sorted(os.listdir(out)) == written
    assert all(content == local_outputs for content in tree(out).values())
    assert not any(p.name.startswith(".") for p in tmp_path.rglob("*")), list(tmp_path.rglob(".*"))
    for name in ("w0", "w1"):
        assert cluster["procs"][name].poll() is None  # the cluster's workers are still up
        log = (cluster["logs"] / f"{name}.log").read_text()
        assert "Traceback" not in log, log[-3000:]
