"""Speed of the batch command: takes per minute, and the BVH round trip against plain I/O.

    .venv/bin/python bench/batch_speed.py
    MOCAP_CLEAN_BENCH_QUICK=1 .venv/bin/python bench/batch_speed.py   # smoke: the 2 smallest takes

Runs ``python -m mocap_clean`` on a folder of the shared BVH takes (../shared/mocap/bvh, else
sample_bvh/) with --jobs 1 and --jobs 2, and times one BVH round trip (read, clean, write)
against reading and writing the same file without cleaning. Writes bench/out/batch_speed.md
(bench/results/ with --publish).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from benchlib import QUICK, publish, take_folder, timed  # noqa: E402

from mocap_clean.core import clean_many  # noqa: E402
from mocap_clean.take.bvh import read_bvh, write_bvh  # noqa: E402
from mocap_clean.take.units import UNIT_METRES  # noqa: E402


def main():
    src = take_folder()
    takes = sorted(src.glob("*.bvh"))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        if QUICK:  # the two smallest takes (two, for --jobs 2 to share them out)
            takes = sorted(takes, key=lambda t: t.stat().st_size)[:2]
            src = Path(tmp) / "takes"
            src.mkdir()
            for t in takes:
                shutil.copy(t, src)
        frames = sum(len(read_bvh(t).rows) for t in takes)
        for jobs in (1, 2):
            out = Path(tmp) / f"out{jobs}"
            t0 = time.perf_counter()
            res = subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "mocap_clean",
                    str(src),
                    "--out",
                    str(out),
                    "--jobs",
                    str(jobs),
                    "--quiet",
                ],
                cwd=ROOT,
                env={**os.environ, "PYTHONPATH": str(ROOT)},
            )
            dt = time.perf_counter() - t0
            if res.returncode != 0:
                raise SystemExit("batch failed")
            rows.append((jobs, dt))
            if len(list(out.glob("*.bvh"))) != len(takes):
                raise SystemExit(
                    f"batch wrote {len(list(out.glob('*.bvh')))} of {len(takes)} takes"
                )
            shutil.rmtree(out)
        take = max(takes, key=lambda t: t.stat().st_size)
        dst = Path(tmp) / "x.bvh"

        def plain():
            b = read_bvh(take)
            write_bvh(b, {}, dst)

        def cleaned():
            b = read_bvh(take)
            cols = b.root_position_columns()
            out = clean_many(b.data[None][:, :, cols] * UNIT_METRES["CMU"], b.fps)
            write_bvh(
                b, {c: out.position[0, :, a] / UNIT_METRES["CMU"] for a, c in enumerate(cols)}, dst
            )

        t_plain = timed(plain)
        t_clean = timed(cleaned)
    lines = [
        "# Batch speed",
        "",
        f"`bench/batch_speed.py`{' (quick mode: one run each)' if QUICK else ''}: "
        f"{len(takes)} BVH takes, {frames:,} frames in all, "
        "`python -m mocap_clean FOLDER --out OUT` (process start-up included).",
        "",
        "| jobs | wall time | takes per minute |",
        "|---|---|---|",
    ]
    lines += [f"| {j} | {dt:.2f} s | {60 * len(takes) / dt:.0f} |" for j, dt in rows]
    lines += [
        "",
        f"BVH round trip of {take.name} ({len(read_bvh(take).rows):,} frames): read + clean + "
        f"write {t_clean * 1e3:.0f} ms against read + write {t_plain * 1e3:.0f} ms "
        f"({t_clean / t_plain:.2f}x).",
    ]
    publish(lines, "batch_speed.md")


if __name__ == "__main__":
    main()
