"""Cleaning part of a take: which frames, the context cleaned around them, and the weights
that blend the cleaned part into the untouched take without a step.

A part is a boolean mask over the take's frames (a frame range, or the frames of selected
keys: one run or several). Inside, the result is ``w * clean + (1 - w) * raw``, with ``w``
rising over ``blend`` frames from each edge that meets an untouched frame as a raised cosine
(``0.5 - 0.5 cos(pi d / (blend + 1))`` at the d-th frame from the edge: continuous in value
and slope at both ends of the ramp), 1 beyond; an edge at the take's first or last frame has
nothing to meet and no ramp. Outside, ``w`` is exactly 0 and the raw values are returned as
they are. Rotations are blended as rotations (slerp of quaternions, the space the rotation
cleaner works in), then put back in the track's representation with the winding continuous.
"""

from __future__ import annotations

import math

import numpy as np

from .api import runs_of
from .rotations import (
    as_quaternions,
    continuous,
    continuous_euler,
    quat_conj,
    quat_exp,
    quat_log,
    quat_mul,
    quat_to_axis_angle,
)

#: Frames cleaned around a part, s: the smoother and the pop search see the motion on both
#: sides (several of its smoothing lengths, ~0.1-0.3 s at any rate) and the noise estimate
#: gets a second of take at least; what is cleaned there is never written.
CONTEXT_S = 1.0


def edge_distance(inside: np.ndarray) -> np.ndarray:
    """Frames from each frame inside the part to the nearest untouched frame (1 next to one),
    (N,) int; 0 outside. A run reaching a take's end counts no edge there; a part that is the
    whole take is N + 1 frames from any edge."""
    inside = np.asarray(inside, bool)
    n = len(inside)
    d = np.zeros(n, dtype=np.int64)
    for a, b in runs_of(inside):
        k = np.arange(a, b)
        left = k - a + 1 if a > 0 else np.full(b - a, n + 1)
        right = b - k if b < n else np.full(b - a, n + 1)
        d[a:b] = np.minimum(left, right)
    return d


def blend_weights(inside: np.ndarray, blend_frames: int) -> np.ndarray:
    """Weight of the cleaned value per frame, (N,) in [0, 1]: 0 outside, the raised-cosine
    ramp over ``blend_frames`` frames at each inner edge, 1 beyond (the module docstring)."""
    if blend_frames < 0:
        raise ValueError(f"blend_frames must be >= 0, got {blend_frames}")
    d = edge_distance(inside)
    span = blend_frames + 1
    w = 0.5 - 0.5 * np.cos(math.pi * np.minimum(d, span) / span)
    w[d == 0] = 0.0
    w[d >= span] = 1.0  # exactly: the cleaned value itself
    return w


def context_slice(inside: np.ndarray, margin: int) -> slice:
    """The frames to clean for a part: from ``margin`` frames before its first frame to
    ``margin`` after its last, within the take."""
    idx = np.flatnonzero(inside)
    if not len(idx):
        raise ValueError("the part to clean has no frame")
    return slice(max(0, int(idx[0]) - margin), min(len(inside), int(idx[-1]) + margin + 1))


def blend_values(raw: np.ndarray, clean: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``w * clean + (1 - w) * raw`` along the first axis (raw, clean (N, ...), w (N,)),
    exactly ``raw`` where w is 0 and exactly ``clean`` where it is 1."""
    raw = np.asarray(raw, dtype=np.float64)
    clean = np.asarray(clean, dtype=np.float64)
    ww = np.asarray(w, dtype=np.float64).reshape((-1,) + (1,) * (raw.ndim - 1))
    out = ww * clean + (1.0 - ww) * raw
    out = np.where(ww == 0.0, raw, out)
    return np.where(ww == 1.0, clean, out)


def blend_rotations(
    raw: np.ndarray,
    clean: np.ndarray,
    w: np.ndarray,
    representation: str,
    order: str = "XYZ",
) -> np.ndarray:
    """Blend a cleaned rotation track into the raw one by slerp with weight ``w`` (N,).

    Parameters
    ----------
    raw, clean : ndarray, shape (N, 4) or (N, 3)
        The track in ``representation`` ("quaternion", "axis_angle", "euler"; radians).
    w : ndarray, shape (N,)
        :func:`blend_weights`.

    Returns
    -------
    ndarray
        Raw rows where w is 0 and clean rows where it is 1, exactly; in between the rotation
        ``w`` of the way from raw to clean (the shorter way), in the representation, each
        Euler frame the equivalent nearest the frame before (no 360-degree step, no gimbal
        flip), a quaternion on the raw frame's hemisphere, an axis-angle nearest the raw.
    """
    raw = np.asarray(raw, dtype=np.float64)
    clean = np.asarray(clean, dtype=np.float64)
    w = np.asarray(w, dtype=np.float64)
    out = raw.copy()
    mid = (w > 0.0) & (w < 1.0)
    out[w == 1.0] = clean[w == 1.0]
    if not mid.any():
        return out
    qr = as_quaternions(raw, representation, order)
    qc = as_quaternions(clean, representation, order)
    qc = qc * np.sign(np.sum(qr * qc, axis=1, keepdims=True) + 1e-300)  # the shorter way
    q = quat_mul(qr, quat_exp(w[:, None] * quat_log(quat_mul(quat_conj(qr), qc))))
    if representation == "quaternion":
        out[mid] = q[mid] * np.sign(np.sum(q[mid] * raw[mid], axis=1, keepdims=True) + 1e-300)
    elif representation == "axis_angle":
        out[mid] = quat_to_axis_angle(q[mid], near=raw[mid])
    else:
        # frame by stretch, each continues the winding of the frame before it (the untouched
        # take's first): a ramp as the Euler angles nearest it, a fully cleaned stretch as
        # cleaned, turned by whole turns per channel if it was wound apart; no step of 360
        # degrees appears at a ramp
        for a, b in runs_of(w > 0.0):
            prev = out[a - 1] if a > 0 else None
            for c, d in _stretches(mid[a:b], a):
                if mid[c]:
                    start = prev if prev is not None else raw[c]
                    out[c:d] = continuous_euler(continuous(q[c:d]), order, start=start)
                elif prev is not None:
                    turns = np.round((prev - clean[c]) / (2 * math.pi))
                    out[c:d] = clean[c:d] + 2 * math.pi * turns if turns.any() else clean[c:d]
                prev = out[d - 1]
    return out


def _stretches(mask: np.ndarray, offset: int) -> list[tuple[int, int]]:
    """(start, stop) of the runs of equal values of ``mask``, shifted by ``offset``."""
    cuts = np.flatnonzero(mask[1:] != mask[:-1]) + 1
    bounds = [0, *cuts.tolist(), len(mask)]
    return [(offset + a, offset + b) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
