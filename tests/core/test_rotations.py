"""Rotation cleaning (a first step of issue 11): conversions against scipy, continuity (sign
flips, 360-degree wraps, near gimbal lock), pops, noise, clean input, gaps, determinism."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mocap_clean.core.rotations import (
    ORDERS,
    clean_rotations,
    continuous,
    euler_to_quat,
    quat_to_euler,
)


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between rotations given as (w, x, y, z) quaternions, degrees (scipy)."""
    ra, rb = (Rotation.from_quat(q[:, [1, 2, 3, 0]]) for q in (a, b))
    return np.degrees((ra.inv() * rb).magnitude())


def motion(fps: float, seconds: float = 10.0) -> np.ndarray:
    """A smooth Euler track (x, y, z components, radians): swings and a steady turn."""
    t = np.arange(int(seconds * fps)) / fps
    return np.stack(
        [0.6 * np.sin(2 * np.pi * 0.5 * t), 0.3 * np.sin(2 * np.pi * 0.8 * t + 1), 1.0 * t], 1
    )


@pytest.mark.parametrize("order", ORDERS)
def test_euler_conversions_match_scipy(order, rng):
    e = rng.uniform(-1.5, 1.5, (200, 3))
    e[:10, "XYZ".index(order[1])] = np.radians(89.9)  # the middle angle near gimbal lock
    q = euler_to_quat(e, order)
    ref = Rotation.from_euler(order.lower(), e[:, ["XYZ".index(c) for c in order]])
    ref_q = ref.as_quat()[:, [3, 0, 1, 2]]  # scipy: (x, y, z, w)
    assert angle_deg(q, ref_q).max() < 1e-6
    back = quat_to_euler(q, order, near=e)
    assert np.abs(back - e).max() < 1e-6
    # the other solution is the same rotation
    other = quat_to_euler(q, order, near=e + np.array([np.pi, 0, np.pi]))
    assert angle_deg(euler_to_quat(other, order), q).max() < 1e-6


def test_quaternion_sign_flips_are_removed(rng):
    q = euler_to_quat(motion(120.0), "XYZ")
    flipped = q * rng.choice([-1.0, 1.0], (len(q), 1))
    c = continuous(flipped)
    assert np.all(np.sum(c[1:] * c[:-1], axis=1) > 0)
    assert np.array_equal(c[0], flipped[0])  # the first frame's sign is kept
    r = clean_rotations(flipped, 120.0, representation="quaternion")
    assert np.all(np.sum(r.rotations[1:] * r.rotations[:-1], axis=1) > 0)
    assert np.sign(r.rotations[0] @ flipped[0]) > 0


@pytest.mark.parametrize("order", ["XYZ", "ZXY"])
def test_noise_pops_and_wraps(order, rng):
    fps = 120.0
    true = motion(fps)
    y = true + rng.normal(0, np.radians(1.0), true.shape)
    y[500:502] += np.radians(40) * np.array([1.0, -0.5, 0.3])  # a two-frame solver glitch
    y[800:, 0] += 2 * np.pi  # one channel wrapped by 360 degrees for the rest of the take
    r = clean_rotations(y, fps, representation="euler", order=order)
    qt, qc, qy = (euler_to_quat(a, order) for a in (true, r.rotations, y))
    err, raw = angle_deg(qc, qt), angle_deg(qy, qt)
    assert np.sqrt(np.mean(err**2)) < 0.3 * np.sqrt(np.mean(raw**2))
    assert err[500:502].max() < 3.0 and raw[500:502].min() > 30.0
    assert r.repaired[500:502].all() and r.report.largest_correction_deg > 30.0
    # no 360-degree step that the motion does not make; the input's first winding kept
    assert np.degrees(np.abs(np.diff(r.rotations, axis=0))).max() < 5.0
    assert np.abs(r.rotations[0] - y[0]).max() < np.radians(5.0)
    assert r.report.noise_deg == pytest.approx(1.0, rel=0.35)


def test_clean_rotation_is_left_alone():
    true = motion(120.0)
    r = clean_rotations(true, 120.0, representation="euler", order="XYZ")
    assert angle_deg(euler_to_quat(r.rotations, "XYZ"), euler_to_quat(true, "XYZ")).max() < 0.01
    assert not r.repaired.any()


def test_angular_velocity_of_a_steady_turn():
    fps = 60.0
    t = np.arange(600) / fps
    e = np.stack([0 * t, 0 * t, 2.0 * t], 1)  # 2 rad/s about Z
    r = clean_rotations(e, fps, representation="euler", order="XYZ")
    assert np.abs(r.angular_velocity[5:-5] - [0, 0, 2.0]).max() < 1e-3


def test_gaps_deterministic_and_bad_input(rng):
    y = motion(120.0) + rng.normal(0, np.radians(0.5), (1200, 3))
    y[300:310] = np.nan
    a = clean_rotations(y, 120.0, representation="euler", order="YXZ")
    b = clean_rotations(y.copy(), 120.0, representation="euler", order="YXZ")
    assert np.isfinite(a.rotations).all() and a.repaired[300:310].all()
    assert np.array_equal(a.rotations, b.rotations)
    with pytest.raises(ValueError, match="order must be one of"):
        clean_rotations(y, 120.0, representation="euler", order="XXY")
    with pytest.raises(ValueError, match=r"shape \(N, 4\)"):
        clean_rotations(y, 120.0, representation="quaternion")
    with pytest.raises(ValueError, match="zero length"):
        clean_rotations(np.zeros((100, 4)), 120.0, representation="quaternion")
