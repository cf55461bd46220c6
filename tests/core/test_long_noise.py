"""The noise of a long looped take (issue 18): a take repeated exactly has a spectrum of
lines over its whole length, the top band between them empty, and read "no measurable noise"
from about 40,000 frames on while its noise read 0.03-0.09 mm."""

from __future__ import annotations

import numpy as np

from mocap_clean.core import Params, clean_positions, noise

from .test_field import real_hip


def _looped(y: np.ndarray, frames: int) -> np.ndarray:
    """``y`` forward then backward (no jump where it turns), repeated to ``frames`` rows."""
    return np.resize(np.concatenate([y, y[::-1]]), (frames, 3))


def test_looped_real_take_keeps_its_noise():
    hip, fps = real_hip("131_03")
    alone = clean_positions(_looped(hip, 3000), fps)  # two loops: measurable, as before
    looped = clean_positions(_looped(hip, 40_000), fps)
    assert not any("no measurable noise" in n for n in alone.report.notes)
    assert not any("no measurable noise" in n for n in looped.report.notes)
    # the same noise as the take itself, and smoothed accordingly: not returned raw
    np.testing.assert_allclose(looped.report.noise_mm, alone.report.noise_mm, rtol=0.1)
    moved = np.linalg.norm(looped.position - _looped(hip, 40_000), axis=1)
    assert np.median(moved) > 0.2 * min(alone.report.noise_mm) * 1e-3


def test_windowed_high_band_reads_a_loop_as_its_noise():
    rng = np.random.default_rng(18)
    sigma = 5e-6  # m
    loop = rng.normal(0.0, sigma, (4000, 3))
    z = noise.clip_norm(noise.differences(np.resize(loop, (40_000, 3))[None]))
    once = noise.clip_norm(noise.differences(loop[None]))
    # one loop: both read the same noise; ten of them: the whole take falls by about
    # sqrt(10), the windows (1,024 differences, shorter than the loop) do not
    whole, windows = noise.high_band_noise(z)[0], noise.windowed_high_band_noise(z)[0]
    reference = noise.high_band_noise(once)[0]
    assert whole < 0.5 * reference
    np.testing.assert_allclose(windows, reference, rtol=0.1)
    # a take of one window is read whole: the same number
    short = z[:, :1000]
    assert noise.windowed_high_band_noise(short)[0] == noise.high_band_noise(short)[0]


def test_keyed_long_take_stays_unmeasurable():
    t = np.arange(40_000) / 120.0
    keyed = np.round(np.stack([np.sin(t), np.cos(0.7 * t), 0.9 + 0.1 * np.sin(2 * t)], 1), 6)
    res = clean_positions(keyed, 120.0, Params())
    assert any("no measurable noise" in n for n in res.report.notes)
