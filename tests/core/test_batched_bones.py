"""Short tracks are cleaned together (issue 18: the 1,000-joint chain of 60 frames), bit for
bit as each alone: both passes' cleans take the bones as channels of one call."""

from __future__ import annotations

import numpy as np

from mocap_clean.core.rotations import euler_to_quat
from mocap_clean.take.body import (
    BATCH_MAX_FRAMES,
    RotationCache,
    clean_rotation_track,
    clean_rotation_tracks,
)

FPS = 120.0


def short_tracks(frames: int = 90, bones: int = 9):
    """Bones of ``frames`` frames in every kind of mode, with noise, pops, a missing frame and
    a held pose: each clean takes another path (repairs, gaps, holds)."""
    rng = np.random.default_rng(18)
    t = np.arange(frames) / FPS
    modes = ["XYZ", "ZXY", "QUATERNION", "YZX", "AXIS_ANGLE", "XZY", "ZYX", "YXZ", "XYZ"]
    tracks = []
    for b in range(bones):
        e = np.radians(
            20 * np.sin(2 * t[:, None] + rng.uniform(0, 6, 3)) + rng.normal(0, 0.3, (frames, 3))
        )
        if b % 3 == 0:
            e[frames // 2 : frames // 2 + 2] += np.radians(25.0)  # a two-frame pop
        if b == 4:
            e[10:20] = e[10]  # a held pose
        mode = modes[b % len(modes)]
        if mode == "QUATERNION":
            v = euler_to_quat(e, "XYZ")
        elif mode == "AXIS_ANGLE":
            q = euler_to_quat(e, "XYZ")
            angle = 2 * np.arccos(np.clip(q[:, :1], -1, 1))
            v = np.concatenate([angle, q[:, 1:]], axis=1)
        else:
            v = e
        if b == 7:
            v = v.copy()
            v[30] = np.nan  # a missing frame
        tracks.append((v, mode))
    return tracks


def test_short_tracks_together_are_bit_identical_to_each_alone():
    tracks = short_tracks()
    assert len(tracks[0][0]) <= BATCH_MAX_FRAMES
    together = clean_rotation_tracks(tracks, FPS)
    for (values, mode), res in zip(tracks, together, strict=True):
        alone = clean_rotation_track(values, mode, FPS)
        assert np.array_equal(res.rotations, alone.rotations, equal_nan=True)
        assert np.array_equal(res.angular_velocity, alone.angular_velocity)
        assert np.array_equal(res.repaired, alone.repaired)
        assert res.report == alone.report
    assert any(r.report.segments for r in together)  # the pops were repaired


def test_together_through_the_cache_and_its_memo():
    tracks = short_tracks()
    cache = RotationCache()
    done = []
    first = clean_rotation_tracks(tracks[:4], FPS, cache=cache)
    again = clean_rotation_tracks(tracks, FPS, cache=cache, progress=lambda k, n: done.append(k))
    assert done == list(range(1, len(tracks) + 1))
    for a, b in zip(first, again[:4], strict=True):  # from the cache
        assert np.array_equal(a.rotations, b.rotations)
    plain = clean_rotation_tracks(tracks, FPS)
    for a, b in zip(plain, again, strict=True):
        assert np.array_equal(a.rotations, b.rotations, equal_nan=True)
        assert a.report == b.report
