"""Helpers shared by the benchmark scripts: timing, the takes, quick mode, writing a table."""

from __future__ import annotations

import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Quick mode (MOCAP_CLEAN_BENCH_QUICK=1, ``make bench-smoke``): tiny takes, one seed, one
#: repeat, the same code paths and tables; a smoke test that the benchmark runs, not a figure.
QUICK = os.environ.get("MOCAP_CLEAN_BENCH_QUICK") == "1"

#: Results are written to bench/out/ (untracked); with ``--publish`` on the command line (or
#: MOCAP_CLEAN_PUBLISH=1) to bench/results/, the tracked tables the README quotes. Quick mode
#: writes to bench/out/quick/ (or MOCAP_CLEAN_BENCH_OUT) and never publishes.
PUBLISHING = "--publish" in sys.argv or os.environ.get("MOCAP_CLEAN_PUBLISH") == "1"
if "--publish" in sys.argv:
    sys.argv.remove("--publish")
if QUICK and PUBLISHING:
    raise SystemExit("quick mode (MOCAP_CLEAN_BENCH_QUICK=1) never writes to bench/results/")
if QUICK:
    RESULTS = Path(os.environ.get("MOCAP_CLEAN_BENCH_OUT") or ROOT / "bench" / "out" / "quick")
else:
    RESULTS = ROOT / "bench" / ("results" if PUBLISHING else "out")

#: The shared real takes (MOCAP_CLEAN_BENCH_SHARED to point elsewhere); a fresh clone without
#: them uses sample_bvh/, which holds some of them.
SHARED = Path(
    os.environ.get("MOCAP_CLEAN_BENCH_SHARED") or ROOT.parent / "shared" / "mocap" / "bvh"
)
SAMPLES = ROOT / "sample_bvh"


def quick(full, small):
    """``small`` in quick mode, else ``full``."""
    return small if QUICK else full


def take_folder() -> Path:
    """The folder of real takes: the shared one, else sample_bvh/."""
    return SHARED if SHARED.is_dir() else SAMPLES


def take_path(name: str, stand_in: str | None = None) -> Path | None:
    """A real take by name: shared, else sample_bvh/, else ``stand_in`` there (said on
    stderr), else None."""
    for path in (SHARED / f"{name}.bvh", SAMPLES / f"{name}.bvh"):
        if path.is_file():
            return path
    if stand_in is not None:
        path = take_path(stand_in)
        if path is not None:
            print(f"note: take {name} not found, {path.name} stands in for it", file=sys.stderr)
        return path
    return None


def timed(fn, repeat: int = 5) -> float:
    """Median wall time of ``fn()`` over ``repeat`` calls (one in quick mode), s."""
    times = []
    for _ in range(quick(repeat, 1)):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def best_of(fn, repeat: int = 3) -> float:
    """Shortest wall time of ``fn()`` over ``repeat`` calls (one in quick mode), s (for
    machines whose timings wander: the least disturbed run)."""
    times = []
    for _ in range(quick(repeat, 1)):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def reproduce() -> str:
    """The command that reproduces this run's tables."""
    script = Path(sys.argv[0]).resolve()
    try:
        script = script.relative_to(ROOT)
    except ValueError:
        pass
    cmd = " ".join([".venv/bin/python", str(script), *sys.argv[1:]])
    if QUICK:
        return (
            f"reproduce: MOCAP_CLEAN_BENCH_QUICK=1 {cmd} (quick mode: a smoke test, not the "
            "README's figures; every benchmark so: make bench-smoke)"
        )
    return (
        f"reproduce: {cmd} (every benchmark: make bench; "
        "into bench/results/, the README's tables: make bench-publish)"
    )


def publish(lines: list[str], name: str) -> None:
    """Print a markdown report, ending with the command that reproduces it, and write it to
    RESULTS/NAME (see ``PUBLISHING`` and ``QUICK``)."""
    txt = "\n".join([*lines, "", reproduce()]) + "\n"
    print(txt, flush=True)
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / name).write_text(txt)
