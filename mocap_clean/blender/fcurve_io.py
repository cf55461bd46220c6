"""Bulk F-curve I/O: sampling curves on a frame grid, baking keys, exact key snapshots.

Everything goes through ``foreach_get`` / ``foreach_set``; the only per-sample call is
``FCurve.evaluate`` for curves that are not piecewise linear (Bezier keys from key-reduced
FBX files), where no bulk evaluation exists.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from ..core.api import runs_of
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


def snapshot_keys(snap) -> tuple[np.ndarray, np.ndarray]:
    """:func:`key_frames_values` of a curve whose :func:`snapshot` is already read."""
    co = snap.arrays["co"]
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


def sample(
    fc, frames: np.ndarray, keys: tuple | None = None, snap: KeySnapshot | None = None
) -> np.ndarray:
    """Values of ``fc``'s keys at ``frames`` (inside its key range), exactly as Blender
    evaluates them, **without its F-curve modifiers**: a clean bakes keys and leaves the
    modifiers on, so a modifier read into the keys would apply twice.

    Linear curves are interpolated in bulk from their keys (exact: at a key frame, its value);
    other curves are evaluated frame by frame with ``FCurve.evaluate``, their modifiers muted
    meanwhile. ``keys``: the curve's :func:`key_frames_values`, ``snap``: its
    :func:`snapshot`, if already read.
    """
    if snap is not None:
        keys = keys if keys is not None else snapshot_keys(snap)
        linear = bool(np.all(snap.arrays["interpolation"][:-1] == LINEAR))
    kf, kv = keys if keys is not None else key_frames_values(fc)
    if len(kf) == 1:
        return np.full(len(frames), kv[0])
    if snap is not None and linear or snap is None and is_linear(fc):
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


def write_baked(fc, frames: np.ndarray, values: np.ndarray, before=None):
    """Replace the curve's keys by one LINEAR key per frame (bulk), then ``update()``.

    Handles are left to ``update()``, which recomputes them (linear segments ignore them).
    ``before``: the curve's :class:`KeySnapshot` as it is now, when already read; then the
    snapshot after the write is returned, read only where the write changed what it does
    not set itself (the handles ``update()`` recomputes; the other attributes of keys kept
    in place are as before) - None when the key count changed (new keys: read them).
    """
    n = len(frames)
    kp = fc.keyframe_points
    kept = len(kp) == n
    if not kept:
        kp.clear()
        kp.add(n)
    co = np.empty(2 * n, np.float32)
    co[0::2] = frames
    co[1::2] = values
    interp = np.full(n, LINEAR, np.int32)
    kp.foreach_set("co", co)
    kp.foreach_set("interpolation", interp)
    fc.update()
    if before is None or not kept or before.count != n:
        return None
    arrays = dict(before.arrays)
    arrays["co"], arrays["interpolation"] = co, interp
    for name in ("handle_left", "handle_right"):
        a = np.empty(2 * n, np.float32)
        kp.foreach_get(name, a)
        arrays[name] = a
    return KeySnapshot(arrays, n)


def write_part(fc, frames: np.ndarray, values: np.ndarray, inside: np.ndarray) -> None:
    """Bake only the frames ``inside`` (N,) bool of ``frames``: the curve's keys within each
    run of them are replaced by one LINEAR key per frame; every other key keeps every stored
    attribute bit for bit (no ``update()``: it would recompute their handles).

    The new keys get flat handles a third of a frame either side (linear segments ignore
    them) and Blender's defaults otherwise. On a curve without a key on every frame (key
    reduced), the frames between a part's edge and the nearest key outside it are baked too,
    from ``values`` there (the curve as it is): the segment into the part would otherwise be
    re-interpolated and move frames outside it.
    """
    inside = np.asarray(inside, bool)
    if not inside.any():
        return
    old = snapshot(fc)
    key_frames = old.arrays["co"][0::2].astype(np.float64)
    inside = _reach_keys(inside, frames, key_frames)
    idx = np.flatnonzero(inside)
    cuts = np.flatnonzero(np.diff(idx) > 1)
    starts = frames[np.concatenate([[idx[0]], idx[cuts + 1]])]
    stops = frames[np.concatenate([idx[cuts], [idx[-1]]])]
    replaced = np.zeros(old.count, bool)
    for a, b in zip(starts, stops, strict=True):
        replaced |= (key_frames >= a - 1e-3) & (key_frames <= b + 1e-3)
    kept = np.flatnonzero(~replaced)
    new_f = np.asarray(frames, np.float64)[idx]
    new_v = np.asarray(values, np.float64)[idx]
    total = len(kept) + len(idx)
    kp = fc.keyframe_points
    kp.clear()
    kp.add(total)
    fresh = snapshot(fc)  # Blender's defaults for new keys
    # the merged order: kept keys and new keys by frame (kept first on a tie, never expected)
    order = np.argsort(np.concatenate([key_frames[kept], new_f]), kind="stable")
    is_new = order >= len(kept)
    for name, a in fresh.arrays.items():
        width = 2 if name in _PAIRS else 1
        merged = a.reshape(total, width).copy()
        src = old.arrays[name].reshape(old.count, width)
        pos_kept = np.flatnonzero(~is_new)
        merged[pos_kept] = src[kept[order[pos_kept]]]
        pos_new = np.flatnonzero(is_new)
        if name == "co":
            merged[pos_new, 0], merged[pos_new, 1] = new_f, new_v
        elif name in ("handle_left", "handle_right"):
            side = -1.0 if name == "handle_left" else 1.0
            merged[pos_new, 0], merged[pos_new, 1] = new_f + side / 3.0, new_v
        elif name == "interpolation":
            merged[pos_new, 0] = LINEAR
        kp.foreach_set(name, merged.ravel())


def _reach_keys(inside: np.ndarray, frames: np.ndarray, key_frames: np.ndarray) -> np.ndarray:
    """``inside`` widened at each run's edges to the frames up to the nearest key outside it
    (nothing added where the frame next to an edge is a key)."""
    out = inside.copy()
    tol = 1e-3
    for a, b in runs_of(inside):
        before = key_frames[key_frames < frames[a] - tol]
        if len(before):
            out[(frames > before[-1] + tol) & (frames < frames[a])] = True
        after = key_frames[key_frames > frames[b - 1] + tol]
        if len(after):
            out[(frames < after[0] - tol) & (frames > frames[b - 1])] = True
    return out


def selected_frames(curves, frames: np.ndarray) -> np.ndarray:
    """(N,) bool: the frames of ``frames`` at which any of ``curves`` (None entries skipped)
    has a selected key (its control point selected, as the Graph Editor and Dope Sheet show)."""
    out = np.zeros(len(frames), bool)
    for fc in curves:
        if fc is None or not len(fc.keyframe_points):
            continue
        kp = fc.keyframe_points
        sel = np.empty(len(kp), bool)
        kp.foreach_get("select_control_point", sel)
        if not sel.any():
            continue
        kf, _ = key_frames_values(fc)
        picked = kf[sel]
        pos = np.clip(np.searchsorted(frames, picked), 0, len(frames) - 1)
        prev = np.clip(pos - 1, 0, len(frames) - 1)
        for p in (pos, prev):
            near = np.abs(frames[p] - picked) <= 1e-3
            out[p[near]] = True
    return out


#: the attributes of a snapshot in the digest's order (sorted names)
_ORDER = tuple(sorted(_PAIRS + _ENUMS + _SCALARS))
#: float32 words per key of a snapshot's buffer
_WORDS = sum(2 if name in _PAIRS else 1 for name in _ORDER)


@dataclass
class KeySnapshot:
    """Every stored attribute of a curve's keys, for a bit-exact restore. ``buffer``: the
    one array they were read into, in the digest's order (None: assembled otherwise)."""

    arrays: dict[str, np.ndarray]
    count: int
    buffer: np.ndarray | None = None


def snapshot(fc) -> KeySnapshot:
    """Every stored attribute of ``fc``'s keys, each read once (``foreach_get``) into a view
    of one buffer laid out as :func:`snapshot_digest` hashes it."""
    kp = fc.keyframe_points
    n = len(kp)
    buffer = np.empty(_WORDS * n, np.float32)
    arrays = {}
    start = 0
    for name in _ORDER:
        stop = start + (2 * n if name in _PAIRS else n)
        view = buffer[start:stop]
        if name in _ENUMS:
            view = view.view(np.int32)
        kp.foreach_get(name, view)
        arrays[name] = view
        start = stop
    return KeySnapshot(arrays, n, buffer)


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
    return snapshot_digest(snapshot(fc))


def snapshot_digest(snap: KeySnapshot) -> str:
    """:func:`digest` of a curve whose :func:`snapshot` is already read."""
    h = hashlib.blake2b(str(snap.count).encode(), digest_size=16)
    if snap.buffer is not None:  # the arrays in this order, hashed at once
        h.update(snap.buffer)
    else:
        for name in _ORDER:
            h.update(np.ascontiguousarray(snap.arrays[name]))
    return h.hexdigest()


def curve_digests(container) -> dict[tuple[str, int], str]:
    """{(data path, array index): :func:`digest`} of every curve of an F-curve container."""
    return {(fc.data_path, fc.array_index): digest(fc) for fc in container.fcurves}


def container_digest(container, digests: dict[tuple[str, int], str] | None = None) -> str:
    """A fingerprint of every curve's keys in an F-curve container, with their paths
    (``digests``: its :func:`curve_digests`, when already read)."""
    if digests is None:
        digests = curve_digests(container)
    h = hashlib.blake2b(digest_size=16)
    for (path, index), d in sorted(digests.items()):
        h.update(f"{path}[{index}]={d};".encode())
    return h.hexdigest()
