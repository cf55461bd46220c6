"""The core's step memo (issue 17 §1: a redo with a new Min Pop keeps what does not depend on
it): a clean with a memo active is bit for bit the clean without one, a redo with another Min
Pop through the rotation cache reuses steps (and is still bit for bit a fresh clean), hits are
copies, the memo stays within its size and is used only inside ``using``."""

from __future__ import annotations

import numpy as np

from mocap_clean.core import clean_many, memo
from mocap_clean.core.rotations import RotationSettings
from mocap_clean.take.body import RotationCache, clean_rotation_track, clean_rotation_tracks

from .test_whole_body_identity import corrupted_take


def same(a, b) -> bool:
    return (
        np.array_equal(a.rotations, b.rotations)
        and np.array_equal(a.angular_velocity, b.angular_velocity)
        and np.array_equal(a.repaired, b.repaired)
        and a.report == b.report
    )


def test_a_redo_with_another_min_pop_reuses_steps_and_is_a_fresh_clean_bit_for_bit():
    tracks, _, fps = corrupted_take("05_20-mb")
    tracks = tracks[:8]
    cache = RotationCache()
    first = clean_rotation_tracks(tracks, fps, cache=cache)
    assert first[0].report == clean_rotation_track(*tracks[0], fps).report
    for pop in (12.0, 6.0):
        settings = RotationSettings(pop_min_deg=pop)
        before = cache.memo.hits
        redo = clean_rotation_tracks(tracks, fps, settings, cache=cache)
        assert cache.memo.hits > before  # steps were reused (fails if nothing is)
        for (values, mode), res in zip(tracks, redo, strict=True):
            assert same(res, clean_rotation_track(values, mode, fps, settings))
    # the pops differ in what they repair: the memo did not hand one pop's result to another
    reports = [clean_rotation_tracks(tracks, fps, RotationSettings(pop_min_deg=p))
               for p in (6.0, 25.0)]  # fmt: skip
    assert any(a.report != b.report for a, b in zip(*reports, strict=True))


def test_a_clean_with_the_memo_active_is_the_clean_without_it(rng):
    y = np.cumsum(rng.normal(0, 0.01, (1, 600, 3)), axis=1) + rng.normal(0, 0.002, (1, 600, 3))
    y[0, 300:302] += 0.05  # a pop
    plain = clean_many(y, 120.0)
    m = memo.Memo()
    with memo.using(m):
        kept = clean_many(y, 120.0)
        again = clean_many(y, 120.0)
    assert m.hits > 0 and len(m) > 0
    for res in (kept, again):
        for key in ("position", "velocity", "acceleration", "repaired"):
            assert np.array_equal(getattr(res, key), getattr(plain, key))
        assert res.report == plain.report


def test_hits_are_copies_and_the_memo_is_bounded():
    m = memo.Memo(max_bytes=3 * 8000)
    with memo.using(m):
        a = memo.cached("step", lambda: np.zeros(1000), 1)
        a[0] = 5.0  # the caller's own array
        b = memo.cached("step", lambda: np.ones(1000), 1)
        assert b[0] == 0.0 and m.hits == 1
        b[1] = 7.0
        assert memo.cached("step", lambda: np.ones(1000), 1)[1] == 0.0
        for k in range(10):
            memo.cached("step", lambda: np.zeros(1000), 2 + k)
    assert m.nbytes <= m.max_bytes and len(m) == 3
    # outside `using` nothing is looked up or kept
    assert memo.active() is None
    assert memo.cached("step", lambda: np.ones(3), 1)[0] == 1.0
    assert len(m) == 3


def test_the_digest_tells_inputs_apart():
    x = np.arange(6.0)
    keys = {
        memo.digest("a", x),
        memo.digest("b", x),
        memo.digest("a", x.reshape(2, 3)),
        memo.digest("a", x.astype(np.float32)),
        memo.digest("a", x, 1),
        memo.digest("a", x, 1.0),
        memo.digest("a", x, None),
    }
    assert len(keys) == 7
    assert memo.digest("a", x, 1) == memo.digest("a", x.copy(), 1)


def test_without_a_search_the_glitch_thresholds_are_never_read(rng):
    """The premise of the second pass's key (rotations._smoothing_pass): with
    ``outlier_max_segment_s`` 0 the result is the same whatever Min Pop, bit for bit."""
    from dataclasses import replace

    from mocap_clean.core.rotations import rotation_params

    dev = rng.normal(0, np.radians(1.0), (1, 900, 3))
    dev[0, 400:402] += np.radians(30.0)  # a glitch no search may repair
    dev[0, 600:610] = np.nan  # gaps are filled either way
    out = [
        clean_many(dev, 120.0, replace(rotation_params(120.0, RotationSettings(pop_min_deg=p)),
                                       outlier_max_segment_s=0.0))
        for p in (1.0, 10.0, 45.0)
    ]  # fmt: skip
    for res in out[1:]:
        for key in ("position", "velocity", "acceleration", "repaired"):
            assert np.array_equal(getattr(res, key), getattr(out[0], key))
        assert res.report == out[0].report


def test_a_full_memo_that_does_not_evict_keeps_its_first_steps():
    m = memo.Memo(max_bytes=3 * 8000, evict=False)
    with memo.using(m):
        for k in range(10):
            memo.cached("step", lambda: np.zeros(1000), k)
        assert len(m) == 3 and m.nbytes <= m.max_bytes
        memo.cached("step", lambda: np.ones(1000), 0)  # the first step is still there
        assert m.hits == 1


def test_the_rotation_cache_keeps_one_takes_steps(rng):
    e = np.cumsum(rng.normal(0, 0.01, (300, 3)), axis=0)
    cache = RotationCache()
    clean_rotation_tracks([(e, "XYZ")], 120.0, cache=cache)
    kept = len(cache.memo)
    assert kept > 0
    clean_rotation_tracks([(e, "XYZ")], 120.0, RotationSettings(pop_min_deg=20.0), cache=cache)
    assert len(cache.memo) >= kept  # the same take: its steps stay
    clean_rotation_tracks([(e + 0.1, "XYZ")], 120.0, cache=cache)  # another take
    fresh = RotationCache()
    clean_rotation_tracks([(e + 0.1, "XYZ")], 120.0, cache=fresh)
    assert len(cache.memo) == len(fresh.memo)  # only the new take's steps
    cache.clear()
    assert len(cache.memo) == 0
