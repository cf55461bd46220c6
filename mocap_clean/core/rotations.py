"""Rotation cleaning (a first step of whole-body cleaning): continuity first, then the default
cleaner on the rotation's deviation from a smooth moving reference.

Rotations come as quaternions (w, x, y, z, as Blender stores them) or Euler angles in any of
Blender's orders (radians; order "XYZ" is R = Rz Ry Rx, X applied first). The steps:

1. Quaternions are made continuous (each frame on the hemisphere of the previous one, the
   first frame's sign kept); Euler angles are converted to such quaternions.
2. A smooth moving reference is the normalised average of the continuous quaternions over
   about 0.1 s; each frame's deviation from it is a small rotation vector (radians).
3. Those rotation vectors are cleaned by the robust default (:mod:`.robust`): noise and
   smoothing estimated from the take, pops and swaps repaired, zero lag; its length
   thresholds are read as angles (``ROTATION_PARAMS``). Steps 2-3 run twice, the second time
   around the cleaned rotation.
4. Back to the input's representation: quaternions continuous from the input's first sign;
   Euler angles the equivalent nearest the input's unwrapped angles, so no 360-degree step
   appears that the motion does not make.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .api import _validate_fps, clean_many
from .params import Params

#: Blender's Euler orders (the first letter is the axis applied first).
ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
_AXIS = {"X": 0, "Y": 1, "Z": 2}

#: The default's thresholds as angles (radians): a one-frame pop of 1 degree or more, a
#: multi-frame swap of 2 degrees or more; the rest as the default.
ROTATION_PARAMS = Params(pop_min_offset_m=math.radians(1.0), swap_min_offset_m=math.radians(2.0))
_REFERENCE_S = 0.1  # length of the moving average that makes the reference, s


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
    """

    frames: int
    noise_deg: float
    frames_repaired: int
    largest_correction_deg: float
    segments: tuple[tuple[int, int], ...]
    notes: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()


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
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_conj(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_log(q: np.ndarray) -> np.ndarray:
    """Rotation vector (..., 3), radians, of unit quaternions (the shorter way round)."""
    q = np.where(q[..., :1] < 0, -q, q)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., :1])
    scale = np.where(s > 1e-12, angle / np.maximum(s, 1e-300), 2.0)
    return v * scale


def quat_exp(v: np.ndarray) -> np.ndarray:
    """Unit quaternion (..., 4) of rotation vectors (..., 3), radians."""
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    half = 0.5 * angle
    k = np.where(angle > 1e-12, np.sin(half) / np.maximum(angle, 1e-300), 0.5)
    return np.concatenate([np.cos(half), v * k], axis=-1)


def continuous(q: np.ndarray) -> np.ndarray:
    """Quaternions (N, 4) with each frame on the hemisphere of the previous one (the first
    frame's sign kept): the same rotations, no sign flips."""
    dots = np.sum(q[1:] * q[:-1], axis=-1)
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
    w, x, y, z = np.moveaxis(q / np.linalg.norm(q, axis=-1, keepdims=True), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def _euler_candidates(q: np.ndarray, order: str) -> tuple[np.ndarray, np.ndarray]:
    """The two Euler solutions (x, y, z components) of each rotation in ``order``."""
    i, j, k = (_AXIS[c] for c in _check_order(order))
    sign = 1.0 if (i, j, k) in ((0, 1, 2), (1, 2, 0), (2, 0, 1)) else -1.0
    m = quat_to_matrix(q)
    b = np.arcsin(np.clip(-sign * m[..., k, i], -1.0, 1.0))
    a = np.arctan2(sign * m[..., k, j], m[..., k, k])
    c = np.arctan2(sign * m[..., j, i], m[..., i, i])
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


def _check_order(order: str) -> str:
    if order not in ORDERS:
        raise ValueError(f"order must be one of {ORDERS}, got {order!r}")
    return order


# ----------------------------------------------------------------------------- cleaning
def _moving_reference(q: np.ndarray, valid: np.ndarray, width: int) -> np.ndarray:
    """Normalised moving average of continuous quaternions over ``width`` frames (gaps:
    only the valid frames count)."""
    kernel = np.ones(width)
    w = valid.astype(float)
    num = np.stack([np.convolve(q[:, c] * w, kernel, mode="same") for c in range(4)], axis=1)
    den = np.convolve(w, kernel, mode="same")[:, None]
    ref = num / np.maximum(den, 1e-12)
    norm = np.linalg.norm(ref, axis=1, keepdims=True)
    # frames with no valid neighbour: hold the nearest valid reference
    good = (den[:, 0] > 0) & (norm[:, 0] > 1e-9)
    idx = np.arange(len(q))
    near = np.interp(idx, idx[good], idx[good]).round().astype(int)
    return (ref / np.maximum(norm, 1e-300))[near]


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
        Quaternions (w, x, y, z) or Euler angles (radians, x/y/z components) per frame. A row
        with NaN is a missing frame. The input is never modified.
    fps : float
        Frame rate, Hz.
    params : Params, optional
        The default's parameters with lengths read as angles (radians); None:
        :data:`ROTATION_PARAMS`.
    representation : {"quaternion", "euler"}
    order : str
        Euler order (Blender's), for ``representation="euler"``.

    Returns
    -------
    RotationResult
    """
    if representation not in ("quaternion", "euler"):
        raise ValueError(f"representation must be 'quaternion' or 'euler', got {representation!r}")
    width = 4 if representation == "quaternion" else 3
    arr = np.array(rotations, dtype=np.float64, copy=True)
    if arr.ndim != 2 or arr.shape[1] != width:
        raise ValueError(
            f"{representation} rotations must have shape (N, {width}), got {arr.shape}"
        )
    fps = _validate_fps(fps)
    params = ROTATION_PARAMS if params is None else params
    valid = np.isfinite(arr).all(axis=1)
    if not valid.any():
        raise ValueError("rotations are all NaN: nothing to clean")
    filled = arr.copy()
    idx = np.arange(len(arr))
    for c in range(width):  # gaps: the nearest frames' values until the cleaner fills them
        filled[:, c] = np.interp(idx, idx[valid], arr[valid, c])
    if representation == "euler":
        _check_order(order)
        raw_q = euler_to_quat(filled, order)
    else:
        norm = np.linalg.norm(filled, axis=1, keepdims=True)
        if np.any(norm[valid] < 1e-9):
            raise ValueError("quaternions of zero length are not rotations")
        raw_q = filled / norm
    raw_q = continuous(raw_q)

    span = max(3, int(round(_REFERENCE_S * fps)) | 1)
    q = raw_q
    result = None
    for _ in range(2):  # the second pass deviates from the cleaned rotation, not the raw
        ref = continuous(_moving_reference(q, valid, span))
        ref = ref * np.sign(np.sum(ref * raw_q, axis=1, keepdims=True) + 1e-300)
        dev = quat_log(quat_mul(quat_conj(ref), raw_q))
        dev[~valid] = np.nan
        result = clean_many(dev[None], fps, params)
        q = continuous(quat_mul(ref, quat_exp(result.position[0])))
    report_core = result.report[0]
    repaired = result.repaired[0]
    # the output on the input's own hemisphere / winding
    q = q * np.sign(np.sum(q[:1] * raw_q[:1]) + 1e-300)
    if representation == "quaternion":
        out = q
    else:
        out = quat_to_euler(q, order, near=np.unwrap(filled, axis=0))
    # angular velocity in the local frame: central differences of the cleaned rotation
    step = quat_log(quat_mul(quat_conj(q[:-1]), q[1:])) * fps
    omega = np.empty((len(q), 3))
    omega[0], omega[-1] = step[0], step[-1]
    omega[1:-1] = 0.5 * (step[1:] + step[:-1])
    corr = np.degrees(np.linalg.norm(quat_log(quat_mul(quat_conj(raw_q), q)), axis=1))
    report = RotationReport(
        frames=len(arr),
        noise_deg=float(np.degrees(max(report_core.noise_mm) * 1e-3)),
        frames_repaired=int(repaired.sum()),
        largest_correction_deg=float(np.where(valid, corr, 0.0).max()),
        segments=tuple((a, b) for a, b, _ in report_core.segments),
        notes=report_core.notes,
        warnings=tuple(w for w in report_core.warnings if "largest correction" not in w),
    )
    return RotationResult(out, omega, repaired, report)
