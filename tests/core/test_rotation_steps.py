"""The rotation clean's cheaper steps (issue 17 §1) give what the steps they replace gave, bit
for bit: the search reference's running median by a sorting network against np.median (exact
zeros of either sign and ties included), and the steps a memo keeps (the output conversion,
the references and deviations) the same with a memo as without, a redo finding them."""

from __future__ import annotations

import itertools

import numpy as np

from mocap_clean.core import memo, rows
from mocap_clean.core import rotations as rot
from mocap_clean.core.rotations import RotationSettings, rotation_params
from mocap_clean.take.body import clean_rotation_track


def median_by_numpy(q: np.ndarray, width: int) -> np.ndarray:
    """The running median as it was computed before the network (np.median of each
    window, the ends repeated, normalised)."""
    half = width // 2
    windows = np.lib.stride_tricks.sliding_window_view(q, width, axis=0)
    med = np.median(windows, axis=-1)
    med = np.concatenate([med[:1].repeat(half, 0), med, med[-1:].repeat(half, 0)])
    return med / np.linalg.norm(med, axis=1, keepdims=True)


def bits(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a).tobytes()


def test_the_network_sorts_every_input_of_seven():
    # the 0/1 principle: a comparator network that sorts every 0/1 input sorts every input
    for ones in itertools.product([0.0, 1.0], repeat=7):
        v = [np.array([[x]]) for x in ones]
        for layer in rot._MEDIAN_7:
            for a, b in layer:
                v[a], v[b] = np.minimum(v[a], v[b]), np.maximum(v[a], v[b])
        assert [float(x[0, 0]) for x in v] == sorted(ones)


def test_the_running_median_is_np_median_bit_for_bit():
    rng = np.random.default_rng(17)
    # a moving bone, with glitches
    q = rot.continuous(rot.quat_exp(np.cumsum(rng.normal(0, 0.05, (3000, 3)), axis=0)))
    q[rng.choice(3000, 40, replace=False)] *= -1.0
    q = rot.continuous(q)
    assert bits(rot._median_reference(q, 7)) == bits(median_by_numpy(q, 7))
    # a rotation about one axis: exact zeros of both signs in two components, and ties
    angle = np.round(rng.normal(0, 0.3, 500), 2)
    e = np.zeros((500, 3))
    e[:, 2] = angle
    qz = rot.euler_to_quat(e, "XYZ")
    qz[::3, 1] = -0.0
    qz[1::5, 2] = -0.0
    assert np.any(np.signbit(qz[:, 1:3]) & (qz[:, 1:3] == 0))
    assert bits(rot._median_reference(qz, 7)) == bits(median_by_numpy(qz, 7))
    # other widths and short tracks: np.median as before
    assert bits(rot._median_reference(q, 9)) == bits(median_by_numpy(q, 9))
    assert bits(rot._median_reference(q[:7], 7)) == bits(q[:7])


def test_the_memo_kept_steps_are_the_clean_without_a_memo():
    rng = np.random.default_rng(5)
    t = np.arange(1200) / 120.0
    e = np.stack([0.6 * np.sin(1.3 * t), 0.4 * np.sin(0.7 * t + 1), 0.3 * np.cos(2 * t)], 1)
    e = e + rng.normal(0, np.radians(1.0), e.shape)
    e[400, 1] += np.radians(15.0)  # a one-frame pop of 11.8 degrees: Min Pop 10 repairs it, 12 not
    e[800:802, 0] += np.radians(35.0)  # one both repair
    fresh = {p: clean_rotation_track(e, "ZXY", 120.0, RotationSettings(p)) for p in (10, 12)}
    kept = memo.Memo()
    for p in (10, 12, 10):
        with memo.using(kept):
            before = kept.hits
            res = rot.clean_rotations(
                e, 120.0, rotation_params(120.0, RotationSettings(p)),
                representation="euler", order="ZXY",
            )  # fmt: skip
        assert bits(res.rotations) == bits(fresh[p].rotations)
        assert bits(res.angular_velocity) == bits(fresh[p].angular_velocity)
        assert res.report == fresh[p].report
    assert kept.hits > before  # the third clean found its steps (fails if nothing is kept)
    assert not np.array_equal(fresh[10].repaired, fresh[12].repaired)  # the pops differ


def test_short_row_sums_and_norms_are_numpys_bit_for_bit():
    rng = np.random.default_rng(23)
    for shape in [(4500, 3), (4500, 4), (2, 2, 999, 3), (7, 5), (3,), (4,)]:
        a = rng.normal(size=shape) * 10.0 ** rng.uniform(-150, 150, shape[:-1] + (1,))
        flat = a.reshape(-1)
        flat[rng.choice(flat.size, max(1, flat.size // 50), replace=False)] = 0.0
        flat[rng.choice(flat.size, max(1, flat.size // 50), replace=False)] = -0.0
        if flat.size > 10:
            flat[:3] = [np.nan, np.inf, 5e-324]
        view = np.concatenate([a, a], axis=-1)[..., : shape[-1]]  # a strided view
        for x in (a, view):
            assert bits(rows.rowsum(x)) == bits(np.sum(x, axis=-1))
            assert bits(rows.norm(x)) == bits(np.linalg.norm(x, axis=-1))
    q = rot.quat_exp(rng.normal(0, 1, (500, 3)))
    assert bits(rot.quat_log(q[0])) == bits(rot.quat_log(q[:1])[0])  # one rotation alone


def continuous_euler_before(q: np.ndarray, order: str, start: np.ndarray) -> np.ndarray:
    """continuous_euler as it was (the full matrix, np.argmin over the two solutions)."""
    i, j, k = (rot._AXIS[c] for c in order)
    sign = 1.0 if (i, j, k) in ((0, 1, 2), (1, 2, 0), (2, 0, 1)) else -1.0
    m = rot.quat_to_matrix(q)
    b = np.arcsin(np.clip(-sign * m[..., k, i], -1.0, 1.0))
    a = np.arctan2(sign * m[..., k, j], m[..., k, k])
    c = np.arctan2(sign * m[..., j, i], m[..., i, i])
    first = np.empty(q.shape[:-1] + (3,))
    first[..., i], first[..., j], first[..., k] = a, b, c
    second = np.empty_like(first)
    second[..., i], second[..., j], second[..., k] = a + np.pi, np.pi - b, c + np.pi
    cand = np.stack([first, second])
    s0 = int(np.argmin([np.sum(rot._wrapped(x[0] - start) ** 2) for x in cand]))
    step = np.sum(rot._wrapped(cand[None, :, 1:] - cand[:, None, :-1]) ** 2, axis=-1)
    f = np.argmin(step, axis=1).T
    span = 1
    while span < len(f):
        f[span:] = np.take_along_axis(f[span:], f[:-span], axis=1)
        span *= 2
    states = np.concatenate([[s0], f[:, s0]])
    chosen = cand[states, np.arange(len(q))]
    chosen[0] = chosen[0] + 2 * np.pi * np.round((start - chosen[0]) / (2 * np.pi))
    return np.unwrap(chosen, axis=0)


def test_the_euler_conversion_is_as_before_bit_for_bit():
    rng = np.random.default_rng(29)
    v = np.cumsum(rng.normal(0, 0.15, (3000, 3)), axis=0)
    v[1000:1100] = [0.0, np.pi / 2, 0.0]  # through gimbal lock and held there
    q = rot.continuous(rot.quat_exp(v))
    for order in rot.ORDERS:
        start = rng.normal(0, 3, 3)
        assert bits(rot.continuous_euler(q, order, start)) == bits(
            continuous_euler_before(q, order, start)
        )
        entries = rot._matrix_entries(q, [(r, c) for r in range(3) for c in range(3)])
        m = rot.quat_to_matrix(q)
        assert all(bits(m[..., r, c]) == bits(e) for (r, c), e in entries.items())
