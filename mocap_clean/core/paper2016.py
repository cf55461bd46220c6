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


def kalman_gains(n_steps: int, dt: float, params: Params) -> tuple[np.ndarray, np.ndarray]:
    """Gains K[k] of the (weak-tracking) filter until they stop changing.

    Returns the transient gains, shape (K, 3), and the steady gain, shape (3,).
    """
    psi = np.array([[1.0, dt, dt * dt / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    delta = np.array([dt**3 / 6, dt * dt / 2, dt])
    q = params.kalman_jerk_variance * np.outer(delta, delta)
    r = params.kalman_noise_m**2
    p = np.diag([r, r / dt**2, r / dt**4])
    gains = []
    k_prev = None
    for _ in range(n_steps):
        pm = psi @ p @ psi.T + q
        k = params.weak_tracking * pm[:, 0] / (pm[0, 0] + r)
        p = pm - np.outer(k, pm[0])  # (I - K H) P-
        if k_prev is not None and np.array_equal(k, k_prev):
            break
        gains.append(k)
        k_prev = k
    if not gains:
        return np.empty((0, 3)), np.zeros(3)
    return np.array(gains), gains[-1]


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
    k_tr, k_ss = kalman_gains(n - 1, dt, params)

    def a_of(k: np.ndarray) -> np.ndarray:
        return (np.eye(3) - np.outer(k, [1.0, 0.0, 0.0])) @ psi @ m_sub

    a_tr = np.array([a_of(k) for k in k_tr]).reshape(-1, 3, 3)
    a_ss = a_of(k_ss)
    # g[k] = (I - K H) Psi e a_hat[k] + K w[k+1], with Psi e = [T^2/2, T, 1]
    gains = np.empty((n - 1, 3))
    nt = min(len(k_tr), n - 1)
    gains[:nt] = k_tr[:nt]
    gains[nt:] = k_ss
    pe = psi[:, 2] * (1.0 - keep_acc)
    g = (pe[None, None, :] - gains[None, :, :] * pe[0]) * a_hat[:, :-1, None]
    g = g + gains[None, :, :] * w[:, 1:, None]
    z0 = np.stack([w[:, 0], v[:, 0], a_hat[:, 0] * (1.0 - keep_acc)], axis=-1)
    states = run_linear_recursion(z0, a_tr, a_ss, g)
    return {
        "position": states[..., 0],
        "velocity": states[..., 1],
        "acceleration": states[..., 2],
        "clamped": clamped,
        "wavelet_levels": levels,
    }
