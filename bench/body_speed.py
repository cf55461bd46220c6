"""Whole-body speed and memory: every joint's rotation and the hip's location of a real take,
against the hip-only default and the standard rotation method in the same run, and issue 17
§1's targets.

    .venv/bin/python bench/body_speed.py [--publish]
    MOCAP_CLEAN_BENCH_QUICK=1 .venv/bin/python bench/body_speed.py   # smoke: 600 frames, 1 run

Take: CMU 01_01 (31 joints, 120 fps) continued by its time reverse to 4,500 frames, with the
rotation benchmark's corruption (1 degree noise, pops, wraps; bench/rotations.py) and 2 mm
noise on the hip. Whole body = the batch's BVH path: each joint's Euler rotation through
``take.body.clean_rotation_track`` and the hip location through ``clean_many`` (94 rotation
channels + 3 location channels). Times are the minimum of 3 runs (this machine's timings
vary by up to 1.5x from run to run), wall and CPU time apart (the CPU time waits for no
core on a shared machine). Memory: tracemalloc's peak of numpy allocations while cleaning
60 bones x 40,000 frames one bone at a time (the batch's way), measured on 4 bones
and the 60 bones' input and output arrays added (the per-bone peak does not grow with the
number of bones). Issue 17 §1: whole body <= 1.5 s (aim 1 s); a redo from the rotation
cache (take.body.RotationCache: the redo panel's Lock Feet, a Whole Body started again) and a
redo with a new Min Pop (10 -> 12 degrees after a Whole Body at 10: every bone cleaned again,
from the cache's memo of the core's steps the change does not reach, against the same redo
with nothing kept) against 0.5 s; and, as processes on a noisy
BVH file of that take, ``python -m mocap_clean TAKE --bones all`` against a process running the
standard method on every joint (reading and writing the same file) - target <= 1.5x. Writes
bench/out/body_speed.md (bench/results with --publish).
"""

from __future__ import annotations

import os
import re
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from benchlib import QUICK, best_of, publish, quick, take_path  # noqa: E402
from rotations import corrupt, load, standard  # noqa: E402

from mocap_clean.core import clean_many  # noqa: E402
from mocap_clean.core.rotations import RotationSettings, continuous_euler  # noqa: E402
from mocap_clean.take.body import (  # noqa: E402
    RotationCache,
    clean_rotation_track,
    clean_rotation_tracks,
)
from mocap_clean.take.bvh import format_value, read_bvh, write_bvh  # noqa: E402


def extend(a: np.ndarray, frames: int) -> np.ndarray:
    while len(a) < frames:
        a = np.concatenate([a, a[::-1][1:]])
    return a[:frames].copy()


def noisy_file(path: Path, name: str, frames: int, seed: int = 7) -> None:
    """Write the benchmark's take as a BVH file: the real take extended to ``frames`` and its
    rotation channels corrupted as bench/rotations.py does, 2 mm of noise on the hip."""
    b = read_bvh(take_path(name))
    data = extend(b.data, frames)
    rng = np.random.default_rng(seed)
    rot_cols = [
        j.first_column + k
        for j in b.joints
        for k, c in enumerate(j.channels)
        if c.lower().endswith("rotation")
    ]
    euler = np.radians(data[:, rot_cols]).reshape(frames, -1, 3)
    noisy, _ = corrupt(euler, round(b.fps), rng)
    data[:, rot_cols] = np.degrees(noisy.reshape(frames, -1))
    hip = b.root_position_columns()
    data[:, hip] += rng.normal(0, 0.2 / 2.54 * 0.45, (frames, 3))  # 2 mm in CMU units
    header = re.sub(r"Frames:\s*\d+", f"Frames: {frames}", b.header)
    rows = (" ".join(format_value(v) for v in row) + "\n" for row in data)
    path.write_text(header + "".join(rows))


def standard_process(take: str, out: str) -> None:
    """What the standard-method process does: read the BVH, the standard method on every
    joint's rotation, write the BVH (its time is compared with the batch command's)."""
    b = read_bvh(take)
    fps = round(b.fps)
    columns = {}
    for j in b.joints:
        rot = [c for c in j.channels if c.lower().endswith("rotation")]
        if len(rot) != 3:
            continue
        cols = [j.first_column + j.channels.index(c) for c in rot]
        e = np.zeros((len(b.data), 3))
        for c, col in zip(rot, cols, strict=True):
            e[:, "xyz".index(c[0].lower())] = np.radians(b.data[:, col])
        order = "".join(c[0].upper() for c in reversed(rot))
        q = standard(e, order, fps)
        back = continuous_euler(q, order, start=e[0])
        for c, col in zip(rot, cols, strict=True):
            columns[col] = np.degrees(back[:, "xyz".index(c[0].lower())])
    write_bvh(b, columns, out)


def cpu_of(fn, repeat: int = 3) -> float:
    """Shortest CPU time of ``fn()`` over ``repeat`` calls (one in quick mode), s: this
    process's and its children's (on a machine shared with other work the wall time waits
    for a core too; the CPU time does not, so old and new code compare better by it)."""

    def now() -> float:
        child = resource.getrusage(resource.RUSAGE_CHILDREN)
        return time.process_time() + child.ru_utime + child.ru_stime

    times = []
    for _ in range(quick(repeat, 1)):
        t0 = now()
        fn()
        times.append(now() - t0)
    return min(times)


def process_times(name: str, frames: int) -> tuple[float, float, float, float]:
    """(batch command --bones all, standard-method process) wall times on a noisy BVH file of
    ``frames`` frames, s (best of 3; one in quick mode), Python's start included in both;
    then their CPU times (:func:`cpu_of`)."""
    with tempfile.TemporaryDirectory() as tmp:
        take = Path(tmp) / "noisy_take.bvh"
        noisy_file(take, name, frames)
        env = {**os.environ, "PYTHONPATH": str(ROOT)}  # this checkout's code, the warnings

        def cli():
            out = Path(tmp) / f"out{time.perf_counter_ns()}"
            cmd = [sys.executable, "-m", "mocap_clean", str(take), "--bones", "all"]
            subprocess.run([*cmd, "--out", str(out), "--jobs", "1"], check=True, env=env,
                           capture_output=True)  # fmt: skip

        def std():
            out = Path(tmp) / "standard.bvh"
            cmd = [sys.executable, str(Path(__file__)), "--standard-process", str(take), str(out)]
            subprocess.run(cmd, check=True, env=env, capture_output=True)

        return best_of(cli), best_of(std), cpu_of(cli), cpu_of(std)


def chain_times(fps: int) -> tuple[float, float]:
    """CPU time, s, of issue 18's chain (1,000 joints of 60 frames; 50 in quick mode: noisy
    sines) through ``clean_rotation_tracks`` (short tracks cleaned together) and bone by
    bone (``clean_rotation_track``, as before), the same bits (asserted)."""
    rng = np.random.default_rng(18)
    t = np.arange(60) / fps
    tracks = [
        (np.radians(10 * np.sin(2 * t[:, None] + rng.uniform(0, 6, 3))
                    + rng.normal(0, 0.2, (60, 3))), "ZXY")
        for _ in range(quick(1000, 50))
    ]  # fmt: skip
    clean_rotation_tracks(tracks[:2], fps)  # the take length's constants, once
    together = cpu_of(lambda: clean_rotation_tracks(tracks, fps), 2)
    one = cpu_of(lambda: [clean_rotation_track(v, m, fps) for v, m in tracks], 2)
    a = clean_rotation_tracks(tracks[:50], fps)
    b = [clean_rotation_track(v, m, fps) for v, m in tracks[:50]]
    assert all(np.array_equal(x.rotations, y.rotations) for x, y in zip(a, b, strict=True))
    return together, one


def main() -> None:
    name = take_path("01_01", stand_in="05_20-mb").stem  # a stand-in without ../shared
    _, _, _, euler, orders, root, fps = load(name)
    frames = quick(4500, 600)
    euler, root = extend(euler, frames), extend(root, frames)
    rng = np.random.default_rng(7)
    noisy, _ = corrupt(euler, fps, rng)
    hip = root + rng.normal(0, 0.002, root.shape)
    joints = euler.shape[1]

    def whole_body():
        for j in range(joints):
            clean_rotation_track(noisy[:, j], orders[j], fps)
        clean_many(hip[None], fps)

    load_start = os.getloadavg()[0]
    t_body = best_of(whole_body)
    c_body = cpu_of(whole_body)
    # redo: every bone from the cache; a new Min Pop: every bone cleaned again
    tracks = [(noisy[:, j], orders[j]) for j in range(joints)]
    cache = RotationCache()
    clean_rotation_tracks(tracks, fps, cache=cache)
    t_redo = best_of(lambda: clean_rotation_tracks(tracks, fps, cache=cache), 5)
    other = RotationSettings(pop_min_deg=12.0)

    def minpop_redo(kept: bool) -> tuple[float, float]:
        """The redo panel's Min Pop 10 -> 12 after a Whole Body at 10, (wall, CPU) s: through
        the cache that Whole Body filled (its memo of the core's steps kept), or a fresh one."""
        cache = RotationCache()
        clean_rotation_tracks(tracks, fps, cache=cache)  # the Whole Body before (untimed)
        cache = cache if kept else RotationCache()
        t0, c0 = time.perf_counter(), time.process_time()
        clean_rotation_tracks(tracks, fps, other, cache=cache)
        clean_many(hip[None], fps)
        return time.perf_counter() - t0, time.process_time() - c0

    # interleaved, each the minimum of its runs (wall and CPU apart)
    runs = [(minpop_redo(True), minpop_redo(False)) for _ in range(quick(3, 1))]
    t_minpop, c_minpop = (min(r[0][k] for r in runs) for k in (0, 1))
    t_minpop_fresh, c_minpop_fresh = (min(r[1][k] for r in runs) for k in (0, 1))
    t_cli, t_std_proc, c_cli, c_std_proc = process_times(name, quick(frames, 240))
    t_hip = best_of(lambda: clean_many(hip[None], fps), 5)
    t_std = best_of(lambda: [standard(noisy[:, j], orders[j], fps) for j in range(joints)])
    per_bone = (t_body - t_hip) / joints

    t_chain, t_chain_one = chain_times(fps)

    # memory: 60 bones x 40,000 frames, cleaned one bone at a time
    long_frames, bones, measured = quick(40000, 2000), 60, quick(4, 2)
    long = extend(noisy, long_frames)[:, :measured]
    tracemalloc.start()
    t0 = time.perf_counter()
    for j in range(measured):
        clean_rotation_track(long[:, j], orders[j], fps)
    t_long = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    arrays = 2 * bones * long_frames * 3 * 8  # the 60 bones' input and output, float64
    load_end = os.getloadavg()[0]
    busy = max(load_start, load_end) > os.cpu_count()

    def verdict(ok: bool) -> str:
        # above one job per core every wall time waits for a core: a verdict on it is noise
        text = "met" if ok else "NOT met"
        return f"{text} (load {max(load_start, load_end):.0f}: not conclusive)" if busy else text

    lines = [
        "# Whole-body speed",
        "",
        f"`bench/body_speed.py` on this machine (2 cores); "
        f"{'quick mode: one run each, tiny takes' if QUICK else 'minimum of 3 runs'}; load "
        f"average {load_start:.1f} at the start and {load_end:.1f} at the end (on 2 "
        "cores: above 2, other work shared the machine and every time here is inflated).",
        "",
        f"CMU {name} extended to {frames:,} frames at {fps} fps: {joints} joints' rotations "
        f"({3 * joints} channels) + the hip's location (3 channels).",
        "",
        "| what | time | per bone | / hip-only default |",
        "|---|---|---|---|",
        f"| whole body, default | {t_body:.2f} s | {per_bone * 1e3:.0f} ms | "
        f"{t_body / t_hip:.0f}x (per bone {per_bone / t_hip:.1f}x) |",
        f"| hip location only, default | {t_hip * 1e3:.0f} ms | - | 1x |",
        f"| rotations, standard method (pops + slerp + Butterworth) | {t_std:.2f} s | "
        f"{t_std / joints * 1e3:.0f} ms | {t_std / t_hip:.1f}x |",
        "",
        f"Targets: whole body <= 5 s ({verdict(t_body <= 5)}: {t_body:.2f} s); "
        f"per bone <= 30x the hip-only default "
        f"({verdict(per_bone / t_hip <= 30)}: {per_bone / t_hip:.1f}x).",
        "",
        "Issue 17 §1 (interactive Whole Body):",
        "",
        "| what | time | CPU time | target | |",
        "|---|---|---|---|---|",
        f"| whole body | {t_body:.2f} s | {c_body:.2f} s | <= 1.5 s (aim 1 s) | "
        f"{verdict(t_body <= 1.5)} |",
        f"| redo, same rotation settings (every bone from the cache) | {t_redo * 1e3:.0f} ms | "
        f"- | <= 0.5 s | {verdict(t_redo <= 0.5)} |",
        f"| redo, new Min Pop 10 -> 12 (every bone cleaned again, the core's steps the change "
        f"does not reach kept: RotationCache.memo) + hip | {t_minpop:.2f} s | "
        f"{c_minpop:.2f} s | <= 0.5 s | {verdict(t_minpop <= 0.5)} |",
        f"| the same redo with nothing kept (a fresh cache) | {t_minpop_fresh:.2f} s | "
        f"{c_minpop_fresh:.2f} s | - | the kept redo: {c_minpop / c_minpop_fresh:.0%} of its "
        "CPU time |",
        f"| `python -m mocap_clean TAKE --bones all` (process, noisy BVH of the take) | "
        f"{t_cli:.2f} s | {c_cli:.2f} s | <= 1.5x the standard process | "
        f"{t_cli / t_std_proc:.1f}x ({c_cli / c_std_proc:.1f}x in CPU time): "
        f"{verdict(t_cli <= 1.5 * t_std_proc)} |",
        f"| standard method as a process (read, every joint, write) | {t_std_proc:.2f} s | "
        f"{c_std_proc:.2f} s | - | 1x |",
        "",
        "(Targets judged on the wall time; the CPU time is the process's own, which other "
        "work on the machine inflates less.)",
        "",
        f"Issue 18's chain, {quick(1000, 50):,} joints x 60 frames (`clean_rotation_tracks`, "
        f"CPU time): {t_chain:.2f} s with short tracks cleaned together "
        f"({t_chain / quick(1000, 50) * 1e3:.1f} ms per joint), {t_chain_one:.2f} s bone by "
        f"bone ({t_chain_one / quick(1000, 50) * 1e3:.1f} ms per joint): "
        f"{t_chain_one / t_chain:.1f}x less, the same bits.",
        "",
        "In the panel Whole Body runs bone by bone from a timer (progress in the status bar "
        "and the cursor, Esc cancels with the take untouched), so the window stays usable "
        "whatever the time.",
        "",
        f"Memory, {bones} bones x {long_frames:,} frames one bone at a time: peak "
        f"{peak / 2**20:.0f} MiB of numpy work per bone (measured on {measured} bones, "
        f"{t_long / measured:.1f} s per bone) + {arrays / 2**20:.0f} MiB for the 60 bones' "
        f"input and output = {(peak + arrays) / 2**20:.0f} MiB "
        f"({'under' if peak + arrays < 2**30 else 'OVER'} 1 GiB). Whole take at that length: "
        f"about {t_long / measured * bones / 60:.0f} min.",
    ]
    publish(lines, "body_speed.md")


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "--standard-process":
        standard_process(sys.argv[2], sys.argv[3])
    else:
        main()
