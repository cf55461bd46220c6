"""Whole-body speed and memory: every joint's rotation and the hip's location of a real take,
against the hip-only default and the standard rotation method in the same run.

    .venv/bin/python bench/body_speed.py [--publish]
    MOCAP_CLEAN_BENCH_QUICK=1 .venv/bin/python bench/body_speed.py   # smoke: 600 frames, 1 run

Take: CMU 01_01 (31 joints, 120 fps) continued by its time reverse to 4,500 frames, with the
rotation benchmark's corruption (1 degree noise, pops, wraps; bench/rotations.py) and 2 mm
noise on the hip. Whole body = the batch's BVH path: each joint's Euler rotation through
``take.body.clean_rotation_track`` and the hip location through ``clean_many`` (94 rotation
channels + 3 location channels). Times are the minimum of 3 runs (this machine's timings
vary by up to 1.5x from run to run). Memory: tracemalloc's peak of numpy allocations while
cleaning 60 bones x 40,000 frames one bone at a time (the batch's way), measured on 4 bones
and the 60 bones' input and output arrays added (the per-bone peak does not grow with the
number of bones). Writes bench/out/body_speed.md (bench/results with --publish).
"""

from __future__ import annotations

import sys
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
from mocap_clean.take.body import clean_rotation_track  # noqa: E402


def extend(a: np.ndarray, frames: int) -> np.ndarray:
    while len(a) < frames:
        a = np.concatenate([a, a[::-1][1:]])
    return a[:frames].copy()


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

    t_body = best_of(whole_body)
    t_hip = best_of(lambda: clean_many(hip[None], fps), 5)
    t_std = best_of(lambda: [standard(noisy[:, j], orders[j], fps) for j in range(joints)])
    per_bone = (t_body - t_hip) / joints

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
    lines = [
        "# Whole-body speed",
        "",
        f"`bench/body_speed.py` on this machine (2 cores); "
        f"{'quick mode: one run each, tiny takes' if QUICK else 'minimum of 3 runs'}.",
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
        f"Targets: whole body <= 5 s ({'met' if t_body <= 5 else 'NOT met'}: {t_body:.2f} s); "
        f"per bone <= 30x the hip-only default "
        f"({'met' if per_bone / t_hip <= 30 else 'NOT met'}: {per_bone / t_hip:.1f}x).",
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
    main()
