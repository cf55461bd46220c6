"""Compound glitches (issue 19 §1): overlapping swaps and pops, repaired as their parts.

Each kind is built every 2 s into a 30 fps walk with 5.2 mm noise (the bench's standard);
the frames of every event must come back within a few noise deviations of the truth, and the
same take without the events must come back unrepaired.
"""

from __future__ import annotations

import numpy as np
import pytest

from mocap_clean.core import clean_positions
from tests.conftest import walk

SIGMA = 0.0052  # m per axis
FPS = 30
_DIRS = np.array([[0.6, 0.64, -0.48], [-0.36, 0.48, 0.8], [0.8, -0.6, 0.0], [0.0, 0.6, 0.8]])

#: (start offset, length, size m, direction index) per displaced segment of one event
KINDS = {
    "nested": [(0, 14, 0.25, 0), (5, 4, 0.15, 1)],
    "nested sharing the start": [(0, 12, 0.20, 0), (0, 5, 0.20, 2)],
    "chained sharing an edge": [(0, 10, 0.20, 0), (10, 10, 0.30, 1)],
    "chained overlapping by 3 frames": [(0, 12, 0.25, 0), (9, 12, 0.20, 3)],
    "chained three": [(0, 6, 0.15, 0), (6, 8, 0.30, 1), (14, 5, 0.20, 2)],
    "pop inside a swap": [(0, 12, 0.25, 0), (6, 1, 0.06, 1)],
}


def _take(seed: int, pattern) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(truth, noisy take, the take with the events, the events' frames) - (N, 3) m."""
    truth, _ = walk(FPS, 30)
    noisy = truth + np.random.default_rng(seed).normal(0.0, SIGMA, truth.shape)
    y = noisy.copy()
    hit = np.zeros(len(truth), bool)
    for anchor in range(2 * FPS, len(truth) - 2 * FPS, 2 * FPS):
        for off, length, size, d in pattern:
            y[anchor + off : anchor + off + length] += size * _DIRS[d]
            hit[anchor + off : anchor + off + length] = True
    return truth, noisy, y, hit


@pytest.mark.parametrize("kind", list(KINDS))
@pytest.mark.parametrize("seed", [0, 1])
def test_compound_event_is_repaired(kind, seed):
    truth, _, y, hit = _take(seed, KINDS[kind])
    r = clean_positions(y, FPS)
    err = np.linalg.norm(r.position - truth, axis=1)
    assert r.repaired[hit].all()
    # raw frames are 150-500 mm off; repaired, within a few noise deviations (3-D: sqrt 3 sigma)
    assert err[hit].max() < 5.0 * np.sqrt(3.0) * SIGMA
    assert np.sqrt(np.mean(err**2)) < 1.2 * np.sqrt(3.0) * SIGMA


@pytest.mark.parametrize("seed", [0, 1])
def test_same_take_without_the_events_is_not_repaired(seed):
    _, noisy, _, _ = _take(seed, [])
    r = clean_positions(noisy, FPS)
    assert r.report.frames_repaired == 0
    assert r.report.segments == ()
