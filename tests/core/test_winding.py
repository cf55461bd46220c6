"""core.winding against closed forms: whole turns added, the sign of a quaternion."""

from __future__ import annotations

import numpy as np

from mocap_clean.core import winding


def test_whole_turns_bring_an_angle_nearest_the_reference():
    rng = np.random.default_rng(17)
    ref = np.cumsum(rng.normal(0.0, 0.05, 500))  # rad, a wandering cleaned curve
    turns = rng.integers(-3, 4, 500)
    jitter = rng.uniform(-0.4, 0.4, 500) * np.pi  # within half a turn of the reference
    raw = ref + jitter - 2 * np.pi * turns
    offset = winding.wind_onto(raw, ref)
    assert np.array_equal(offset, 2 * np.pi * turns)  # exactly the turns taken off
    assert np.allclose(raw + offset, ref + jitter)
    # degrees: +720 against the reference comes back onto it
    deg = np.degrees(ref)
    assert np.allclose(deg + 720.0 + winding.wind_onto(deg + 720.0, deg, 360.0), deg)


def test_quaternions_go_to_the_reference_hemisphere():
    rng = np.random.default_rng(3)
    q = rng.normal(size=(200, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    flip = rng.random(200) < 0.5
    raw = np.where(flip[:, None], -q, q)
    signs = winding.quaternion_signs(raw, q)
    assert np.array_equal(signs, np.where(flip, -1.0, 1.0))
    assert np.allclose(signs[:, None] * raw, q)
