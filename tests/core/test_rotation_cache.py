"""The cache of cleaned rotations (issue 17 §1: a redo cleans only what changed): keyed by
everything a bone's clean depends on, hits the same bits as a fresh clean and copies, the
least recently used dropped past its size."""

from __future__ import annotations

import numpy as np

from mocap_clean.core.rotations import RotationSettings
from mocap_clean.take.body import (
    RotationCache,
    clean_rotation_track,
    clean_rotation_tracks,
    track_key,
)


def track(rng, n: int = 240) -> np.ndarray:
    t = np.arange(n) / 120.0
    e = np.stack([0.5 * np.sin(2 * t), 0.2 * np.cos(3 * t), 0.1 * t], 1)
    return e + rng.normal(0, np.radians(1.0), e.shape)


def test_the_key_changes_with_each_input_and_setting(rng):
    e = track(rng)
    key = track_key(e, "XYZ", 120.0)
    assert key == track_key(e.copy(), "XYZ", 120.0, RotationSettings())  # the defaults
    bumped = e.copy()
    bumped[7, 1] = np.nextafter(bumped[7, 1], 1.0)  # one bit of one value
    others = [
        track_key(bumped, "XYZ", 120.0),
        track_key(e, "ZXY", 120.0),
        track_key(e, "XYZ", 119.88),
        track_key(e, "XYZ", 120.0, RotationSettings(pop_min_deg=12.0)),
        track_key(e[:-1], "XYZ", 120.0),
    ]
    assert len({key, *others}) == 6


def test_a_hit_is_the_fresh_clean_bit_for_bit_and_a_copy(rng):
    tracks = [(track(rng), "XYZ"), (track(rng), "YXZ")]
    cache = RotationCache()
    first = clean_rotation_tracks(tracks, 120.0, cache=cache)
    assert len(cache) == 2
    again = clean_rotation_tracks(tracks, 120.0, cache=cache)
    for (values, mode), a, b in zip(tracks, first, again, strict=True):
        fresh = clean_rotation_track(values, mode, 120.0)
        for x in (a, b):
            assert np.array_equal(x.rotations, fresh.rotations)
            assert np.array_equal(x.angular_velocity, fresh.angular_velocity)
            assert np.array_equal(x.repaired, fresh.repaired)
            assert x.report == fresh.report
        assert b.rotations is not a.rotations
    again[0].rotations[:] = 0.0  # a caller's change never reaches the cache
    third = clean_rotation_tracks(tracks[:1], 120.0, cache=cache)
    assert np.array_equal(third[0].rotations, first[0].rotations)


def test_the_least_recently_used_goes_first_past_the_size(rng):
    tracks = [(track(rng), "XYZ") for _ in range(3)]
    one = clean_rotation_track(*tracks[0], 120.0)
    size = one.rotations.nbytes + one.angular_velocity.nbytes + one.repaired.nbytes
    cache = RotationCache(max_bytes=2 * size)
    keys = [track_key(v, m, 120.0) for v, m in tracks]
    clean_rotation_tracks(tracks[:2], 120.0, cache=cache)
    assert cache.get(keys[0]) is not None  # used: now the most recent
    clean_rotation_tracks(tracks[2:], 120.0, cache=cache)
    assert len(cache) == 2
    assert keys[1] not in cache and keys[0] in cache and keys[2] in cache
