"""Bulk F-curve I/O: sampling curves on a frame grid, baking keys, exact key snapshots.

Everything goes through ``foreach_get`` / ``foreach_set``; the only per-sample call is
``FCurve.evaluate`` for curves that are not piecewise linear (Bezier keys from key-reduced
FBX files), where no bulk evaluation exists.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from .compat import LINEAR

_PAIRS = ("co", "handle_left", "handle_right")
_ENUMS = ("interpolation", "handle_left_type", "handle_right_type", "easing", "type")
_SCALARS = ("back", "amplitude", "period")


def key_frames_values(fc) -> tuple[np.ndarray, np.ndarray]:
    """Frames and values of a curve's keys, (K,) each, float64 (stored as float32)."""
    kp = fc.keyframe_points
    co = np.empty(2 * len(kp), np.float32)
    kp.foreach_get("co", co)
    return co[0::2].astype(np.float64), co[1::2].astype(np.float64)


def is_linear(fc) -> bool:
    """True if every segment of the keys is linear (F-curve modifiers aside: the cleans read
    and write keys, see :func:`sample`)."""
    kp = fc.keyframe_points
    interp = np.empty(len(kp), np.int32)
    kp.foreach_get("interpolation", interp)
    # the last key's interpolation does not matter (no segment after it)
    return bool(np.all(interp[:-1] == LINEAR))


def active_modifiers(fc) -> list[str]:
    """The names of the curve's F-curve modifiers that are on (not muted)."""
    return [getattr(m, "name", "") or m.type.title() for m in fc.modifiers if not m.mute]


def sample(fc, frames: np.ndarray, keys: tuple | None = None) -> np.ndarray:
    """Values of ``fc``'s keys at ``frames`` (inside its key range), exactly as Blender
    evaluates them, **without its F-curve modifiers**: a clean bakes keys and leaves the
    modifiers on, so a modifier read into the keys would apply twice.

    Linear curves are interpolated in bulk from their keys (exact: at a key frame, its value);
    other curves are evaluated frame by frame with ``FCurve.evaluate``, their modifiers muted
    meanwhile. ``keys``: the curve's :func:`key_frames_values`, if already read.
    """
    kf, kv = keys if keys is not None else key_frames_values(fc)
    if len(kf) == 1:
        return np.full(len(frames), kv[0])
    if is_linear(fc):
        return np.interp(frames, kf, kv)
    on = [m for m in fc.modifiers if not m.mute]
    for m in on:
        m.mute = True
    try:
        evaluate = fc.evaluate
        return np.fromiter((evaluate(f) for f in frames.tolist()), np.float64, len(frames))
    finally:
        for m in on:
            m.mute = False


def write_baked(fc, frames: np.ndarray, values: np.ndarray) -> None:
    """Replace the curve's keys by one LINEAR key per frame (bulk), then ``update()``.

    Handles are left to ``update()``, which recomputes them (linear segments ignore them).
    """
    n = len(frames)
    kp = fc.keyframe_points
    if len(kp) != n:
        kp.clear()
        kp.add(n)
    co = np.empty(2 * n, np.float32)
    co[0::2] = frames
    co[1::2] = values
    kp.foreach_set("co", co)
    kp.foreach_set("interpolation", np.full(n, LINEAR, np.int32))
    fc.update()


@dataclass
class KeySnapshot:
    """Every stored attribute of a curve's keys, for a bit-exact restore."""

    arrays: dict[str, np.ndarray]
    count: int


def snapshot(fc) -> KeySnapshot:
    kp = fc.keyframe_points
    n = len(kp)
    arrays = {}
    for name in _PAIRS:
        a = np.empty(2 * n, np.float32)
        kp.foreach_get(name, a)
        arrays[name] = a
    for name in _ENUMS:
        a = np.empty(n, np.int32)
        kp.foreach_get(name, a)
        arrays[name] = a
    for name in _SCALARS:
        a = np.empty(n, np.float32)
        kp.foreach_get(name, a)
        arrays[name] = a
    return KeySnapshot(arrays, n)


def restore(fc, snap: KeySnapshot) -> None:
    """Give ``fc`` exactly the keys of ``snap``.

    No ``update()``: it would recompute the handles, and importers leave handles that
    Blender's recalculation does not reproduce; the snapshot's keys are already in order.
    """
    kp = fc.keyframe_points
    if len(kp) != snap.count:
        kp.clear()
        kp.add(snap.count)
    for name, a in snap.arrays.items():
        kp.foreach_set(name, a)


def digest(fc) -> str:
    """A fingerprint of every stored attribute of the curve's keys (:func:`snapshot`): equal
    digests, the same keys bit for bit."""
    snap = snapshot(fc)
    h = hashlib.blake2b(str(snap.count).encode(), digest_size=16)
    for name in sorted(snap.arrays):
        h.update(snap.arrays[name].tobytes())
    return h.hexdigest()


def container_digest(container) -> str:
    """A fingerprint of every curve's keys in an F-curve container, with their paths."""
    h = hashlib.blake2b(digest_size=16)
    for fc in sorted(container.fcurves, key=lambda c: (c.data_path, c.array_index)):
        h.update(f"{fc.data_path}[{fc.array_index}]={digest(fc)};".encode())
    return h.hexdigest()
