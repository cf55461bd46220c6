"""Blending a cleaned part into the untouched take (issue 17 §8): the ramp against its closed
form (constant raw 0, constant clean 1 gives the ramp itself), frames outside exactly raw,
slerp of rotations against scipy's, Euler winding continuous across the ramps."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from mocap_clean.core.blend import (
    blend_rotations,
    blend_values,
    blend_weights,
    context_slice,
    edge_distance,
)
from mocap_clean.core.rotations import euler_to_quat


def slow_ramp(inside: list[bool], blend: int) -> list[float]:
    """The ramp frame by frame: walk out from each frame to the nearest untouched frame (a
    take's end is none), then 0.5 - 0.5 cos(pi d / (blend + 1)), 1 from blend + 1 on."""
    n = len(inside)
    out = []
    for k in range(n):
        if not inside[k]:
            out.append(0.0)
            continue
        d = math.inf
        for j in range(n):
            if not inside[j]:
                d = min(d, abs(j - k))
        if d > blend:
            out.append(1.0)
        else:
            out.append(0.5 - 0.5 * math.cos(math.pi * d / (blend + 1)))
    return out


@pytest.mark.parametrize("blend", [0, 1, 4, 7])
def test_constant_raw_and_clean_give_the_exact_ramp(blend):
    n = 60
    inside = np.zeros(n, bool)
    inside[0:12] = True  # touches the take's start: no ramp there
    inside[20:41] = True
    inside[47:50] = True  # shorter than two ramps: the ramps meet
    raw = np.zeros((n, 3))
    clean = np.ones((n, 3))
    out = blend_values(raw, clean, blend_weights(inside, blend))
    ref = np.array(slow_ramp(list(inside), blend))
    np.testing.assert_allclose(out, np.repeat(ref[:, None], 3, 1), rtol=0, atol=1e-15)
    assert np.all(out[~inside] == 0.0)
    if blend == 4:
        # frames 20-24 are 1-5 frames in: sin^2(pi d / 10) for d = 1..4, then 1
        d = np.arange(1, 5)
        np.testing.assert_allclose(out[20:24, 0], np.sin(np.pi * d / 10) ** 2, atol=1e-15)
        assert out[24, 0] == 1.0
    # the ramp is monotone up to the middle of the run and symmetric
    w = blend_weights(inside, blend)
    assert np.all(np.diff(w[19:31]) >= 0)
    np.testing.assert_array_equal(w[20:41], w[20:41][::-1])


def test_outside_is_raw_bit_for_bit_and_full_weight_is_clean():
    rng = np.random.default_rng(1)
    raw, clean = rng.normal(size=(2, 200, 3)) * 1e3
    inside = np.zeros(200, bool)
    inside[50:150] = True
    w = blend_weights(inside, 10)
    out = blend_values(raw, clean, w)
    assert np.array_equal(out[~inside], raw[~inside])
    assert np.array_equal(out[w == 1.0], clean[w == 1.0])
    assert (w == 1.0).sum() == 100 - 2 * 10
    # the whole take: no edge to meet, the clean itself
    assert np.array_equal(blend_values(raw, clean, blend_weights(np.ones(200, bool), 10)), clean)


def test_edge_distance_and_context():
    inside = np.array([0, 1, 1, 1, 0, 0, 1, 1], bool)
    np.testing.assert_array_equal(edge_distance(inside), [0, 1, 2, 1, 0, 0, 1, 2])
    np.testing.assert_array_equal(edge_distance(np.ones(3, bool)), [4, 4, 4])
    assert context_slice(inside, 2) == slice(0, 8)
    assert context_slice(np.arange(100) >= 60, 10) == slice(50, 100)
    with pytest.raises(ValueError, match="no frame"):
        context_slice(np.zeros(5, bool), 2)
    with pytest.raises(ValueError, match="blend_frames"):
        blend_weights(inside, -1)


@pytest.mark.parametrize("order", ["XYZ", "YXZ", "ZXY"])
def test_rotations_blend_by_slerp(order):
    rng = np.random.default_rng(7)
    n = 40
    raw = rng.uniform(-1.0, 1.0, (n, 3))
    clean = raw + rng.normal(0, 0.2, (n, 3))
    inside = np.zeros(n, bool)
    inside[5:35] = True
    w = blend_weights(inside, 8)
    out = blend_rotations(raw, clean, w, "euler", order)
    assert np.array_equal(out[~inside], raw[~inside])
    assert np.array_equal(out[w == 1.0], clean[w == 1.0])
    # scipy's slerp between each frame's raw and clean rotation, at w
    # scipy's extrinsic lower-case sequence is Blender's order, its angles in that order
    seq, idx = order.lower(), ["XYZ".index(a) for a in order]
    for k in np.flatnonzero((w > 0) & (w < 1)):
        pair = Rotation.from_euler(seq, np.stack([raw[k], clean[k]])[:, idx])
        want = Slerp([0.0, 1.0], pair)([w[k]])
        got = Rotation.from_euler(seq, out[k][None, idx])
        assert (want.inv() * got).magnitude()[0] < 1e-9


def test_euler_winding_stays_continuous_across_a_ramp():
    # raw near +179 degrees about Z, the cleaned part on the far side of the wrap (-178 wound
    # as -178): the blended frames go the short way, continuing the raw's winding
    n = 30
    raw = np.zeros((n, 3))
    raw[:, 2] = np.radians(179.0)
    clean = np.zeros((n, 3))
    clean[:, 2] = np.radians(-178.0)
    inside = np.zeros(n, bool)
    inside[10:] = True
    out = blend_rotations(raw, clean, blend_weights(inside, 6), "euler", "XYZ")
    steps = np.degrees(np.abs(np.diff(out[:, 2])))
    assert steps.max() < 1.0  # 3 degrees over 7 frames, never 357
    # the cleaned stretch itself whole turns from its cleaned numbers: 182 degrees
    np.testing.assert_allclose(np.degrees(out[17:, 2]), 182.0, atol=1e-9)


def test_quaternion_and_axis_angle_blends():
    n = 20
    angle = np.radians(np.linspace(10, 50, n))
    raw = np.stack([np.cos(angle / 2), 0 * angle, 0 * angle, np.sin(angle / 2)], 1)
    clean = euler_to_quat(np.stack([0 * angle, 0 * angle, angle + np.radians(20)], 1), "XYZ")
    clean = -clean  # the other hemisphere: the same rotations
    inside = np.zeros(n, bool)
    inside[4:16] = True
    w = blend_weights(inside, 5)
    out = blend_rotations(raw, clean, w, "quaternion")
    mid = (w > 0) & (w < 1)
    got = 2 * np.arctan2(out[mid, 3], out[mid, 0])
    np.testing.assert_allclose(got, angle[mid] + w[mid] * np.radians(20), atol=1e-12)
    assert np.all(np.sum(out[mid] * raw[mid], axis=1) > 0)  # on the raw's hemisphere
    aa_raw = np.stack([angle, 0 * angle, 0 * angle, 1 + 0 * angle], 1)
    aa_clean = np.stack([angle + np.radians(20), 0 * angle, 0 * angle, 1 + 0 * angle], 1)
    aa = blend_rotations(aa_raw, aa_clean, w, "axis_angle")
    np.testing.assert_allclose(aa[mid, 0], angle[mid] + w[mid] * np.radians(20), atol=1e-12)
