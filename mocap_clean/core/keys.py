"""Key reduction after a bake: few Bezier keys that stay within a tolerance of the dense curve.

A baked curve has a key on every frame. A reduced curve keeps some of those keys, each with
the dense curve's own slope, and Bezier handles a third of the way to the neighbouring keys.
With handles at a third of the interval Blender's Bezier segment is exactly the cubic Hermite
interpolant of the two keys' values and slopes (its x runs linearly in the curve parameter),
so :meth:`ReducedCurve.evaluate` reproduces what Blender will draw and play, and the error
can be measured here, on every frame, before anything is written.

Keys are chosen greedily from the first frame: each next key is the farthest one (among spans
of 2 to 256 frames, a longer span tried where the shorter one fitted) whose segment stays
within the tolerance on every frame it covers. The tolerance therefore holds by construction
on every original frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .params import ParamInfo, check_ranges

#: Segment lengths tried, frames (geometric: few evaluations per frame).
SPANS = (2, 3, 4, 5, 6, 8, 10, 12, 16, 20, 24, 32, 40, 48, 64, 96, 128, 192, 256)


@dataclass(frozen=True)
class KeyTolerance:
    """How far a reduced curve may stray from the cleaned one, on any frame.

    Attributes
    ----------
    location_mm : float
        Bone locations, mm (the bone's world distance).
    rotation_deg : float
        Bone rotations, degrees (the angle between the rotations).
    """

    location_mm: float = 0.5
    rotation_deg: float = 0.5

    def __post_init__(self) -> None:
        check_ranges(self, TOLERANCE_INFO)


#: The one description of each tolerance (panel, ``--help``, validation).
TOLERANCE_INFO = {
    "location_mm": ParamInfo(
        "Location mm",
        "Key reduction: largest distance of a reduced location from the cleaned one",
        "mm",
        lo=0.001,
        hi=100.0,
        soft_hi=5.0,
        step=1,
        precision=2,
    ),
    "rotation_deg": ParamInfo(
        "Rotation deg",
        "Key reduction: largest angle between a reduced rotation and the cleaned one",
        "degrees",
        lo=0.001,
        hi=45.0,
        soft_hi=5.0,
        step=1,
        precision=2,
    ),
}

#: Per-channel share of a rotation tolerance (radians per radian of tolerance): an error of
#: e on each channel moves the rotation by at most 3e (Euler: three axis rotations), 4e
#: (quaternion components: twice the chord, of a 4-vector), or (1 + pi sqrt 3) e
#: (axis-angle: the angle, and the axis times an angle of up to pi).
ROTATION_CHANNEL_SHARE = {
    "euler": 1.0 / 3.0,
    "quaternion": 0.25,
    "axis_angle": 1.0 / (1.0 + math.pi * math.sqrt(3.0)),
}


@dataclass(frozen=True)
class ReducedCurve:
    """Kept keys of one curve: ``frames``, ``values`` and ``slopes`` (value units per frame),
    (K,) each, and the worst deviation from the dense curve on its frames (value units)."""

    frames: np.ndarray
    values: np.ndarray
    slopes: np.ndarray
    max_error: float

    def handles(self) -> tuple[np.ndarray, np.ndarray]:
        """(left, right) handle positions (K, 2) as (frame, value), a third of the way to
        the neighbouring keys along each key's slope (the ends: a third of the one
        neighbouring interval)."""
        gap = np.diff(self.frames) / 3.0
        left_dx = np.concatenate([[gap[0] if len(gap) else 1.0], gap])
        right_dx = np.concatenate([gap, [gap[-1] if len(gap) else 1.0]])
        left = np.stack([self.frames - left_dx, self.values - self.slopes * left_dx], 1)
        right = np.stack([self.frames + right_dx, self.values + self.slopes * right_dx], 1)
        return left, right

    def evaluate(self, frames: np.ndarray) -> np.ndarray:
        """The reduced curve's values at ``frames`` (within its key range), as Blender's
        Bezier evaluates them."""
        return _hermite(self.frames, self.values, self.slopes, np.asarray(frames, float))


def _hermite(kf, kv, ks, x):
    seg = np.clip(np.searchsorted(kf, x, side="right") - 1, 0, max(len(kf) - 2, 0))
    if len(kf) == 1:
        return np.full(len(x), kv[0])
    x0, x1 = kf[seg], kf[seg + 1]
    h = x1 - x0
    t = (x - x0) / h
    return _hermite_t(kv[seg], kv[seg + 1], ks[seg] * h, ks[seg + 1] * h, t)


def _hermite_t(y0, y1, d0, d1, t):
    """Cubic Hermite on t in [0, 1]: values y0, y1, slopes d0, d1 (per unit t)."""
    t2 = t * t
    t3 = t2 * t
    return (
        (2 * t3 - 3 * t2 + 1) * y0
        + (t3 - 2 * t2 + t) * d0
        + (-2 * t3 + 3 * t2) * y1
        + (t3 - t2) * d1
    )


def _fits(v: np.ndarray, s: np.ndarray, i: int, j: int, tol: float) -> bool:
    """Whether the segment from sample i to j stays within ``tol`` of the samples between."""
    span = j - i
    t = np.arange(1, span) / span
    fit = _hermite_t(v[i], v[j], s[i] * span, s[j] * span, t)
    return bool(np.all(np.abs(fit - v[i + 1 : j]) <= tol))


def dense_slopes(values: np.ndarray) -> np.ndarray:
    """Slopes (per frame) of dense per-frame samples (..., N): central differences,
    one-sided at the ends."""
    s = np.empty_like(values)
    s[..., 1:-1] = 0.5 * (values[..., 2:] - values[..., :-2])
    s[..., 0] = values[..., 1] - values[..., 0]
    s[..., -1] = values[..., -1] - values[..., -2]
    return s


def reduce_curves(frames: np.ndarray, values: np.ndarray, tolerance: np.ndarray) -> list:
    """Reduce C curves sampled on one grid of consecutive frames.

    Parameters
    ----------
    frames : ndarray, shape (N,)
        The dense keys' frames, evenly spaced (a bake: one key per frame or per step).
    values : ndarray, shape (C, N)
        The dense keys' values, per curve in its own units.
    tolerance : ndarray, shape (C,)
        Largest deviation allowed on any frame, in each curve's units (> 0).

    Returns
    -------
    list of ReducedCurve
        One per curve; the first and last frame are always kept.
    """
    frames = np.asarray(frames, float)
    values = np.atleast_2d(np.asarray(values, float))
    tol = np.broadcast_to(np.asarray(tolerance, float), values.shape[:1])
    c_, n = values.shape
    if np.any(tol <= 0) or not np.isfinite(tol).all():
        raise ValueError("key tolerances must be positive")
    if n < 2:
        return [ReducedCurve(frames, values[c], np.zeros(n), 0.0) for c in range(c_)]
    slopes = dense_slopes(values)  # per sample
    step = (frames[-1] - frames[0]) / (n - 1)
    # best[c, i]: the longest span from sample i whose segment stays within the tolerance
    best = np.ones((c_, n), np.int64)
    # longer spans are tried only where the previous one fitted (a span that does not fit
    # rarely has a longer one that does; skipping those costs a few keys, never accuracy)
    cand_c, cand_i = np.repeat(np.arange(c_), n - 1), np.tile(np.arange(n - 1), c_)
    for span in SPANS:
        keep = cand_i + span < n
        cand_c, cand_i = cand_c[keep], cand_i[keep]
        if len(cand_i) == 0:
            break
        t = np.arange(1, span) / span
        y0, y1 = values[cand_c, cand_i, None], values[cand_c, cand_i + span, None]
        d0 = slopes[cand_c, cand_i, None] * span
        d1 = slopes[cand_c, cand_i + span, None] * span
        fit = _hermite_t(y0, y1, d0, d1, t[None, :])
        inner = values[cand_c[:, None], cand_i[:, None] + np.arange(1, span)[None, :]]
        ok = np.abs(fit - inner).max(axis=-1) <= tol[cand_c]
        best[cand_c[ok], cand_i[ok]] = span
        cand_c, cand_i = cand_c[ok], cand_i[ok]
    out = []
    for c in range(c_):
        kept = [0]
        i = 0
        while i < n - 1:
            last = n - 1  # straight to the end when that segment fits
            if last - i <= SPANS[-1] and _fits(values[c], slopes[c], i, last, tol[c]):
                i = last
            else:
                i = min(i + int(best[c, i]), last)
            kept.append(i)
        kf, kv, ks = frames[kept], values[c, kept], slopes[c, kept] / step
        err = float(np.abs(_hermite(kf, kv, ks, frames) - values[c]).max())
        out.append(ReducedCurve(kf, kv, ks, err))
    return out
