"""Noise level and smoothing level estimated from the take itself.

Third differences (of order ORDER in general) remove the motion's low-frequency bulk. Under
the smoother's model (white jerk of density q plus white noise of variance R) the third
difference of a sampled axis is a stationary process with spectrum

    S(w) = q T^5 b(w) + R c(w),   b(w) = (66 + 52 cos w + 2 cos 2w) / 120,   c(w) = (2 - 2 cos w)^3

(b is the quintic B-spline's, c the noise through the difference filter). Both are fitted by
Whittle's approximate maximum likelihood on the periodogram, summed over the three axes so the
estimate does not depend on the performer's heading. Globally that gives R and q; in short
overlapping windows, with R held at its global value, a local q that lets the smoother stiffen
while the performer stands and follow jumps and landings.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from . import memo as _memo
from .rows import rowsum
from .smoother import ORDER

#: Bounds of the dimensionless smoothing lam = R / (q T^5).
LAM_MIN, LAM_MAX = 1e-6, 1e11
_NOISE_FLOOR_M = 1e-6  # float32 keys of a take a few metres from the origin are ~1e-7 m apart
_GRID_STEP = 0.02  # log10 resolution of every search


def _bspline_at_integers(degree: int) -> np.ndarray:
    """Centred cardinal B-spline of odd ``degree`` at 0, 1, 2, ... (its nonzero values)."""
    # truncated-power formula: M(x) = sum_j (-1)^j C(k, j) (x + k/2 - j)_+^(k-1) / (k-1)!
    k = degree + 1
    half = k / 2.0
    out = []
    for x in range(0, int(half) + 1):
        total = 0.0
        for j in range(k + 1):
            t = x + half - j
            if t > 0:
                total += (-1) ** j * math.comb(k, j) * t ** (k - 1)
        out.append(total / math.factorial(k - 1))
    return np.array([v for v in out if v > 1e-15])


def _spectra(m: int, order: int = ORDER) -> tuple[np.ndarray, np.ndarray]:
    """b(w) (motion) and c(w) (noise) for order-th differences, frequencies 1..m/2."""
    w = 2.0 * np.pi * np.arange(1, m // 2 + 1) / m
    beta = _bspline_at_integers(2 * order - 1)
    b = beta[0] + 2.0 * sum(beta[k] * np.cos(k * w) for k in range(1, len(beta)))
    c = (2.0 - 2.0 * np.cos(w)) ** order
    return b, c


def _periodogram(z: np.ndarray, taper: np.ndarray | None) -> np.ndarray:
    """|FFT|^2 / sum(taper^2) of z (..., m, 3) along the frame axis, for frequencies 1..m/2."""
    m = z.shape[-2]
    if taper is not None:
        z = z * taper[:, None]
        norm = float(np.sum(taper**2))
    else:
        norm = float(m)
    f = np.fft.rfft(z, axis=-2)[..., 1 : m // 2 + 1, :]
    return (f.real**2 + f.imag**2) / norm


def differences(y: np.ndarray, order: int = ORDER) -> np.ndarray:
    """order-th differences along frames, (C, N, 3) -> (C, N - order, 3), m."""
    return np.diff(y, n=order, axis=1)


def clip_norm(z: np.ndarray, factor: float = 4.0) -> np.ndarray:
    """Shrink 3-D vectors longer than ``factor`` x the median length (robust to pops)."""
    norm = np.sqrt(rowsum(z * z))[..., None]
    limit = factor * np.median(norm, axis=-2, keepdims=True)
    scale = np.where(norm > limit, limit / np.maximum(norm, 1e-300), 1.0)
    return z * scale


def high_band_noise(z: np.ndarray) -> np.ndarray:
    """White-noise level from the top quarter of the spectrum of third differences, (C,) m.

    There white noise is strongest (c(w) peaks at Nyquist) and human motion has next to no
    power, so this tells measurement noise from motion even where the likelihood fit cannot
    (at a few micrometres): a keyed, synthetic or already cleaned take shows the level of its
    number formatting (6 decimals, float32: about 1 micrometre or less). ``z`` should have its
    pops shrunk (:func:`clip_norm`).
    """
    return _memo.cached("high_band_noise", lambda: _high_band_noise(z), z)


def _high_band_noise(z: np.ndarray) -> np.ndarray:
    m = z.shape[-2]
    per = rowsum(_periodogram(z - z.mean(axis=-2, keepdims=True), None)) / 3.0
    w = 2.0 * np.pi * np.arange(1, m // 2 + 1) / m
    c = (2.0 - 2.0 * np.cos(w)) ** ORDER
    band = w >= 0.75 * np.pi
    return np.sqrt(np.median(per[..., band] / c[band], axis=-1))


#: Windows of :func:`windowed_high_band_noise`, differences: shorter than the loop of a
#: looped take (a take repeated exactly), whose spectrum over the whole take is a comb of
#: lines, the top band between them empty (its median fell as 1 / sqrt(repeats): 0.09 mm of
#: noise read 0.0014 mm at 40,000 frames, 18 repeats of 2,204), long enough for a stable median.
HIGH_BAND_WINDOW = 1024


def windowed_high_band_noise(z: np.ndarray, window: int = HIGH_BAND_WINDOW) -> np.ndarray:
    """:func:`high_band_noise` of each window of ``window`` differences (not overlapping;
    the last one ends at the take's end), their median, (C,) m.

    A window holds no repeat of a loop longer than it, so exact repeats do not empty its
    spectrum's top band as they do the whole take's.

    Parameters
    ----------
    z : ndarray, shape (C, M, 3)
        Differences of order ORDER, m, pops shrunk (:func:`clip_norm`).
    window : int
        Window length in differences; a take of at most one window is read whole.
    """
    m = z.shape[-2]
    if m <= window:
        return high_band_noise(z)
    starts = np.arange(0, m - window + 1, window)
    if starts[-1] != m - window:
        starts = np.append(starts, m - window)
    segs = z[:, starts[:, None] + np.arange(window)[None, :]]  # (C, W, window, 3)
    return np.median(_high_band_noise(segs), axis=-1)


def quiet_noise(
    z: np.ndarray, usable: np.ndarray, window: int, quantile: float = 0.1, min_windows: int = 4
) -> float | None:
    """Noise level of a take's quietest stretches, m: the ``quantile`` of
    :func:`high_band_noise` over windows of ``window`` differences (overlapping by half).

    Measurement noise belongs to the capture and stays the same all take long; the power of
    the motion does not. Where the motion is fast everywhere at a low frame rate it reaches
    the top of the spectrum, and a fit over the whole take counts it as noise (a 30 fps dance:
    a foot at 1.8 degrees that measures 0.4 at 120 fps); its quiet stretches still show the
    noise alone (0.4). For pure white noise the 10th percentile of 1 s windows is 0.8-1.0x
    the noise (``bench/rotations.py``'s 1-degree takes).

    Parameters
    ----------
    z : ndarray, shape (M, 3)
        Differences of order ORDER of one channel (pops are shrunk in each window).
    usable : ndarray of bool, shape (M,)
        Differences made of measured, fresh frames only (no gap, no exact repeat).
    window : int
        Window length in differences (>= 16).

    Returns
    -------
    float or None
        None with fewer than ``min_windows`` windows of usable differences.
    """
    m = z.shape[0]
    if m < window:
        return None
    starts = np.arange(0, m - window + 1, max(1, window // 2))
    bad = np.concatenate([[0], np.cumsum(~usable)])
    starts = starts[bad[starts + window] == bad[starts]]
    if len(starts) < min_windows:
        return None
    segs = clip_norm(z[starts[:, None] + np.arange(window)[None, :]])  # (W, window, 3)
    return float(np.quantile(high_band_noise(segs), quantile))


def estimate_global(
    z: np.ndarray, noise_m: float | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Whittle fit of R and lam on third differences.

    Parameters
    ----------
    z : ndarray, shape (C, M, 3)
        Differences of order ORDER of the (repaired) positions, m.
    noise_m : float or None
        Known noise standard deviation, m, or None to estimate it.

    Returns
    -------
    lam : ndarray, shape (C,)
        Dimensionless smoothing.
    r : ndarray, shape (C,)
        Noise variance per axis (isotropic), m^2.
    r_axis : ndarray, shape (C, 3)
        Noise variance of each axis at that smoothing, m^2.
    """
    return _memo.cached("estimate_global", lambda: _estimate_global(z, noise_m), z, noise_m)


def _estimate_global(
    z: np.ndarray, noise_m: float | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    per_axis = _periodogram(z, None)  # (C, J, 3)
    i_sum = rowsum(per_axis)
    grid = _Grid.of(z.shape[-2])
    b, c, edges = grid.b, grid.c, grid.edges
    i_bin = np.add.reduceat(i_sum, edges[:-1], axis=-1)
    lam = np.empty(z.shape[0])
    r = np.empty(z.shape[0])
    for ch in range(z.shape[0]):
        lam[ch], r[ch] = _fit_one(i_bin[ch], grid, noise_m)
    denom = c[None, :] + b[None, :] / lam[:, None]
    r_axis = np.mean(per_axis / denom[:, :, None], axis=1)
    if noise_m is not None:
        r_axis[:] = noise_m**2
    return lam, r, r_axis


class _Grid:
    """What the likelihood search of :func:`estimate_global` needs that depends only on the
    number of differences m, not on the data: the spectra b, c (frequencies 1..m/2), the
    log-frequency bins (``edges``, ``count``, binned ``b_bin``, ``c_bin``) and, per search
    grid of log10 lam, S / R of every bin and its log-likelihood term. Computed once per m
    (a whole-body clean fits ~5 per bone, every one the same length) with the same
    expressions as before: the same bits."""

    def __init__(self, m: int) -> None:
        b, c = _spectra(m)
        # the spectra are smooth in log frequency: bins of ~1 % width lose nothing and make
        # the likelihood search cheap on long takes
        edges = np.unique(np.round(np.geomspace(1, len(b) + 1, 1200)).astype(int)) - 1
        edges[-1] = len(b)
        count = np.diff(edges).astype(float)
        self.b, self.c, self.edges, self.count = b, c, edges, count
        self.b_bin = np.add.reduceat(b, edges[:-1]) / count
        self.c_bin = np.add.reduceat(c, edges[:-1]) / count
        self._terms: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        for a in (b, c, edges, count, self.b_bin, self.c_bin):
            a.setflags(write=False)

    @staticmethod
    @lru_cache(maxsize=4)
    def of(m: int) -> _Grid:
        return _Grid(m)

    def terms(self, log_lam: np.ndarray, key: int) -> tuple[np.ndarray, np.ndarray]:
        """(d = S / R (G, bins), 3 sum(count log d) (G,)) on the grid ``log_lam`` (G,), kept
        under ``key`` (the grid is a function of it)."""
        hit = self._terms.get(key)
        if hit is None:
            lam = 10.0 ** log_lam[:, None]
            d = self.c_bin[None, :] + self.b_bin[None, :] / lam  # S / R
            hit = (log_lam, d, 3.0 * np.sum(self.count * np.log(d), axis=1))
            if len(self._terms) < 25:  # the coarse grid, the fine ones around its minima (a MB)
                self._terms[key] = hit
        return hit[1], hit[2]


def _fit_one(i_bin, grid: _Grid, noise_m):
    """Profile Whittle likelihood of lam on binned periodogram sums (R profiled out)."""
    floor = _NOISE_FLOOR_M**2
    count = grid.count
    j = count.sum()

    def objective(log_lam: np.ndarray, key: int) -> tuple[np.ndarray, np.ndarray]:
        d, log_term = grid.terms(log_lam, key)
        if noise_m is None:
            r = np.maximum(np.sum(i_bin[None, :] / d, axis=1) / (3.0 * j), floor)
        else:
            r = np.full(len(log_lam), noise_m**2)
        obj = log_term + 3.0 * j * np.log(r)
        obj = obj + np.sum(i_bin[None, :] / d, axis=1) / r
        return obj, r

    lo, hi = np.log10(LAM_MIN), np.log10(LAM_MAX)
    coarse = np.arange(lo, hi + 1e-9, 0.25)
    obj, _ = objective(coarse, -1)
    at = int(np.argmin(obj))
    best = coarse[at]
    fine = np.arange(max(lo, best - 0.3), min(hi, best + 0.3) + 1e-9, _GRID_STEP)
    obj, r = objective(fine, at)
    k = int(np.argmin(obj))
    return 10.0 ** fine[k], r[k]


def estimate_local(
    z: np.ndarray, r: np.ndarray, lam_global: np.ndarray, window: int, n_intervals: int
) -> np.ndarray:
    """Local smoothing per frame interval from windowed Whittle fits of q with R fixed.

    Parameters
    ----------
    z : ndarray, shape (C, M, 3)
        Differences of order ORDER, m (M = N - ORDER).
    r : ndarray, shape (C,)
        Global noise variance, m^2.
    lam_global : ndarray, shape (C,)
        Global smoothing, used where the take is too short for windows.
    window : int
        Window length in frames (>= 16).
    n_intervals : int
        N - 1, the number of frame intervals.

    Returns
    -------
    ndarray, shape (C, N - 1)
        Dimensionless smoothing lam of each interval.
    """
    return _memo.cached(
        "estimate_local",
        lambda: _estimate_local(z, r, lam_global, window, n_intervals),
        z, r, lam_global, int(window), int(n_intervals),
    )  # fmt: skip


def _estimate_local(
    z: np.ndarray, r: np.ndarray, lam_global: np.ndarray, window: int, n_intervals: int
) -> np.ndarray:
    c_, m, _ = z.shape
    if window >= m:
        return np.repeat(lam_global[:, None], n_intervals, axis=1)
    hop = max(1, window // 2)
    starts = np.arange(0, m - window + 1, hop)
    if starts[-1] != m - window:
        starts = np.append(starts, m - window)
    idx = starts[:, None] + np.arange(window)[None, :]
    segs = z[:, idx, :]  # (C, W, window, 3)
    taper = np.hanning(window + 2)[1:-1]
    i_sum = rowsum(_periodogram(segs, taper))  # (C, W, J)
    b, c = _spectra(window)
    # theta = q T^5 relative to the global value, searched on a log grid
    ratio = 10.0 ** np.arange(-6.0, 6.0 + 1e-9, 0.1)
    theta_g = r / lam_global  # (C,)
    theta = theta_g[:, None] * ratio[None, :]  # (C, G)
    s = theta[:, None, :, None] * b + r[:, None, None, None] * c  # (C, 1, G, J)
    obj = np.sum(np.log(s), axis=-1) * 3.0  # (C, 1, G)
    obj = obj + np.einsum("cwj,cgj->cwg", i_sum, 1.0 / s[:, 0])
    best = np.argmin(obj, axis=-1)  # (C, W)
    log_theta = np.log(theta_g)[:, None] + np.log(ratio)[best]
    centres = starts + (window - 1) / 2.0 + ORDER / 2.0  # difference k spans k..k+ORDER
    frames = np.arange(n_intervals) + 0.5
    out = np.empty((c_, n_intervals))
    for ch in range(c_):
        out[ch] = r[ch] / np.exp(np.interp(frames, centres, log_theta[ch]))
    return np.clip(out, LAM_MIN, LAM_MAX)
