"""Takes whose frames repeat in a regular pattern: captured at a lower rate, then re-timed by
holding every sample for k frames (60 Hz doubled to 120: every other frame repeats).

Such a take carries fps / k samples per second. Cleaned frame by frame it looks like a take
full of one-frame holds and steps, and the noise and swap tests go wrong; cleaned at its true
rate (one frame per sample) it is an ordinary take. The frames in between are then filled from
the smoother's states: between two known states (position, velocity, acceleration) the
white-jerk model's mean path is the quintic that matches both (it minimises the integral of
squared jerk), so the result is smooth at the take's own frame rate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Share of the runs of identical frames that must have the same length k >= 2 (the others:
#: multiples of k, e.g. a dropout hold in the original samples; and the take's two ends).
_REGULAR_SHARE = 0.9
#: Fewest runs for a pattern to count.
_MIN_RUNS = 16


@dataclass(frozen=True)
class RepeatPattern:
    """Every sample held for ``k`` frames; the samples sit on frames ``phase + m k``.

    ``grid`` holds the frame (time) of each sample, in order; a partial first run (frames
    before ``phase``) holds the sample of frame ``phase - k``, which is negative: its value is
    read from frame 0 (``source``).
    """

    k: int
    phase: int
    grid: np.ndarray  # (M,) frame numbers of the samples, phase - k (if phase > 0), phase, ...
    source: np.ndarray  # (M,) frame each sample's value is read from (>= 0)


def repeat_pattern(y: np.ndarray, valid: np.ndarray) -> RepeatPattern | None:
    """The regular repeat pattern of one channel, or None.

    Parameters
    ----------
    y : ndarray, shape (N, 3)
        Positions, m.
    valid : ndarray of bool, shape (N,)
        Only complete takes (every frame valid) are considered.
    """
    n = len(y)
    if not valid.all() or n < 2 * _MIN_RUNS:
        return None
    new = np.ones(n, bool)
    new[1:] = np.any(y[1:] != y[:-1], axis=1)  # a frame that starts a run
    starts = np.flatnonzero(new)
    lengths = np.diff(np.append(starts, n))
    inner = lengths[1:-1]
    if len(inner) < _MIN_RUNS:
        return None
    values, counts = np.unique(inner, return_counts=True)
    k = int(values[np.argmax(counts)])
    if k < 2 or counts.max() < _REGULAR_SHARE * len(inner) or np.any(inner % k):
        return None
    phase = int(starts[1] % k) if len(starts) > 1 else 0
    if lengths[0] > k or lengths[-1] > k or np.any((starts[1:] - phase) % k):
        return None
    grid = np.arange(phase, n, k)
    source = grid.copy()
    if phase > 0:
        grid = np.concatenate([[phase - k], grid])
        source = np.concatenate([[0], source])
    return RepeatPattern(k, phase, grid, source)


def quintic_fill(
    pattern: RepeatPattern,
    n: int,
    fps: float,
    pos: np.ndarray,
    vel: np.ndarray,
    acc: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity, acceleration at every frame 0..n-1 from the samples' states.

    Parameters
    ----------
    pattern : RepeatPattern
    n : int
        Frames of the take.
    fps : float
        The take's frame rate, Hz.
    pos, vel, acc : ndarray, shape (M, 3)
        States of the samples (m, m/s, m/s^2), one per ``pattern.grid`` frame.

    Returns
    -------
    (N, 3) arrays: m, m/s, m/s^2.
    """
    frames = np.arange(n)
    grid = pattern.grid
    h = pattern.k / fps  # s between samples
    j = np.clip(np.searchsorted(grid, frames, side="right") - 1, 0, len(grid) - 1)
    last = j == len(grid) - 1
    j1 = np.minimum(j + 1, len(grid) - 1)
    s = ((frames - grid[j]) / pattern.k)[:, None]  # 0 <= s < 1 within an interval
    # quintic Hermite basis (value, slope, curvature at both ends) and its derivatives
    s2, s3, s4, s5 = s * s, s**3, s**4, s**5
    basis = [
        (
            1 - 10 * s3 + 15 * s4 - 6 * s5,
            -30 * s2 + 60 * s3 - 30 * s4,
            -60 * s + 180 * s2 - 120 * s3,
        ),
        (
            s - 6 * s3 + 8 * s4 - 3 * s5,
            1 - 18 * s2 + 32 * s3 - 15 * s4,
            -36 * s + 96 * s2 - 60 * s3,
        ),
        (
            0.5 * s2 - 1.5 * s3 + 1.5 * s4 - 0.5 * s5,
            s - 4.5 * s2 + 6 * s3 - 2.5 * s4,
            1 - 9 * s + 18 * s2 - 10 * s3,
        ),
        (10 * s3 - 15 * s4 + 6 * s5, 30 * s2 - 60 * s3 + 30 * s4, 60 * s - 180 * s2 + 120 * s3),
        (-4 * s3 + 7 * s4 - 3 * s5, -12 * s2 + 28 * s3 - 15 * s4, -24 * s + 84 * s2 - 60 * s3),
        (0.5 * s3 - s4 + 0.5 * s5, 1.5 * s2 - 4 * s3 + 2.5 * s4, 3 * s - 12 * s2 + 10 * s3),
    ]
    ends = [pos[j], h * vel[j], h * h * acc[j], pos[j1], h * vel[j1], h * h * acc[j1]]
    p = sum(b[0] * e for b, e in zip(basis, ends, strict=True))
    v = sum(b[1] * e for b, e in zip(basis, ends, strict=True)) / h
    a = sum(b[2] * e for b, e in zip(basis, ends, strict=True)) / (h * h)
    # after the last sample: its own motion, at most k - 1 frames
    dt = ((frames - grid[j]) / fps)[:, None]
    p = np.where(last[:, None], pos[j] + vel[j] * dt + 0.5 * acc[j] * dt * dt, p)
    v = np.where(last[:, None], vel[j] + acc[j] * dt, v)
    a = np.where(last[:, None], acc[j], a)
    return p, v, a
