"""Helpers shared by the benchmark scripts: timing and writing a results table."""

from __future__ import annotations

import statistics
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def timed(fn, repeat: int = 5) -> float:
    """Median wall time of ``fn()`` over ``repeat`` calls, s."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def publish(lines: list[str], name: str) -> None:
    """Print a markdown report and write it to bench/results/NAME."""
    txt = "\n".join(lines) + "\n"
    print(txt)
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / name).write_text(txt)
