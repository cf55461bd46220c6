"""A long take cleaned in overlapping windows (core.chunks, issue 18: memory bounded by a
window): a take of one window bit for bit as before, a longer one within a small tolerance
of the whole-take clean, the same frames repaired."""

from __future__ import annotations

import numpy as np
import pytest

from mocap_clean.core import Params, clean_many
from mocap_clean.core.chunks import CHUNK_FRAMES, margin_frames, robust_clean_chunked, windows
from mocap_clean.core.robust import robust_clean

FPS = 120.0
MM = 1e-3


def _take(n: int, seed: int, noise_m: float = 0.5 * MM) -> tuple[np.ndarray, np.ndarray]:
    """(C=2, n, 3) seeded motion (slow sines and a random walk of velocity), white noise,
    pops of 1-3 frames, a 40-frame swap and a gap, some of them at the windows' seams."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FPS
    out = []
    for c in range(2):
        vel = np.cumsum(rng.normal(0, 0.02, (n, 3)), axis=0)
        vel -= np.linspace(vel[0], vel[-1], n)  # no drift to the end of the room
        walk = np.cumsum(vel, axis=0) / FPS
        walk -= walk.mean(axis=0)
        y = 0.3 * np.stack([np.sin(0.7 * t + c), np.cos(0.4 * t), np.sin(1.3 * t)], 1) + walk
        out.append(y + rng.normal(0, noise_m, (n, 3)))
    y = np.stack(out)
    valid = np.ones((2, n), bool)
    spans = windows(n, margin_frames(FPS, Params()), 8192)
    seams = [a for _, _, a, _ in spans[1:]]
    for k, at in enumerate([1000, 5000, *seams, n - 3000]):
        y[k % 2, at : at + 1 + k % 3] += np.array([0.04, -0.03, 0.02])  # a pop
    y[0, 12_000:12_040] += np.array([0.05, 0.0, 0.03])  # a swap
    valid[1, 20_000:20_012] = False
    y[~valid] = np.nan
    return y, valid


def test_windows_partition_the_take():
    margin = margin_frames(FPS, Params())
    assert windows(8192, margin, 8192) == [(0, 8192, 0, 8192)]
    spans = windows(100_000, margin, 8192)
    assert spans[0][2] == 0 and spans[-1][3] == 100_000
    for (_, _, _, b), (_, _, a, _) in zip(spans[:-1], spans[1:], strict=True):
        assert a == b  # the kept frames follow on
    for lo, hi, a, b in spans:
        assert hi - lo <= 8192
        assert a - lo >= min(margin, a) and hi - b >= min(margin, 100_000 - b)


def test_one_window_is_bit_identical():
    y, valid = _take(6000, 1)
    y = np.where(valid[..., None], y, 0.0)
    whole = robust_clean(y, valid, FPS, Params())
    for chunk in (CHUNK_FRAMES, 6000, 6001):  # and a chunk that holds one channel only
        for cut in (chunk, 6000):
            got = robust_clean_chunked(y, valid, FPS, Params(), chunk=cut)
            np.testing.assert_array_equal(got.position, whole.position)
            np.testing.assert_array_equal(got.velocity, whole.velocity)
            np.testing.assert_array_equal(got.repaired, whole.repaired)
            np.testing.assert_array_equal(got.noise_axis_m, whole.noise_axis_m)
            assert got.segments == whole.segments


def test_long_take_matches_the_whole_take_clean():
    n = 40_000
    y, valid = _take(n, 2)
    y0 = np.where(valid[..., None], y, 0.0)
    whole = robust_clean(y0, valid, FPS, Params())
    got = robust_clean_chunked(y0, valid, FPS, Params(), chunk=8192)
    spans = windows(n, margin_frames(FPS, Params()), 8192)
    assert len(spans) == 7
    np.testing.assert_array_equal(got.repaired, whole.repaired)
    assert [sorted((s.start, s.stop) for s in c) for c in got.segments] == [
        sorted((s.start, s.stop) for s in c) for c in whole.segments
    ]
    diff = np.linalg.norm(got.position - whole.position, axis=-1)
    # the difference is each window's own estimate of the noise and of the local smoothing
    # (a step of its grid, 26 %, where the take's estimate sits near a step's edge): a
    # fraction of the noise (0.5 mm), the same at the seams as elsewhere
    assert np.percentile(diff, 99) < 0.1 * MM
    assert diff.max() < 0.3 * MM
    np.testing.assert_allclose(got.noise_axis_m, whole.noise_axis_m, rtol=0.05)
    # no step at a seam: the cleaned path's frame-to-frame change there is what it is around
    for _, _, a, _ in spans[1:]:
        step = np.linalg.norm(np.diff(got.position[:, a - 3 : a + 3], axis=1), axis=-1)
        ref = np.linalg.norm(np.diff(whole.position[:, a - 3 : a + 3], axis=1), axis=-1)
        assert np.abs(step - ref).max() < 0.01 * MM


def test_clean_many_reports_a_chunked_take_as_a_whole(monkeypatch):
    n = 40_000
    y, _ = _take(n, 3)
    monkeypatch.setattr("mocap_clean.core.chunks.CHUNK_FRAMES", 8192)
    monkeypatch.setattr(
        "mocap_clean.core.api.robust_clean_chunked",
        lambda *a, **k: robust_clean_chunked(*a, **k, chunk=8192),
    )
    got = clean_many(y, FPS)
    ref = []
    for c in range(2):  # the reports' frame counts are the take's, not a window's
        rep = got.report[c]
        assert rep.frames == n
        assert rep.frames_repaired == int(got.repaired[c].sum())
        assert rep.frames_missing == int(np.isnan(y[c]).any(axis=-1).sum())
        ref.append(rep.repairs)
    assert all(a < b for runs in ref for a, b, _ in runs)


@pytest.mark.parametrize("gap", [9000])
def test_a_gap_longer_than_a_window_is_cleaned_whole(gap):
    y, valid = _take(30_000, 4)
    valid[0, 5000 : 5000 + gap] = False
    y0 = np.where(valid[..., None], y, 0.0)
    whole = robust_clean(y0, valid, FPS, Params())
    got = robust_clean_chunked(y0, valid, FPS, Params(), chunk=8192)
    np.testing.assert_array_equal(got.position[0], whole.position[0])


def _report_seams():  # (run by hand: the worst differences, for docs/results.md)
    n = 40_000
    y, valid = _take(n, 2)
    y0 = np.where(valid[..., None], y, 0.0)
    whole = robust_clean(y0, valid, FPS, Params())
    got = robust_clean_chunked(y0, valid, FPS, Params(), chunk=8192)
    diff = np.linalg.norm(got.position - whole.position, axis=-1)
    margin = margin_frames(FPS, Params())
    near = np.zeros(n, bool)
    for _, _, a, _ in windows(n, margin, 8192)[1:]:
        near[a - margin // 4 : a + margin // 4] = True
    print("worst mm: at seams", diff[:, near].max() / MM, "elsewhere", diff[:, ~near].max() / MM)


def _rotation_track(n: int, spin: bool = False) -> np.ndarray:
    """Seeded Euler angles (N, 3) rad: slow sines (or a yaw spinning 3 turns), 0.3 degrees of
    noise, a 2-frame solver glitch of 25 degrees."""
    rng = np.random.default_rng(5)
    t = np.arange(n) / FPS
    euler = np.stack([0.6 * np.sin(0.9 * t), 0.4 * np.cos(0.5 * t + 1), 0.5 * np.sin(1.7 * t)], 1)
    if spin:
        euler[:, 2] += 6 * np.pi * t / t[-1]
    euler += np.radians(0.3) * rng.normal(size=(n, 3))
    euler[9000:9002] += np.radians(25)
    return euler


@pytest.mark.parametrize("spin", [False, True])
def test_long_rotation_matches_the_whole_take_clean(spin):
    from mocap_clean.core.rotation_chunks import clean_rotations_chunked
    from mocap_clean.core.rotations import clean_rotations, rotation_params

    euler = _rotation_track(40_000, spin)
    params = rotation_params(FPS)
    whole = clean_rotations(euler, FPS, params, representation="euler", order="XYZ")
    got = clean_rotations_chunked(euler, FPS, params, "euler", "XYZ", chunk=8192)
    np.testing.assert_array_equal(got.repaired, whole.repaired)
    assert whole.repaired[9000:9002].all()
    deg = np.degrees(np.abs(got.rotations - whole.rotations)).max(axis=1)
    # a fraction of the noise (0.3 degrees), on the same winding all through
    assert np.percentile(deg, 99) < 0.02
    assert deg.max() < 0.1
    rep, ref = got.report, whole.report
    assert rep.frames == 40_000 and rep.frames_repaired == ref.frames_repaired
    assert [r[:2] for r in rep.repairs] == [r[:2] for r in ref.repairs]
    assert [r[2] for r in rep.repairs] == pytest.approx([r[2] for r in ref.repairs], abs=0.1)
    assert rep.largest_correction_frame == ref.largest_correction_frame
    assert rep.noise_deg == pytest.approx(ref.noise_deg, rel=0.05)


def test_short_rotation_is_bit_identical():
    from mocap_clean.core.rotation_chunks import clean_rotations_chunked
    from mocap_clean.core.rotations import clean_rotations, rotation_params

    euler = _rotation_track(10_000)
    params = rotation_params(FPS)
    whole = clean_rotations(euler, FPS, params, representation="euler", order="XYZ")
    got = clean_rotations_chunked(euler, FPS, params, "euler", "XYZ")
    np.testing.assert_array_equal(got.rotations, whole.rotations)
    assert got.report == whole.report
