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

import bisect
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
    jump = np.abs(np.diff(x, axis=1)) > step_limit
    # While the output equals the input, a clamp can only start where the input itself jumps;
    # from there run the exact recursion until the output rejoins the input.
    for c in range(x.shape[0]):
        starts = (np.flatnonzero(jump[c]) + 1).tolist()
        if not starts:
            continue
        row = x[c].tolist()
        out = w[c]
        n = len(row)
        i = 0
        while i < len(starts):
            t = starts[i]
            prev = row[t - 1]
            while t < n:
                d = row[t] - prev
                if d > step_limit:
                    prev = prev + step_limit
                elif d < -step_limit:
                    prev = prev - step_limit
                else:
                    break  # back in step with the input
                out[t] = prev
                clamped[c, t] = True
                t += 1
            i = bisect.bisect_right(starts, t, lo=i)
    return w, clamped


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


def wavelet_kalman(x: np.ndarray, fps: float, params: Params) -> dict[str, np.ndarray]:
    """Run steps 1-4 on every row of ``x``.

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
    dt = 1.0 / fps
    w, clamped = reject_error_points(x, params.velocity_limit_m_s * dt)
    v, a = forward_differences(w, dt)
    if params.use_wavelet_acceleration:
        a_hat, levels = wavelet_denoise(a, params)
        keep_acc = 0.0
    else:
        a_hat, levels = np.zeros_like(a), 0
        keep_acc = 1.0
    c, n = x.shape
    psi = np.array([[1.0, dt, dt * dt / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    m_sub = np.diag([1.0, 1.0, keep_acc])  # X' = M X + e a_hat
    gains = kalman_gains(n - 1, dt, params)  # (n-1, 3)
    # A[k] = (I - K[k] H) Psi M and g[k] = (I - K[k] H) Psi e a_hat[k] + K[k] w[k+1]
    psi_m = psi @ m_sub
    a_k = psi_m[None] - gains[:, :, None] * psi_m[0][None, None, :]
    pe = psi[:, 2] * (1.0 - keep_acc)
    g = (pe[None, None, :] - gains[None, :, :] * pe[0]) * a_hat[:, :-1, None]
    g = g + gains[None, :, :] * w[:, 1:, None]
    z0 = np.stack([w[:, 0], v[:, 0], a_hat[:, 0] * (1.0 - keep_acc)], axis=-1)
    states = run_linear_recursion(z0, a_k, g)
    return {
        "position": states[..., 0],
        "velocity": states[..., 1],
        "acceleration": states[..., 2],
        "clamped": clamped,
        "wavelet_levels": levels,
    }
