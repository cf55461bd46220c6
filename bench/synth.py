"""Synthetic human-like hip trajectories with analytic truth, and mocap corruption.

Every trajectory is a closed-form function of time, so position, velocity and acceleration of
the truth are exact at any frame rate.
"""

from __future__ import annotations

import numpy as np

TWO_PI = 2.0 * np.pi


def _sig(x):
    # far before a bout's edge exp(-x) overflows to inf and 1 / (1 + inf) is 0, the exact
    # limit (the true value is below 1e-308): the overflow is expected, not a warning
    with np.errstate(over="ignore"):
        return 1.0 / (1.0 + np.exp(-x))


def _softplus(x):
    return np.logaddexp(0.0, x)


def _envelope(t, bouts, tau):
    """g(t) = sum of smooth on/off bouts, with g' and g''; and its integral G."""
    g = np.zeros_like(t)
    g1 = np.zeros_like(t)
    g2 = np.zeros_like(t)
    big = np.zeros_like(t)
    for a, b in bouts:
        for sign, c in ((1.0, a), (-1.0, b)):
            s = _sig((t - c) / tau)
            g += sign * s
            g1 += sign * s * (1 - s) / tau
            g2 += sign * s * (1 - s) * (1 - 2 * s) / tau**2
            big += sign * tau * _softplus((t - c) / tau)
    return g, g1, g2, big


def locomotion(
    fps: float,
    seconds: float,
    speed: float,
    step_hz: float,
    bob_m: float,
    rng: np.random.Generator,
    jumps: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Walk or jog with stops, a curved path, gait bob/sway/surge and optional jumps.

    Returns position (N, 3) m, velocity (N, 3) m/s, acceleration (N, 3) m/s^2 (Z up).
    """
    n = int(round(seconds * fps))
    t = np.arange(n) / fps
    # walking bouts separated by stands of 2-4 s
    bouts = []
    s0 = rng.uniform(1.0, 3.0)
    while s0 < seconds - 4:
        e0 = min(seconds - 1.0, s0 + rng.uniform(6.0, 14.0))
        bouts.append((s0, e0))
        s0 = e0 + rng.uniform(2.0, 4.0)
    tau = 0.35
    g, g1, g2, big = _envelope(t, bouts, tau)
    # progression along a circle of radius rho: arc length D(t) = speed * G(t)
    rho = rng.uniform(6.0, 12.0)
    d0, d1, d2 = speed * big, speed * g, speed * g1
    th = d0 / rho
    px = rho * np.sin(th)
    py = rho * (1 - np.cos(th))
    vx = np.cos(th) * d1
    vy = np.sin(th) * d1
    ax = -np.sin(th) * d1**2 / rho + np.cos(th) * d2
    ay = np.cos(th) * d1**2 / rho + np.sin(th) * d2
    # gait oscillations in the path frame, faded in and out with g (product rule)
    ph = rng.uniform(0, TWO_PI, 4)
    w = TWO_PI * step_hz

    def osc(amp, freq, phase):
        f = amp * np.sin(freq * t + phase)
        f1 = amp * freq * np.cos(freq * t + phase)
        f2 = -amp * freq**2 * np.sin(freq * t + phase)
        return f * g, f1 * g + f * g1, f2 * g + 2 * f1 * g1 + f * g2

    bz = [a + b for a, b in zip(osc(bob_m, w, ph[0]), osc(0.2 * bob_m, 2 * w, ph[1]), strict=True)]
    sway = osc(0.6 * bob_m, 0.5 * w, ph[2])
    surge = osc(0.4 * bob_m, w, ph[3])
    # standing sway, always present
    st = [
        0.004 * np.sin(TWO_PI * 0.3 * t),
        0.004 * TWO_PI * 0.3 * np.cos(TWO_PI * 0.3 * t),
        -0.004 * (TWO_PI * 0.3) ** 2 * np.sin(TWO_PI * 0.3 * t),
    ]
    # lateral (normal to the path) and fore-aft (along it) offsets rotate with the heading;
    # kept small, their rotation terms are included exactly via the heading derivatives
    nx, ny = -np.sin(th), np.cos(th)
    ex, ey = np.cos(th), np.sin(th)
    om = d1 / rho  # heading rate
    om1 = d2 / rho
    pos = np.stack([px, py, 0.95 + bz[0] + st[0]], axis=1)
    vel = np.stack([vx, vy, bz[1] + st[1]], axis=1)
    acc = np.stack([ax, ay, bz[2] + st[2]], axis=1)
    for (f, f1, f2), (ux, uy), (dux, duy) in (
        (sway, (nx, ny), (-ex, -ey)),  # d(normal)/dtheta = -e
        (surge, (ex, ey), (nx, ny)),  # d(e)/dtheta = n
    ):
        # r = f u(theta): r' = f' u + f om du; r'' = f'' u + 2 f' om du + f om1 du - f om^2 u
        pos[:, 0] += f * ux
        pos[:, 1] += f * uy
        vel[:, 0] += f1 * ux + f * om * dux
        vel[:, 1] += f1 * uy + f * om * duy
        acc[:, 0] += f2 * ux + 2 * f1 * om * dux + f * om1 * dux - f * om**2 * ux
        acc[:, 1] += f2 * uy + 2 * f1 * om * duy + f * om1 * duy - f * om**2 * uy
    # jumps: crouch then a Gaussian flight bump, while standing
    for _ in range(jumps):
        tj = rng.uniform(2.0, seconds - 2.0)
        for amp, width, dt_ in ((-0.12, 0.18, -0.25), (0.35, 0.16, 0.0)):
            u = (t - tj - dt_) / width
            e = np.exp(-(u**2))
            pos[:, 2] += amp * e
            vel[:, 2] += amp * e * (-2 * u / width)
            acc[:, 2] += amp * e * (4 * u**2 - 2) / width**2
    return pos, vel, acc


def walk(fps, seconds, rng):
    return locomotion(fps, seconds, 1.3, 1.9, 0.025, rng)


def jog(fps, seconds, rng):
    return locomotion(fps, seconds, rng.uniform(1.5, 3.0), 2.8, 0.05, rng, jumps=6)


def corrupt(
    truth: np.ndarray,
    fps: float,
    rng: np.random.Generator,
    noise_m: float,
    swaps_per_min: float = 20,
    pops_per_min: float = 20,
    dropouts_per_min: float = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """White noise, marker swaps (1-20 frames, 5-40 cm), pops (1 frame, 2-10 cm), dropouts.

    Returns the corrupted take and a bool mask of corrupted frames (not counting noise).
    Events do not overlap each other (at least 5 frames apart).
    """
    n = len(truth)
    y = truth + rng.normal(0.0, noise_m, truth.shape)
    mask = np.zeros(n, bool)
    busy = np.zeros(n, bool)
    minutes = n / fps / 60.0

    def place(length):
        for _ in range(200):
            a = int(rng.integers(5, n - length - 5))
            if not busy[max(0, a - 5) : a + length + 5].any():
                busy[a : a + length] = True
                return a
        return None

    def direction():
        d = rng.normal(size=3)
        return d / np.linalg.norm(d)

    for _ in range(int(round(swaps_per_min * minutes))):
        length = int(rng.integers(1, 21))
        a = place(length)
        if a is not None:
            y[a : a + length] += direction() * rng.uniform(0.05, 0.40)
            mask[a : a + length] = True
    for _ in range(int(round(pops_per_min * minutes))):
        a = place(1)
        if a is not None:
            y[a] += direction() * rng.uniform(0.02, 0.10)
            mask[a] = True
    for _ in range(int(round(dropouts_per_min * minutes))):
        length = max(1, int(round(rng.uniform(0.03, 0.3) * fps)))
        a = place(length)
        if a is not None:
            y[a : a + length] = y[a - 1]
            mask[a : a + length] = True
    return y, mask
