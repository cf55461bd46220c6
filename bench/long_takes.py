"""Long low-rate takes: compound glitches (issue 19, part 1).

    .venv/bin/python bench/long_takes.py            # full: 3 seeds, takes of 1-4 minutes
    MOCAP_CLEAN_BENCH_QUICK=1 .venv/bin/python bench/long_takes.py   # smoke: 20 s takes, 1 seed

Truth: the hip position of real 120 fps takes (shared, else sample_bvh/), decimated to 30 or
24 fps and joined end to end into takes of 1-4 minutes (each next piece is moved so that
position and velocity carry on across the join, its velocity mismatch fading out over 0.5 s;
the joins are smooth motion, not glitches).

Corruption: the standard one (5.2 mm noise, 0.2 swaps/s of 1-20 frames and 50-400 mm, 0.3
pops/s of 20-100 mm) but with events placed independently, as a capture has them: on long
takes they overlap (a swap inside a swap, a pop inside a swap, two swaps sharing an edge).
bench/synth.py's ``corrupt`` keeps events 5 frames apart, which never makes such compound
events. Then cases built to overlap, one kind per table row, every 2 s on a 30 fps take.

Printed per case: RMSE, 99th and 99.9th percentiles and the worst frame of the 3-D error
(mm; per seed, the worst seed's figures for the percentiles), and the raw take's RMSE.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from benchlib import QUICK, publish, quick, take_path  # noqa: E402

from mocap_clean.core import clean_positions  # noqa: E402
from mocap_clean.take.bvh import read_bvh  # noqa: E402
from mocap_clean.take.units import UNIT_METRES  # noqa: E402

NOISE_M = 0.0052
SWAPS_PER_S = 0.2
POPS_PER_S = 0.3


def hip120(name: str) -> np.ndarray | None:
    path = take_path(name)
    if path is None:
        return None
    b = read_bvh(path)
    return b.data[:, b.root_position_columns()] * UNIT_METRES["CMU"]


def join(pieces: list[np.ndarray], fps: float, frames: int, tau_s: float = 0.5) -> np.ndarray:
    """Pieces looped end to end to ``frames`` frames, continuous in position and velocity."""
    out = [pieces[0]]
    k = 1
    total = len(pieces[0])
    while total < frames:
        prev, nxt = out[-1], pieces[k % len(pieces)].copy()
        k += 1
        v_prev = (prev[-1] - prev[-4]) / 3.0  # per frame
        v_next = (nxt[3] - nxt[0]) / 3.0
        nxt = nxt - nxt[0] + prev[-1] + v_prev
        t = np.arange(len(nxt))[:, None]
        tau = tau_s * fps
        nxt = nxt + (v_prev - v_next) * tau * (1.0 - np.exp(-t / tau))
        out.append(nxt)
        total += len(nxt)
    return np.concatenate(out)[:frames]


def corrupt_free(truth: np.ndarray, fps: float, rng: np.random.Generator) -> np.ndarray:
    """The standard corruption with independently placed (overlapping) events."""
    n = len(truth)
    y = truth + rng.normal(0.0, NOISE_M, truth.shape)

    def direction():
        d = rng.normal(size=3)
        return d / np.linalg.norm(d)

    seconds = n / fps
    for _ in range(rng.poisson(SWAPS_PER_S * seconds)):
        length = int(rng.integers(1, 21))
        a = int(rng.integers(5, n - length - 5))
        y[a : a + length] += direction() * rng.uniform(0.05, 0.40)
    for _ in range(rng.poisson(POPS_PER_S * seconds)):
        a = int(rng.integers(5, n - 6))
        y[a] += direction() * rng.uniform(0.02, 0.10)
    return y


#: Built overlaps: (name, [(start offset, length, size m, direction index)...]) relative to an
#: anchor frame; each pattern is placed every 2 s.
_DIRS = np.array([[0.6, 0.64, -0.48], [-0.36, 0.48, 0.8], [0.8, -0.6, 0.0], [0.0, 0.6, 0.8]])
KINDS = {
    "nested: 4 frames inside 14": [(0, 14, 0.25, 0), (5, 4, 0.15, 1)],
    "nested, sharing the start: 5 inside 12": [(0, 12, 0.20, 0), (0, 5, 0.20, 2)],
    "chained: 10 then 10 frames, sharing an edge": [(0, 10, 0.20, 0), (10, 10, 0.30, 1)],
    "chained, overlapping: 12 and 12, 3 shared": [(0, 12, 0.25, 0), (9, 12, 0.20, 3)],
    "chained three: 6 + 8 + 5 frames": [(0, 6, 0.15, 0), (6, 8, 0.30, 1), (14, 5, 0.20, 2)],
    "pop inside a swap: 60 mm in the middle of 12 frames": [(0, 12, 0.25, 0), (6, 1, 0.06, 1)],
    "pop on a swap's last frame": [(0, 10, 0.25, 0), (9, 1, 0.08, 2)],
    "pop just after a swap (its edge)": [(0, 10, 0.25, 0), (10, 1, 0.08, 2)],
    "two chained swaps and a pop on the shared edge": [
        (0, 12, 0.30, 0),
        (9, 16, 0.15, 1),
        (25, 1, 0.05, 3),
    ],
}


def built(truth: np.ndarray, fps: float, pattern, rng: np.random.Generator) -> np.ndarray:
    y = truth + rng.normal(0.0, NOISE_M, truth.shape)
    step = int(2 * fps)
    for anchor in range(step, len(truth) - step, step):
        for off, length, size, d in pattern:
            y[anchor + off : anchor + off + length] += size * _DIRS[d]
    return y


def stats(y_clean: np.ndarray, truth: np.ndarray) -> tuple[float, float, float, float, int]:
    e = 1e3 * np.linalg.norm(y_clean - truth, axis=1)
    i = int(np.argmax(e))
    return (
        float(np.sqrt(np.mean(e**2))),
        float(np.percentile(e, 99)),
        float(np.percentile(e, 99.9)),
        float(e[i]),
        i,
    )


def long_takes(lines: list[str], seeds: int) -> None:
    lines += [
        f"### Long takes, standard corruption with overlapping events ({seeds} seeds)",
        "",
        "| take | fps | minutes | RMSE mm (mean / worst seed) | 99th pct mm | 99.9th pct mm | "
        "worst frame mm (frame, seed) | raw RMSE mm |",
        "|---|---|---|---|---|---|---|---|",
    ]
    cases = [
        ("locomotion: 94_01 + 01_01 + 131_03 looped", ("94_01", "01_01", "131_03"), 30, 4.0),
        ("locomotion at 24 fps: 01_01 + 94_01 + 131_01", ("01_01", "94_01", "131_01"), 24, 2.0),
        ("dance: 05_20-mb looped", ("05_20-mb",), 30, 1.0),
        ("dance at 24 fps: 05_20-mb looped", ("05_20-mb",), 24, 1.0),
    ]
    for label, names, fps, minutes in cases:
        found = [hip120(n) for n in names]
        if any(f is None for f in found):
            lines.append(f"| {label} | not found: left out |" + " |" * 6)
            continue
        decim = round(120 / fps)
        minutes = quick(minutes, 20 / 60)
        truth = join([f[::decim] for f in found], fps, int(minutes * 60 * fps))
        out = []
        for s in range(seeds):
            y = corrupt_free(truth, fps, np.random.default_rng(1900 + s))
            st = stats(clean_positions(y, fps).position, truth)
            raw = float(np.sqrt(np.mean((1e3 * np.linalg.norm(y - truth, axis=1)) ** 2)))
            out.append((*st, raw, s))
        o = np.array(out)
        w = int(np.argmax(o[:, 3]))
        lines.append(
            f"| {label} | {fps} | {minutes:.2f} | {o[:, 0].mean():.1f} / {o[:, 0].max():.1f} | "
            f"{o[:, 1].max():.0f} | {o[:, 2].max():.0f} | {o[w, 3]:.0f} ({int(o[w, 4])}, "
            f"{int(o[w, 6])}) | {o[:, 5].mean():.0f} |"
        )
    lines.append("")


def built_cases(lines: list[str], seeds: int) -> None:
    lines += [
        f"### Built overlaps, every 2 s on 94_01 at 30 fps, 5.2 mm noise ({seeds} seeds)",
        "",
        "| kind | RMSE mm (worst seed) | 99th pct mm | 99.9th pct mm | worst frame mm |",
        "|---|---|---|---|---|",
    ]
    p = hip120("94_01")
    if p is None:
        lines.append("| 94_01 not found: left out | | | | |")
        return
    truth = p[::4][: quick(None, 600)]
    for kind, pattern in KINDS.items():
        o = np.array(
            [
                stats(clean_positions(built(truth, 30, pattern, np.random.default_rng(s)), 30)
                      .position, truth)[:4]
                for s in range(seeds)
            ]
        )  # fmt: skip
        lines.append(
            f"| {kind} | {o[:, 0].max():.1f} | {o[:, 1].max():.0f} | {o[:, 2].max():.0f} | "
            f"{o[:, 3].max():.0f} |"
        )
    lines.append("")


def main() -> None:
    seeds = 1 if QUICK else 3
    lines = [
        "# Long takes and compound glitches",
        "",
        f"`bench/long_takes.py`{' (quick mode: 20 s takes)' if QUICK else ''}: the default on "
        "1-4 minute takes at 24 and 30 fps with the standard corruption, events placed "
        "independently (so they overlap), and on overlaps built one kind at a time. Errors "
        "are 3-D distances to the truth.",
        "",
    ]
    long_takes(lines, seeds)
    built_cases(lines, seeds)
    publish(lines, "long_takes.md")


if __name__ == "__main__":
    main()
