"""Shared fixtures: seeded synthetic takes with analytic truth."""

from __future__ import annotations

import numpy as np
import pytest


def walk(fps: float, seconds: float, speed: float = 1.3) -> tuple[np.ndarray, np.ndarray]:
    """A smooth walking hip path, m (and its analytic velocity, m/s)."""
    t = np.arange(int(round(seconds * fps))) / fps
    w = 2 * np.pi
    pos = np.stack(
        [
            speed * t + 0.03 * np.sin(w * 1.0 * t),
            0.02 * np.sin(w * 1.0 * t + 0.3),
            0.95 + 0.025 * np.sin(w * 2.0 * t),
        ],
        axis=1,
    )
    vel = np.stack(
        [
            speed + 0.03 * w * np.cos(w * t),
            0.02 * w * np.cos(w * t + 0.3),
            0.025 * 2 * w * np.cos(2 * w * t),
        ],
        axis=1,
    )
    return pos, vel


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20160101)
