"""Lock Feet window by window (issue 18's memory budget): a take of one window is locked bit
for bit as the whole-take lock; a longer one nearly so, measured against the whole-take lock
(core.feet.lock_feet, itself tested against the synthetic walker's known contacts)."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_clean.core import feet
from mocap_clean.core.feet_chunks import lock_feet_chunked, window_frames
from mocap_clean.core.skeleton import forward

from .test_feet import noisy_walk


def chunked(sk, rot, loc, fps, chunk, **kw):
    """lock_feet_chunked on arrays: its emitted windows put back together."""
    out_rot, out_loc = np.full_like(rot, np.nan), np.full_like(loc, np.nan)
    out_changed = np.zeros(rot.shape[:2], bool)
    seen = []

    def emit(lo, hi, r, x, c):
        seen.append((lo, hi))
        out_rot[lo:hi], out_loc[lo:hi], out_changed[lo:hi] = r, x, c

    lock = lock_feet_chunked(sk, lambda f: (rot[f], loc[f]), len(rot), fps, emit, chunk=chunk,
                             **kw)  # fmt: skip
    if seen:  # in order, every frame once
        assert [lo for lo, _ in seen] == [0] + [hi for _, hi in seen[:-1]]
        assert seen[-1][1] == len(rot)
    return lock, out_rot, out_loc, out_changed, len(seen)


def test_a_take_of_one_window_is_locked_bit_for_bit_as_the_whole_take(rng):
    sk, rot, loc, _ = noisy_walk(120.0, rng)
    whole = feet.lock_feet(sk, rot, loc, 120.0, keep_first=1)
    lock, r, x, c, count = chunked(sk, rot, loc, 120.0, chunk=len(rot) * len(sk.names),
                                   keep_first=1)  # fmt: skip
    assert count == 1
    assert np.array_equal(r, whole.rotation) and np.array_equal(x, whole.location)
    assert np.array_equal(c, whole.changed) and np.array_equal(lock.root_moved, whole.root_moved)
    assert lock.reports == whole.reports and lock.hip_drop_m == whole.hip_drop_m


def test_a_long_take_in_windows_is_the_whole_take_lock(rng):
    # 24 s at 120 fps (2,880 frames) in windows of 300 frames: contacts cut by the seams
    sk, rot, loc, truth = noisy_walk(120.0, rng)
    reps = 4
    rot = np.concatenate([rot] * reps)
    loc = np.concatenate([loc] * reps)
    # walking on: each repeat starts where the last one ended
    step = loc[len(loc) // reps - 1, 0] - loc[0, 0] + (loc[1, 0] - loc[0, 0])
    for k in range(1, reps):
        loc[k * len(loc) // reps : (k + 1) * len(loc) // reps, 0] += k * step
    # out-of-reach targets too: the root is lowered, across the seams
    loc[:, 0] += np.outer(0.03 * np.sin(np.arange(len(loc)) / 40.0), [0, 0, 1.0])
    fps = 120.0
    chunk = 300 * len(sk.names)
    assert window_frames(len(sk.names), chunk) == 300
    whole = feet.lock_feet(sk, rot, loc, fps, keep_first=1)
    lock, r, x, c, count = chunked(sk, rot, loc, fps, chunk, keep_first=1)
    assert count == 10 and whole.root_moved.any()
    assert [g.ankle for g in lock.legs] == [g.ankle for g in whole.legs]
    assert np.array_equal(lock.up, whole.up)
    for a, b in zip(lock.contacts, whole.contacts, strict=True):
        assert np.array_equal(a.ankle, b.ankle) and np.array_equal(a.toe, b.toe)
    assert np.array_equal(c, whole.changed) and np.array_equal(lock.root_moved, whole.root_moved)
    # joint positions of the windowed lock against the whole take's, mm
    p_win = forward(sk, r, x).position
    p_whole = forward(sk, whole.rotation, whole.location).position
    diff_mm = np.abs(p_win - p_whole).max() * 1e3
    print(f"windowed lock vs whole take: max joint position difference {diff_mm:.3g} mm")
    # the same to rounding (the knees' usual axes summed window by window): far below the
    # 0.01 mm a BVH file's numbers are written to
    assert diff_mm < 1e-6
    assert lock.hip_drop_m == whole.hip_drop_m
    for a, b in zip(lock.reports, whole.reports, strict=True):
        assert (a.name, a.ankle_spans, a.toe_spans) == (b.name, b.ankle_spans, b.toe_spans)
        assert abs(a.sliding_before_cm_s - b.sliding_before_cm_s) < 1e-9
        assert abs(a.sliding_after_cm_s - b.sliding_after_cm_s) < 1e-6
        assert abs(a.largest_move_mm - b.largest_move_mm) < 1e-6


def test_no_legs_in_windows_changes_nothing():
    sk, rot, loc, _ = noisy_walk(30.0, np.random.default_rng(3))
    rot, loc = np.concatenate([rot] * 3), np.concatenate([loc] * 3)  # 540 frames
    arms = feet.Skeleton(sk.names[9:], (-1, 0, 0, 2, 3, 0, 5, 6), sk.offsets[9:],
                         sk.rest[9:], sk.tips[9:])  # fmt: skip
    lock, r, x, c, count = chunked(arms, rot[:, 9:], loc[:, 9:], 30.0, chunk=256 * 8)
    assert count == 0 and not c.any() and lock.notes and lock.rotation is None


def _old_lock_bvh(bvh, data, m_per_unit, keep_first):
    """take.feet.lock_bvh before the windows (the whole take's matrices at once), written out
    here: the reference a take of one window must match bit for bit."""
    from mocap_clean.core.rotations import euler_to_quat, quat_to_matrix
    from mocap_clean.take.body import bvh_rotation_mode
    from mocap_clean.take.feet import _rotation_columns, bvh_skeleton, values_in_mode

    skel = bvh_skeleton(bvh, m_per_unit)
    n, jn = len(data), len(bvh.joints)
    rot = np.broadcast_to(np.eye(3), (n, jn, 3, 3)).copy()
    loc = np.zeros((n, jn, 3))
    modes = {}
    for j, joint in enumerate(bvh.joints):
        cols = _rotation_columns(joint)
        if cols is not None:
            modes[j] = (cols, bvh_rotation_mode(joint.channels))
            rot[:, j] = quat_to_matrix(euler_to_quat(np.radians(data[:, cols]), modes[j][1]))
        if bvh.position_columns(j) is not None:
            loc[:, j] = data[:, bvh.position_columns(j)] * m_per_unit
    lock = feet.lock_feet(skel, rot, loc, bvh.fps, keep_first=keep_first)
    columns = {}
    for j in np.flatnonzero(lock.changed.any(axis=0)):
        cols, mode = modes[j]
        rows = lock.changed[:, j]
        old = np.radians(data[:, cols])
        new = old.copy()
        new[rows] = values_in_mode(lock.rotation[rows, j], mode, old[rows])
        for a, c in enumerate(cols):
            columns[c] = np.where(rows, np.degrees(new[:, a]), data[:, c])
    if lock.root_moved.any():
        for a, c in enumerate(bvh.position_columns(lock.root)):
            columns[c] = np.where(lock.root_moved, lock.location[:, lock.root, a] / m_per_unit,
                                  data[:, c])  # fmt: skip
    return columns, lock


def test_a_bvh_take_one_window_bit_for_bit_and_in_windows_within_rounding():
    from mocap_clean.take.bvh import read_bvh
    from mocap_clean.take.feet import lock_bvh

    from ..cli.test_cli import SAMPLES

    bvh = read_bvh(SAMPLES / "131_03.bvh")
    m = 0.056444  # CMU's inches-ish unit: any scale works, the same for both
    ref, ref_lock = _old_lock_bvh(bvh, bvh.data, m, 1)
    one, lock = lock_bvh(bvh, bvh.data, m, bvh.position_columns, 1,
                         chunk=len(bvh.data) * len(bvh.joints))  # fmt: skip
    assert lock.rotation is not None and sorted(one) == sorted(ref) and ref
    assert all(np.array_equal(one[c], ref[c]) for c in ref)
    small = 400 * len(bvh.joints)  # windows of 400 frames
    win, wlock = lock_bvh(bvh, bvh.data, m, bvh.position_columns, 1, chunk=small)
    assert wlock.rotation is None and sorted(win) == sorted(ref)
    assert np.array_equal(wlock.changed, ref_lock.changed)
    deg = max(np.abs(win[c] - ref[c]).max() for c in ref)
    print(f"131_03 in windows of 400 frames vs whole: max channel difference {deg:.3g} (deg/units)")
    assert deg < 1e-9
    assert [r.sliding_after_cm_s for r in wlock.reports] == pytest.approx(
        [r.sliding_after_cm_s for r in ref_lock.reports], abs=1e-9
    )
