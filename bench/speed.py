"""Speed benchmark of the core: samples per second against baselines measured in the same run.

    .venv/bin/python bench/speed.py
    MOCAP_CLEAN_BENCH_QUICK=1 .venv/bin/python bench/speed.py   # smoke: 2,000-frame takes

Cases: 3 channels x 40,845 frames (the paper's take, 100 fps walk with 5.2 mm noise, marker
swaps and pops), a real glitchy take (CMU 01_01 at 120 fps, continued by its time reverse to
4,511 frames, with 150 injected 1-3-frame glitches of 3-8 mm; and the same 4x longer, for
linearity) and 420 channels x 40,000 frames (a full body, for the per-channel paper filter).
Each time is the median of several runs and is compared with
- the memory floor: numpy copying the same float64 data once;
- a plain per-sample Python loop of the paper's filter (steps 1, 2 and 4; timed on a slice
  and scaled linearly, it is linear in N).
Writes bench/results/speed.md.
"""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from benchlib import QUICK, publish, quick, take_path, timed  # noqa: E402
from synth import corrupt, walk  # noqa: E402

from mocap_clean.core import Params, clean_many, clean_positions  # noqa: E402
from mocap_clean.take.bvh import read_bvh  # noqa: E402
from mocap_clean.take.units import UNIT_METRES  # noqa: E402

#: the real take under the glitches: CMU 01_01, or a stand-in on a clone without ../shared
GLITCHY = take_path("01_01", stand_in="05_20-mb")


def glitchy_take(frames: int = 4511, glitches: int = 150, seed: int = 11) -> np.ndarray:
    """A real take with many small glitches: CMU 01_01's hip (m), continued by its time
    reverse (continuous) to ``frames``, with 1-3-frame offsets of 3-8 mm injected."""
    b = read_bvh(GLITCHY)
    hip = b.data[:, b.root_position_columns()] * UNIT_METRES["CMU"]
    y = hip
    while len(y) < frames:
        y = np.concatenate([y, y[::-1][1:]])
    y = y[:frames].copy()
    rng = np.random.default_rng(seed)
    for k in rng.choice(np.arange(10, frames - 10), glitches, replace=False):
        d = rng.normal(size=3)
        y[k : k + int(rng.integers(1, 4))] += rng.uniform(0.003, 0.008) * d / np.linalg.norm(d)
    return y


def cpu_time(fn, repeat: int = 5) -> float:
    """Shortest CPU time of this process for ``fn()`` over ``repeat`` calls (one in quick
    mode), s: on a shared machine it is far less disturbed by the other work than wall time."""
    times = []
    for _ in range(quick(repeat, 1)):
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
    return min(times)


def python_loop_paper(x, fps, p):
    """Per-sample loop of rejection, differences and the weak-tracking filter, one axis."""
    n = len(x)
    t = 1.0 / fps
    lim = p.velocity_limit_m_s * t
    w = [x[0]]
    for k in range(1, n):
        d = x[k] - w[-1]
        w.append(w[-1] + math.copysign(lim, d) if abs(d) > lim else x[k])
    v = [(w[k + 1] - w[k]) / t for k in range(n - 1)] + [0.0]
    v[-1] = v[-2]
    psi = np.array([[1, t, t * t / 2], [0, 1, t], [0, 0, 1]])
    dq = np.array([t**3 / 6, t * t / 2, t])
    q = p.kalman_jerk_variance * np.outer(dq, dq)
    r = p.kalman_noise_m**2
    xs = np.array([w[0], v[0], 0.0])
    pm = np.diag([r, r / t**2, r / t**4])
    for k in range(n - 1):
        xm = psi @ xs
        pp = psi @ pm @ psi.T + q
        kk = p.weak_tracking * pp[:, 0] / (pp[0, 0] + r)
        xs = xm + kk * (w[k + 1] - xm[0])
        pm = pp - np.outer(kk, pp[0])
    return xs


def load() -> str:
    """The 1, 5 and 15 minute load averages (the machine is shared)."""
    try:
        return ", ".join(f"{v:.1f}" for v in os.getloadavg())
    except OSError:
        return "unknown"


def main():
    fps = 100
    rng = np.random.default_rng(0)
    truth, _, _ = walk(fps, quick(40845, 2000) / fps, rng)
    y, _ = corrupt(truth, fps, rng, 0.0052, 20, 20, 0)
    n = len(y)
    rows = []

    floor = timed(lambda: y.copy(), 20)
    t_paper = timed(lambda: clean_positions(y, fps, Params.paper2016()), 7)
    t_default = timed(lambda: clean_positions(y, fps), 3)
    sl = min(4000, n)
    t_loop = timed(lambda: python_loop_paper(y[:sl, 0], fps, Params.paper2016()), 1) * (n / sl) * 3
    rows.append(("paper2016", f"3 x {n:,}", t_paper, floor, t_loop))
    rows.append(("default", f"3 x {n:,}", t_default, floor, t_loop))

    # a real take with many small glitches, and the same four times as long
    g = glitchy_take(quick(4511, 1000), quick(150, 30))
    g4 = np.concatenate([g, g[::-1][1:], g[1:], g[::-1][1:]])
    t_gp = timed(lambda: clean_positions(g, 120, Params.paper2016()), 7)
    t_gd = timed(lambda: clean_positions(g, 120), 5)
    t_g4 = timed(lambda: clean_positions(g4, 120), 3)
    # CPU times beside them (the machine is shared: wall times wander with the others' work)
    c_paper = cpu_time(lambda: clean_positions(y, fps, Params.paper2016()), 7)
    c_default = cpu_time(lambda: clean_positions(y, fps), 3)
    c_gp = cpu_time(lambda: clean_positions(g, 120, Params.paper2016()), 7)
    c_gd = cpu_time(lambda: clean_positions(g, 120), 5)
    c_g4 = cpu_time(lambda: clean_positions(g4, 120), 3)
    segs = len(clean_positions(g, 120).report.segments)
    glitchy = [
        ("paper2016", f"3 x {len(g):,}", t_gp, c_gp),
        ("default", f"3 x {len(g):,}", t_gd, c_gd),
        ("default", f"3 x {len(g4):,}", t_g4, c_g4),
    ]

    # full body: 140 three-axis channels (420 curves) x 40,000 frames, paper filter per curve
    body = np.stack([y[:40000] + 0.1 * k for k in range(140)])
    bc, bn = 3 * len(body), body.shape[1]
    floor_b = timed(lambda: body.copy(), 5)
    t_body = timed(lambda: clean_many(body, fps, Params.paper2016()), 3)
    rows.append(("paper2016", f"{bc} x {bn:,}", t_body, floor_b, t_loop * (bc * bn) / (3 * n)))

    lines = [
        "# Speed benchmark",
        "",
        f"`bench/speed.py`{' (quick mode: tiny takes, one run each)' if QUICK else ''} on this "
        "machine (2 cores); medians; baselines measured in the same run.",
        "",
        "| method | channels x frames | time | samples/s | / memory copy | per-sample Python loop (extrapolated) | speed-up vs loop |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, size, t, fl, loop in rows:
        c, f = (int(v.replace(",", "")) for v in size.split(" x "))
        lines.append(
            f"| {name} | {size} | {t * 1e3:.1f} ms | {c * f / t / 1e6:.2f} M | {t / fl:.0f}x | "
            f"{loop:.2f} s | {loop / t:.0f}x |"
        )
    lines.append("")
    lines.append(
        f"default / paper2016 on 3 x {n:,}: {t_default / t_paper:.1f}x "
        "(the default estimates its noise, finds and repairs swaps, and smooths without lag)."
    )
    lines.append(
        f"CPU time (this process, shortest of several runs): paper2016 {c_paper * 1e3:.1f} ms, "
        f"default {c_default * 1e3:.0f} ms = {c_default / c_paper:.1f}x."
    )
    lines += [
        "",
        f"Real glitchy take (CMU {GLITCHY.stem}, 120 fps, {quick(150, 30)} injected glitches; {segs} segments repaired):",
        "",
        "| method | channels x frames | time | / paper2016 on the same take | CPU time | / paper2016 (CPU) |",
        "|---|---|---|---|---|---|",
    ]
    for name, size, t, c in glitchy:
        lines.append(
            f"| {name} | {size} | {t * 1e3:.1f} ms | {t / t_gp:.1f}x | {c * 1e3:.1f} ms | "
            f"{c / c_gp:.1f}x |"
        )
    lines.append("")
    lines.append(
        f"4x the take: {t_g4 / t_gd:.2f}x the time, {c_g4 / c_gd:.2f}x the CPU time (linear in "
        "length: 4x)."
    )
    lines.append(f"Load average at the end of the run: {load()}.")
    publish(lines, "speed.md")


if __name__ == "__main__":
    main()
