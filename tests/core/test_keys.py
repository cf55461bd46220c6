"""Key reduction: the tolerance holds on every frame, evaluation is Blender's Bezier with
handles at a third (checked against scipy's cubic Hermite spline and a direct Bezier)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicHermiteSpline

from mocap_clean.core.keys import reduce_curves


def bezier_eval(p0, p1, p2, p3, x, iters: int = 60):
    """A cubic Bezier's y at x, x found by bisection on the curve parameter (what Blender
    does, without its shortcuts)."""
    lo, hi = np.zeros_like(x), np.ones_like(x)
    for _ in range(iters):
        t = 0.5 * (lo + hi)
        bx = (1 - t) ** 3 * p0[0] + 3 * (1 - t) ** 2 * t * p1[0] + 3 * (1 - t) * t**2 * p2[0]
        bx = bx + t**3 * p3[0]
        lo, hi = np.where(bx < x, t, lo), np.where(bx < x, hi, t)
    t = 0.5 * (lo + hi)
    return (
        (1 - t) ** 3 * p0[1]
        + 3 * (1 - t) ** 2 * t * p1[1]
        + 3 * (1 - t) * t**2 * p2[1]
        + (t**3 * p3[1])
    )


def take_like(rng, n: int = 2000) -> np.ndarray:
    """Cleaned-take-like curves: smooth motion of a few frequencies (C=3, N)."""
    t = np.arange(n) / 120.0
    out = []
    for _ in range(3):
        f = rng.uniform(0.2, 2.0, 4)
        a = rng.uniform(0.01, 0.2, 4)
        ph = rng.uniform(0, 2 * np.pi, 4)
        out.append(np.sum(a[:, None] * np.sin(2 * np.pi * f[:, None] * t + ph[:, None]), 0))
    return np.array(out)


def test_tolerance_holds_and_keys_shrink(rng):
    values = take_like(rng)
    frames = np.arange(values.shape[1], dtype=float) + 1.0
    tol = np.array([5e-4, 1e-4, 2e-3])
    curves = reduce_curves(frames, values, tol)
    for c, curve in enumerate(curves):
        err = np.abs(curve.evaluate(frames) - values[c]).max()
        assert err <= tol[c] * (1 + 1e-9) and curve.max_error == pytest.approx(err)
        assert curve.frames[0] == frames[0] and curve.frames[-1] == frames[-1]
        assert len(curve.frames) * 5 <= len(frames)  # at least 5x fewer keys
        # the same curve as scipy's cubic Hermite spline through the kept keys and slopes
        ref = CubicHermiteSpline(curve.frames, curve.values, curve.slopes)(frames)
        assert np.abs(curve.evaluate(frames) - ref).max() < 1e-12


def test_handles_at_a_third_are_that_hermite(rng):
    values = take_like(rng, 600)[:1]
    frames = np.arange(600, dtype=float) * 4.0  # a bake every 4th frame
    (curve,) = reduce_curves(frames, values, [1e-3])
    left, right = curve.handles()
    x = np.linspace(curve.frames[0], curve.frames[-1], 997)
    seg = np.clip(np.searchsorted(curve.frames, x, side="right") - 1, 0, len(curve.frames) - 2)
    p0 = (curve.frames[seg], curve.values[seg])
    p1 = (right[seg, 0], right[seg, 1])
    p2 = (left[seg + 1, 0], left[seg + 1, 1])
    p3 = (curve.frames[seg + 1], curve.values[seg + 1])
    assert np.abs(bezier_eval(p0, p1, p2, p3, x) - curve.evaluate(x)).max() < 1e-9
    assert np.abs(curve.evaluate(frames) - values[0]).max() <= 1e-3


def test_steps_holds_and_noise_keep_what_they_need(rng):
    frames = np.arange(400, dtype=float)
    step = np.where(frames < 200, 0.0, 1.0)  # a keyed step: must stay a step
    noise = rng.normal(0, 1.0, 400)  # white noise at a tiny tolerance: nearly every key
    hold = np.full(400, 3.0)
    a, b, c = reduce_curves(frames, np.stack([step, noise, hold]), [1e-3, 1e-3, 1e-3])
    for curve, v in ((a, step), (b, noise), (c, hold)):
        assert np.abs(curve.evaluate(frames) - v).max() <= 1e-3
    assert len(c.frames) <= 4 and len(b.frames) > 350
    with pytest.raises(ValueError, match="positive"):
        reduce_curves(frames, step, [0.0])
