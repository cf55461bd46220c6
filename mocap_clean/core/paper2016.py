"""The method of Feng et al. (2016), J. System Simulation 28(1): 213-219, exactly.

Per channel (one coordinate axis), with T = 1/fps:

1. error-point rejection: a sample that moved more than V1*T from the previous accepted
   sample is clamped to V1*T in the same direction;
2. forward differences of the accepted positions give velocity and acceleration;
3. wavelet threshold denoising of the acceleration (universal threshold, soft);
4. a weak-tracking Kalman filter on [position, velocity, acceleration] whose acceleration
   state is replaced by the denoised acceleration before every prediction.

``use_wavelet_acceleration=False`` with ``weak_tracking=1`` is the paper's classic Kalman
baseline. Everything is vectorised over channels; the filter's gains do not depend on the data
and are computed once (see :mod:`mocap_clean.core.recursion`).
"""

from __future__ import annotations

import math

import numpy as np
import pywt

from .params import Params
from .recursion import run_linear_recursion


def reject_error_points(x: np.ndarray, step_limit: float) -> tuple[np.ndarray, np.ndarray]:
    """Step 1: clamp every sample to within ``step_limit`` of the previous accepted one.

    Parameters
    ----------
    x : ndarray, shape (C, N)
        Positions, m; no NaN.
    step_limit : float
        V1 * T, m.

    Returns
    -------
    w : ndarray, shape (C, N)
        Accepted positions, m.
    clamped : ndarray of bool, shape (C, N)
        Frames whose sample was replaced.
    """
    w = x.copy()
    clamped = np.zeros(x.shape, bool)
    if not math.isfinite(step_limit):
        return w, clamped
    c_, n = x.shape
    if c_ >= _LOCKSTEP_CHANNELS:
        # many channels: one vectorised step per frame over all of them is cheapest
        lo, hi = -step_limit, step_limit
        prev = w[:, 0]
        for t in range(1, n):
            d = x[:, t] - prev
            prev = np.where(d > hi, prev + step_limit, np.where(d < lo, prev - step_limit, x[:, t]))
            w[:, t] = prev
        np.not_equal(w, x, out=clamped)
        return w, clamped
    # While the output equals the input, a clamp can only start where the input itself jumps.
    jump = np.zeros(x.shape, bool)
    jump[:, 1:] = np.abs(np.diff(x, axis=1)) > step_limit
    # Most clamps last one frame: the next input is back within the limit of the clamped
    # value. In a run of consecutive jumps made only of such clamps, the first jump clamps,
    # the next one is the frame that resyncs, and so on alternately: resolve those at once.
    run_start = jump & ~np.roll(jump, 1, axis=1)
    run_start[:, 0] = jump[:, 0]
    idx = np.arange(n)
    first = np.maximum.accumulate(np.where(run_start, idx, 0), axis=1)
    starts = jump & ((idx - first) % 2 == 0)
    tc, tt = np.nonzero(starts)
    prev = x[tc, tt - 1]
    value = prev + np.sign(x[tc, tt] - prev) * step_limit
    nxt = np.minimum(tt + 1, n - 1)
    short = (tt == n - 1) | (np.abs(x[tc, nxt] - value) <= step_limit)
    w[tc, tt] = value
    clamped[tc, tt] = True
    # Longer clamps (a large pop or swap, or a performer faster than V1) are run exactly,
    # frame by frame, until the output is back in step with the input and a fresh run of
    # jumps begins; from there the resolution above holds again.
    for c in np.unique(tc[~short]):
        long_starts = tt[(tc == c) & ~short]
        _reject_long(x[c], w[c], clamped[c], jump[c], long_starts, step_limit)
    return w, clamped


def _reject_long(x, w, clamped, jump, long_starts, step_limit):
    """Exact recursion of step 1 over the stretches of one channel that need it."""
    n = len(x)
    row = x.tolist()
    starts = long_starts.tolist()
    k = 0
    pos = 0
    while True:
        while k < len(starts) and starts[k] < pos:
            k += 1
        if k == len(starts):
            return
        t = starts[k]
        prev = row[t - 1]
        while t < n:
            d = row[t] - prev
            if d > step_limit:
                prev += step_limit
            elif d < -step_limit:
                prev -= step_limit
            else:
                prev = row[t]
                w[t] = prev
                clamped[t] = False
                if t + 1 == n or not jump[t + 1]:
                    break  # in step, and the next frame starts afresh
                t += 1
                continue
            w[t] = prev
            clamped[t] = True
            t += 1
        pos = t + 1


def forward_differences(w: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Step 2: v[k] = (w[k+1]-w[k])/T, v[N-1] = v[N-2]; a[k] = (v[k+1]-v[k])/T, a[N-2:] = 0."""
    v = np.empty_like(w)
    v[:, :-1] = (w[:, 1:] - w[:, :-1]) / dt
    v[:, -1] = v[:, -2]
    a = np.zeros_like(w)
    a[:, :-2] = (v[:, 1:-1] - v[:, :-2]) / dt
    return v, a


def wavelet_denoise(a: np.ndarray, params: Params) -> tuple[np.ndarray, int]:
    """Step 3: universal-threshold soft denoising of each row of ``a``.

    Returns the denoised rows and the number of levels used (``params.wavelet_levels``,
    capped at PyWavelets' maximum for the take's length so short takes still work).
    """
    n = a.shape[1]
    wav = pywt.Wavelet(params.wavelet)
    levels = max(1, min(params.wavelet_levels, pywt.dwt_max_level(n, wav.dec_len)))
    coeffs = pywt.wavedec(a, wav, mode=params.wavelet_mode, level=levels, axis=-1)
    sigma = np.median(np.abs(coeffs[-1]), axis=-1, keepdims=True) / 0.6745
    thr = params.threshold_scale * sigma * math.sqrt(2.0 * math.log(n))
    out = [coeffs[0]]
    for d in coeffs[1:]:
        soft = np.sign(d) * np.maximum(np.abs(d) - thr, 0.0)
        out.append(np.where(sigma > 0, soft, d))  # sigma = 0: keep every coefficient
    rec = pywt.waverec(out, wav, mode=params.wavelet_mode, axis=-1)
    return rec[:, :n], levels


def kalman_gains(n_steps: int, dt: float, params: Params) -> np.ndarray:
    """Gains K[k], k = 0 .. n_steps-1, of the (weak-tracking) filter, shape (n_steps, 3).

    The covariance recursion does not depend on the data; it is run (in plain floats, it is
    tiny) until the gain stops changing, and the last gain is repeated from there on.
    """
    a = params.kalman_jerk_variance
    r = params.kalman_noise_m**2
    beta = params.weak_tracking
    t = dt
    d0, d1, d2 = t**3 / 6, t * t / 2, t
    # symmetric P as its six entries
    p00, p01, p02, p11, p12, p22 = r, 0.0, 0.0, r / t**2, 0.0, r / t**4
    gains = np.empty((max(n_steps, 0), 3))
    prev = None
    k = 0
    while k < n_steps:
        # P- = Psi P Psi^T + Delta Q Delta^T, Psi = [[1, t, t^2/2], [0, 1, t], [0, 0, 1]]
        h = t * t / 2
        r0 = (p00 + t * p01 + h * p02, p01 + t * p11 + h * p12, p02 + t * p12 + h * p22)
        r1 = (p01 + t * p02, p11 + t * p12, p12 + t * p22)
        r2 = (p02, p12, p22)
        m00 = r0[0] + t * r0[1] + h * r0[2] + a * d0 * d0
        m01 = r0[1] + t * r0[2] + a * d0 * d1
        m02 = r0[2] + a * d0 * d2
        m11 = r1[1] + t * r1[2] + a * d1 * d1
        m12 = r1[2] + a * d1 * d2
        m22 = r2[2] + a * d2 * d2
        s = m00 + r
        k0, k1, k2 = beta * m00 / s, beta * m01 / s, beta * m02 / s
        # P = (I - K H) P-
        p00, p01, p02 = m00 - k0 * m00, m01 - k0 * m01, m02 - k0 * m02
        p11, p12, p22 = m11 - k1 * m01, m12 - k1 * m02, m22 - k2 * m02
        gain = (k0, k1, k2)
        gains[k] = gain
        k += 1
        if gain == prev:
            gains[k:] = gain
            break
        prev = gain
    return gains


def _transient_length(gains: np.ndarray) -> int:
    """Number of leading gains before they settle to the last one (bit for bit)."""
    same = np.all(gains == gains[-1], axis=1) if len(gains) else np.zeros(0, bool)
    changed = np.flatnonzero(~same)
    return int(changed[-1]) + 1 if len(changed) else 0


_LOCKSTEP_CHANNELS = 32
_CHUNK = 12  # channels per pass: keeps every temporary array in cache on full-body takes


def wavelet_kalman(x: np.ndarray, fps: float, params: Params) -> dict[str, np.ndarray]:
    """Run steps 1-4 on every row of ``x`` (in chunks of rows, each vectorised).

    Parameters
    ----------
    x : ndarray, shape (C, N)
        Positions of C channels, m, no NaN, N >= 3.
    fps : float
        Frame rate, Hz.
    params : Params
        ``method="wavelet_kalman"`` parameters.

    Returns
    -------
    dict with ``position``, ``velocity``, ``acceleration`` (C, N) in m, m/s, m/s^2,
    ``clamped`` (C, N) bool and ``wavelet_levels`` (int).
    """
    keys = ("position", "velocity", "acceleration")
    out = {k: np.empty(x.shape) for k in keys}
    out["clamped"] = np.empty(x.shape, bool)
    gains = kalman_gains(x.shape[1] - 1, 1.0 / fps, params)
    w, out["clamped"] = reject_error_points(x, params.velocity_limit_m_s / fps)
    for lo in range(0, x.shape[0], _CHUNK):
        part = _wavelet_kalman_rows(w[lo : lo + _CHUNK], fps, params, gains)
        for k in keys:
            out[k][lo : lo + _CHUNK] = part[k]
        out["wavelet_levels"] = part["wavelet_levels"]
    return out


def _wavelet_kalman_rows(
    w: np.ndarray, fps: float, params: Params, gains: np.ndarray
) -> dict[str, np.ndarray]:
    """Steps 2-4 on rows of accepted positions ``w`` (C, N)."""
    dt = 1.0 / fps
    v, a = forward_differences(w, dt)
    c, n = w.shape
    n_tr = _transient_length(gains)
    hh = dt * dt / 2
    levels = 0
    if params.use_wavelet_acceleration:
        a_hat, levels = wavelet_denoise(a, params)

        # The acceleration state is replaced by a_hat before every prediction, so only
        # [s, v] recur: X- = [s + T v + T^2/2 a_hat, v + T a_hat], innovation i = w - X-[0],
        # [s, v]' = X-[:2] + K[:2] i, and a' = a_hat + K[2] i.
        def step(k):  # k: (..., 3) gains -> (..., 2, 2)
            k0, k1 = k[..., 0], k[..., 1]
            return np.stack(
                [np.stack([1.0 - k0, dt * (1.0 - k0)], -1), np.stack([-k1, 1.0 - k1 * dt], -1)],
                -2,
            )

        drive = np.stack([hh * a_hat[:, :-1], dt * a_hat[:, :-1]], axis=-1)
        g = drive + gains[None, :, :2] * (w[:, 1:] - hh * a_hat[:, :-1])[..., None]
        z0 = np.stack([w[:, 0], v[:, 0]], axis=-1)
        sv = run_linear_recursion(z0, step(gains[:n_tr]), step(gains[-1]), g)
        s_, v_ = sv[..., 0], sv[..., 1]
        innov = w[:, 1:] - (s_[:, :-1] + dt * v_[:, :-1] + hh * a_hat[:, :-1])
        acc = np.empty_like(s_)
        acc[:, 0] = a_hat[:, 0]
        acc[:, 1:] = a_hat[:, :-1] + gains[None, :, 2] * innov
    else:
        psi = np.array([[1.0, dt, hh], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])

        def step(k):  # (I - K H) Psi for (..., 3) gains
            return psi - k[..., :, None] * psi[0]

        g = gains[None, :, :] * w[:, 1:, None]
        z0 = np.stack([w[:, 0], v[:, 0], np.zeros(c)], axis=-1)
        st = run_linear_recursion(z0, step(gains[:n_tr]), step(gains[-1]), g)
        s_, v_, acc = st[..., 0], st[..., 1], st[..., 2]
    return {
        "position": s_,
        "velocity": v_,
        "acceleration": acc,
        "wavelet_levels": levels,
    }
