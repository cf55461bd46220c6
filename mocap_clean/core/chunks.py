"""The robust cleaner on a long take in overlapping windows: memory bounded by a window.

:func:`.robust.robust_clean` works on a whole signal at once: about 1.2 kB per channel and
frame (the smoother's factors, the search's residuals and responses), 1.2 GB for one
channel of 1,000,000 frames, more than the BVH file it came from. :func:`robust_clean_chunked`
gives it at most :data:`CHUNK_FRAMES` channel-frames at a time:

- channels are cleaned in groups (each channel comes out of the cleaner bit for bit as it
  would alone, so grouping changes nothing);
- a channel longer than one window is cleaned in windows of at most :data:`CHUNK_FRAMES`
  frames that overlap by twice a margin (:func:`margin_frames`: several times the
  smoother's reach, the longest displaced segment and the noise's re-estimation window);
  each window's result is kept in its middle, the frames between its neighbours' kept
  frames, and cross-faded with its neighbour's over a quarter of the margin either side
  of the seam, so the seam has no step. Masks (repairs, holds, frames kept raw) and
  segments are each taken from the window whose middle holds the frame (the segment's
  first frame).

A take of at most one window is cleaned whole: bit for bit what :func:`.robust.robust_clean`
gives. A longer one differs from the whole-take clean by each window's own estimate of the
noise and smoothing (the same capture: well below the noise, ``tests/core/test_chunks.py``).
"""

from __future__ import annotations

import math

import numpy as np

from .outliers import Segment
from .params import MIN_FRAMES, Params
from .robust import RobustFit, robust_clean

#: Most channel-frames cleaned at once: 16,384 frames of one channel (2.3 min at 120 fps),
#: about 20 MB of the cleaner's working memory (a rotation track's window about 15 MB more).
#: Frames, not seconds: the memory is per frame. A take of up to this many frames (and a
#: channel group within it) is cleaned whole, as before the windows.
CHUNK_FRAMES = 16_384
#: Context on each side of a window's kept frames, s (at least; see :func:`margin_frames`).
MARGIN_S = 5.0
#: The search's context for a local solve, frames (robust._pad_frames' cap).
_PAD_FRAMES = 400


def margin_frames(fps: float, params: Params) -> int:
    """Frames of context each side of a window's kept frames: :data:`MARGIN_S`, twice the
    longest displaced segment and the longest bridge, four adaptation windows - whichever
    is longest - plus the search's context."""
    seconds = max(
        MARGIN_S,
        2.0 * params.outlier_max_segment_s,
        2.0 * params.bridge_max_s,
        4.0 * params.adapt_window_s,
    )
    return int(math.ceil(seconds * fps)) + _PAD_FRAMES


def windows(n: int, margin: int, chunk: int = CHUNK_FRAMES) -> list[tuple[int, int, int, int]]:
    """The windows of a signal of ``n`` frames: ``(lo, hi, keep_lo, keep_hi)`` each, frames
    lo..hi-1 cleaned, keep_lo..keep_hi-1 its middle (the kept frames partition 0..n-1).
    One window ``(0, n, 0, n)`` if ``n`` fits in ``chunk`` (at least 4 margins)."""
    chunk = max(chunk, 4 * margin)
    if n <= chunk:
        return [(0, n, 0, n)]
    count = math.ceil(n / (chunk - 2 * margin))
    edges = [round(i * n / count) for i in range(count + 1)]
    return [
        (max(0, a - margin), min(n, b + margin), a, b)
        for a, b in zip(edges[:-1], edges[1:], strict=True)
    ]


def robust_clean_chunked(
    y: np.ndarray,
    valid: np.ndarray,
    fps: float,
    params: Params,
    chunk: int = CHUNK_FRAMES,
    compound_events: bool = True,
) -> RobustFit:
    """:func:`.robust.robust_clean` with at most ``chunk`` channel-frames at once.

    Parameters
    ----------
    y : ndarray, shape (C, N, 3)
        Positions, m (any value where not ``valid``).
    valid : ndarray of bool, shape (C, N)
    fps : float
        Hz.
    params : Params
    chunk : int
        Channel-frames per call (:data:`CHUNK_FRAMES`).
    compound_events : bool
        As for :func:`.robust.robust_clean`.

    Returns
    -------
    RobustFit
        As :func:`.robust.robust_clean`'s; for a take of at most one window its own.
    """
    c_, n, _ = y.shape
    margin = margin_frames(fps, params)
    spans = windows(n, margin, chunk)
    per_call = max(1, chunk // max(spans[0][1] - spans[0][0], 1))
    if c_ <= per_call and len(spans) == 1:
        return robust_clean(y, valid, fps, params, compound_events)
    groups = [list(range(a, min(a + per_call, c_))) for a in range(0, c_, per_call)]
    fits = [_one_group(y[g], valid[g], fps, params, spans, margin, compound_events) for g in groups]
    if len(fits) == 1:
        return fits[0]
    return RobustFit(
        position=np.concatenate([f.position for f in fits]),
        velocity=np.concatenate([f.velocity for f in fits]),
        acceleration=np.concatenate([f.acceleration for f in fits]),
        repaired=np.concatenate([f.repaired for f in fits]),
        noise_axis_m=np.concatenate([f.noise_axis_m for f in fits]),
        segments=[s for f in fits for s in f.segments],
        measurable=np.concatenate([f.measurable for f in fits]),
        holds_missing=np.concatenate([f.holds_missing for f in fits]),
        kept_raw=np.concatenate([f.kept_raw for f in fits]),
        safety_bound_m=np.concatenate([f.safety_bound_m for f in fits]),
    )


def _one_group(y, valid, fps, params, spans, margin, compound_events=True) -> RobustFit:
    """One group of channels, window by window (:func:`windows`)."""
    if len(spans) == 1 or not _measured_everywhere(valid, spans):
        return robust_clean(y, valid, fps, params, compound_events)
    c_, n, _ = y.shape
    out = RobustFit(
        position=np.empty_like(y),
        velocity=np.empty_like(y),
        acceleration=np.empty_like(y),
        repaired=np.zeros((c_, n), bool),
        noise_axis_m=np.zeros((c_, 3)),
        segments=[[] for _ in range(c_)],
        measurable=np.zeros(c_, bool),
        holds_missing=np.zeros((c_, n), bool),
        kept_raw=np.zeros((c_, n), bool),
        safety_bound_m=np.zeros(c_),
    )
    fade = max(1, margin // 4)
    variance = np.zeros((c_, 3))
    prev = None  # the previous window's (lo, fit): its frames past the seam fade out
    for lo, hi, a, b in spans:
        fit = robust_clean(y[:, lo:hi], valid[:, lo:hi], fps, params, compound_events)
        for name in ("position", "velocity", "acceleration", "repaired", "holds_missing",
                     "kept_raw"):  # fmt: skip
            getattr(out, name)[:, a:b] = getattr(fit, name)[:, a - lo : b - lo]
        if prev is not None:
            _cross_fade(out, prev, fit, lo, a, fade)
        for c in range(c_):
            out.segments[c] += [
                Segment(s.start + lo, s.stop + lo, s.offset, s.chi2)
                for s in fit.segments[c]
                if a <= s.start + lo < b
            ]
        # the noise over the take: the windows' variances, weighted by their kept frames
        variance += fit.noise_axis_m**2 * (b - a)
        out.measurable |= fit.measurable  # smoothed anywhere: not "no measurable noise"
        out.safety_bound_m = np.maximum(out.safety_bound_m, fit.safety_bound_m)
        prev = (lo, fit)
    out.noise_axis_m = np.sqrt(variance / n)
    return out


def _measured_everywhere(valid: np.ndarray, spans) -> bool:
    """Whether every window has enough measured frames in every channel to be cleaned on
    its own (a gap longer than a window is bridged by the whole take's clean only)."""
    return all((valid[:, lo:hi].sum(axis=1) >= MIN_FRAMES).all() for lo, hi, _, _ in spans)


def _cross_fade(out: RobustFit, prev: tuple, fit: RobustFit, lo: int, seam: int, fade: int):
    """Blend the previous window's states into ``fit``'s over ``seam - fade`` ..
    ``seam + fade - 1`` (linear weights): no step where one window's frames end."""
    p_lo, p_fit = prev
    a = seam - fade
    b = min(seam + fade, p_lo + p_fit.position.shape[1], lo + fit.position.shape[1])
    if b <= a:
        return
    t = ((np.arange(a, b) - a + 0.5) / (b - a))[None, :, None]  # 0 -> 1: this window's
    for name in ("position", "velocity", "acceleration"):
        mine = getattr(fit, name)[:, a - lo : b - lo]
        theirs = getattr(p_fit, name)[:, a - p_lo : b - p_lo]
        getattr(out, name)[:, a:b] = (1.0 - t) * theirs + t * mine
