"""Finding dropouts, pops and marker swaps in a take.

A marker swap displaces the hip by a roughly constant 3-D offset for a few frames: against a
smooth fit, the residual jumps out at the segment's first frame and back after its last.
Candidate segments are therefore bounded by one-frame residual steps well above the noise, and
each is tested for a constant offset by generalised least squares: with S the smoother's hat
matrix and e the segment's indicator, the offset's estimate and information are

    delta = e^T W (I - S) y / g,    g = e^T W (I - S) e,    cov(delta) = R / g,

accepted when |delta|^2 g / R exceeds the chi-square (3 dof) quantile of the chosen false-alarm
rate and |delta| exceeds the physical minimum.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .smoother import smooth

_BATCH = 256  # windows per batched solve (memory)


def chi2_3dof_quantile(p: float) -> float:
    """x with P(chi^2_3 > x) = p, by bisection on the closed-form survival function."""

    def survival(x: float) -> float:
        return math.erfc(math.sqrt(x / 2)) + math.sqrt(2 * x / math.pi) * math.exp(-x / 2)

    lo, hi = 0.0, 400.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if survival(mid) > p:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def held_frames(y: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Frames that repeat the previous valid frame exactly on all axes, (C, N) bool.

    Channels where most frames repeat are noise-free takes: their repeats are real poses and
    are not flagged.
    """
    same = np.zeros(valid.shape, bool)
    same[:, 1:] = valid[:, 1:] & valid[:, :-1] & np.all(y[:, 1:] == y[:, :-1], axis=-1)
    mostly = same.sum(axis=1) > 0.5 * np.maximum(valid.sum(axis=1), 1)
    same[mostly] = False
    return same


@dataclass(frozen=True)
class Segment:
    """Frames ``start`` .. ``stop - 1`` displaced by ``offset`` (m, shape (3,))."""

    start: int
    stop: int
    offset: tuple[float, float, float]
    chi2: float

    @property
    def length(self) -> int:
        return self.stop - self.start


def residual_steps(resid: np.ndarray, usable: np.ndarray) -> np.ndarray:
    """Step of the residual into each usable frame from the previous usable one, (N, 3) m."""
    steps = np.zeros_like(resid)
    idx = np.flatnonzero(usable)
    if len(idx) > 1:
        steps[idx[1:]] = np.diff(resid[idx], axis=0)
    return steps


def candidate_segments(
    steps: np.ndarray,
    r: float,
    step_min: float,
    max_len: int,
    weighted_resid: np.ndarray | None = None,
    cap: int = 1500,
) -> list[tuple[int, int]]:
    """Segments bounded by residual steps: a jump out at ``start`` and back at ``stop``.

    Parameters
    ----------
    steps : ndarray, shape (N, 3)
        :func:`residual_steps` of observation minus smooth fit, m.
    r : float
        Noise variance per axis, m^2.
    step_min : float
        Smallest residual step that can bound a segment, m.
    max_len : int
        Longest segment, frames.
    weighted_resid : ndarray, shape (N, 3), optional
        w * residual; when given, pairs whose edges do not jump along the residual's mean
        direction over the segment are dropped.
    cap : int
        Most edges considered (the largest steps).
    """
    n = len(steps)
    size = np.sqrt(np.sum(steps**2, axis=1))
    # a step between two frames with independent noise has variance 2R per axis
    thr = max(math.sqrt(2.0 * r * chi2_3dof_quantile(1e-2)), step_min)
    hit = np.flatnonzero(size > thr)
    if len(hit) > cap:
        hit = np.sort(hit[np.argsort(size[hit])[-cap:]])
    edges = sorted(set(hit.tolist()) | {0, n})
    pairs = []
    # a segment that runs into a take end has one edge only: allow it a quarter of the length
    end_len = max(1, max_len // 4)
    for i, a in enumerate(edges[:-1]):
        for b in edges[i + 1 :]:
            if b - a > max_len:
                break
            if (a == 0 or b == n) and b - a > end_len:
                continue
            if not (a == 0 and b == n):
                pairs.append((a, b))
    if not pairs or weighted_resid is None:
        return pairs
    # cheap screen before the costly test: the residual's mean direction over the segment
    # must be where both edges jump (out at the start, back at the stop)
    p = np.array(pairs)
    cw = np.concatenate([np.zeros((1, 3)), np.cumsum(weighted_resid, axis=0)])
    mean = cw[p[:, 1]] - cw[p[:, 0]]
    unit = mean / np.maximum(np.linalg.norm(mean, axis=1, keepdims=True), 1e-300)
    ext = np.concatenate([steps, np.zeros((1, 3))])
    out_ok = (p[:, 0] == 0) | (np.sum(ext[p[:, 0]] * unit, axis=1) > 0)
    back_ok = (p[:, 1] == n) | (np.sum(ext[p[:, 1]] * unit, axis=1) < 0)
    keep = out_ok & back_ok
    return [pairs[i] for i in np.flatnonzero(keep)]


def segment_gram(
    spans: list[tuple[int, int]],
    weights: np.ndarray,
    lam: np.ndarray,
    pad: int,
    diagonal: bool = False,
) -> np.ndarray:
    """G[i, j] = e_i^T W (I - S) e_j for segment indicators e_i, from local smoother solves.

    The smoother's response to a segment's indicator dies out within a few smoothing lengths,
    so each segment is solved on a window of ``pad`` frames either side, all windows in
    batched solves; segments outside each other's windows do not interact.

    Parameters
    ----------
    spans : list of (start, stop)
    weights : ndarray, shape (N,)
    lam : ndarray, shape (N - 1,)
        Smoothing of each interval (see :mod:`mocap_clean.core.smoother`).
    pad : int
        Frames of context either side of a segment.
    diagonal : bool
        Return only the diagonal, each segment's information g, shape (K,).

    Returns
    -------
    ndarray, shape (K, K) (symmetric) or (K,)
    """
    n = len(weights)
    k = len(spans)
    if k == 0:
        return np.empty(0 if diagonal else (0, 0))
    seg = np.array(spans)
    # batches of similar length keep the windows short
    order = np.argsort(seg[:, 1] - seg[:, 0], kind="stable")
    out = np.empty(k) if diagonal else np.empty((k, k))
    for lo in range(0, k, _BATCH):
        sl = order[lo : lo + _BATCH]
        length = int(min(n, (seg[sl, 1] - seg[sl, 0]).max() + 2 * pad))
        w0 = np.clip(seg[:, 0] - pad, 0, n - length)
        frames = w0[sl, None] + np.arange(length)[None, :]
        e = ((frames >= seg[sl, :1]) & (frames < seg[sl, 1:])).astype(float)
        w = weights[frames]
        # indicators are O(1): the one-step solve is accurate enough for a significance test
        se = smooth(e[:, :, None], w, lam[frames[:, :-1]], precise=False)[:, :, 0, 0]
        resid = w * (e - se)
        if diagonal:
            out[sl] = np.sum(resid * e, axis=1)
            continue
        cs = np.concatenate([np.zeros((len(e), 1)), np.cumsum(resid, axis=1)], axis=1)
        rel_a = np.clip(seg[None, :, 0] - w0[sl, None], 0, length)  # all segments vs window
        rel_b = np.clip(seg[None, :, 1] - w0[sl, None], 0, length)
        rows = np.arange(len(e))[:, None]
        out[sl] = cs[rows, rel_b] - cs[rows, rel_a]  # out[j, i]: segment i in window j
    return out if diagonal else 0.5 * (out + out.T)


def test_segments(
    candidates: list[tuple[int, int]],
    weighted_resid: np.ndarray,
    info: np.ndarray,
    r: float,
    steps: np.ndarray | None = None,
) -> list[tuple[int, int, np.ndarray, float]]:
    """GLS offset and chi-square (3 dof) of every candidate segment.

    Parameters
    ----------
    candidates : list of (start, stop)
    weighted_resid : ndarray, shape (N, 3)
        w * (observation - smooth fit), m.
    info : ndarray, shape (K,)
        g of each candidate (the diagonal of :func:`segment_gram`).
    r : float
        Noise variance per axis, m^2.
    steps : ndarray, shape (N, 3), optional
        Residual steps (:func:`residual_steps`). When given, a segment must jump out at its
        start and back at its stop by at least half its offset each (take ends excepted), so a
        noise step far from a real swap cannot borrow that swap's significance, and neither
        edge may be a one-frame spike (out and straight back).

    Returns
    -------
    list of (start, stop, offset (3,) m, chi2)
    """
    n = len(weighted_resid)
    cw = np.concatenate([np.zeros((1, 3)), np.cumsum(weighted_resid, axis=0)])
    out = []
    for (a, b), g in zip(candidates, info, strict=True):
        if g <= 1e-9:
            continue
        total = cw[b] - cw[a]
        delta = total / g
        if steps is not None:
            size = math.sqrt(float(np.dot(delta, delta)))
            unit = delta / max(size, 1e-300)
            if a > 0 and float(np.dot(steps[a], unit)) < 0.5 * size:
                continue
            if b < n and float(-np.dot(steps[b], unit)) < 0.5 * size:
                continue
            if not _step_shaped(steps, a, b, unit, size):
                continue
        out.append((a, b, delta, float(np.dot(total, total) / (g * r))))
    return out


def _step_shaped(steps, a, b, unit, size) -> bool:
    """Neither edge of the segment belongs to a one-frame spike (out and straight back).

    The jump out at ``a`` must stay out (no jump back at a+1) and must not be the return of
    a spike just before it; likewise the jump back at ``b``. Two spikes must not bound a
    segment.
    """
    n = len(steps)
    half = 0.5 * size
    if a > 0:
        if b - a >= 2 and float(-steps[a + 1] @ unit) >= half:
            return False
        if a >= 2 and float(-steps[a - 1] @ unit) >= half:
            return False
    if b < n:
        if b - a >= 2 and float(steps[b - 1] @ unit) >= half:
            return False
        if b + 1 < n and float(steps[b + 1] @ unit) >= half:
            return False
    return True


def select_segments(
    tested: list[tuple[int, int, np.ndarray, float]],
    accepted: list[Segment],
    chi2_min: float,
    offset_min: tuple[float, float],
    separation: int,
) -> list[Segment]:
    """Greedy choice, most significant first, of segments that do not cross accepted ones.

    ``offset_min`` is (one frame, longer segment): the smallest offsets accepted, m.

    Segments chosen in one round are at least ``separation`` frames apart: a large offset
    drags the smooth fit, which makes its neighbours look displaced until it is repaired. A
    segment held back for that reason also holds back the weaker candidates near it (they
    are mostly its drag), until the next round.
    """
    new: list[Segment] = []
    deferred: list[tuple[int, int]] = []
    for a, b, delta, chi2 in sorted(tested, key=lambda t: -t[3]):
        need = offset_min[0] if b - a == 1 else offset_min[1]
        if chi2 < chi2_min or math.sqrt(float(np.dot(delta, delta))) < need:
            continue
        # earlier accepted segments may contain new ones (a pop inside a swap); segments
        # accepted together may not overlap at all
        if any(_crosses(a, b, s) or (a == s.start and b == s.stop) for s in accepted):
            continue
        if any(a < s.stop + separation and s.start < b + separation for s in new):
            deferred.append((a, b))
            continue
        if any(a < e + separation and s < b + separation for s, e in deferred):
            continue
        new.append(Segment(a, b, tuple(float(v) for v in delta), chi2))
    return new


def _crosses(a: int, b: int, s: Segment) -> bool:
    """True if [a, b) and s overlap without one containing the other."""
    if b <= s.start or a >= s.stop:
        return False
    inside = s.start <= a and b <= s.stop
    contains = a <= s.start and s.stop <= b
    return not (inside or contains)
