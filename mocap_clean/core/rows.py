"""Sums and norms over a short last axis (a position's 3 axes, a quaternion's 4 entries), bit
for bit numpy's, without its loop per row.

``np.sum(a, axis=-1)`` adds fewer than 8 entries left to right (its pairwise summation starts
at 8) but runs its reduction loop once per row: on (4,500, 3) that is most of its time. The
same additions as whole columns give the same bits 5-9x faster
(tests/core/test_rotation_steps.py holds the bits on numpy 1.26 and 2.x).
"""

from __future__ import annotations

import numpy as np


def rowsum(a: np.ndarray) -> np.ndarray:
    """``np.sum(a, axis=-1)``, bit for bit, for a last axis of 2 to 7 entries (others: that
    call itself)."""
    if not 2 <= a.shape[-1] < 8:
        return np.sum(a, axis=-1)
    out = a[..., 0] + a[..., 1]
    for k in range(2, a.shape[-1]):
        out += a[..., k]
    return out


def norm(v: np.ndarray) -> np.ndarray:
    """``np.linalg.norm(v, axis=-1)``, bit for bit, for a short last axis (it is the square
    root of numpy's sum of the squares)."""
    return np.sqrt(rowsum(v * v))
