"""Field benchmark: takes as animators really have them, default against the raw take.

    .venv/bin/python bench/field.py            # full: 10 seeds for the real 30/24 fps takes
    .venv/bin/python bench/field.py --quick    # 3 seeds
    MOCAP_CLEAN_BENCH_QUICK=1 .venv/bin/python bench/field.py   # smoke: tiny takes, 1 seed

Cases (each prints a table; written to bench/results/field.md):
- holds of 0.1-2 s at both ends of an exact walk (keyed / already cleaned) and of a noisy one;
- a hand-keyed root: hold, linear ramp, hold (30 fps), and a stepped (constant) key;
- a reference pose on frame 0 (and on the last frame) of real takes, 30-300 mm off;
- duplicated frames: 60 Hz doubled to 120 Hz, 30 Hz doubled to 60 and held x4 to 120;
- real takes decimated to 30 and 24 fps with the standard corruption (5.2 mm noise,
  0.2 swaps/s, 0.3 pops/s): RMSE, 99.9th percentile and worst frame of the error.
Real takes not found (a clone without ../shared has only sample_bvh/) are left out, said so.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from benchlib import QUICK, publish, quick, take_path  # noqa: E402
from synth import corrupt, walk  # noqa: E402

from mocap_clean.core import clean_positions  # noqa: E402
from mocap_clean.take.bvh import read_bvh  # noqa: E402
from mocap_clean.take.units import UNIT_METRES  # noqa: E402


def hip(name: str, unit: str = "CMU") -> tuple[np.ndarray, float] | None:
    """A real take's hip in metres and its fps (shared takes, else sample_bvh; quick mode: its
    first 480 frames); None when neither has it."""
    path = take_path(name)
    if path is None:
        return None
    b = read_bvh(path)
    return b.data[: quick(None, 480), b.root_position_columns()] * UNIT_METRES[unit], round(b.fps)


def not_found(lines: list[str], name: str, columns: int) -> None:
    lines.append(f"| {name} | not found: left out |" + " |" * (columns - 2))


def dist_mm(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return 1e3 * np.linalg.norm(a - b, axis=1)


def rmse(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(e**2)))


def holds(lines: list[str]) -> None:
    lines += [
        "### Holds at both ends (120 fps, 6 s walk between them)",
        "",
        "| hold | exact walk: max change mm | noisy walk (5.2 mm): max error in the holds mm, "
        "raw | default |",
        "|---|---|---|---|",
    ]
    for hold in (0.1, 0.25, 0.5, 1.0, 2.0):
        fps = 120
        tp, _, _ = walk(fps, 6.0, np.random.default_rng(1))
        h = int(round(hold * fps))
        exact = np.concatenate([np.repeat(tp[:1], h, 0), tp, np.repeat(tp[-1:], h, 0)])
        change = dist_mm(clean_positions(exact, fps).position, exact).max()
        noisy_walk = tp + np.random.default_rng(2).normal(0, 0.0052, tp.shape)
        noisy = np.concatenate(
            [np.repeat(noisy_walk[:1], h, 0), noisy_walk, np.repeat(noisy_walk[-1:], h, 0)]
        )
        ends = np.r_[0:h, len(noisy) - h : len(noisy)]
        err = dist_mm(clean_positions(noisy, fps).position, exact)[ends].max()
        raw = dist_mm(noisy, exact)[ends].max()
        lines.append(f"| {hold:g} s | {change:.3f} | {raw:.1f} | {err:.1f} |")
    lines.append("")


def keyed(lines: list[str]) -> None:
    fps = 30
    t = np.arange(int(3.0 * fps)) / fps
    ramp = np.stack([np.clip((t - 0.5) / 2.0, 0, 1), 0 * t, 0 * t + 1.0], 1)
    step = np.stack([np.where(t < 1.5, 0.0, 0.3), 0 * t, 0 * t + 1.0], 1)
    lines += [
        "### Hand-keyed roots (30 fps)",
        "",
        "| curve | max change mm | notes |",
        "|---|---|---|",
    ]
    for name, y in (("hold 0.5 s, ramp 1 m over 2 s, hold 0.5 s", ramp), ("step 0.3 m", step)):
        r = clean_positions(y, fps)
        lines.append(
            f"| {name} | {dist_mm(r.position, y).max():.3f} | {'; '.join(r.report.notes)} |"
        )
    lines.append("")


def reference_pose(lines: list[str]) -> None:
    lines += [
        "### A reference pose on the first / last frame of real takes",
        "",
        "| take | fps | offset mm | first frame repaired | max change frames 1-5 mm | "
        "last frame repaired | max change frames N-6..N-2 mm |",
        "|---|---|---|---|---|---|---|",
    ]
    d = np.array([0.6, 0.64, -0.48])
    for name in ("131_01", "05_20-mb", "01_01"):
        if (found := hip(name)) is None:
            not_found(lines, name, 7)
            continue
        p, fps = found
        for decim in (1, 4):
            q, f = p[::decim], fps / decim
            for off in (0.03, 0.1, 0.3):
                first, last = q.copy(), q.copy()
                first[0] += off * d
                last[-1] += off * d
                rf, rl = clean_positions(first, f), clean_positions(last, f)
                lines.append(
                    f"| {name} | {f:g} | {off * 1e3:g} | {bool(rf.repaired[0])} | "
                    f"{dist_mm(rf.position[1:6], q[1:6]).max():.1f} | {bool(rl.repaired[-1])} | "
                    f"{dist_mm(rl.position[-6:-1], q[-6:-1]).max():.1f} |"
                )
    lines.append("")


def duplicated(lines: list[str]) -> None:
    lines += [
        f"### Duplicated frames (every sample held for k frames), walk, 3 mm noise, "
        f"{quick(60, 10)} s",
        "",
        "Truth: the motion at every frame of the take. RMSE on the samples compares like with "
        "like (the raw take's own measurements); over all frames the raw take also lags.",
        "",
        "| take | segments found | RMSE on samples mm: raw | default | ratio | "
        "RMSE all frames mm: raw | default |",
        "|---|---|---|---|---|---|---|",
    ]
    for base, k in ((60, 2), (30, 2), (30, 4)):
        fps = base * k
        tp, _, _ = walk(fps, quick(60.0, 10.0), np.random.default_rng(2))
        samples = tp[::k] + np.random.default_rng(3).normal(0, 0.003, tp[::k].shape)
        y = np.repeat(samples, k, axis=0)[: len(tp)]
        r = clean_positions(y, fps)
        e, er = dist_mm(r.position, tp), dist_mm(y, tp)
        lines.append(
            f"| {base} Hz held x{k} = {fps} fps | {len(r.report.segments)} | "
            f"{rmse(er[::k]):.2f} | {rmse(e[::k]):.2f} | {rmse(e[::k]) / rmse(er[::k]):.2f} | "
            f"{rmse(er):.2f} | {rmse(e):.2f} |"
        )
    lines.append("")


def low_fps(lines: list[str], seeds: int) -> None:
    lines += [
        f"### Real takes at 30 and 24 fps + 5.2 mm noise, 0.2 swaps/s, 0.3 pops/s ({seeds} seeds)",
        "",
        "| take | fps | RMSE mm (mean / worst seed) | 99.9th pct mm (worst seed) | "
        "worst frame mm | raw RMSE mm |",
        "|---|---|---|---|---|---|",
    ]
    cases = [(name, "CMU", decim, f) for name in ("94_01", "01_01", "05_20-mb", "131_03")
             for decim, f in ((4, 30), (5, 24))]  # fmt: skip
    cases.append(("eyesjapan_sample", "INCH", 1, None))  # its native 30 fps
    for name, unit, decim, f in cases:
        if (found := hip(name, unit)) is None:
            not_found(lines, name, 6)
            continue
        p, fps = found
        q, f = p[::decim], f or fps
        out = []
        for s in range(seeds):
            y, _ = corrupt(q, f, np.random.default_rng(5000 + s), 0.0052, 12, 18, 0)
            e = dist_mm(clean_positions(y, f).position, q)
            out.append((rmse(e), np.percentile(e, 99.9), e.max(), rmse(dist_mm(y, q))))
        o = np.array(out)
        label = f"{name} (native)" if decim == 1 else name
        lines.append(
            f"| {label} | {f:g} | {o[:, 0].mean():.1f} / {o[:, 0].max():.1f} | "
            f"{o[:, 1].max():.0f} | {o[:, 2].max():.0f} | {o[:, 3].mean():.0f} |"
        )
    lines.append("")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="3 seeds for the low-fps takes")
    args = ap.parse_args(argv)
    seeds = 1 if QUICK else 3 if args.quick else 10
    lines = [
        "# Field benchmark",
        "",
        f"`bench/field.py{' --quick' if args.quick else ''}`{' (quick mode: tiny takes)' if QUICK else ''}: "
        "the default on takes as animators "
        "have them. Errors are 3-D distances.",
        "",
    ]
    field_cases(lines, seeds)
    publish(lines, "field-quick.md" if args.quick else "field.md")


def field_cases(lines: list[str], seeds: int) -> None:
    """Every field case's table, appended to ``lines`` (bench/quality.py runs them too)."""
    holds(lines)
    keyed(lines)
    reference_pose(lines)
    duplicated(lines)
    low_fps(lines, seeds)


if __name__ == "__main__":
    main()
