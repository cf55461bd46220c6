"""Params() (the robust default): closed forms, invariances, gaps, outliers, determinism."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from mocap_clean.core import Params, clean_many, clean_positions
from tests.conftest import walk


def _rot(rng):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


def _noisy_walk(rng, fps=120, seconds=20, sigma=0.0052, swaps=0):
    truth, vel = walk(fps, seconds)
    y = truth + rng.normal(0, sigma, truth.shape)
    spans = []
    for i in range(swaps):
        a = 150 + i * (len(y) - 300) // max(swaps, 1)
        length = 1 + (i * 7) % 20
        d = rng.normal(size=3)
        y[a : a + length] += d / np.linalg.norm(d) * rng.uniform(0.05, 0.4)
        spans.append((a, a + length))
    return truth, vel, y, spans


@pytest.mark.parametrize("fps", [30, 120])
def test_polynomials_come_out_exact(fps):
    """Constant, ramp and parabola are in the motion model's null space: exact, derivatives too."""
    t = np.arange(300) / fps
    for coeffs in ([0.3, 0, 0], [0.3, 1.2, 0], [0.3, 1.2, -3.7]):  # vertex off the frame grid
        c0, c1, c2 = coeffs
        base = np.array([1.0, -2.0, 0.5])
        pos = base[None] * (c0 + c1 * t + c2 * t**2)[:, None]
        r = clean_positions(pos, fps)
        np.testing.assert_allclose(r.position, pos, rtol=0, atol=1e-8)
        np.testing.assert_allclose(r.velocity, base[None] * (c1 + 2 * c2 * t)[:, None], atol=1e-6)
        np.testing.assert_allclose(
            r.acceleration, np.broadcast_to(base * 2 * c2, pos.shape), atol=1e-4
        )
        assert r.report.frames_repaired == 0


def test_translation_and_rotation_invariance(rng):
    _, _, y, _ = _noisy_walk(rng, swaps=6)
    ref = clean_positions(y, 120).position
    shift = np.array([12.0, -3.0, 0.7])
    np.testing.assert_allclose(clean_positions(y + shift, 120).position, ref + shift, atol=1e-9)
    rot = _rot(rng)
    got = clean_positions(y @ rot.T, 120).position
    np.testing.assert_allclose(got, ref @ rot.T, rtol=0, atol=1e-6)


def test_same_motion_at_60_and_120_fps(rng):
    """Sampling rate does not change the result: both within 1 mm RMS of each other."""
    t120, _ = walk(120, 20)
    t60, _ = walk(60, 20)
    a = clean_positions(t120 + rng.normal(0, 0.001, t120.shape), 120).position[::2]
    b = clean_positions(t60 + rng.normal(0, 0.001, t60.shape), 60).position
    i = slice(60, -60)
    diff = np.sqrt(np.mean(np.sum((a - b)[i] ** 2, axis=1)))
    assert diff < 0.001
    assert np.sqrt(np.mean(np.sum((b - t60)[i] ** 2, axis=1))) < 0.001


def test_noise_reduced_and_zero_lag(rng):
    truth, vel, y, _ = _noisy_walk(rng, seconds=30)
    r = clean_positions(y, 120)
    i = slice(120, -120)
    err = np.sqrt(np.mean(np.sum((r.position - truth)[i] ** 2, axis=1)))
    raw = np.sqrt(np.mean(np.sum((y - truth)[i] ** 2, axis=1)))
    assert err < 0.3 * raw
    lag = -np.sum((r.position - truth)[i] * vel[i]) / np.sum(vel[i] ** 2) * 120
    assert abs(lag) < 0.1
    assert all(4.5 < n < 6.0 for n in r.report.noise_mm)


def test_marker_swaps_are_repaired(rng):
    truth, _, y, spans = _noisy_walk(rng, seconds=30, swaps=12)
    r = clean_positions(y, 120)
    found = {(a, b) for a, b, _ in r.report.segments}
    assert set(spans) <= found
    i = slice(120, -120)
    err = np.linalg.norm(r.position - truth, axis=1)
    assert np.sqrt(np.mean(err[i] ** 2)) < 0.003
    for a, b in spans:
        assert r.repaired[a:b].all()
        assert err[a:b].max() < 3 * 0.0052


def test_clean_input_barely_changes():
    truth, _ = walk(120, 20)
    r = clean_positions(truth, 120)
    assert np.abs(r.position - truth).max() < 5e-5


def test_nan_gaps_are_filled(rng):
    truth, _, y, _ = _noisy_walk(rng, sigma=0.002)
    y[500:530] = np.nan
    y[0:3] = np.nan
    y[1000, 1] = np.nan  # one NaN makes the whole row missing
    r = clean_positions(y, 120)
    assert np.isfinite(r.position).all()
    assert r.repaired[500:530].all() and r.repaired[1000] and r.repaired[0]
    assert np.linalg.norm(r.position[500:530] - truth[500:530], axis=1).max() < 0.01
    assert r.report.frames_missing == 34


def test_dropout_holds_are_bridged(rng):
    truth, _, y, _ = _noisy_walk(rng)
    y[800:830] = y[799]  # the value holds for 0.25 s, then jumps back
    r = clean_positions(y, 120)
    assert r.repaired[800:830].all()
    assert np.linalg.norm(r.position[800:830] - truth[800:830], axis=1).max() < 0.015


def test_clean_many_equals_separate_calls(rng):
    """Bit for bit, also when the channels differ (a noisy hip beside a noise-free root)."""
    takes = [_noisy_walk(rng, seconds=10, swaps=3)[2] for _ in range(2)]
    t = np.arange(1200) / 120
    takes.append(np.stack([0 * t, 0 * t, 0.01 * t], axis=1))
    takes = np.stack(takes)
    for params in (Params(), Params.paper2016()):
        many = clean_many(takes, 120, params)
        for c in range(len(takes)):
            one = clean_positions(takes[c], 120, params)
            assert np.array_equal(many.position[c], one.position)
            assert np.array_equal(many.acceleration[c], one.acceleration)
            assert (many.repaired[c] == one.repaired).all()
            assert many.report[c].segments == one.report.segments


@pytest.mark.parametrize("params", [Params(), Params.paper2016()])
def test_input_unchanged_and_deterministic(rng, params):
    _, _, y, _ = _noisy_walk(rng, seconds=10, swaps=3)
    before = y.copy()
    a = clean_positions(y, 120, params)
    assert np.array_equal(y, before)
    b = clean_positions(np.asfortranarray(y), 120, params)
    c = clean_positions(y[::-1].copy()[::-1], 120, params)
    for r in (b, c):
        assert np.array_equal(a.position, r.position)
        assert np.array_equal(a.velocity, r.velocity)


def test_bit_identical_across_thread_counts(tmp_path):
    code = textwrap.dedent(
        """
        import hashlib, numpy as np
        from mocap_clean.core import clean_positions
        rng = np.random.default_rng(5)
        t = np.arange(2400) / 120
        y = np.stack([t, np.sin(t), 0 * t], 1) + rng.normal(0, 0.005, (2400, 3))
        y[700:712] += 0.2
        r = clean_positions(y, 120)
        print(hashlib.sha256(r.position.tobytes() + r.acceleration.tobytes()).hexdigest())
        """
    )
    out = set()
    for threads in ("1", "2"):
        env = {"OMP_NUM_THREADS": threads, "OPENBLAS_NUM_THREADS": threads, "PATH": ""}
        res = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        )
        out.add(res.stdout.strip())
    assert len(out) == 1


@pytest.mark.parametrize(("fps", "sigma"), [(24, 0.0005), (30, 0.01), (240, 0.00005), (120, 0.002)])
def test_never_worse_than_raw(rng, fps, sigma):
    truth, _ = walk(fps, 20)
    y = truth + rng.normal(0, sigma, truth.shape)
    r = clean_positions(y, fps)
    i = slice(fps, -fps)
    assert np.mean((r.position - truth)[i] ** 2) <= np.mean((y - truth)[i] ** 2)


def test_real_take_acceleration_is_usable():
    """131_01 (CMU walk) has 0.01 mm jitter and sparse 1-3 mm steps: the cleaned hip
    acceleration must stay human (its raw second differences reach 50 m/s^2)."""
    from pathlib import Path

    from mocap_clean.take.bvh import read_bvh

    bvh = read_bvh(Path(__file__).resolve().parents[2] / "sample_bvh" / "131_01.bvh")
    y = bvh.data[:, bvh.root_position_columns()] * (0.0254 / 0.45)
    raw_acc = np.linalg.norm(np.diff(y, 2, axis=0), axis=1) * bvh.fps**2
    r = clean_positions(y, bvh.fps)
    acc = np.linalg.norm(r.acceleration, axis=1)[5:-5]
    assert raw_acc.max() > 40 and acc.max() < 20
    assert np.abs(r.position - y).max() < 0.002  # and the take is not flattened


def test_real_take_spikes_are_pops_not_swaps():
    """05_20-mb (CMU dance) carries one-frame hip spikes up to ~9 mm and no marker swap."""
    from pathlib import Path

    from mocap_clean.take.bvh import read_bvh

    bvh = read_bvh(Path(__file__).resolve().parents[2] / "sample_bvh" / "05_20-mb.bvh")
    y = bvh.data[:, bvh.root_position_columns()] * (0.0254 / 0.45)
    rep = clean_positions(y, bvh.fps).report
    assert 3 <= len(rep.segments) <= 12
    assert all(b - a <= 4 for a, b, _ in rep.segments)
    assert 5.0 < rep.largest_correction_mm < 12.0
