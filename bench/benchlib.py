"""Helpers shared by the benchmark scripts: timing and writing a results table."""

from __future__ import annotations

import os
import statistics
import sys
import time
from pathlib import Path

#: Results are written to bench/out/ (untracked); with ``--publish`` on the command line (or
#: MOCAP_CLEAN_PUBLISH=1) to bench/results/, the tracked tables the README quotes.
PUBLISHING = "--publish" in sys.argv or os.environ.get("MOCAP_CLEAN_PUBLISH") == "1"
if "--publish" in sys.argv:
    sys.argv.remove("--publish")
RESULTS = Path(__file__).resolve().parent / ("results" if PUBLISHING else "out")


def timed(fn, repeat: int = 5) -> float:
    """Median wall time of ``fn()`` over ``repeat`` calls, s."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def best_of(fn, repeat: int = 3) -> float:
    """Shortest wall time of ``fn()`` over ``repeat`` calls, s (for machines whose timings
    wander: the least disturbed run)."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def publish(lines: list[str], name: str) -> None:
    """Print a markdown report and write it to RESULTS/NAME (see ``PUBLISHING``)."""
    txt = "\n".join(lines) + "\n"
    print(txt)
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / name).write_text(txt)
