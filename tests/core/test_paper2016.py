"""Params.paper2016() and classic_kalman() against a straightforward per-sample reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
import pywt

from mocap_clean.core import Params, clean_positions
from tests.conftest import walk


def reference_paper(x: np.ndarray, fps: float, p: Params) -> tuple[np.ndarray, ...]:
    """Steps 1-5 of the issue, one sample at a time, one axis (x: (N,))."""
    n = len(x)
    T = 1.0 / fps
    v1t = p.velocity_limit_m_s * T
    # 1. error-point rejection
    w = np.empty(n)
    w[0] = x[0]
    for t in range(1, n):
        d = x[t] - w[t - 1]
        if abs(d) > v1t:
            w[t] = w[t - 1] + math.copysign(v1t, d)
        else:
            w[t] = x[t]
    # 2. forward differences
    v = np.empty(n)
    for k in range(n - 1):
        v[k] = (w[k + 1] - w[k]) / T
    v[n - 1] = v[n - 2]
    a = np.zeros(n)
    for k in range(n - 2):
        a[k] = (v[k + 1] - v[k]) / T
    # 3. wavelet threshold denoising
    if p.use_wavelet_acceleration:
        coeffs = pywt.wavedec(a, "db4", mode="symmetric", level=5)
        sigma = np.median(np.abs(coeffs[-1])) / 0.6745
        thr = sigma * math.sqrt(2 * math.log(n))
        if sigma > 0:
            coeffs = [coeffs[0]] + [pywt.threshold(d, thr, mode="soft") for d in coeffs[1:]]
        a_hat = pywt.waverec(coeffs, "db4", mode="symmetric")[:n]
    else:
        a_hat = np.zeros(n)
    # 4. weak-tracking Kalman filter
    psi = np.array([[1, T, T * T / 2], [0, 1, T], [0, 0, 1]])
    delta = np.array([[T**3 / 6], [T * T / 2], [T]])
    H = np.array([[1.0, 0.0, 0.0]])
    Q = p.kalman_jerk_variance
    R = p.kalman_noise_m**2
    X = np.array([w[0], v[0], a_hat[0] if p.use_wavelet_acceleration else 0.0])
    P = np.diag([R, R / T**2, R / T**4])
    out = np.empty((n, 3))
    out[0] = X
    for k in range(n - 1):
        Xp = X.copy()
        if p.use_wavelet_acceleration:
            Xp[2] = a_hat[k]
        Xm = psi @ Xp
        Pm = psi @ P @ psi.T + delta @ delta.T * Q
        K = p.weak_tracking * (Pm @ H.T) / (H @ Pm @ H.T + R)
        X = Xm + (K * (w[k + 1] - (H @ Xm)[0])).ravel()
        P = (np.eye(3) - K @ H) @ Pm
        out[k + 1] = X
    return out[:, 0], out[:, 1], out[:, 2], w != x


def _take(rng: np.random.Generator, fps: float, seconds: float, speed: float) -> np.ndarray:
    pos, _ = walk(fps, seconds, speed)
    y = pos + rng.normal(0, 0.0052, pos.shape)
    for _ in range(5):  # pops, so the rejection step has work to do
        k = rng.integers(10, len(y) - 10)
        y[k] += rng.normal(0, 0.1, 3)
    return y


@pytest.mark.parametrize(
    ("fps", "seconds", "speed", "preset"),
    [
        (100, 30, 1.3, "paper2016"),
        (120, 20, 2.5, "paper2016"),  # above V1: the clamp runs for long stretches
        (30, 30, 1.3, "paper2016"),
        (100, 30, 1.3, "classic_kalman"),
    ],
)
def test_matches_per_sample_reference(rng, fps, seconds, speed, preset):
    p = getattr(Params, preset)()
    y = _take(rng, fps, seconds, speed)
    got = clean_positions(y, fps, p)
    for ax in range(3):
        s, v, a, clamped = reference_paper(y[:, ax], fps, p)
        np.testing.assert_allclose(got.position[:, ax], s, rtol=0, atol=1e-9)
        np.testing.assert_allclose(got.velocity[:, ax], v, rtol=0, atol=1e-9 * np.abs(v).max())
        np.testing.assert_allclose(
            # + 1e-12: on a clamped axis the acceleration is exactly 0 but for rounding
            got.acceleration[:, ax],
            a,
            rtol=0,
            atol=1e-9 * np.abs(a).max() + 1e-12,
        )
        assert not (clamped & ~got.repaired).any()
    assert got.repaired.sum() > 0


def test_paper_presets_fields():
    p = Params.paper2016()
    assert (p.velocity_limit_m_s, p.wavelet, p.wavelet_levels, p.wavelet_mode) == (
        1.5,
        "db4",
        5,
        "symmetric",
    )
    assert p.kalman_jerk_variance == 289.0 and p.kalman_noise_m == 0.0052
    assert p.weak_tracking == 0.1 and p.use_wavelet_acceleration
    c = Params.classic_kalman()
    assert c.weak_tracking == 1.0 and not c.use_wavelet_acceleration


def test_paper_lags_a_gait_bob(rng):
    """The published filter lags a noisy 2 Hz bob by frames (the reason for the default)."""
    fps = 120
    t = np.arange(7200) / fps
    bob = 0.025 * np.sin(2 * np.pi * 2 * t)
    y = np.stack([bob, 0 * t, 0 * t], axis=1) + rng.normal(0, 0.0052, (len(t), 3))
    got = clean_positions(y, fps, Params.paper2016()).position[:, 0]
    vel = 0.025 * 2 * np.pi * 2 * np.cos(2 * np.pi * 2 * t)
    i = slice(240, -240)
    # got(t) ~ truth(t - lag): least-squares lag from the first-order expansion
    lag_frames = -np.sum((got - bob)[i] * vel[i]) / np.sum(vel[i] ** 2) * fps
    assert 1.0 < lag_frames < 6.0


@pytest.mark.parametrize("channels", [8, 40])  # per-channel events / all channels in lockstep
@pytest.mark.parametrize("speed", [0.5, 1.4, 1.6, 3.0])
def test_rejection_matches_loop(rng, speed, channels):
    """Step 1 alone, slow (single-frame clamps) to fast (long clamps)."""
    from mocap_clean.core.paper2016 import reject_error_points

    fps = 100
    lim = 1.5 / fps
    steps = speed / fps + rng.normal(0, 0.008, (channels, 3000))
    x = np.cumsum(steps, axis=1)
    x[:, 1000] += 0.3  # a pop
    w, clamped = reject_error_points(x, lim)
    for c in range(0, channels, 3):
        ref = x[c].copy()
        for t in range(1, x.shape[1]):
            d = x[c, t] - ref[t - 1]
            ref[t] = ref[t - 1] + math.copysign(lim, d) if abs(d) > lim else x[c, t]
        np.testing.assert_array_equal(w[c], ref)
        np.testing.assert_array_equal(clamped[c], ref != x[c])
