"""Every bone of a take: which bones' rotation and location channels to clean, each rotation
in its own mode, and what a cleaned rotation's summary says - decided once for BVH files and
Blender armatures alike (the hip-only default is :mod:`.pipeline`'s)."""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import astuple, replace

import numpy as np

from ..core import clean_many
from ..core.api import missing_frames_warning, repair_runs
from ..core.memo import Memo, using
from ..core.params import Params
from ..core.rotation_chunks import clean_rotations_chunked
from ..core.rotations import (
    ORDERS,
    RotationReport,
    RotationResult,
    RotationSettings,
    clean_rotations_many,
    rotation_params,
)
from .naming import missing_names
from .pipeline import TakeError

#: Blender's rotation modes: quaternion, axis-angle and the six Euler orders.
ROTATION_MODES = ("QUATERNION", "AXIS_ANGLE", *ORDERS)
#: What ``--bones`` (or the panel's Whole Body) says to mean every bone.
ALL_BONES = "all"
#: Tracks of at most this many frames are cleaned together by :func:`clean_rotation_tracks`
#: (their fixed cost per bone dominates; longer ones gain little and would hold every
#: bone's work at once).
BATCH_MAX_FRAMES = 1000


def means_all_bones(requested: Sequence[str]) -> bool:
    """Whether ``--bones`` (or the panel's Whole Body) asked for every bone."""
    return [r.lower() for r in requested] == [ALL_BONES]


def clean_rotation_track(
    values: np.ndarray,
    mode: str,
    fps: float,
    settings: RotationSettings | None = None,
    smoothing: float = 1.0,
    memo: Memo | None = None,
) -> RotationResult:
    """Clean one bone's rotation channels in its Blender rotation ``mode``.

    Parameters
    ----------
    values : ndarray, shape (N, 4) or (N, 3)
        (w, x, y, z) for QUATERNION, (angle, x, y, z) for AXIS_ANGLE, Euler angles (x, y, z
        components, radians) for an Euler order.
    mode : str
        One of :data:`ROTATION_MODES`.
    fps : float
        Frame rate, Hz.
    settings : RotationSettings, optional
        The user's rotation settings (None: the defaults), made into the core's parameters by
        :func:`mocap_clean.core.rotations.rotation_params`.
    smoothing : float
        The strength (``Params.smoothing``, 0.25-4; 1: as estimated from the take), the
        same one the locations are cleaned with.
    memo : mocap_clean.core.memo.Memo, optional
        The core's step results kept from earlier cleans (:attr:`RotationCache.memo`): a
        clean of the same values with another Min Pop reuses every step the change does not
        reach (the same bits as without it).
    """
    representation, order = rotation_representation(mode)
    params = rotation_params(fps, settings, smoothing)
    # a long track in windows (memory bounded by one); a short one as clean_rotations gives it
    with using(memo):
        return clean_rotations_chunked(
            values, fps, params, representation=representation, order=order
        )


def rotation_representation(mode: str) -> tuple[str, str]:
    """(representation, Euler order) of the core's rotation functions for a Blender rotation
    ``mode`` (the order is "XYZ", unused, for quaternion and axis-angle)."""
    if mode == "QUATERNION":
        return "quaternion", "XYZ"
    if mode == "AXIS_ANGLE":
        return "axis_angle", "XYZ"
    if mode in ORDERS:
        return "euler", mode
    raise TakeError(f"unknown rotation mode {mode!r}: one of {', '.join(ROTATION_MODES)}")


def track_key(
    values: np.ndarray,
    mode: str,
    fps: float,
    settings: RotationSettings | None = None,
    smoothing: float = 1.0,
) -> str:
    """A digest of everything one bone's rotation clean depends on: its values (bit for bit),
    rotation mode, frame rate, settings and strength (the key of :class:`RotationCache`)."""
    arr = np.ascontiguousarray(values, dtype=np.float64)
    h = hashlib.sha256(arr.tobytes())
    settings = RotationSettings() if settings is None else settings
    key = (arr.shape, mode, float(fps), astuple(settings))
    if smoothing != 1.0:  # (the keys of strength 1 as they were)
        key += (float(smoothing),)
    h.update(repr(key).encode())
    return h.hexdigest()


class RotationCache:
    """Cleaned rotations kept by :func:`track_key`, the least recently used dropped past
    ``max_bytes``: a redo of Whole Body (the redo panel's Lock Feet, a cancelled run started
    again) reuses every bone whose input and settings did not change instead of cleaning it
    again. A hit is a copy: a caller may change its arrays.

    ``memo`` (:class:`mocap_clean.core.memo.Memo`, ``memo_bytes`` at most) keeps the core's
    step results of the bones cleaned through this cache: a redo with another Min Pop cleans
    every bone again but reuses each step its new value does not reach (the noise estimates,
    the first search rounds' solves), bit for bit. It holds one take's steps
    (:meth:`begin`: another take's clean empties it); once full it keeps no more (a long
    take's redo finds its first bones' steps rather than none)."""

    def __init__(self, max_bytes: int = 256 * 2**20, memo_bytes: int = 192 * 2**20) -> None:
        self.max_bytes = max_bytes
        self._items: OrderedDict[str, RotationResult] = OrderedDict()
        self._bytes = 0
        self.memo = Memo(memo_bytes, evict=False)
        self._take = ""

    def begin(self, tracks: Sequence[tuple[np.ndarray, str]], fps: float) -> None:
        """A clean of ``tracks`` (``[(values, mode)]``) at ``fps`` starts: the memo is
        emptied unless it holds this take's steps (the same values, modes and rate)."""
        h = hashlib.sha1(repr((float(fps), len(tracks))).encode(), usedforsecurity=False)
        for values, mode in tracks:
            arr = np.ascontiguousarray(values, dtype=np.float64)
            h.update(repr((arr.shape, mode)).encode())
            h.update(arr.tobytes())
        take = h.hexdigest()
        if take != self._take:
            self.memo.clear()
            self._take = take

    def __len__(self) -> int:
        return len(self._items)

    def __contains__(self, key: str) -> bool:
        return key in self._items

    def get(self, key: str) -> RotationResult | None:
        res = self._items.get(key)
        if res is None:
            return None
        self._items.move_to_end(key)
        return _copied(res)

    def put(self, key: str, res: RotationResult) -> None:
        if key in self._items:
            self._items.move_to_end(key)
            return
        self._items[key] = _copied(res)
        self._bytes += _size(res)
        while self._bytes > self.max_bytes and len(self._items) > 1:
            _, old = self._items.popitem(last=False)
            self._bytes -= _size(old)

    def clear(self) -> None:
        self._items.clear()
        self._bytes = 0
        self.memo.clear()
        self._take = ""


def _copied(res: RotationResult) -> RotationResult:
    return replace(
        res,
        rotations=res.rotations.copy(),
        angular_velocity=res.angular_velocity.copy(),
        repaired=res.repaired.copy(),
    )


def _size(res: RotationResult) -> int:
    return res.rotations.nbytes + res.angular_velocity.nbytes + res.repaired.nbytes


def clean_rotation_tracks(
    tracks: Sequence[tuple[np.ndarray, str]],
    fps: float,
    settings: RotationSettings | None = None,
    progress=None,
    cache: RotationCache | None = None,
    smoothing: float = 1.0,
) -> list[RotationResult]:
    """Clean many bones' rotations: ``tracks`` is ``[(values, mode)]`` as for
    :func:`clean_rotation_track`; one result each, in order, bit-identical to cleaning each
    alone. ``progress(done, total)`` is called after each bone. With a ``cache``, a bone
    whose values, mode, rate and settings were cleaned before is taken from it (the same
    bits), and each new result is kept there.

    Tracks of at most :data:`BATCH_MAX_FRAMES` frames are cleaned together
    (:func:`mocap_clean.core.rotations.clean_rotations_many`: on short tracks the per-bone
    fixed cost dominates, 3x less CPU on a 1,000-joint chain of 60 frames); longer ones one
    at a time (batching 31 bones of 4,500 frames gained little, and held every bone's work
    at once).
    """
    out: list[RotationResult | None] = []
    if cache is not None:
        cache.begin(tracks, fps)
    memo = cache.memo if cache is not None else None
    keys = [
        track_key(values, mode, fps, settings, smoothing) if cache is not None else ""
        for values, mode in tracks
    ]
    out = [cache.get(key) if cache is not None else None for key in keys]
    # short tracks (issue 18: a 1,000-joint chain of 60 frames) at once, their cleans' fixed
    # cost paid once (clean_rotations_many: the same bits as one at a time); long ones one at
    # a time (memory bounded by a bone; the Min Pop redo's memo keeps each bone's steps)
    batch = [
        k for k, (values, _) in enumerate(tracks)
        if out[k] is None and len(values) <= BATCH_MAX_FRAMES and len(tracks) > 1
    ]  # fmt: skip
    if batch:
        params = rotation_params(fps, settings, smoothing)
        with using(memo):
            cleaned = clean_rotations_many(
                [(tracks[k][0], *rotation_representation(tracks[k][1])) for k in batch],
                fps,
                params,
            )
        for k, res in zip(batch, cleaned, strict=True):
            out[k] = res
            if cache is not None:
                cache.put(keys[k], res)
    for k, (values, mode) in enumerate(tracks):
        if out[k] is None:
            out[k] = clean_rotation_track(values, mode, fps, settings, smoothing, memo)
            if cache is not None:
                cache.put(keys[k], out[k])
        if progress is not None:
            progress(k + 1, len(tracks))
    return out


def reference_pose_frames(reports: Sequence[RotationReport]) -> int:
    """Leading frames in which the take holds a reference pose, by its cleaned rotations: the
    most that any bone kept as captured, when at least 3 bones (every bone, if fewer) kept
    some; 0 otherwise."""
    kept = [r.first_frames_kept for r in reports]
    if not kept or sum(k > 0 for k in kept) < min(3, len(kept)):
        return 0
    return max(kept)


def location_keep_first(
    bones: Sequence[str], rotations: dict[str, RotationReport], take_level: int
) -> list[int]:
    """Leading frames to keep as captured in each bone's location: those the take's reference
    pose holds (``take_level``, :func:`reference_pose_frames`) or the bone's own rotation
    kept (a hip whose rotation starts in another pose starts there in location too)."""
    own = {b: r.first_frames_kept for b, r in rotations.items()}
    return [max(take_level, own.get(b, 0)) for b in bones]


def clean_locations(
    world: np.ndarray, fps: float, params: Params, keep_first: int | Sequence[int] = 0
):
    """:func:`mocap_clean.core.clean_many` for bone locations (C, N, 3) m, with the first
    ``keep_first`` frames (one count, or one per bone) kept as captured: a reference pose the
    rotations kept (:func:`location_keep_first`) stays whole, its hip height included,
    instead of being repaired onto the motion as a bad first frame (Clean Hip's rule for a
    hip alone). They are left out of the clean (gaps) and written back; the reports count
    them as kept."""
    keep = np.broadcast_to(np.asarray(keep_first, dtype=int), (len(world),))
    if not keep.any():
        return clean_many(world, fps, params)
    y = np.array(world, dtype=np.float64, copy=True)
    own = ~np.isfinite(y).all(axis=-1)  # the take's own missing frames
    for c, k in enumerate(keep):
        y[c, :k] = np.nan
    out = clean_many(y, fps, params)
    reports = []
    for c, rep in enumerate(out.report):
        k = int(keep[c])
        if not k:
            reports.append(rep)
            continue
        out.position[c, :k] = world[c, :k]
        out.repaired[c, :k] = own[c, :k]
        frames = "frame 0" if k == 1 else f"frames 0-{k - 1}"
        added = int((~own[c, :k]).sum())
        missing = rep.frames_missing - added
        # the fill of the kept frames is no fill of the take's: only its own missing frames
        warnings = [w for w in rep.warnings if w != missing_frames_warning(rep.frames_missing)]
        if missing:
            warnings.insert(0, missing_frames_warning(missing))
        # the kept frames are no repair: the runs are those of the frames cleaned
        dist = np.linalg.norm(out.position[c] - world[c], axis=-1) * 1e3
        reports.append(
            replace(
                rep,
                repairs=repair_runs(out.repaired[c], np.where(own[c], np.nan, dist)),
                frames_repaired=rep.frames_repaired - added,
                frames_missing=missing,
                warnings=tuple(warnings),
                notes=rep.notes
                + (f"{frames} kept as captured: a reference pose (the rotations start in it)",),
            )
        )
    return replace(out, report=reports)


def clean_locations_first_frame(
    world: np.ndarray,
    fps: float,
    params: Params,
    bones: Sequence[str],
    rotations: dict[str, RotationReport] | Callable[[], dict[str, RotationReport]],
):
    """Clean bone locations (C, N, 3) m under the one first-frame rule (Clean Hip, Clean
    bones and the batch alike).

    A first frame (or frames) the cleaner would repair as off the motion is a *reference
    pose* - kept as captured - when the take's rotations say so (3 or more bones' rotations,
    or the bone's own rotation, keep their first frames: :func:`reference_pose_frames`,
    :func:`location_keep_first`), and a bad frame - repaired - otherwise.

    Parameters
    ----------
    world : ndarray, shape (C, N, 3)
        Bone locations, m.
    fps : float
        Hz.
    params : Params
    bones : sequence of str
        The C bones' names.
    rotations : dict or callable
        ``{bone: RotationReport}`` of the take's cleaned rotations, or a function returning
        them: called only when a first frame would be repaired (Clean Hip cleans no rotation
        otherwise).
    """
    out = clean_many(world, fps, params)
    own = np.isfinite(world[:, 0]).all(axis=-1)
    first = out.repaired[:, 0] & own
    if not first.any():
        return out
    rotated = rotations() if callable(rotations) else rotations
    keep = location_keep_first(bones, rotated, reference_pose_frames(list(rotated.values())))
    keep = [k if f else 0 for k, f in zip(keep, first.tolist(), strict=True)]
    if not any(keep):
        return out
    return clean_locations(world, fps, params, keep)


def bvh_rotation_mode(channels: Sequence[str]) -> str | None:
    """The Blender Euler order of a BVH joint's rotation channels, None without all three.

    BVH channels ``Zrotation Xrotation Yrotation`` mean R = Rz Rx Ry: Y is applied first,
    which Blender calls "YXZ".
    """
    rot = [c[0].upper() for c in channels if c.lower().endswith("rotation")]
    if sorted(rot) != ["X", "Y", "Z"]:
        return None
    return "".join(reversed(rot))


def choose_body_bones(
    names: Sequence[str],
    has_rotation: Sequence[bool],
    has_location: Sequence[bool],
    requested: Sequence[str],
    owner: str,
    kind: str = "bone",
) -> tuple[list[str], list[str]]:
    """(bones whose rotation to clean, bones whose location to clean) for ``requested``:
    ``["all"]`` is every bone with those channels; named bones must have one or both."""
    if means_all_bones(requested):
        rot = [n for n, r in zip(names, has_rotation, strict=True) if r]
        loc = [n for n, x in zip(names, has_location, strict=True) if x]
        if not rot and not loc:
            raise TakeError(f"{owner}: no {kind} has rotation or location channels")
        return rot, loc
    missing = [b for b in requested if b not in names]
    if missing:
        raise TakeError(missing_names(owner, kind, missing, names))
    index = {n: i for i, n in enumerate(names)}
    bare = [b for b in requested if not (has_rotation[index[b]] or has_location[index[b]])]
    if bare:
        raise TakeError(f"{owner}: {kind} {', '.join(bare)} has no rotation or location channels")
    rot = [b for b in dict.fromkeys(requested) if has_rotation[index[b]]]
    loc = [b for b in dict.fromkeys(requested) if has_location[index[b]]]
    return rot, loc


def rotation_summary(report: RotationReport) -> dict:
    """What the report of one cleaned rotation says, as plain values (the JSON report and the
    panel alike)."""
    return {
        "frames": report.frames,
        "noise_deg": report.noise_deg,
        "frames_repaired": report.frames_repaired,
        "largest_correction_deg": report.largest_correction_deg,
        "largest_correction_frame": report.largest_correction_frame,
        "segments": [list(s) for s in report.segments],
        "repairs": [list(r) for r in report.repairs],
        "warnings": list(report.warnings),
        "notes": list(report.notes),
    }


def worst_first(items: list, report_of=lambda item: item[-1]) -> list:
    """Cleaned rotations ordered by their largest correction, the largest first."""
    return sorted(items, key=lambda it: -report_of(it).largest_correction_deg)
