"""Lock Feet benchmark (issue 15): the whole body cleaned as a body, scored by forward
kinematics on real takes at 120, 30 and 24 fps, corrupted as in bench/rotations.py and as
captured.

    .venv/bin/python bench/feet.py            # seeds 0 and 1
    MOCAP_CLEAN_BENCH_QUICK=1 .venv/bin/python bench/feet.py   # smoke: short takes, 1 seed

Methods (per take): the raw input; the default whole-body clean (every joint's rotation by
``clean_rotation_track``, the root's position by ``clean_locations``) without and with Lock
Feet (``core.feet.lock_feet``); the standard method of bench/rotations.py (pops + slerp +
Butterworth 6 Hz on every rotation) with the same lock.

Scores against the uncorrupted capture (the truth):
- sliding: planted frames measured on the capture (the ankle within 8 cm of its ground, its
  2nd percentile height, or the toe within 4 cm, slower than 0.15 m/s, for 0.1 s); the mean
  horizontal speed of that point over consecutive planted frames, cm/s, both feet;
- penetration: frames with an ankle or toe more than 2 cm under its ground (%), beyond the
  capture's own;
- range: the worst joint's share of frames with every Euler channel within the capture's
  range +-10 degrees (%);
- MPJPE (mm), acceleration error (mm/frame^2), the worst joint's largest error (mm);
- time: the clean, and what the lock adds.
Writes bench/out/feet.md (bench/results with --publish).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from benchlib import QUICK, publish, quick, take_path  # noqa: E402
from rotations import corrupt, standard  # noqa: E402

from mocap_clean.core import Params  # noqa: E402
from mocap_clean.core.feet import (  # noqa: E402
    PLANTED_ANKLE_M,
    PLANTED_TOE_M,
    find_legs,
    lock_feet,
    planted_frames,
    runs_of,
    sliding_cm_s,
)
from mocap_clean.core.rotations import euler_to_quat, quat_to_euler, quat_to_matrix  # noqa: E402
from mocap_clean.core.skeleton import forward, matrix_to_quat  # noqa: E402
from mocap_clean.take.body import (  # noqa: E402
    bvh_rotation_mode,
    clean_locations_first_frame,
    clean_rotation_track,
    reference_pose_frames,
)
from mocap_clean.take.bvh import read_bvh  # noqa: E402
from mocap_clean.take.feet import bvh_skeleton  # noqa: E402
from mocap_clean.take.pipeline import resolve_unit  # noqa: E402

#: (take, decimation): real takes at 120 fps, and decimated to 30 and 24 fps.
TAKES = [("131_03", 1), ("01_01", 1), ("131_03", 4), ("eyesjapan_sample", 1), ("01_01", 5)]
QUICK_FRAMES = 600  # at the take's own rate


def load(name: str, decim: int):
    """(skeleton, Euler (N, J, 3) rad x/y/z, orders, root (N, 3) m, fps, name) of a take."""
    path = take_path(name, "131_01")
    b = read_bvh(path)
    data = b.data[: quick(None, QUICK_FRAMES)][::decim]
    m, _ = resolve_unit("auto", b.skeleton_size(), 1.0, "m")
    sk = bvh_skeleton(b, m)
    n, jn = len(data), len(b.joints)
    euler, orders = np.zeros((n, jn, 3)), []
    for j, joint in enumerate(b.joints):
        mode = bvh_rotation_mode(joint.channels)
        orders.append(mode or "XYZ")
        if mode is None:
            continue
        for k, c in enumerate(joint.channels):
            if c.lower().endswith("rotation"):
                euler[:, j, "xyz".index(c[0].lower())] = np.radians(data[:, joint.first_column + k])
    root = data[:, b.root_position_columns()] * m
    return sk, euler, orders, root, b.fps / decim, path.stem


def motion(euler, orders, root):
    n, jn, _ = euler.shape
    rot = np.stack([quat_to_matrix(euler_to_quat(euler[:, j], orders[j])) for j in range(jn)], 1)
    loc = np.zeros((n, jn, 3))
    loc[:, 0] = root
    return rot, loc


def clean_default(euler, orders, root, fps):
    """The default whole-body clean: (rotations (N, J, 3, 3), locations, reference frames)."""
    jn = euler.shape[1]
    res = [clean_rotation_track(euler[:, j], orders[j], fps) for j in range(jn)]
    keep = reference_pose_frames([r.report for r in res])
    # the one first-frame rule of the panel and the batch (joint 0 is the root)
    rotated = {str(j): r.report for j, r in enumerate(res)}
    loc = clean_locations_first_frame(root[None], fps, Params(), ["0"], rotated).position[0]
    e = np.stack([r.rotations for r in res], 1)
    return motion(e, orders, loc), keep


def clean_standard(euler, orders, root, fps):
    jn = euler.shape[1]
    q = np.stack([standard(euler[:, j], orders[j], fps) for j in range(jn)], 1)
    rot = quat_to_matrix(q)
    loc = np.zeros(rot.shape[:2] + (3,))
    loc[:, 0] = root
    return rot, loc


def euler_of(rot, orders, near):
    jn = rot.shape[1]
    return np.stack(
        [quat_to_euler(matrix_to_quat(rot[:, j]), orders[j], near=near[:, j]) for j in range(jn)],
        1,
    )


def scores(sk, rot, loc, truth, orders, euler_true, planted, legs, up, fps):
    pose = forward(sk, rot, loc)
    pos = pose.position
    err = np.linalg.norm(pos - truth.position, axis=-1) * 1e3
    acc = np.linalg.norm(np.diff(pos - truth.position, 2, axis=0), axis=-1) * 1e3
    slide, under = [], []
    for g, (pa, pt) in zip(legs, planted, strict=True):
        for point, mask in ((pos[:, g.ankle], pa), (g.toe_position(pose), pt)):
            s = sliding_cm_s(point, mask, up, fps)
            if np.isfinite(s):
                slide.append(s)
        for point, ref in ((pos[:, g.ankle], truth.position[:, g.ankle]),
                           (g.toe_position(pose), g.toe_position(truth))):  # fmt: skip
            ground = np.percentile(ref @ up, 2.0)
            made = (point @ up < ground - 0.02) & ~(ref @ up < ground - 0.02)
            under.append(made)
    e = euler_of(rot, orders, euler_true)
    lo = euler_true.min(axis=0) - np.radians(10)
    hi = euler_true.max(axis=0) + np.radians(10)
    inside = np.all((e >= lo) & (e <= hi), axis=2)  # (N, J)
    return {
        "slide": float(np.mean(slide)),
        "under": float(100 * np.mean(np.any(under, axis=0))),
        "range": float(100 * inside.mean(axis=0).min()),
        "mpjpe": float(err.mean()),
        "accel": float(acc.mean()),
        "worst": float(err.max()),
    }


def run(name, decim, seed, corrupted=True):
    sk, euler, orders, root, fps, stem = load(name, decim)
    truth = forward(sk, *motion(euler, orders, root))
    legs, up = find_legs(sk, truth)
    planted = [
        (
            planted_frames(truth.position[:, g.ankle], up, fps, PLANTED_ANKLE_M),
            planted_frames(g.toe_position(truth), up, fps, PLANTED_TOE_M),
        )
        for g in legs
    ]
    if corrupted:
        noisy, _ = corrupt(euler, fps, np.random.default_rng(seed))
    else:
        noisy = euler
    args = (sk, truth, orders, euler, planted, legs, up, fps)
    out = {}
    raw_rot, raw_loc = motion(noisy, orders, root)
    out["raw input"] = scores(sk, raw_rot, raw_loc, *args[1:])
    t0 = time.perf_counter()
    (rot, loc), keep = clean_default(noisy, orders, root, fps)
    t_clean = time.perf_counter() - t0
    out["default"] = scores(sk, rot, loc, *args[1:])
    t0 = time.perf_counter()
    lock = lock_feet(sk, rot, loc, fps, keep_first=keep)
    t_lock = time.perf_counter() - t0
    out["default + Lock Feet"] = scores(sk, lock.rotation, lock.location, *args[1:])
    rot_s, loc_s = clean_standard(noisy, orders, root, fps)
    out["standard"] = scores(sk, rot_s, loc_s, *args[1:])
    lock_s = lock_feet(sk, rot_s, loc_s, fps)
    out["standard + Lock Feet"] = scores(sk, lock_s.rotation, lock_s.location, *args[1:])
    capture = scores(sk, *motion(euler, orders, root), *args[1:])
    return out, capture["slide"], t_clean, t_lock, len(euler), fps, stem


COLUMNS = [
    ("sliding cm/s", "slide", "{:.2f}"),
    ("penetration added %", "under", "{:.2f}"),
    ("worst joint in range %", "range", "{:.2f}"),
    ("MPJPE mm", "mpjpe", "{:.2f}"),
    ("accel error mm/frame²", "accel", "{:.3f}"),
    ("worst joint error mm", "worst", "{:.0f}"),
]


def table(rows: dict) -> list[str]:
    lines = ["| method | " + " | ".join(c[0] for c in COLUMNS) + " |",
             "|---" * (len(COLUMNS) + 1) + "|"]  # fmt: skip
    for method, vals in rows.items():
        lines.append(f"| {method} | " + " | ".join(f.format(vals[k]) for _, k, f in COLUMNS) + " |")
    return lines


def mean_rows(runs: list[dict]) -> dict:
    return {m: {k: float(np.mean([r[m][k] for r in runs])) for k in runs[0][m]} for m in runs[0]}


def plot_foot(name: str = "131_03", decim: int = 4, seed: int = 0) -> str:
    """A planted foot before and after: the left ankle's horizontal path over two seconds of
    the corrupted take at 30 fps - the capture, the default clean, and with Lock Feet - with
    the capture's planted frames shaded. Returns the file written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sk, euler, orders, root, fps, stem = load(name, decim)
    truth = forward(sk, *motion(euler, orders, root))
    legs, up = find_legs(sk, truth)
    g = legs[0]
    noisy, _ = corrupt(euler, fps, np.random.default_rng(seed))
    (rot, loc), keep = clean_default(noisy, orders, root, fps)
    lock = lock_feet(sk, rot, loc, fps, keep_first=keep)
    tracks = {
        "capture (truth)": truth.position[:, g.ankle],
        "default clean": forward(sk, rot, loc).position[:, g.ankle],
        "default + Lock Feet": forward(sk, lock.rotation, lock.location).position[:, g.ankle],
    }
    planted = planted_frames(truth.position[:, g.ankle], up, fps, PLANTED_ANKLE_M)
    flat_axes = [a for a in range(3) if abs(up[a]) < 0.5]
    n = len(planted)
    span = slice(0, min(n, int(2.5 * fps)))
    t = np.arange(n)[span] / fps
    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for ax, a in zip(axes, flat_axes, strict=True):
        for label, p in tracks.items():
            ax.plot(t, 100 * (p[span, a] - tracks["capture (truth)"][span, a].mean()), label=label,
                    lw=1.6 if "Lock" in label else 1.0)  # fmt: skip
        for s0, s1 in runs_of(planted[span]):
            ax.axvspan(s0 / fps, s1 / fps, color="0.9", zorder=0)
        ax.set_ylabel(f"ankle {'xyz'[a]}, cm")
    axes[0].set_title(
        f"{stem}, {sk.names[g.ankle]} at {fps:.0f} fps, corrupted: planted frames shaded"
    )
    axes[0].legend(loc="best", fontsize=8)
    axes[1].set_xlabel("s")
    fig.tight_layout()
    from benchlib import RESULTS

    RESULTS.mkdir(parents=True, exist_ok=True)
    out = RESULTS / "feet.png"
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return str(out)


def main() -> None:
    seeds = quick([0, 1], [0])
    takes = quick(TAKES, [("131_03", 1), ("131_03", 4)])
    lines = [
        "# Lock Feet benchmark",
        "",
        f"`bench/feet.py`{' (quick mode: first 600 frames)' if QUICK else ''}: seeds {seeds}, "
        "means over seeds; corruption of bench/rotations.py (1 degree noise, 20-60 degree "
        "pops, 360-degree wraps) on every joint's rotation. The capture itself slides as shown "
        "on its own planted frames.",
    ]
    for name, decim in takes:
        runs, lock_share = [], []
        for seed in seeds:
            out, capture_slide, t_clean, t_lock, n, fps, stem = run(name, decim, seed)
            runs.append(out)
            lock_share.append(t_lock / t_clean)
        clean_out, _, t_c, t_l, *_ = run(name, decim, 0, corrupted=False)
        lines += [
            "",
            f"### {stem} at {fps:.0f} fps ({n} frames)",
            "",
            *table(mean_rows(runs)),
            "",
            f"The capture slides {capture_slide:.2f} cm/s on its planted frames. Lock Feet adds "
            f"{100 * np.mean(lock_share):.0f} % to the clean's time ({t_lock:.2f} s after "
            f"{t_clean:.2f} s).",
            "",
            "As captured (nothing added), cleaned:",
            "",
            *table(clean_out),
        ]
    picture = plot_foot()
    lines += [
        "",
        f"Picture: `{Path(picture).name}` beside this table (the left ankle of 131_03 at 30 fps).",
    ]
    publish(lines, "feet.md")


if __name__ == "__main__":
    main()
