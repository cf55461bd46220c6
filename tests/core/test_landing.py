"""A jump's flight is not a marker swap (issue 19 §1).

CMU 01_01's hip at 30 fps (frames 3224-3537 of bench/long_takes.py's 30 fps locomotion take,
stored in data/landing_01_01.txt to 0.01 mm) holds a jump: 13 frames of flight under gravity
between a take-off and a landing. With the bench's noise-only draw for that take (seed 1901,
5.2 mm) the smoothing rounds the flight off and its residual looks like a 44 mm, 13-frame
swap; repaired as one, the take came back 48 mm off there. A real swap on the same frames
must still be found (its repair then carries the flight's rounding with it: its offset is
fitted against the same smoothing, 48 mm off at most, as before the motion check - a known
weakness, pinned here so that it does not grow).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mocap_clean.core import clean_positions

DATA = Path(__file__).resolve().parent / "data" / "landing_01_01.txt"
FPS = 30
SIGMA = 0.0052  # m per axis, the bench's noise
FLIGHT = (150, 163)  # frames of the flight in the excerpt (3374-3386 in the bench's take)


def noisy_take() -> tuple[np.ndarray, np.ndarray]:
    """(truth, observations) (N, 3) m: the excerpt and the bench's seed-1901 noise on it."""
    truth = np.loadtxt(DATA) * 1e-3
    # the bench draws the noise for its whole 7200-frame take; the excerpt starts at 3224
    noise = np.random.default_rng(1901).normal(0.0, SIGMA, (7200, 3))[3224 : 3224 + len(truth)]
    return truth, truth + noise


def test_the_flight_of_a_jump_is_not_repaired_as_a_swap():
    truth, y = noisy_take()
    res = clean_positions(y, FPS)
    a, b = FLIGHT
    assert not any(s < b + 5 and a - 5 < e for s, e, _ in res.report.segments)
    err = np.linalg.norm(res.position - truth, axis=1)
    # repaired as a swap the flight came back 48 mm off; smoothed, within 30 mm
    assert err.max() < 0.030


@pytest.mark.parametrize("size", [0.05, 0.10])
def test_a_real_swap_over_the_flight_is_still_repaired(size):
    truth, y = noisy_take()
    a, b = FLIGHT
    direction = np.array([0.6, 0.64, -0.48])
    y[a:b] += size * direction
    res = clean_positions(y, FPS)
    assert any(abs(s - a) <= 1 and abs(e - b) <= 1 for s, e, _ in res.report.segments)
    err = np.linalg.norm(res.position - truth, axis=1)
    assert err[a:b].max() < 0.050
