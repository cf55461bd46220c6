"""Rotation benchmark (issue 11's first step): every joint's rotation cleaned, scored on world
joint positions by forward kinematics, side by side with a standard method.

    .venv/bin/python bench/rotations.py            # 3 seeds
    .venv/bin/python bench/rotations.py --quick    # 1 seed
    MOCAP_CLEAN_BENCH_QUICK=1 .venv/bin/python bench/rotations.py   # smoke: 240 frames, 1 seed

Takes: real CMU takes at 120 fps and decimated to 30 fps. Corruption of every joint's Euler
channels: 1 degree noise, pops of 20-60 degrees on 1-3 frames at 0.03 per second per joint,
and one 360-degree wrap of one channel over a span in a tenth of the joints. Methods:
- default: ``clean_rotations`` per joint (Euler, the joint's own order);
- standard: per joint, pops found robustly (angle to a 7-frame median-filtered track above
  5 median absolute deviations and 10 degrees) and bridged by slerp, then a zero-lag 4th-order
  Butterworth at 6 Hz on the continuous quaternions, renormalised.
Scores (the uncorrupted take is the truth): MPJPE (mean joint position error, mm), the
acceleration error of SmoothNet (mean |second difference of predicted minus true positions|,
mm/frame^2), the worst joint's error on popped frames (mm), the largest Euler step (degrees)
and the Euler steps over 90 degrees that the truth does not make (on that joint, within 2
frames). Writes bench/out/rotations.md (bench/results with --publish).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from scipy.signal import butter, filtfilt, medfilt

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from benchlib import QUICK, SHARED, publish, quick, take_path  # noqa: E402

from mocap_clean.core import clean_rotations  # noqa: E402
from mocap_clean.core.rotations import (  # noqa: E402
    continuous,
    euler_to_quat,
    quat_conj,
    quat_exp,
    quat_log,
    quat_mul,
    quat_to_euler,
    quat_to_matrix,
)
from mocap_clean.take.bvh import read_bvh  # noqa: E402
from mocap_clean.take.units import UNIT_METRES  # noqa: E402


def load(name: str, stand_in: str | None = None):
    """(joints, offsets (J, 3) m, parents, Euler (N, J, 3) rad as x/y/z, Blender orders,
    root positions (N, 3) m, fps) of a take whose joints all rotate (shared, else sample_bvh,
    else ``stand_in``; quick mode: its first 240 frames)."""
    path = take_path(name, stand_in)
    if path is None:
        raise SystemExit(f"take {name} not found in {SHARED} or sample_bvh/")
    b = read_bvh(path)
    b.data = b.data[: quick(None, 240)]
    m = UNIT_METRES["CMU"]
    joints, eulers, orders = [], [], []
    for j in b.joints:
        rot = [c for c in j.channels if c.lower().endswith("rotation")]
        if len(rot) != 3:
            eulers.append(np.zeros((len(b.data), 3)))
            orders.append("XYZ")
            continue
        cols = [j.first_column + j.channels.index(c) for c in rot]
        e = np.zeros((len(b.data), 3))
        for c, col in zip(rot, cols, strict=True):
            e[:, "xyz".index(c[0].lower())] = np.radians(b.data[:, col])
        eulers.append(e)
        # BVH channels c1 c2 c3 mean R = Rc1 Rc2 Rc3: the last is applied first
        orders.append("".join(c[0].upper() for c in reversed(rot)))
        joints.append(j.name)
    offsets = np.array([j.offset for j in b.joints]) * m
    parents = [j.parent for j in b.joints]
    root = b.data[:, b.root_position_columns()] * m
    return b.joints, offsets, parents, np.stack(eulers, 1), orders, root, round(b.fps)


def fk(offsets, parents, rot_q, root) -> np.ndarray:
    """World joint positions (N, J, 3) m from local rotations (N, J, 4)."""
    n, jn = rot_q.shape[:2]
    mats = quat_to_matrix(rot_q.reshape(-1, 4)).reshape(n, jn, 3, 3)
    g_rot = np.empty_like(mats)
    g_pos = np.empty((n, jn, 3))
    for j, p in enumerate(parents):
        if p < 0:
            g_rot[:, j], g_pos[:, j] = mats[:, j], root + offsets[j]
        else:
            g_rot[:, j] = g_rot[:, p] @ mats[:, j]
            g_pos[:, j] = g_pos[:, p] + np.einsum("nab,b->na", g_rot[:, p], offsets[j])
    return g_pos


def corrupt(euler, fps, rng):
    """Noise, pops and wraps on every joint's Euler channels; returns (corrupted, pop mask)."""
    y = euler + rng.normal(0, np.radians(1.0), euler.shape)
    n, jn, _ = euler.shape
    popped = np.zeros((n, jn), bool)
    for j in range(jn):
        for _ in range(rng.poisson(0.03 * n / fps)):
            a = int(rng.integers(5, n - 8))
            length = int(rng.integers(1, 4))
            d = rng.normal(size=3)
            y[a : a + length, j] += np.radians(rng.uniform(20, 60)) * d / np.linalg.norm(d)
            popped[a : a + length, j] = True
        if rng.random() < 0.1:
            a = int(rng.integers(0, n // 2))
            y[a : a + int(rng.integers(n // 10, n // 2)), j, int(rng.integers(0, 3))] += 2 * np.pi
    return y, popped


def standard(euler_j, order, fps):
    """Robust pop removal + slerp + zero-lag Butterworth 6 Hz on continuous quaternions."""
    q = continuous(euler_to_quat(euler_j, order))
    med = np.stack([medfilt(q[:, c], 7) for c in range(4)], 1)
    med /= np.linalg.norm(med, axis=1, keepdims=True)
    dev = np.degrees(np.linalg.norm(quat_log(quat_mul(quat_conj(med), q)), axis=1))
    mad = np.median(np.abs(dev - np.median(dev))) + 1e-9
    bad = (dev > np.median(dev) + 5 * 1.4826 * mad) & (dev > 10.0)
    good = np.flatnonzero(~bad)
    for k in np.flatnonzero(bad):  # slerp between the nearest good frames
        lo = good[good < k]
        hi = good[good > k]
        if len(lo) and len(hi):
            a, b = lo[-1], hi[0]
            t = (k - a) / (b - a)
            q[k] = quat_mul(q[a], quat_exp(t * quat_log(quat_mul(quat_conj(q[a]), q[b]))))
        elif len(lo) or len(hi):
            q[k] = q[lo[-1] if len(lo) else hi[0]]
    q = continuous(q)
    bb, aa = butter(2, 6.0 / (fps / 2.0))
    q = filtfilt(bb, aa, q, axis=0)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def unmade_jumps(e_out, e_true, limit_deg=90.0, reach=2):
    """Euler steps over ``limit_deg`` (frame, channel) in an output where the capture makes
    none on that joint within ``reach`` frames (near gimbal lock it does make them, and which
    of the three angles jumps depends on a fraction of a degree)."""
    out = np.degrees(np.abs(np.diff(e_out, axis=0))) > limit_deg  # (N-1, J, 3)
    made = (np.degrees(np.abs(np.diff(e_true, axis=0))) > limit_deg).any(axis=-1, keepdims=True)
    near = made.copy()
    for k in range(1, reach + 1):
        near[k:] |= made[:-k]
        near[:-k] |= made[k:]
    return int((out & ~near).sum())


def scores(pos, truth, popped, e_out, e_true):
    err = np.linalg.norm(pos - truth, axis=-1) * 1e3  # (N, J) mm
    acc = np.linalg.norm(np.diff(pos - truth, 2, axis=0), axis=-1) * 1e3
    pop_frames = popped.any(axis=1)
    worst_pop = float(err[pop_frames].max(axis=1).mean()) if pop_frames.any() else 0.0
    return {
        "mpjpe": float(err.mean()),
        "accel": float(acc.mean()),
        "pop": worst_pop,
        "step": float(np.degrees(np.abs(np.diff(e_out, axis=0))).max()),
        "unmade": unmade_jumps(e_out, e_true),
    }


def run(name, decim, seed):
    joints, offsets, parents, euler, orders, root, fps = load(name)
    euler, root = euler[::decim], root[::decim]
    fps = fps / decim
    rng = np.random.default_rng(seed)
    noisy, popped = corrupt(euler, fps, rng)
    jn = euler.shape[1]
    q_true = np.stack([euler_to_quat(euler[:, j], orders[j]) for j in range(jn)], 1)
    q_raw = np.stack([euler_to_quat(noisy[:, j], orders[j]) for j in range(jn)], 1)
    truth = fk(offsets, parents, q_true, root)
    true_steps = np.degrees(np.abs(np.diff(euler, axis=0))).max()
    out = {"raw input": scores(fk(offsets, parents, q_raw, root), truth, popped, noisy, euler)}
    t0 = time.perf_counter()
    cleaned_e = np.stack(
        [
            clean_rotations(noisy[:, j], fps, representation="euler", order=orders[j]).rotations
            for j in range(jn)
        ],
        1,
    )
    t_default = time.perf_counter() - t0
    q_def = np.stack([euler_to_quat(cleaned_e[:, j], orders[j]) for j in range(jn)], 1)
    out["default"] = scores(fk(offsets, parents, q_def, root), truth, popped, cleaned_e, euler)
    t0 = time.perf_counter()
    q_std = np.stack([standard(noisy[:, j], orders[j], fps) for j in range(jn)], 1)
    t_std = time.perf_counter() - t0
    std_e = np.stack(
        [quat_to_euler(q_std[:, j], orders[j], near=np.unwrap(noisy[:, j], axis=0))
         for j in range(jn)], 1)  # fmt: skip
    out["standard (pops + slerp + Butterworth 6 Hz)"] = scores(
        fk(offsets, parents, q_std, root), truth, popped, std_e, euler
    )
    # an uncorrupted take, cleaned: how far it moves (mean joint distance per frame)
    clean_e = np.stack([clean_rotations(euler[:, j], fps, representation="euler",
                                        order=orders[j]).rotations for j in range(jn)], 1)  # fmt: skip
    q_cc = np.stack([euler_to_quat(clean_e[:, j], orders[j]) for j in range(jn)], 1)
    moved = float((np.linalg.norm(fk(offsets, parents, q_cc, root) - truth, axis=-1) * 1e3).mean())
    return out, true_steps, moved, t_default, t_std, jn, len(euler)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    seeds = [0] if args.quick or QUICK else [0, 1, 2]
    lines = [
        "# Rotation benchmark",
        "",
        f"`bench/rotations.py`{' (quick mode: first 240 frames of each take)' if QUICK else ''}: "
        f"seeds {seeds}; means over seeds.",
        "",
    ]
    for name, decim in (("05_20-mb", 1), ("131_03", 1), ("05_20-mb", 4), ("131_03", 4)):
        rows, meta = {}, []
        for s in seeds:
            out, true_steps, moved, t_def, t_std, jn, n = run(name, decim, 4000 + s)
            meta.append((true_steps, moved, t_def, t_std))
            for k, v in out.items():
                rows.setdefault(k, []).append(v)
        fps = 120 // decim
        true_steps, moved, t_def, t_std = np.mean(meta, axis=0)
        lines += [
            f"### {name} at {fps} fps ({jn} joints x {n} frames)",
            "",
            "| method | MPJPE mm | accel error mm/frame² | worst joint on popped frames mm | "
            f"largest Euler step deg (truth: {true_steps:.0f}) | Euler jumps > 90 deg the capture "
            "does not make |",
            "|---|---|---|---|---|---|",
        ]
        for k, vs in rows.items():
            m = {key: float(np.mean([v[key] for v in vs])) for key in vs[0]}
            lines.append(
                f"| {k} | {m['mpjpe']:.2f} | {m['accel']:.3f} | {m['pop']:.1f} | {m['step']:.0f} "
                f"| {m['unmade']:.1f} |"
            )
        lines += [
            "",
            f"Uncorrupted take cleaned: moves {moved:.2f} mm per joint and frame on average. "
            f"Time: default {t_def:.2f} s, standard {t_std:.2f} s.",
            "",
        ]
        print("\n".join(lines[-(len(rows) + 7) :]), flush=True)
    publish(lines, "rotations-quick.md" if args.quick else "rotations.md")


if __name__ == "__main__":
    main()
