"""Rotation cleaning: continuity first, then the default cleaner on the rotation's deviation
from a smooth reference, in two passes.

Rotations come as quaternions (w, x, y, z, as Blender stores them) or Euler angles in any of
Blender's orders (radians; order "XYZ" is R = Rz Ry Rx, X applied first). The steps:

1. Quaternions are made continuous (each frame on the hemisphere of the previous one, the
   first frame's sign kept); Euler angles are converted to such quaternions.
2. Search: the reference is a running median of the quaternions over 7 frames (a glitch of
   up to 3 frames leaves no trace in it, even at 30 fps), then a local quadratic fit over
   0.2 s (unbiased on a turn that speeds up); each frame's deviation from it is a small
   rotation vector (radians), cleaned by the robust default (:mod:`.robust`): noise and
   smoothing estimated from the take, pops and swaps repaired, zero lag, its length
   thresholds read as angles (:func:`rotation_params`).
3. Smoothing: the reference is a moving average of the cleaned rotation (it carries no
   repairs smeared over its width); the deviation of the raw rotation from it is cleaned
   again with the first pass's short repairs as gaps and no new search, unless the first
   pass found a long displaced segment (its offset was underestimated: the first reference
   partly followed it), which is searched for again.
4. Back to the input's representation: quaternions continuous from the input's first sign;
   Euler angles each the equivalent nearest the previous frame (of both solutions and any
   winding), from the input's first frame's winding: no 360-degree step and no gimbal flip
   appears that the rotation does not make (:func:`continuous_euler`).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace

import numpy as np

from . import memo as _memo
from . import noise
from .api import CleanResult, _validate_fps, clean_many, repair_runs, runs_of
from .params import ParamInfo, Params, check_ranges, param_infos
from .rows import norm as _norm
from .rows import rowsum as _rowsum

#: Blender's Euler orders (the first letter is the axis applied first).
ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
REPRESENTATIONS = ("quaternion", "axis_angle", "euler")
_AXIS = {"X": 0, "Y": 1, "Z": 2}

#: A glitch of 2-3 frames is repaired from this times the one-frame threshold on (10 / 16
#: degrees by default: solver and marker glitches are 10 degrees and more; below, fast real
#: motion - a foot strike, a hand flick - passes for one, most at 30 fps: the uncorrupted 05_20
#: dance at 30 fps moved 2.4 mm per joint at 5 / 8 degrees and 1.6 mm at 10 / 16, its 1-degree
#: noisy copy came out better too, 120 fps takes the same, bench/rotations.py).
_MULTI_FRAME_FACTOR = 1.6


@dataclass(frozen=True)
class RotationSettings:
    """What a user sets for rotation cleaning (everything else follows from the take).

    Attributes
    ----------
    pop_min_deg : float
        Smallest rotation glitch repaired, degrees (see :data:`ROTATION_INFO`).
    """

    pop_min_deg: float = 10.0

    def __post_init__(self) -> None:
        check_ranges(self, ROTATION_INFO)


#: The one description of each rotation setting (panel, ``--help``, validation).
ROTATION_INFO = {
    "pop_min_deg": ParamInfo(
        "Min Pop deg",
        "Rotation cleaning: smallest glitch repaired, degrees off the bone's motion on one "
        f"frame (on 2-3 frames from {_MULTI_FRAME_FACTOR:g}x this). Raise it if fast real "
        "motion (a hand flick at 30 fps) is taken for a glitch",
        "degrees",
        lo=1.0,
        hi=90.0,
        soft_hi=45.0,
        step=100,
        precision=1,
    ),
}
#: A rotation glitch lasts a few frames: 3 frames, or 0.025 s at high frame rates. A longer
#: displaced stretch is not repaired: a bone that turns 30 degrees in 3 frames and back half
#: a second later is a fast hand, not a swapped marker (as a "segment" it was removed).
_LONGEST_GLITCH_FRAMES, _LONGEST_GLITCH_S = 3, 0.025
#: A correction larger than this is warned about (a pop of a solver glitch is 20-60).
WARN_CORRECTION_DEG = 30.0
#: A repair must look like a glitch in the data (:func:`glitch_evidence`): the jumps into and
#: out of the repaired frames, and their excursion off the motion, each at least this times
#: the bone's own largest step on the two frames either side. A fast real motion - a hand
#: flick of 22-35 degrees per frame at 30 fps - builds up and slows down over its
#: neighbours and fails it; a solver glitch on a moving bone jumps far beyond its speed.
EVIDENCE_FACTOR = 2.0
#: Around frames kept as captured that way, a frame the smoothing moved more than this (or 3x
#: the noise) keeps its captured rotation, degrees.
_WEAK_SMOOTH_DEG = 2.0
#: An exactly repeated rotation (or, for Euler angles, one channel) over at least this many
#: frames, or this long, is a held pose and stays exactly as captured.
_HOLD_FRAMES, _HOLD_S = 3, 0.05
#: The cleaned Euler angles stay within the capture's own range per channel, plus this
#: (degrees): smoothing rounds a corner at a joint limit, never across it. A frame that
#: would move more than _RANGE_REACH_DEG is on another winding or solution and is left alone.
RANGE_MARGIN_DEG = 0.5
_RANGE_REACH_DEG = 5.0
_GIMBAL_DEG = 20.0
#: The range the longest repair must stay in (at a frame every 5 s, 3.4 frames is 17 s).
_SEGMENT_INFO = {f.name: i for f, i in param_infos()}["outlier_max_segment_s"]


def rotation_params(
    fps: float, settings: RotationSettings | None = None, smoothing: float = 1.0
) -> Params:
    """The default's parameters for rotations at ``fps`` Hz: its lengths read as angles
    (radians), the glitch thresholds from ``settings`` (None: the defaults), the longest
    repair a glitch's length, the strength ``smoothing`` (``Params.smoothing``: the one
    setting the hip's location and the rotations share)."""
    settings = RotationSettings() if settings is None else settings
    pop = math.radians(settings.pop_min_deg)
    longest = max((_LONGEST_GLITCH_FRAMES + 0.4) / fps, _LONGEST_GLITCH_S)
    longest = min(longest, _SEGMENT_INFO.hi)  # a frame every 5 s: within the setting's range
    # a rotation held exactly is a pose (a solver's clamped limit, a straight knee), never a
    # marker dropout: filled as missing it became a smooth bump across the hold (a support
    # knee held at 0 degrees for 0.4 s bent backwards by 30)
    return Params(
        pop_min_offset_m=pop,
        swap_min_offset_m=_MULTI_FRAME_FACTOR * pop,
        outlier_max_segment_s=longest,
        holds_are_dropouts=False,
        smoothing=smoothing,
    )


#: The references the deviations are taken from (see clean_rotations), s: a local quadratic
#: fit of the running median for the search (unbiased on fast turns, which a moving average
#: rounds by degrees and the search then took for swaps; blind to 3-frame glitches, which a
#: plain fit follows at 30 fps), a moving average of the cleaned rotation for the smoothing
_SEARCH_REFERENCE_S = 0.2
_SMOOTH_REFERENCE_S = 0.2  # length of the moving average that makes the reference, s
#: At a low frame rate the smoothing pass never assumes more noise than this times the take's
#: quietest stretches show (:func:`noise.quiet_noise`, windows of about 1 s): fast real motion
#: reaches the top of the spectrum there and passes for noise otherwise. At 1.5 an uncorrupted
#: dance at 30 fps moved 2.4 mm per joint instead of 3.9, and the 1-degree noisy takes came
#: out as well or slightly better (bench/rotations.py); white noise alone is not capped (its
#: global estimate is 1.0-1.5x the quiet one).
QUIET_NOISE_FACTOR = 1.5
_QUIET_WINDOW_S = 1.0
#: Human motion has power up to about this, Hz: the noise estimate reads the top quarter of
#: the spectrum (from 3/8 of the frame rate), which is free of motion from 53 fps up. There
#: a global estimate above the quiet stretches' is noise that grows with the motion (at
#: 120 fps the cap left 05_20's cleaned dance needing twice the keys: 4.8x fewer instead of
#: 10.6x at 0.5 mm / 0.5 degrees), and the cap does not apply.
MOTION_BAND_HZ = 20.0


@dataclass(frozen=True)
class RotationReport:
    """What a rotation clean did to one channel.

    Attributes
    ----------
    frames : int
    noise_deg : float
        Estimated noise of the rotation, degrees (per axis of the rotation vector).
    frames_repaired : int
        Frames repaired as pops or swaps (and NaN rows filled).
    largest_correction_deg : float
        Largest angle between an input frame and its cleaned rotation, degrees.
    segments : tuple of (start, stop)
        Frames repaired as displaced segments.
    notes, warnings : tuple of str
    first_frames_kept : int
        Leading frames kept as captured, off the motion (a reference pose such as a T-pose).
    largest_correction_frame : int
        The frame (row index) of the largest correction; -1 without a valid frame.
    repairs : tuple of (start, stop, largest_deg)
        Each run of repaired frames (rows start..stop-1) and its largest correction, degrees.
    """

    frames: int
    noise_deg: float
    frames_repaired: int
    largest_correction_deg: float
    segments: tuple[tuple[int, int], ...]
    notes: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    first_frames_kept: int = 0
    largest_correction_frame: int = -1
    repairs: tuple[tuple[int, int, float], ...] = ()


@dataclass(frozen=True)
class RotationResult:
    """``rotations`` in the input's representation, ``angular_velocity`` (N, 3) rad/s in the
    rotating (local) frame, ``repaired`` (N,) bool, ``report``."""

    rotations: np.ndarray
    angular_velocity: np.ndarray
    repaired: np.ndarray
    report: RotationReport


# ----------------------------------------------------------------------------- quaternions
def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (..., 4) quaternions (w, x, y, z)."""
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    # written into one array (no moveaxis and stack: a third of the call's time on a short
    # track; the same expressions, the same bits)
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = aw * bw - ax * bx - ay * by - az * bz
    out[..., 1] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 2] = aw * by - ax * bz + ay * bw + az * bx
    out[..., 3] = aw * bz + ax * by - ay * bx + az * bw
    return out


def quat_conj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_log(q: np.ndarray) -> np.ndarray:
    """Rotation vector (..., 3), radians, of unit quaternions (the shorter way round)."""
    q = np.where(q[..., :1] < 0, -q, q)
    v = q[..., 1:]
    s = _norm(v)[..., None]
    angle = 2.0 * np.arctan2(s, q[..., :1])
    scale = np.where(s > 1e-12, angle / np.maximum(s, 1e-300), 2.0)
    return v * scale


def quat_exp(v: np.ndarray) -> np.ndarray:
    """Unit quaternion (..., 4) of rotation vectors (..., 3), radians."""
    angle = _norm(v)[..., None]
    half = 0.5 * angle
    k = np.where(angle > 1e-12, np.sin(half) / np.maximum(angle, 1e-300), 0.5)
    return np.concatenate([np.cos(half), v * k], axis=-1)


def continuous(q: np.ndarray) -> np.ndarray:
    """Quaternions (N, 4) with each frame on the hemisphere of the previous one (the first
    frame's sign kept): the same rotations, no sign flips."""
    dots = _rowsum(q[1:] * q[:-1])
    flips = np.concatenate([[1.0], np.cumprod(np.where(dots < 0, -1.0, 1.0))])
    return q * flips[:, None]


# ----------------------------------------------------------------------------- Euler angles
def _axis_quat(angle: np.ndarray, axis: int) -> np.ndarray:
    q = np.zeros(angle.shape + (4,))
    q[..., 0] = np.cos(0.5 * angle)
    q[..., 1 + axis] = np.sin(0.5 * angle)
    return q


def euler_to_quat(euler: np.ndarray, order: str = "XYZ") -> np.ndarray:
    """(N, 3) Euler angles (x, y, z components, radians) in Blender's ``order`` -> (N, 4)."""
    i, j, k = (_AXIS[c] for c in _check_order(order))
    qi, qj, qk = (_axis_quat(euler[..., a], a) for a in (i, j, k))
    return quat_mul(qk, quat_mul(qj, qi))  # R = Rk Rj Ri: the first axis applied first


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.moveaxis(q / _norm(q)[..., None], -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def _matrix_entries(q: np.ndarray, which) -> dict[tuple[int, int], np.ndarray]:
    """Entries ``which`` ((row, column), ...) of :func:`quat_to_matrix` (q), each (...,)."""
    w, x, y, z = np.moveaxis(q / _norm(q)[..., None], -1, 0)
    entry = {
        (0, 0): lambda: 1 - 2 * (y * y + z * z),
        (0, 1): lambda: 2 * (x * y - w * z),
        (0, 2): lambda: 2 * (x * z + w * y),
        (1, 0): lambda: 2 * (x * y + w * z),
        (1, 1): lambda: 1 - 2 * (x * x + z * z),
        (1, 2): lambda: 2 * (y * z - w * x),
        (2, 0): lambda: 2 * (x * z - w * y),
        (2, 1): lambda: 2 * (y * z + w * x),
        (2, 2): lambda: 1 - 2 * (x * x + y * y),
    }
    return {rc: entry[rc]() for rc in dict.fromkeys(which)}


def _euler_candidates(q: np.ndarray, order: str) -> tuple[np.ndarray, np.ndarray]:
    """The two Euler solutions (x, y, z components) of each rotation in ``order``."""
    i, j, k = (_AXIS[c] for c in _check_order(order))
    sign = 1.0 if (i, j, k) in ((0, 1, 2), (1, 2, 0), (2, 0, 1)) else -1.0
    # the five entries of quat_to_matrix(q) read here, by its own expressions (the same bits,
    # without the other four and the stacking: a fifth of the conversion's time)
    m = _matrix_entries(q, ((k, i), (k, j), (k, k), (j, i), (i, i)))
    b = np.arcsin(np.clip(-sign * m[(k, i)], -1.0, 1.0))
    a = np.arctan2(sign * m[(k, j)], m[(k, k)])
    c = np.arctan2(sign * m[(j, i)], m[(i, i)])
    first = np.empty(q.shape[:-1] + (3,))
    first[..., i], first[..., j], first[..., k] = a, b, c
    second = np.empty_like(first)  # the equivalent with the middle angle beyond +-90 degrees
    second[..., i], second[..., j], second[..., k] = a + math.pi, math.pi - b, c + math.pi
    return first, second


def quat_to_euler(q: np.ndarray, order: str = "XYZ", near: np.ndarray | None = None):
    """(N, 4) quaternions -> (N, 3) Euler angles in ``order``, each the equivalent nearest
    ``near`` (N, 3) (default: the principal solution, made continuous frame to frame)."""
    first, second = _euler_candidates(q, order)
    if near is None:
        near = np.unwrap(first, axis=0)
    out = []
    for cand in (first, second):
        d = np.remainder(cand - near + math.pi, 2 * math.pi) - math.pi
        out.append(near + d)
    cost = [np.sum((o - near) ** 2, axis=-1) for o in out]
    return np.where((cost[0] <= cost[1])[:, None], out[0], out[1])


def axis_angle_to_quat(aa: np.ndarray) -> np.ndarray:
    """(N, 4) axis-angle (angle rad, axis x, y, z of any non-zero length) -> quaternions."""
    axis = aa[..., 1:] / np.linalg.norm(aa[..., 1:], axis=-1, keepdims=True)
    half = 0.5 * aa[..., :1]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)


def quat_to_axis_angle(q: np.ndarray, near: np.ndarray) -> np.ndarray:
    """(N, 4) quaternions -> axis-angle (angle, unit axis), each frame the equivalent nearest
    ``near`` (N, 4): the angle kept on the input's winding (the same rotation is (a, n),
    (-a, -n) and a + 2 pi k), the axis on the input's side."""
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s[..., 0], q[..., 0])
    ref_axis = near[..., 1:] / np.linalg.norm(near[..., 1:], axis=-1, keepdims=True)
    # no rotation: any axis will do; keep the input's
    axis = np.where(s > 1e-12, v / np.maximum(s, 1e-300), ref_axis)
    flip = np.sum(axis * ref_axis, axis=-1) < 0
    axis = np.where(flip[..., None], -axis, axis)
    angle = np.where(flip, -angle, angle)
    angle = angle + 2 * math.pi * np.round((near[..., 0] - angle) / (2 * math.pi))
    return np.concatenate([angle[..., None], axis], axis=-1)


def as_quaternions(values: np.ndarray, representation: str, order: str = "XYZ") -> np.ndarray:
    """Unit quaternions (N, 4) of (N, 4) quaternions, (N, 4) axis-angle or (N, 3) Euler
    angles in ``order`` (no checks: see :func:`clean_rotations` for those)."""
    if representation == "euler":
        return euler_to_quat(values, order)
    if representation == "axis_angle":
        return axis_angle_to_quat(values)
    return values / _norm(values)[..., None]


def _wrapped(d: np.ndarray) -> np.ndarray:
    """Angles (radians) wrapped into [-pi, pi)."""
    return np.remainder(d + math.pi, 2 * math.pi) - math.pi


def continuous_euler(q: np.ndarray, order: str, start: np.ndarray) -> np.ndarray:
    """(N, 4) quaternions -> (N, 3) Euler angles in ``order`` with each frame the equivalent
    nearest the previous frame (of the two solutions, and any winding), the first frame the
    one nearest ``start`` (3,): no 360-degree step and no 180-degree solution flip at gimbal
    lock that the rotation does not make.

    Which solution each frame takes depends on the previous frame's: a two-state chain whose
    transitions are composed as a prefix scan (log2 N vectorised steps, no per-frame loop).
    """
    first, second = _euler_candidates(q, order)
    cand = np.stack([first, second])  # (2, N, 3)
    n = len(q)
    s0 = int(np.argmin([np.sum(_wrapped(c[0] - start) ** 2) for c in cand]))
    if n > 1:
        # step[x, y, k]: cost of going from solution x at k-1 to solution y at k
        step = _rowsum(_wrapped(cand[None, :, 1:] - cand[:, None, :-1]) ** 2)
        # (N-1, 2): the next solution from each current one - np.argmin over the two, its
        # first minimum (a NaN counts as one), without its loop per frame
        s0_, s1_ = step[:, 0], step[:, 1]
        f = ((s1_ < s0_) | (np.isnan(s1_) & ~np.isnan(s0_))).astype(np.intp).T
        span = 1
        while span < len(f):  # prefix composition: f[k] becomes f_k o ... o f_1
            f[span:] = np.take_along_axis(f[span:], f[:-span], axis=1)
            span *= 2
        states = np.concatenate([[s0], f[:, s0]])
    else:
        states = np.array([s0])
    chosen = cand[states, np.arange(n)]
    chosen[0] = chosen[0] + 2 * math.pi * np.round((start - chosen[0]) / (2 * math.pi))
    return np.unwrap(chosen, axis=0)


def _check_order(order: str) -> str:
    if order not in ORDERS:
        raise ValueError(f"order must be one of {ORDERS}, got {order!r}")
    return order


# ----------------------------------------------------------------------------- cleaning
def _median_reference(q: np.ndarray, width: int) -> np.ndarray:
    """Running median of continuous quaternions' components over ``width`` frames (the ends:
    the window shifted inside the take), normalised: a glitch of up to width // 2 frames
    leaves no trace in it."""
    half = width // 2
    if len(q) <= width:
        return q
    windows = np.lib.stride_tricks.sliding_window_view(q, width, axis=0)  # (N-w+1, 4, w)
    if width == 7 and np.isfinite(q).all():
        med = _median_of_7(q)
        # the network and np.median agree on every value; a zero's sign is np.median's own
        zero = med == 0.0
        if zero.any():
            rows = np.flatnonzero(zero.any(axis=1))
            med[rows] = np.median(windows[rows], axis=-1)
    else:
        med = np.median(windows, axis=-1)
    med = np.concatenate([med[:1].repeat(half, 0), med, med[-1:].repeat(half, 0)])
    return med / _norm(med)[:, None]


#: A sorting network of 7 inputs (16 compare-exchanges; tests/core/test_rotation_median.py
#: checks it sorts every 0/1 input, hence every input): the running median of the search's
#: reference in 32 elementwise min / max instead of np.median's partition of every window
#: (8x faster on a 4,500-frame track, 2.6 % of a Whole Body; the same values, bit for bit).
_MEDIAN_7 = (
    ((0, 6), (2, 3), (4, 5)),
    ((0, 2), (1, 4), (3, 6)),
    ((0, 1), (2, 5), (3, 4)),
    ((1, 2), (4, 6)),
    ((2, 3), (4, 5)),
    ((1, 2), (3, 4), (5, 6)),
)


def _median_of_7(q: np.ndarray) -> np.ndarray:
    """Median of each 7 consecutive rows of finite ``q`` (N, C), (N - 6, C): the middle of
    the sorted window, the value ``np.median`` gives (it selects the same element)."""
    n = len(q) - 6
    v = [q[k : k + n] for k in range(7)]
    for layer in _MEDIAN_7:
        for a, b in layer:
            v[a], v[b] = np.minimum(v[a], v[b]), np.maximum(v[a], v[b])
    return v[3].copy()


def _box_reference(q: np.ndarray, width: int, reflect: bool = False) -> np.ndarray:
    """Normalised moving average of continuous quaternions over ``width`` frames (the ends:
    over the frames in reach; ``reflect``: of the take extended by its point reflection at
    each end, which keeps a wide window's ends as smooth as its middle)."""
    if reflect and len(q) > width:
        half = width // 2
        padded = np.concatenate([2 * q[:1] - q[half:0:-1], q, 2 * q[-1:] - q[-2 : -half - 2 : -1]])
        kernel = np.ones(width) / width
        ref = np.stack([np.convolve(padded[:, c], kernel, mode="valid") for c in range(4)], 1)
        return ref / _norm(ref)[:, None]
    kernel = np.ones(width)
    num = np.stack([np.convolve(q[:, c], kernel, mode="same") for c in range(4)], axis=1)
    den = np.convolve(np.ones(len(q)), kernel, mode="same")[:, None]
    ref = num / den
    return ref / _norm(ref)[:, None]


def _quadratic_reference(q: np.ndarray, width: int) -> np.ndarray:
    """Local quadratic fit (Savitzky-Golay) of continuous quaternions' components over
    ``width`` frames, normalised: zero lag, and no bias on a turn that speeds up."""
    half = width // 2
    t = np.arange(-half, half + 1, dtype=float)
    basis = np.stack([np.ones_like(t), t, t * t], 1)
    coef = np.linalg.pinv(basis)[0]  # the fit's value at the window's centre
    padded = np.concatenate([2 * q[:1] - q[half:0:-1], q, 2 * q[-1:] - q[-2 : -half - 2 : -1]])
    ref = np.stack([np.convolve(padded[:, c], coef[::-1], mode="valid") for c in range(4)], 1)
    return ref / _norm(ref)[:, None]


def _smoothing_pass(dev: np.ndarray, fps: float, params: Params):
    """``clean_many(dev, fps, params, compound_events=False)`` of deviation tracks (C, N, 3)
    rad for the second pass (the rotations never search for compounds), from the active memo
    (:mod:`.memo`) when it holds it. Without a search (``outlier_max_segment_s`` 0) the
    glitch thresholds are never read, so the key leaves them out: a redo with another Min
    Pop whose first pass came out the same finds the whole second pass (the same bits:
    tests/core/test_step_memo.py)."""
    if _memo.active() is None:
        return clean_many(dev, fps, params, compound_events=False)
    keyed = params
    if params.outlier_max_segment_s == 0.0:
        plain = Params()
        keyed = replace(
            params,
            pop_min_offset_m=plain.pop_min_offset_m,
            swap_min_offset_m=plain.swap_min_offset_m,
        )
    return _memo.cached(
        "smoothing_pass",
        lambda: clean_many(dev, fps, params, compound_events=False),
        dev,
        float(fps),
        repr(keyed),
    )


def _search_reference(raw_q: np.ndarray, span: int) -> np.ndarray:
    """The first pass's glitch-blind reference: the local quadratic fit over ``span`` frames
    of the running median over a glitch's length either side."""
    median = _median_reference(raw_q, 2 * _LONGEST_GLITCH_FRAMES + 1)
    return _reference(_quadratic_reference(median, span), raw_q)


def _deviation(ref: np.ndarray, raw_q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(``ref``, the rotation vectors (N, 3) rad of ``raw_q`` (N, 4) off it)."""
    return ref, quat_log(quat_mul(quat_conj(ref), raw_q))


def _reference(ref: np.ndarray, raw_q: np.ndarray) -> np.ndarray:
    """A reference made continuous and put on ``raw_q``'s hemisphere."""
    ref = continuous(ref)
    return ref * np.sign(_rowsum(ref * raw_q)[:, None] + 1e-300)


def _quiet_noise_cap(dev: np.ndarray, gaps: np.ndarray, raw_q: np.ndarray, fps: float):
    """(global noise, cap) of a deviation track (N, 3) rad whose ``gaps`` are NaN, when its
    noise over the whole take is more than :data:`QUIET_NOISE_FACTOR` times its quietest
    stretches' (the cap); None otherwise (or too short a take to tell)."""
    fresh = ~gaps
    fresh[1:] &= np.any(raw_q[1:] != raw_q[:-1], axis=1)  # an exact repeat carries no noise
    if fresh.sum() < 2:
        return None
    idx = np.arange(len(dev))
    filled = np.stack([np.interp(idx, idx[fresh], dev[fresh, c]) for c in range(3)], 1)
    z = noise.differences(filled[None])
    k = noise.ORDER + 1
    usable = np.lib.stride_tricks.sliding_window_view(fresh, k).all(axis=1)
    window = max(32, int(round(_QUIET_WINDOW_S * fps)))
    quiet = noise.quiet_noise(z[0], usable, window)
    if quiet is None:
        return None
    glob = float(np.sqrt(noise.estimate_global(noise.clip_norm(z), None)[1][0]))
    cap = QUIET_NOISE_FACTOR * quiet
    return (glob, cap) if glob > cap else None


def _in_degrees(text: str) -> str:
    """A message of the position cleaner, which ran on rotation vectors (radians read as
    metres), with its lengths in degrees."""
    return re.sub(
        r"(\d+(?:\.\d+)?) mm",
        lambda m: f"{math.degrees(float(m.group(1)) * 1e-3):.1f} degrees",
        text,
    )


def frame_steps(q: np.ndarray) -> np.ndarray:
    """Angle of each frame-to-frame step of unit quaternions (N, 4), (N-1,) radians."""
    return _norm(quat_log(quat_mul(quat_conj(q[:-1]), q[1:])))


def glitch_evidence(q: np.ndarray, a: int, b: int, step: np.ndarray | None = None) -> bool:
    """Whether frames [a, b) of continuous unit quaternions (N, 4) look like a glitch: the
    jumps into and out of them and their largest excursion off the slerp between their
    neighbours are each at least :data:`EVIDENCE_FACTOR` times the largest step of the
    motion on the two frames either side. At a take's end only the inner edge is tested.
    ``step``: :func:`frame_steps` of ``q`` when the caller has it (one per take, not one
    per repair).
    """
    n = len(q)
    step = frame_steps(q) if step is None else step  # (N-1,)
    around = np.concatenate([step[max(0, a - 3) : max(0, a - 1)], step[b : b + 2]])
    speed = float(around.max()) if len(around) else 0.0
    jumps = ([step[a - 1]] if a > 0 else []) + ([step[b - 1]] if b < n else [])
    if not jumps:
        return False
    if a > 0 and b < n:
        rel = quat_log(quat_mul(quat_conj(q[a - 1]), q[b]))
        t = (np.arange(a, b) - (a - 1)) / (b - (a - 1))
        line = quat_mul(np.broadcast_to(q[a - 1], (b - a, 4)), quat_exp(t[:, None] * rel))
        off = np.linalg.norm(quat_log(quat_mul(quat_conj(line), q[a:b])), axis=1)
        excursion = float(off.max())
    else:
        excursion = float(min(jumps))
    need = EVIDENCE_FACTOR * speed
    return min(jumps) >= need and excursion >= need


def _trailing(mask: np.ndarray) -> int:
    """How many frames at the end of ``mask`` (N,) are True, when not all are."""
    if not mask[-1] or mask.all():
        return 0
    return len(mask) - 1 - int(np.flatnonzero(~mask)[-1])


def held_frames(values: np.ndarray, fps: float) -> np.ndarray:
    """(N, C) bool: the frames of each column that belong to an exact hold (the same number
    on at least ``max(3 frames, 0.05 s)`` consecutive frames, the first one included)."""
    need = max(_HOLD_FRAMES, int(math.ceil(_HOLD_S * fps)))
    out = np.zeros(values.shape, bool)
    same = values[1:] == values[:-1]  # (N-1, C)
    for c in range(values.shape[1]):
        for a, b in runs_of(same[:, c]):
            if b - a + 1 >= need:
                out[a : b + 1, c] = True
    return out


def _weak_repairs(q: np.ndarray, repaired: np.ndarray, step: np.ndarray) -> np.ndarray:
    """(N,) bool: the repaired frames (runs of ``repaired``) whose data does not look like a
    glitch (:func:`glitch_evidence`; ``step``: :func:`frame_steps` of ``q``)."""
    weak = np.zeros(len(q), bool)
    for a, b in runs_of(repaired):
        if not glitch_evidence(q, a, b, step):
            weak[a:b] = True
    return weak


def _kept_jumps(step: np.ndarray, repaired: np.ndarray, pop: float) -> np.ndarray:
    """(N,) bool: frames the rotation jumps into by more than ``pop`` (radians) and
    :data:`EVIDENCE_FACTOR` times its steps on the two frames either side, where neither
    side was repaired (``step``: :func:`frame_steps` of the rotation)."""
    n = len(step)
    pad = np.concatenate([np.zeros(2), step, np.zeros(2)])
    around = np.max(np.stack([pad[0:n], pad[1 : n + 1], pad[3 : n + 3], pad[4 : n + 4]]), axis=0)
    big = (step > pop) & (step >= EVIDENCE_FACTOR * around) & ~repaired[1:] & ~repaired[:-1]
    return np.concatenate([[False], big])


def _within_capture(
    out: np.ndarray, captured: np.ndarray, held: np.ndarray, order: str
) -> np.ndarray:
    """Cleaned Euler angles (N, 3) in ``order`` kept within the capture's own range per
    channel (plus :data:`RANGE_MARGIN_DEG`) and exactly on its held values (``held`` (N, 3),
    from :func:`held_frames`). Frames with a channel more than :data:`_RANGE_REACH_DEG` away
    from the capture's are on another winding or Euler solution (or repaired), and frames near
    gimbal lock (the middle angle within
    :data:`_GIMBAL_DEG` of 90 degrees, where the outer channels mean little alone) are left
    as they are."""
    out = out.copy()
    reach = math.radians(_RANGE_REACH_DEG)
    margin = math.radians(RANGE_MARGIN_DEG)
    hold = held & (np.abs(out - captured) < reach)
    out[hold] = captured[hold]
    lo = np.nanmin(captured, axis=0) - margin
    hi = np.nanmax(captured, axis=0) + margin
    middle = out[:, _AXIS[order[1]]]
    # only where the cleaned frame is the captured one's solution and winding, near it
    near = np.all(np.abs(out - captured) < reach, axis=1)
    free = (near & (np.abs(np.cos(middle)) > math.sin(math.radians(_GIMBAL_DEG))))[:, None]
    below = (out < lo) & (lo - out < reach) & free
    above = (out > hi) & (out - hi < reach) & free
    out = np.where(below, lo, np.where(above, hi, out))
    return out


def clean_rotations(
    rotations: np.ndarray,
    fps: float,
    params: Params | None = None,
    *,
    representation: str,
    order: str = "XYZ",
) -> RotationResult:
    """Clean one bone's rotation track.

    Parameters
    ----------
    rotations : array_like, shape (N, 4) or (N, 3)
        Quaternions (w, x, y, z), axis-angle (angle in radians, axis x, y, z: Blender's
        ``rotation_axis_angle``) or Euler angles (radians, x/y/z components) per frame. A row
        with NaN is a missing frame. The input is never modified.
    fps : float
        Frame rate, Hz.
    params : Params, optional
        The default's parameters with lengths read as angles (radians); None:
        :func:`rotation_params` (fps).
    representation : {"quaternion", "axis_angle", "euler"}
    order : str
        Euler order (Blender's), for ``representation="euler"``.

    Returns
    -------
    RotationResult
    """
    return clean_rotations_many([(rotations, representation, order)], fps, params)[0]


def clean_rotations_many(
    tracks: list[tuple[np.ndarray, str, str]], fps: float, params: Params | None = None
) -> list[RotationResult]:
    """:func:`clean_rotations` of many bones at once: ``tracks`` is
    ``[(rotations, representation, order)]``; one result each, in order, bit for bit what
    :func:`clean_rotations` gives each alone.

    Why: both passes' cleans (:func:`.api.clean_many`) take every bone of the same length
    and parameters as channels of one call, each channel cleaned as it would be alone, so
    the fixed cost of a clean (its rounds' Python work, the solves' calls) is paid once per
    take instead of once per bone: what dominates on short tracks (issue 18: a 1,000-joint
    chain of 60 frames). Memory: every track's work at once (for long tracks, clean one at
    a time or through :mod:`.rotation_chunks`).
    """
    fps = _validate_fps(fps)
    params = rotation_params(fps) if params is None else params
    bones = [_Bone(r, rep, order, fps, params) for r, rep, order in tracks]
    firsts = _grouped([(b.dev, params) for b in bones], fps, _first_pass)
    for b, first in zip(bones, firsts, strict=True):
        b.between(first)
    seconds = _grouped([(b.dev, b.smooth_params) for b in bones], fps, _smoothing_pass)
    return [b.finish(second) for b, second in zip(bones, seconds, strict=True)]


def _first_pass(dev: np.ndarray, fps: float, params: Params) -> CleanResult:
    """The first pass's clean of deviation tracks (C, N, 3) rad (no compound search)."""
    return clean_many(dev, fps, params, compound_events=False)


def _grouped(items: list, fps: float, clean) -> list[CleanResult]:
    """``clean(devs (C, N, 3), fps, params)`` on the tracks of ``items`` ``[(dev (N, 3),
    params)]`` that share a length and parameters, as channels of one call; each track's
    own result (one channel each), in order."""
    groups: dict[tuple, list[int]] = {}
    for k, (dev, params) in enumerate(items):
        groups.setdefault((len(dev), repr(params)), []).append(k)
    out: list = [None] * len(items)
    for idx in groups.values():
        params = items[idx[0]][1]
        res = clean(np.stack([items[k][0] for k in idx]), fps, params)
        for c, k in enumerate(idx):
            out[k] = CleanResult(
                position=res.position[c : c + 1],
                velocity=res.velocity[c : c + 1],
                acceleration=res.acceleration[c : c + 1],
                repaired=res.repaired[c : c + 1],
                report=[res.report[c]],
            )
    return out


class _Bone:
    """One bone's clean between its steps (:func:`clean_rotations_many`): its input and
    references, then the first pass's outcome, then the result."""

    def __init__(self, rotations, representation: str, order: str, fps: float, params) -> None:
        if representation not in REPRESENTATIONS:
            raise ValueError(
                f"representation must be one of {REPRESENTATIONS}, got {representation!r}"
            )
        width = 3 if representation == "euler" else 4
        arr = np.array(rotations, dtype=np.float64, copy=True)
        if arr.ndim != 2 or arr.shape[1] != width:
            raise ValueError(
                f"{representation} rotations must have shape (N, {width}), got {arr.shape}"
            )
        valid = np.isfinite(arr).all(axis=1)
        if not valid.any():
            raise ValueError("rotations are all NaN: nothing to clean")
        filled = arr.copy()
        idx = np.arange(len(arr))
        for c in range(width):  # gaps: the nearest frames' values until the cleaner fills them
            filled[:, c] = np.interp(idx, idx[valid], arr[valid, c])
        if representation == "euler":
            _check_order(order)
        elif representation == "axis_angle":
            if np.any(np.linalg.norm(filled[valid, 1:], axis=1) < 1e-12):
                raise ValueError("an axis-angle rotation needs a non-zero axis")
        elif np.any(np.linalg.norm(filled[valid], axis=1) < 1e-9):
            raise ValueError("quaternions of zero length are not rotations")
        raw_q = _memo.cached(
            "raw_quaternions",
            lambda: continuous(as_quaternions(filled, representation, order)),
            filled, representation, order,
        )  # fmt: skip

        # the references are never wider than the take (20 frames at 120 fps; 2 kHz)
        widest = len(arr) - 1 + len(arr) % 2
        search_span = min(max(5, int(round(_SEARCH_REFERENCE_S * fps)) | 1), widest)
        # the strength widens the smoothing reference too: the output keeps the reference's own
        # fine ripple (a moving average passes some of the first pass's noise), which a
        # stronger smoothing must also shed (at 1 the span is as it always was)
        reach = _SMOOTH_REFERENCE_S * (1.0 if params.smoothing == 1.0 else params.smoothing)
        smooth_span = min(max(3, int(round(reach * fps)) | 1), widest)
        near_span = min(max(3, int(round(_SMOOTH_REFERENCE_S * fps)) | 1), widest)
        # pass 1 (search): the default on the deviation from a glitch-blind reference of the raw
        # rotation (gaps: their interpolated values make the reference there)
        ref, dev = _memo.cached("search_deviation", lambda: _deviation(
            _search_reference(raw_q, search_span), raw_q), raw_q, search_span)  # fmt: skip
        dev[~valid] = np.nan
        # (the strength, params.smoothing, scales only the final solve of each pass: the repairs
        # found do not depend on it; this pass's result makes the next pass's reference, whose
        # own jerk the output keeps, so both passes take it)
        self.__dict__.update(
            arr=arr, width=width, valid=valid, filled=filled, raw_q=raw_q, fps=fps,
            params=params, representation=representation, order=order, ref=ref, dev=dev,
            smooth_span=smooth_span, near_span=near_span,
        )  # fmt: skip

    def between(self, first: CleanResult) -> None:
        """After the first pass (``first``: its clean of :attr:`dev`): the repairs kept, the
        second pass's reference, deviation and parameters."""
        raw_q, valid, params, fps = self.raw_q, self.valid, self.params, self.fps
        ref, smooth_span = self.ref, self.smooth_span
        q = continuous(quat_mul(ref, quat_exp(first.position[0])))
        repaired = first.repaired[0].copy()
        # a repair must look like a glitch in the data; where the motion around it is as fast, it
        # is fast real motion (or weak evidence) and stays as captured
        # one per take: every repair's evidence reads it
        raw_steps = _memo.cached("frame_steps", lambda: frame_steps(raw_q), raw_q)
        weak = _weak_repairs(raw_q, repaired & valid, raw_steps)
        if weak.any():
            repaired &= ~weak
            sign = np.sign(np.sum(raw_q[weak] * q[weak], axis=1, keepdims=True) + 1e-300)
            q[weak] = raw_q[weak] * sign
        # pass 2: the same around the cleaned rotation (the first reference carries the repairs
        # smeared over its width). Short repairs stay repaired (gaps now); only a long displaced
        # segment needs a new search (the first reference followed it, so its offset was
        # underestimated); otherwise the take is only smoothed again.
        bridge = params.bridge_max_s * fps
        found = [(a, b) for a, b, _ in first.report[0].segments if not weak[a:b].any()]
        short = [(a, b) for a, b in found if b - a <= bridge]
        long_segments = [(a, b) for a, b in found if b - a > bridge]
        gaps = ~valid | repaired
        for a, b in long_segments:
            gaps[a:b] = False
        reflect = params.smoothing != 1.0
        ref, dev = _memo.cached("smoothing_deviation", lambda: _deviation(_reference(
            _box_reference(q, smooth_span, reflect=reflect), raw_q), raw_q),
            q, raw_q, smooth_span, reflect)  # fmt: skip
        dev[gaps] = np.nan
        smooth_params = params if long_segments else replace(params, outlier_max_segment_s=0.0)
        low_rate = 0.375 * fps < MOTION_BAND_HZ
        capped = None
        if params.noise_m is None and low_rate:
            capped = _quiet_noise_cap(dev, gaps, raw_q, fps)
        if capped is not None:
            smooth_params = replace(smooth_params, noise_m=max(capped[1], 1e-7))
        self.__dict__.update(
            first=first, q=q, repaired=repaired, weak=weak, raw_steps=raw_steps, short=short,
            long_segments=long_segments, gaps=gaps, ref=ref, dev=dev,
            smooth_params=smooth_params, capped=capped,
        )  # fmt: skip

    def finish(self, second: CleanResult) -> RotationResult:
        """The result, from the second pass's clean of :attr:`dev` (``second``)."""
        raw_q, valid, params, fps, arr = self.raw_q, self.valid, self.params, self.fps, self.arr
        first, repaired, weak, raw_steps = self.first, self.repaired, self.weak, self.raw_steps
        short, gaps, ref, dev = self.short, self.gaps, self.ref, self.dev
        smooth_params, capped, near_span = self.smooth_params, self.capped, self.near_span
        long_segments, filled = self.long_segments, self.filled
        representation, order = self.representation, self.order
        if long_segments:  # that pass searched again: its new repairs need the same evidence
            weak_2 = _weak_repairs(raw_q, second.repaired[0] & ~gaps & valid, raw_steps)
            if weak_2.any():
                weak |= weak_2
                plain = replace(smooth_params, outlier_max_segment_s=0.0)
                second = clean_many(dev[None], fps, plain)
        q = continuous(quat_mul(ref, quat_exp(second.position[0])))
        repaired |= second.repaired[0]
        segments = sorted(set(short) | {(a, b) for a, b, _ in second.report[0].segments})
        extra_notes: tuple[str, ...] = ()
        # A first frame that is no part of the motion - the T-pose that MotionBuilder-ready takes
        # carry for retargeting - is kept as it is: it was left out of the smoothing (a repair is
        # a gap), and "repairing" it would turn the reference pose into motion. A glitch there
        # stays too (one frame, at the edge: weak evidence), and the report says so.
        lead = int(np.argmin(repaired & valid)) if not (repaired & valid).all() else 0
        if lead:
            off = np.degrees(
                np.linalg.norm(quat_log(quat_mul(quat_conj(raw_q[:lead]), q[:lead])), axis=1)
            )
            q[:lead] = raw_q[:lead] * np.sign(
                np.sum(raw_q[:lead] * q[:lead], axis=1, keepdims=True) + 1e-300
            )
            repaired[:lead] = False
            segments = [(a, b) for a, b in segments if a >= lead]
            frames = "frame 0" if lead == 1 else f"frames 0-{lead - 1}"
            extra_notes = (
                f"{frames} kept as captured, {off.max():.0f} degrees from the motion that follows "
                "(a reference pose such as a T-pose, or a glitch): left out of the cleaning",
            )
        # The last frames likewise: a repair that runs to the take's end has no frame after it
        # to show the motion coming back - a glitch cannot be told from a real movement there (a
        # thumb turning at the end of a 2 kHz take was "repaired" by 176 degrees). Kept as
        # captured, and said.
        tail = _trailing(repaired & valid)
        if tail:
            end = len(q) - tail
            off = np.degrees(
                np.linalg.norm(quat_log(quat_mul(quat_conj(raw_q[end:]), q[end:])), axis=1)
            )
            q[end:] = raw_q[end:] * np.sign(
                np.sum(raw_q[end:] * q[end:], axis=1, keepdims=True) + 1e-300
            )
            repaired[end:] = False
            segments = [(a, b) for a, b in segments if a < end]
            segments = [(a, min(b, end)) for a, b in segments]
            frames = f"frame {end}" if tail == 1 else f"frames {end}-{len(q) - 1}"
            extra_notes += (
                f"{frames} at the take's end kept as captured, {off.max():.0f} degrees off the "
                "motion before them: no frame after them shows the motion coming back (a "
                "glitch, or a real movement: check the take there)",
            )
        # a jump kept as captured (a step the data never comes back from, or a repair with weak
        # evidence) is no part of the motion to smooth across: around it, frames the smoothing
        # moved further than the noise explains keep their captured rotation (a thumb's
        # 172-degree flip in one frame was rounded off by 63 degrees)
        breaks = _kept_jumps(raw_steps, repaired | ~valid, params.pop_min_offset_m) | weak
        if breaks.any():
            near = np.zeros(len(q), bool)
            half = near_span // 2 + 1  # the neighbourhood of a jump, whatever the strength
            for a, b in runs_of(breaks):
                near[max(0, a - half) : b + half] = True
            noise_rad = max(first.report[0].noise_mm) * 1e-3
            limit = math.radians(_WEAK_SMOOTH_DEG) * min(
                max(3.0 * noise_rad / math.radians(_WEAK_SMOOTH_DEG), 1.0), 5.0
            )
            # a stronger smoothing moves every frame further (the safety net's bound widens the
            # same way): only what moved further than that strength explains keeps its capture
            limit *= max(params.smoothing, 1.0)
            moved = _norm(quat_log(quat_mul(quat_conj(raw_q), q)))
            back = near & valid & ~repaired & (moved > limit)
            if back.any():
                sign = np.sign(np.sum(raw_q[back] * q[back], axis=1, keepdims=True) + 1e-300)
                q[back] = raw_q[back] * sign
                extra_notes += (
                    f"{int(back.sum())} frames beside a jump kept as captured: the jump is not "
                    "smoothed across",
                )
        # a pose held exactly (a clamped limit, a straight knee) stays exactly as captured
        held = held_frames(arr, fps)
        held_rows = held.all(axis=1)
        if held_rows.any():
            q[held_rows] = raw_q[held_rows] * np.sign(
                np.sum(raw_q[held_rows] * q[held_rows], axis=1, keepdims=True) + 1e-300
            )
            repaired[held_rows] = False
            extra_notes += (
                f"{int(held_rows.sum())} frames held exactly kept as captured (a pose at a joint "
                "limit or a clamped straight leg - or a frozen sensor: check the take there)",
            )
        if weak.any():
            extra_notes += (
                f"{int(weak.sum())} frames that stood off the motion kept as captured: the bone "
                "moves as fast around them (fast real motion, or too weak evidence of a glitch)",
            )
        report_core = first.report[0]
        # the messages of the take (missing frames, holds) are the first pass's; the safety net
        # that shaped the output is the second's (its gaps are the first pass's repairs)
        messages = [w for w in report_core.warnings if "kept raw" not in w]
        messages += [w for w in second.report[0].warnings if "kept raw" in w]
        # the output in the input's representation, its angular velocity and corrections: a
        # pure step of the cleaned rotation (kept by an active memo: a Min Pop redo whose
        # bone came out the same does not convert it again)
        out, omega, corr = _memo.cached(
            "rotation_output",
            lambda: _output(q, raw_q, filled, arr, held, lead, tail, representation, order, fps),
            q, raw_q, filled, arr, held, lead, tail, representation, order, float(fps),
        )  # fmt: skip
        warnings = [_in_degrees(w) for w in messages if "largest correction" not in w]
        largest = float(np.where(valid, corr, 0.0).max())
        frame = int(np.argmax(np.where(valid, corr, -1.0))) if valid.any() else -1
        if largest > WARN_CORRECTION_DEG:
            warnings.append(
                f"largest correction {largest:.1f} degrees at frame {frame} (over "
                f"{WARN_CORRECTION_DEG:g} degrees): check the take there"
            )
        noise_deg = float(np.degrees(max(report_core.noise_mm) * 1e-3))
        if capped is not None:
            noise_deg = min(noise_deg, math.degrees(capped[1]))
            extra_notes += (
                f"noise {math.degrees(capped[0]):.2f} degrees over the take, smoothed for "
                f"{math.degrees(capped[1]):.2f} as its quietest stretches show (fast motion is "
                "not noise)",
            )
        report = RotationReport(
            frames=len(arr),
            noise_deg=noise_deg,
            frames_repaired=int(repaired.sum()),
            largest_correction_deg=largest,
            segments=tuple(segments),
            first_frames_kept=lead,
            largest_correction_frame=frame,
            repairs=repair_runs(repaired, np.where(valid, corr, np.nan)),
            notes=tuple(_in_degrees(t) for t in report_core.notes) + extra_notes,
            warnings=tuple(warnings),
        )
        return RotationResult(out, omega, repaired, report)


def _output(
    q: np.ndarray,
    raw_q: np.ndarray,
    filled: np.ndarray,
    arr: np.ndarray,
    held: np.ndarray,
    lead: int,
    tail: int,
    representation: str,
    order: str,
    fps: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rotations (N, D) in the input's representation, angular velocity (N, 3) rad/s in the
    local frame, correction (N,) degrees) of the cleaned unit quaternions ``q`` (N, 4):
    on the input's own hemisphere / winding (``raw_q`` its continuous quaternions, ``filled``
    its values with gaps filled, ``arr`` as given), its first ``lead`` and last ``tail``
    frames the input's own numbers, Euler angles within the capture's range (``held``:
    :func:`held_frames`)."""
    q = q * np.sign(np.sum(q[:1] * raw_q[:1]) + 1e-300)
    if representation == "quaternion":
        out = q.copy()  # q stays the unit rotation (omega, corrections) when out takes raw rows
    elif representation == "axis_angle":
        out = quat_to_axis_angle(q, near=filled)
    else:
        out = continuous_euler(q, order, start=filled[0])
    out[:lead] = filled[:lead]  # kept as captured: the input's own numbers
    if tail:
        out[len(out) - tail :] = filled[len(out) - tail :]
    if representation == "euler":
        out = _within_capture(out, arr, held, order)
        q = continuous(euler_to_quat(out, order))
        q = q * np.sign(np.sum(q[:1] * raw_q[:1]) + 1e-300)
    # angular velocity in the local frame: central differences of the cleaned rotation
    step = quat_log(quat_mul(quat_conj(q[:-1]), q[1:])) * fps
    omega = np.empty((len(q), 3))
    omega[0], omega[-1] = step[0], step[-1]
    omega[1:-1] = 0.5 * (step[1:] + step[:-1])
    corr = np.degrees(_norm(quat_log(quat_mul(quat_conj(raw_q), q))))
    return out, omega, corr
