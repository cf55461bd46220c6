"""Peak memory of the batch command against the take's file size (issue 18: the budget is
3 times the file per worker).

    .venv/bin/python bench/memory.py
    MOCAP_CLEAN_BENCH_QUICK=1 .venv/bin/python bench/memory.py   # smoke: 3,000 frames

Builds a long take from sample_bvh/05_20-mb.bvh (96 channels; 100,000 frames, a 72 MB file)
and a 200-frame one from the same rows, and runs ``python -m mocap_clean TAKE --out OUT
--jobs 1`` on each, without and with ``--bones all`` (and ``--lock-feet``), each in a fresh process whose peak
resident memory is read from ``getrusage``. The ratio is (peak of the long take - peak of the
short one) / the long take's file size: the interpreter and libraries, the same for both
runs of one kind, cancel out. Writes bench/out/memory.md (bench/results/ with --publish).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchlib import QUICK, SAMPLES, publish, quick  # noqa: E402

_PEAK = (
    "import resource, subprocess, sys\n"
    "r = subprocess.run([sys.executable, '-m', 'mocap_clean', *sys.argv[1:]])\n"
    "print(r.returncode, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)\n"
)


def peak_bytes(take: Path, out: Path, extra: list[str]) -> int:
    """Peak resident memory of one run of the command on ``take``, bytes (Linux: kB)."""
    res = subprocess.run(
        [sys.executable, "-c", _PEAK, str(take), "--out", str(out), "--jobs", "1", "--quiet",
         *extra],
        capture_output=True, text=True, cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )  # fmt: skip
    code, kb = res.stdout.split()[-2:]
    if code != "0":
        raise SystemExit(f"the batch command failed on {take.name}: {res.stderr[-2000:]}")
    return int(kb) * 1024


def _take(rows: list[str], head: str, n: int, path: Path) -> Path:
    body = (rows * (n // len(rows) + 1))[:n]
    path.write_text(head + f"MOTION\nFrames: {n}\nFrame Time: 0.0083333\n" + "\n".join(body) + "\n")
    return path


def main():
    head, motion = (SAMPLES / "05_20-mb.bvh").read_text().split("MOTION", 1)
    rows = motion.strip().splitlines()[2:]
    frames = quick(100_000, 3_000)
    load = [os.getloadavg()]
    table = []
    with tempfile.TemporaryDirectory() as tmp:
        big = _take(rows, head, frames, Path(tmp) / "long.bvh")
        small = _take(rows, head, 200, Path(tmp) / "short.bvh")
        size = big.stat().st_size
        for label, extra in (
            ("hip (default)", []),
            ("--bones all", ["--bones", "all"]),
            ("--bones all --lock-feet", ["--bones", "all", "--lock-feet"]),
        ):
            base = peak_bytes(small, Path(tmp) / "o_small", extra)
            peak = peak_bytes(big, Path(tmp) / "o_big", extra)
            table.append((label, base, peak, (peak - base) / size))
            for d in ("o_small", "o_big"):
                for p in (Path(tmp) / d).iterdir():
                    p.unlink()
    load.append(os.getloadavg())
    lines = [
        "# Batch memory",
        "",
        f"`bench/memory.py`{' (quick mode)' if QUICK else ''}: `python -m mocap_clean TAKE "
        f"--out OUT --jobs 1` on a {frames:,}-frame take of 96 channels ({size / 1e6:.1f} MB), "
        "peak resident memory above the same command on a 200-frame take, against the file "
        "size (the budget: 3 times).",
        "",
        "| cleaning | peak, 200 frames | peak, long take | above, / file size |",
        "|---|---|---|---|",
    ]
    lines += [
        f"| {label} | {base / 2**20:.0f} MiB | {peak / 2**20:.0f} MiB | {ratio:.2f}x |"
        for label, base, peak, ratio in table
    ]
    lines += [
        "",
        "Load average (1, 5, 15 min) at the start "
        + ", ".join(f"{x:.2f}" for x in load[0])
        + " and the end "
        + ", ".join(f"{x:.2f}" for x in load[1])
        + f" on {os.cpu_count()} CPUs (peak memory hardly depends on it).",
    ]
    publish(lines, "memory.md")


if __name__ == "__main__":
    main()
