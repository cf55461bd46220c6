"""Planted feet: the legs found from the hierarchy, foot contacts detected on the motion, and
the lock that keeps a planted foot where it is by analytic two-bone IK (numpy only).

Everything is in metres and seconds on world joint positions from the take's own forward
kinematics (:mod:`.skeleton`), so it holds at any frame rate, import scale and up axis.

- **Legs** (:func:`find_legs`): every chain from the root to a leaf; the thigh and the shin are
  its two consecutive longest links (zero-length joints and in-line twist joints merged into
  their links), the ankle the end of the shin, the toe the next joint (or the foot's tip).
  Legs are the chains whose thigh + shin is at least 0.75x the longest's and whose ankle
  hangs below the root; the up axis is the median hip-to-ankle direction, snapped to an axis.
- **Contacts** (:func:`detect_contacts`): the ankle and the toe each separately, planted when
  low above their own ground (the 2nd percentile of their height) and nearly still
  horizontally, with hysteresis (enter below, leave above higher thresholds) and a minimum
  span. A toe planted while the heel moves (toe-off, a pivot on the ball of the foot) locks
  the toe's position only: the foot keeps turning as captured.
- **Lock** (:func:`lock_feet`): during a contact the planted point is held at the span's
  median horizontal position (at its captured height: near full extension a centimetre up or
  down is a large turn of the knee), the offset at the span's edges eased in and out; the leg
  reaches it by two-bone IK - the knee a hinge about its own axis (from the knee's bend,
  carried through straight stretches: no flips), the thigh swung by the smallest rotation -
  and the foot keeps its world orientation (or turns to its toe's anchor when both are
  planted). Bone lengths never change. A target
  beyond the reach the capture itself uses is reached by lowering the root, smoothly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .api import runs_of
from .rotations import quat_exp, quat_log, quat_to_matrix
from .skeleton import (
    Pose,
    Skeleton,
    axis_angle_matrix,
    forward,
    local_rotation,
    matrix_to_quat,
    rotation_between,
)

#: Contact thresholds (SI): heights above a point's own ground (m), horizontal speeds (m/s).
ANKLE_ENTER_M, ANKLE_LEAVE_M = 0.05, 0.065
TOE_ENTER_M, TOE_LEAVE_M = 0.03, 0.04
SPEED_ENTER_M_S, SPEED_LEAVE_M_S = 0.20, 0.40
#: A point rising into a frame faster than this has left its contact, and one sinking out of
#: it faster has not reached it yet, m/s (a heel lifting off, a foot coming down).
RISE_LEAVE_M_S = 0.25
MIN_CONTACT_S = 0.1
#: A contact is where the point stays within this of its span's median horizontally, m: the
#: longest such stretch of a detected span is kept (a foot that slides further - a dance
#: slide, the roll of a heel strike - is moving, and locking it would move it that far).
CONTACT_RADIUS_M = 0.04
#: Contacts closer than this are one where the point stays within that radius over both, s.
MERGE_GAP_S = 0.15
#: Windows of the local linear fits that give the speed to enter and to stay in a contact, s
#: (5 mm of noise at 120 fps would be 0.6 m/s frame to frame).
SPEED_WINDOW_S, LEAVE_WINDOW_S = 0.14, 0.05
#: Easing in and out of a contact, s (inside it).
BLEND_S = 0.08
#: The root is never lowered more than this, m: a target further out of reach is reached as
#: far as the straight leg goes.
MAX_HIP_DROP_M = 0.05
#: Links within this angle of each other on 99 % of frames are one link (twist bones), deg.
_INLINE_DEG = 3.0
#: Legs: at least this fraction of the longest chain's thigh + shin.
_LEG_FRACTION = 0.75
#: A knee bent more than this has its own hinge axis; less is straight, deg.
_CLEAR_BEND_DEG = 3.0
#: A leg's hip joint is within this fraction of the leg's reach from the root.
_PELVIS_FRACTION = 0.35
#: A thigh and a shin are within this ratio of each other's length (or its inverse).
_PAIR_RATIO = 0.6

#: The measure of planted frames used to score sliding (issue 15), on the capture itself.
PLANTED_ANKLE_M, PLANTED_TOE_M, PLANTED_SPEED_M_S, PLANTED_MIN_S = 0.08, 0.04, 0.15, 0.1


@dataclass(frozen=True)
class Leg:
    """One leg: joint indices of the hip (the thigh's joint), knee and ankle; the toe point
    is joint ``toe`` at ``toe_local`` (m, in its frame: zeros for a toe joint's head, the tip
    of the foot otherwise), ``toe = -1`` when the foot has neither."""

    hip: int
    knee: int
    ankle: int
    toe: int
    toe_local: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def toe_position(self, pose: Pose) -> np.ndarray:
        if self.toe < 0:
            return pose.position[:, self.ankle]
        return pose.position[:, self.toe] + pose.rotation[:, self.toe] @ np.asarray(self.toe_local)


@dataclass(frozen=True)
class Contacts:
    """Planted frames of one leg's ankle and toe, (N,) bool each."""

    ankle: np.ndarray
    toe: np.ndarray

    def spans(self) -> dict[str, list[tuple[int, int]]]:
        return {"ankle": runs_of(self.ankle), "toe": runs_of(self.toe)}


@dataclass
class LegReport:
    """What the lock did to one leg: ``name`` (the ankle joint), the contact spans (start,
    stop frames), the mean horizontal speed of the planted points during the contacts
    before and after (cm/s), the largest move of the ankle (mm)."""

    name: str
    ankle_spans: list[tuple[int, int]]
    toe_spans: list[tuple[int, int]]
    sliding_before_cm_s: float
    sliding_after_cm_s: float
    largest_move_mm: float


@dataclass
class FootLock:
    """The result of :func:`lock_feet`.

    Attributes
    ----------
    rotation : ndarray, shape (N, J, 3, 3), or None
        Local rotations, the leg joints' changed during contacts (every other the input's);
        None from :func:`.feet_chunks.lock_feet_chunked` on a long take (given window by
        window).
    location : ndarray, shape (N, J, 3), or None
        Local locations, m: the root's lowered where a target was out of reach (None as
        ``rotation``).
    changed : ndarray of bool, shape (N, J)
        Frames and joints whose rotation changed.
    root_moved : ndarray of bool, shape (N,)
        Frames where the root was lowered.
    legs, contacts, reports : per leg
    up : ndarray, shape (3,)
    hip_drop_m : float
        Largest lowering of the root, m.
    """

    rotation: np.ndarray | None
    location: np.ndarray | None
    changed: np.ndarray
    root_moved: np.ndarray
    legs: list[Leg]
    contacts: list[Contacts]
    reports: list[LegReport]
    up: np.ndarray
    root: int
    hip_drop_m: float = 0.0
    notes: list[str] = field(default_factory=list)


# ----------------------------------------------------------------------------- legs
def _chain(skeleton: Skeleton, leaf: int) -> list[int]:
    out = [leaf]
    while skeleton.parents[out[-1]] >= 0:
        out.append(skeleton.parents[out[-1]])
    return out[::-1]


def _links(
    skeleton: Skeleton, pose: Pose, chain: list[int], merge: bool = True
) -> list[tuple[int, int, float]]:
    """(rotor, end, length m) of a chain's links: each segment is swung by the joint at its
    start (the last of coincident joints); zero-length segments are dropped and, with
    ``merge``, in-line ones (twist joints) merged into one link swung by the first."""
    pos = pose.position
    segs = []
    for a, b in zip(chain[:-1], chain[1:], strict=True):
        length = float(np.linalg.norm(skeleton.offsets[b]))
        if length > 1e-6:
            segs.append([a, b, length])
    merged: list[list] = []
    for seg in segs:
        if merge and merged:
            prev = merged[-1]
            u = pos[:, prev[1]] - pos[:, prev[0]]
            v = pos[:, seg[1]] - pos[:, seg[0]]
            cos = np.sum(u * v, -1) / (np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1))
            ang = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
            if prev[1] == seg[0] and np.percentile(ang, 99) < _INLINE_DEG:
                prev[1] = seg[1]
                prev[2] += seg[2]
                continue
        merged.append(seg)
    return [(int(a), int(b), float(n)) for a, b, n in merged]


def _thigh_and_shin(skeleton: Skeleton, pose: Pose, chain: list[int]):
    """(links, i): a chain's links and the index of its thigh (the shin follows): the two
    consecutive longest links. Links are merged over in-line joints only when the unmerged
    pair is no plausible thigh and shin (lengths more than 1.67x apart: a twist joint splits
    the thigh) - a leg held straight all take long is in line too, and stays two links."""
    found = None
    for merge in (False, True):
        links = _links(skeleton, pose, chain, merge)
        if len(links) < 2:
            continue
        i = max(range(len(links) - 1), key=lambda k: links[k][2] + links[k + 1][2])
        if links[i][1] != links[i + 1][0]:
            continue
        found = (links, i)
        ratio = links[i][2] / links[i + 1][2]
        if _PAIR_RATIO <= ratio <= 1.0 / _PAIR_RATIO:
            break
    return found


def find_legs(skeleton: Skeleton, pose: Pose) -> tuple[list[Leg], np.ndarray]:
    """The legs of a skeleton and the take's up direction (3,), from the hierarchy and the
    motion (see the module's notes). Legs share no joint: of chains through the same hip or
    knee (a twist bone hanging from the calf) the one reaching lowest is the leg; its toe is the
    foot's point farthest from the ankle horizontally (the ball, not a heel bone). No legs:
    ``([], +Z)``."""
    if not np.isfinite(pose.position).all():
        raise ValueError("the take has NaN or infinite joint positions: no legs to find")
    leaves = [j for j in range(len(skeleton.names)) if not skeleton.children(j)]
    cands: dict[tuple[int, int, int], tuple[float, list]] = {}
    for leaf in leaves:
        found = _thigh_and_shin(skeleton, pose, _chain(skeleton, leaf))
        if found is None:
            continue
        links, i = found
        hip, knee, ankle = links[i][0], links[i + 1][0], links[i + 1][1]
        toes = cands.setdefault((hip, knee, ankle), (links[i][2] + links[i + 1][2], []))[1]
        if i + 2 < len(links) and links[i + 2][0] == ankle:
            toes.append((links[i + 2][1], (0.0, 0.0, 0.0)))
        elif np.isfinite(skeleton.tips[ankle]).all():
            toes.append((ankle, tuple(float(x) for x in skeleton.tips[ankle])))
    if not cands:
        return [], np.array([0.0, 0.0, 1.0])
    best = max(c[0] for c in cands.values())
    kept = {k: v for k, v in cands.items() if v[0] >= _LEG_FRACTION * best}
    down = np.concatenate([pose.position[:, a] - pose.position[:, h] for h, _, a in kept])
    up = _snap(-np.median(down / np.linalg.norm(down, axis=1, keepdims=True), axis=0))

    def height(j):
        return float(np.median(pose.position[:, j] @ up))

    legs, used, reaches = [], set(), {}
    for (hip, knee, ankle), (reach, toes) in sorted(kept.items(), key=lambda kv: height(kv[0][2])):
        # a leg hangs: its ankle well below its hip (an arm as long as a leg does not)
        if height(hip) - height(ankle) <= 0.5 * reach or {hip, knee, ankle} & used:
            continue
        used |= {hip, knee, ankle}
        toe, local = -1, (0.0, 0.0, 0.0)
        if toes:
            toe, local = max(toes, key=lambda t: _reach_ahead(pose, ankle, t, up))
        legs.append(Leg(hip, knee, ankle, toe, local))
        reaches[ankle] = reach

    def reach_of(g: Leg) -> float:
        return reaches[g.ankle]

    # legs come in pairs and hang from the pelvis: a neck and head alone, or arms hanging
    # from the shoulders, are no legs (their "up" would be their own downward line)
    legs = [g for g in legs if _from_pelvis(skeleton, pose, g.hip, reach_of(g))]
    if len(legs) < 2:
        return [], up
    legs.sort(key=lambda g: g.ankle)  # in the hierarchy's order
    return legs, up


def _from_pelvis(skeleton: Skeleton, pose: Pose, hip: int, reach: float) -> bool:
    """Whether a leg's hip joint sits at the pelvis: within 0.35x the leg's reach of the root
    (a shoulder is half a leg above it)."""
    root = root_of(skeleton, hip)
    d = np.median(np.linalg.norm(pose.position[:, hip] - pose.position[:, root], axis=1))
    return bool(d <= _PELVIS_FRACTION * reach)


def _reach_ahead(pose: Pose, ankle: int, toe: tuple, up: np.ndarray) -> float:
    """Median horizontal distance (m) of a toe option (joint, local point) from the ankle."""
    j, local = toe
    p = pose.position[:, j] + pose.rotation[:, j] @ np.asarray(local)
    d = p - pose.position[:, ankle]
    return float(np.median(np.linalg.norm(d - np.outer(d @ up, up), axis=1)))


def _snap(v: np.ndarray) -> np.ndarray:
    """A unit direction, on the nearest coordinate axis if within 25 degrees of it."""
    v = v / np.linalg.norm(v)
    k = int(np.argmax(np.abs(v)))
    if abs(v[k]) > math.cos(math.radians(25.0)):
        out = np.zeros(3)
        out[k] = math.copysign(1.0, v[k])
        return out
    return v


# ----------------------------------------------------------------------------- contacts
def horizontal_speed(position: np.ndarray, up: np.ndarray, fps: float, half: int) -> np.ndarray:
    """Horizontal speed (N,) m/s of a point (N, 3) m: the slope of a local linear fit over
    ``2 half + 1`` frames (the ends mirrored)."""
    flat = position - np.outer(position @ up, up)
    if len(flat) < 2 * half + 2:  # a take shorter than the window: its mean speed
        step = np.linalg.norm(flat[-1] - flat[0]) * fps / max(len(flat) - 1, 1)
        return np.full(len(flat), step)
    pad = np.concatenate(
        [2 * flat[:1] - flat[half:0:-1], flat, 2 * flat[-1:] - flat[-2 : -half - 2 : -1]]
    )
    t = np.arange(-half, half + 1, dtype=float)
    kernel = t / np.sum(t * t)
    vel = np.stack([np.convolve(pad[:, c], kernel[::-1], mode="valid") for c in range(3)], 1)
    return np.linalg.norm(vel, axis=1) * fps


def rise_speed(height: np.ndarray, fps: float) -> np.ndarray:
    """How fast (N,) m/s a height (N,) m rose into each frame from the one before (0 on the
    first): backward, so a contact lasts to the last frame on the floor."""
    out = np.zeros(len(height))
    out[1:] = np.diff(height) * fps
    return out


def _hysteresis(enter: np.ndarray, stay: np.ndarray, min_frames: int) -> np.ndarray:
    """The runs of ``stay`` that hold an ``enter`` frame, of at least ``min_frames``."""
    out = np.zeros(len(stay), bool)
    for a, b in runs_of(stay):
        if b - a >= min_frames and enter[a:b].any():
            out[a:b] = True
    return out


def detect_contacts(
    ankle: np.ndarray, toe: np.ndarray | None, up: np.ndarray, fps: float
) -> Contacts:
    """Planted frames of an ankle and a toe point ((N, 3) m each; ``toe`` None: none)."""
    min_frames = max(2, int(math.ceil(MIN_CONTACT_S * fps)))

    # entering reads the speed over 0.14 s (5 frames at least: residual noise at 30 fps is
    # 0.1-0.2 m/s frame to frame), leaving over 0.05 s (3 frames at least), so a contact
    # ends on the frame the foot starts to move
    wide = max(2, int(0.5 * SPEED_WINDOW_S * fps))
    narrow = max(1, int(0.5 * LEAVE_WINDOW_S * fps))

    def one(p, enter_m, leave_m):
        h = p @ up
        h = h - np.percentile(h, 2.0)
        enter = (h < enter_m) & (horizontal_speed(p, up, fps, wide) < SPEED_ENTER_M_S)
        stay = (h < leave_m) & (horizontal_speed(p, up, fps, narrow) < SPEED_LEAVE_M_S)
        rise = rise_speed(h, fps)
        stay &= rise < RISE_LEAVE_M_S  # a heel lifting off
        stay[:-1] &= rise[1:] > -RISE_LEAVE_M_S  # a foot still coming down
        spans = _still(_hysteresis(enter, stay, min_frames), p, up, min_frames)
        return _merge_close(spans, p, up, max(2, int(round(MERGE_GAP_S * fps))))

    a = one(ankle, ANKLE_ENTER_M, ANKLE_LEAVE_M)
    t = one(toe, TOE_ENTER_M, TOE_LEAVE_M) if toe is not None else np.zeros_like(a)
    return Contacts(a, t)


def _still(mask: np.ndarray, position: np.ndarray, up: np.ndarray, min_frames: int):
    """Each span of ``mask`` cut to its longest stretch within :data:`CONTACT_RADIUS_M` of
    the span's median horizontal position (dropped when shorter than ``min_frames``)."""
    flat = position - np.outer(position @ up, up)
    out = np.zeros_like(mask)
    for a, b in runs_of(mask):
        near = np.linalg.norm(flat[a:b] - np.median(flat[a:b], axis=0), axis=1)
        spans = runs_of(near <= CONTACT_RADIUS_M)
        if spans:
            s, e = max(spans, key=lambda r: r[1] - r[0])
            if e - s >= min_frames:
                out[a + s : a + e] = True
    return out


def _merge_close(mask: np.ndarray, position: np.ndarray, up: np.ndarray, gap: int):
    """Contact spans at most ``gap`` frames apart joined into one where the whole stretch stays
    within :data:`CONTACT_RADIUS_M` of its median (one anchor: no jump between two)."""
    flat = position - np.outer(position @ up, up)
    out = mask.copy()
    spans = runs_of(mask)
    for (a0, b0), (a1, b1) in zip(spans[:-1], spans[1:], strict=True):
        if a1 - b0 > gap:
            continue
        start = a0
        while start > 0 and out[start - 1]:  # the span as merged so far
            start -= 1
        stretch = flat[start:b1]
        if np.all(np.linalg.norm(stretch - np.median(stretch, axis=0), axis=1) <= CONTACT_RADIUS_M):
            out[b0:a1] = True
    return out


def planted_frames(position: np.ndarray, up: np.ndarray, fps: float, height_m: float):
    """The measure of issue 15 on a capture: frames (N,) where the point is within
    ``height_m`` of its ground (its 2nd percentile height) and moves slower than 0.15 m/s
    horizontally (central differences), for at least 0.1 s."""
    h = position @ up
    h = h - np.percentile(h, 2.0)
    flat = position - np.outer(position @ up, up)
    v = np.zeros(len(flat))
    if len(flat) > 2:
        v[1:-1] = np.linalg.norm(flat[2:] - flat[:-2], axis=1) * 0.5 * fps
        v[0], v[-1] = v[1], v[-2]
    ok = (h < height_m) & (v < PLANTED_SPEED_M_S)
    need = max(2, int(math.ceil(PLANTED_MIN_S * fps)))
    out = np.zeros(len(ok), bool)
    for a, b in runs_of(ok):
        if b - a >= need:
            out[a:b] = True
    return out


def sliding_cm_s(position: np.ndarray, planted: np.ndarray, up: np.ndarray, fps: float):
    """Mean horizontal speed (cm/s) of a point (N, 3) m over consecutive planted frames
    (NaN when there are none)."""
    both = planted[1:] & planted[:-1]
    if not both.any():
        return float("nan")
    flat = position - np.outer(position @ up, up)
    step = np.linalg.norm(np.diff(flat, axis=0), axis=1)[both]
    return float(np.mean(step) * fps * 100.0)


# ----------------------------------------------------------------------------- lock
def _corrections(point: np.ndarray, mask: np.ndarray, frames: int, up: np.ndarray):
    """How far (N, 3) m to move a point so it stays put during each contact span of ``mask``,
    and the weight (N,) of that move: inside a span the point goes to the span's median
    horizontal position (weight 1), at its own height; over ``frames`` before and after, the
    offset it had at the span's edge fades in and out (smoothstep) - the point keeps its
    captured motion there, shifted by at most :data:`CONTACT_RADIUS_M`, and is never pulled
    towards where it was. Between two spans closer than that the two fades add up (weights
    normalised past 1), so the move never jumps."""
    n = len(point)
    inside = np.zeros((n, 3))
    faded = np.zeros((n, 3))
    fade_w = np.zeros(n)
    # horizontally only: the point keeps its captured height (near full extension a
    # centimetre up or down is a large turn of the knee, and sliding is horizontal)
    point = point - np.outer(point @ up, up)
    for a, b in runs_of(mask):
        anchor = np.median(point[a:b], axis=0)
        inside[a:b] = anchor - point[a:b]
        for edge, zone in ((a, np.arange(a - 1, max(-1, a - 1 - frames), -1)),
                           (b - 1, np.arange(b, min(n, b + frames)))):  # fmt: skip
            x = 1.0 - np.arange(1, len(zone) + 1) / (frames + 1)
            w = x * x * (3 - 2 * x)
            faded[zone] += w[:, None] * (anchor - point[edge])
            fade_w[zone] += w
    scale = np.where(fade_w > 1.0, 1.0 / np.maximum(fade_w, 1e-300), 1.0)
    corr = np.where(mask[:, None], inside, faded * scale[:, None])
    weight = np.where(mask, 1.0, np.minimum(fade_w, 1.0))
    return corr, weight


def _bend_axes(thigh: np.ndarray, shin: np.ndarray):
    """Each frame's own knee axis (N, 3) (unit where bent) and whether the knee is clearly
    bent there (N,) bool (more than :data:`_CLEAR_BEND_DEG`)."""
    n = np.cross(thigh, shin)
    size = np.linalg.norm(n, axis=1)
    bend = np.arctan2(size, np.sum(thigh * shin, axis=1))
    clear = bend > math.radians(_CLEAR_BEND_DEG)
    return n / np.maximum(size, 1e-300)[:, None], clear


def _usual_axis_sums(thigh, shin, w_hip, foot) -> tuple[np.ndarray, np.ndarray, bool]:
    """What the leg's usual knee axis is the direction of, in the thigh's frame (3,) each:
    the sum of its clearly bent frames' own axes, the sum of the directions towards the toes
    (for a leg never bent), and whether any frame is clearly bent. Sums over frames, so a
    long take adds them up window by window (:mod:`.feet_chunks`)."""
    own, clear = _bend_axes(thigh, shin)
    bent = np.einsum("nba,nb->na", w_hip[clear], own[clear]).sum(axis=0)
    towards = np.cross(foot, thigh)
    towards /= np.maximum(np.linalg.norm(towards, axis=1, keepdims=True), 1e-300)
    return bent, np.einsum("nba,nb->na", w_hip, towards).sum(axis=0), bool(clear.any())


def _hinge_axes(
    thigh: np.ndarray,
    shin: np.ndarray,
    w_hip: np.ndarray,
    foot: np.ndarray,
    usual_local: np.ndarray | None = None,
):
    """The knee's hinge axis (N, 3) in world, positive rotation about it bending the knee:
    each frame's own where the knee is clearly bent (more than :data:`_CLEAR_BEND_DEG`: a
    captured bend, forwards or back, stays on its side), elsewhere the leg's usual one - the
    mean axis of its clearly bent frames in the thigh's frame, or, for a leg never bent,
    towards the toes. Noise on a straight knee never flips the bend from frame to frame.
    ``usual_local`` (3,): that usual axis's direction in the thigh's frame, if known (summed
    over the whole take by :func:`_usual_axis_sums`); None: from these frames."""
    own, clear = _bend_axes(thigh, shin)
    if usual_local is not None:
        usual_local = np.array(usual_local, dtype=float)
    elif clear.any():
        usual_local = np.einsum("nba,nb->na", w_hip[clear], own[clear]).sum(axis=0)
    else:
        towards = np.cross(foot, thigh)
        towards /= np.maximum(np.linalg.norm(towards, axis=1, keepdims=True), 1e-300)
        usual_local = np.einsum("nba,nb->na", w_hip, towards).sum(axis=0)
    usual_local /= np.linalg.norm(usual_local)
    usual = np.einsum("nab,b->na", w_hip, usual_local)
    out = np.where(clear[:, None], own, usual)
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def two_bone_ik(hip, knee, ankle, target, axis):
    """Analytic two-bone IK.

    Parameters
    ----------
    hip, knee, ankle, target : ndarray, shape (N, 3)
        Joint positions and the ankle's target, m.
    axis : ndarray, shape (N, 3)
        The knee's hinge axis (unit; :func:`_hinge_axes`): positive rotation about it bends.

    Returns
    -------
    (thigh_rotation, knee_rotation) : ndarray, shape (N, 3, 3) each
        World rotations to apply: the knee's about ``axis`` at the knee, then the whole leg's
        (the smallest that puts the ankle on the hip-target line) at the hip. The target is
        reached exactly when within ``[|a - b|, a + b]`` of the hip.
    """
    thigh, shin = knee - hip, ankle - knee
    a, b = np.linalg.norm(thigh, axis=1), np.linalg.norm(shin, axis=1)
    d = np.clip(np.linalg.norm(target - hip, axis=1), np.abs(a - b) + 1e-9, a + b)
    # current bend (0 = straight), signed about the axis
    bend0 = np.arctan2(np.sum(np.cross(thigh, shin) * axis, axis=1), np.sum(thigh * shin, axis=1))
    bend = math.pi - np.arccos(np.clip((a * a + b * b - d * d) / (2 * a * b), -1.0, 1.0))
    r_knee = axis_angle_matrix(axis, bend - bend0)
    bent = knee + np.einsum("nab,nb->na", r_knee, shin)
    r_hip = rotation_between(bent - hip, target - hip)
    return r_hip, r_knee


def root_of(skeleton: Skeleton, j: int) -> int:
    """The root joint above joint ``j``."""
    while skeleton.parents[j] >= 0:
        j = skeleton.parents[j]
    return j


def _path(skeleton: Skeleton, top: int, bottom: int) -> list[int]:
    """Joints from ``top`` (excluded) down to ``bottom`` (included)."""
    out = [bottom]
    while skeleton.parents[out[-1]] != top:
        out.append(skeleton.parents[out[-1]])
        if out[-1] < 0:
            raise ValueError("not a descendant")
    return out[::-1]


def _drop_needed(hip, target, up, reach):
    """How far (N,) m the hip must go down along ``up`` for ``target`` to be within
    ``reach`` (0 where it is)."""
    r = target - hip
    dist = np.linalg.norm(r, axis=1)
    ru = r @ up
    disc = ru * ru - (dist * dist - reach * reach)
    need = np.where(disc >= 0, -ru - np.sqrt(np.maximum(disc, 0.0)), -ru)
    return np.where(dist > reach, np.maximum(need, 0.0), 0.0)


def _smooth_cover(x: np.ndarray, frames: int) -> np.ndarray:
    """A smooth curve >= ``x`` (N,): a running max over ``4 frames + 1``, then two moving
    averages over ``2 frames + 1`` (every frame of their support is within the max's reach,
    so the result never falls below ``x``; its corners are quadratic, not kinks)."""
    if not x.any():
        return x
    w = 2 * frames + 1
    reach = 2 * frames
    pad = np.concatenate([np.zeros(reach), x, np.zeros(reach)])
    out = np.lib.stride_tricks.sliding_window_view(pad, 2 * reach + 1).max(axis=1)
    for _ in range(2):
        pad = np.concatenate([np.zeros(frames), out, np.zeros(frames)])
        out = np.convolve(pad, np.ones(w) / w, mode="valid")
    return out


def lock_feet(
    skeleton: Skeleton,
    rotation: np.ndarray,
    location: np.ndarray,
    fps: float,
    contacts: list[Contacts] | None = None,
    legs: list[Leg] | None = None,
    keep_first: int = 0,
    lower_hip: bool = True,
    pose: Pose | None = None,
) -> FootLock:
    """Lock the planted feet of a (cleaned) take.

    Parameters
    ----------
    skeleton : Skeleton
    rotation : ndarray, shape (N, J, 3, 3)
        Local rotations.
    location : ndarray, shape (N, J, 3)
        Local locations, m.
    fps : float
        Frame rate, Hz.
    contacts : list of Contacts, optional
        Per leg (in :func:`find_legs`' order): the contacts to lock (the animator's keyed
        ones); None: detected on this motion.
    legs : list of Leg, optional
        None: :func:`find_legs`.
    keep_first : int
        Leading frames never changed (a reference pose the cleaning kept as captured).
    lower_hip : bool
        Whether the root may be lowered to reach a foot (False: a foot out of reach is held
        as far as the straight leg goes).
    pose : Pose, optional
        ``forward(skeleton, rotation, location)`` when the caller has it already (None:
        computed here): the forward kinematics is a fifth of a whole-body lock's time.
    """
    if pose is None:
        pose = forward(skeleton, rotation, location)
    before = pose  # the motion as it came in, for the reports
    found, up = find_legs(skeleton, pose)
    legs = found if legs is None else legs
    if contacts is None:
        contacts = [
            detect_contacts(
                pose.position[:, g.ankle], g.toe_position(pose) if g.toe >= 0 else None, up, fps
            )
            for g in legs
        ]
    n = len(rotation)
    if keep_first:
        lead = np.arange(n) < keep_first
        contacts = [Contacts(c.ankle & ~lead, c.toe & ~lead) for c in contacts]
    blend = max(2, int(round(BLEND_S * fps)))
    out_rot = rotation.copy()
    out_loc = location.copy()
    changed = np.zeros(rotation.shape[:2], bool)
    if not legs:
        return FootLock(
            out_rot,
            out_loc,
            changed,
            np.zeros(n, bool),
            [],
            [],
            [],
            up,
            0,
            notes=["no legs found in the hierarchy: feet not locked"],
        )
    root = root_of(skeleton, legs[0].hip)
    # targets for each leg's ankle, the toe's aim, and the weights
    plans = []
    drop = np.zeros(n)
    for leg, con in zip(legs, contacts, strict=True):
        ankle, toe = pose.position[:, leg.ankle], leg.toe_position(pose)
        hip = pose.position[:, leg.hip]
        w_a, w_t, toe_goal, target, active, need = leg_plan(
            leg, con, ankle, toe, hip, blend, up, keep_first
        )
        drop = np.maximum(drop, need)
        plans.append((leg, con, w_a, w_t, toe_goal, target, active))
    drop = _smooth_cover(np.minimum(drop, MAX_HIP_DROP_M), blend)
    drop[:keep_first] = 0.0
    if not lower_hip:
        drop[:] = 0.0
    root_moved = drop > 0
    if root_moved.any():
        shift = -drop[:, None] * up  # world; the root's parent is the world
        out_loc[:, root] += shift @ skeleton.rest[root]  # into the root's rest frame
        pose = forward(skeleton, rotation, out_loc)
    for leg, _con, w_a, w_t, toe_goal, target, active in plans:
        # where the hip went down, a foot in the air stays where it was too (the knee bends):
        # lowered with the hip it went through the floor
        active = active | root_moved
        if not active.any():
            continue
        k = np.flatnonzero(active)
        p = pose.position[k]
        w = pose.rotation[k]
        hip, knee, ankle = p[:, leg.hip], p[:, leg.knee], p[:, leg.ankle]
        foot_dir = (leg.toe_position(Pose(w, p)) - ankle) if leg.toe >= 0 else None
        if foot_dir is None or not np.all(np.linalg.norm(foot_dir, axis=1) > 0):
            foot_dir = np.cross(knee - hip, np.tile(up, (len(k), 1)))
        both = w_a[k] * w_t[k]
        for j, r in leg_rotations(skeleton, leg, p, w, target[k], toe_goal[k], both, foot_dir):
            out_rot[k, j] = r
            changed[k, j] = True
    after = forward(skeleton, out_rot, out_loc)
    reports = [
        _report(skeleton, leg, con, before, after, up, fps)
        for leg, con in zip(legs, contacts, strict=True)
    ]
    return FootLock(
        out_rot,
        out_loc,
        changed,
        root_moved,
        legs,
        contacts,
        reports,
        up,
        root,
        hip_drop_m=float(drop.max()),
    )


def leg_plan(
    leg: Leg,
    con: Contacts,
    ankle: np.ndarray,
    toe: np.ndarray,
    hip: np.ndarray,
    blend: int,
    up: np.ndarray,
    keep_first: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Where one leg's planted ankle and toe go, and how far the hip must come down for it.

    Parameters
    ----------
    ankle, toe, hip : ndarray, (N, 3)
        The leg's joints as captured (world, m).
    blend : int
        Frames of the blend in and out of a contact.
    keep_first : int
        Leading frames kept as captured (a reference pose).

    Returns
    -------
    w_a, w_t : ndarray, (N,)
        The ankle's and the toe's contact weights (0-1).
    toe_goal, target : ndarray, (N, 3)
        Where the toe and the ankle go (world, m).
    active : ndarray of bool, (N,)
        Frames where the leg is locked.
    need : ndarray, (N,)
        How far the hip must come down for the ankle to reach its target (m).
    """
    n = len(ankle)
    c_a, w_a = _corrections(ankle, con.ankle, blend, up)
    if leg.toe >= 0:
        c_t, w_t = _corrections(toe, con.toe, blend, up)
    else:
        c_t, w_t = np.zeros((n, 3)), np.zeros(n)
    for c, w in ((c_a, w_a), (c_t, w_t)):
        c[:keep_first], w[:keep_first] = 0.0, 0.0
    # the ankle goes where its own contact puts it, else where the toe's takes the foot
    target = ankle + c_a + (1 - w_a)[:, None] * c_t
    toe_goal = toe + c_t
    active = (w_a > 0) | (w_t > 0)
    reach = float(np.max(np.linalg.norm(ankle - hip, axis=1)))  # as the capture reaches
    need = np.where(active, _drop_needed(hip, target, up, reach), 0.0)
    return w_a, w_t, toe_goal, target, active, need


def leg_rotations(
    skeleton: Skeleton,
    leg: Leg,
    p: np.ndarray,
    w: np.ndarray,
    target: np.ndarray,
    toe_goal: np.ndarray,
    both: np.ndarray,
    foot_dir: np.ndarray,
    usual_local: np.ndarray | None = None,
) -> list[tuple[int, np.ndarray]]:
    """One leg locked on K frames: the ankle taken to ``target`` by two-bone IK, the foot
    turned onto its toe's goal where both are planted.

    Parameters
    ----------
    p, w : ndarray, (K, J, 3) and (K, J, 3, 3)
        The pose's world positions (m) and rotations on those frames.
    target, toe_goal : ndarray, (K, 3)
        Where the ankle and the toe go (world, m).
    both : ndarray, (K,)
        The ankle's and the toe's contact weights multiplied (0-1): how far the foot turns.
    foot_dir : ndarray, (K, 3)
        The foot's direction (toward the toe, or sideways), for the knee's hinge axis.
    usual_local : ndarray, (3,), optional
        The knee's usual hinge axis in the hip's frame (:func:`_hinge_axes`).

    Returns
    -------
    list of (joint, ndarray (K, 3, 3))
        The new local rotations of the hip, knee and ankle (the joints between keep theirs).
    """
    hip, knee, ankle = p[:, leg.hip], p[:, leg.knee], p[:, leg.ankle]
    axis = _hinge_axes(knee - hip, ankle - knee, w[:, leg.hip], foot_dir, usual_local)
    r_hip, r_knee = two_bone_ik(hip, knee, ankle, target, axis)
    new_w = w.copy()
    for j in _path(skeleton, skeleton.parents[leg.hip], leg.knee)[:-1]:
        new_w[:, j] = r_hip @ w[:, j]
    for j in _path(skeleton, leg.hip, leg.ankle)[:-1]:
        if j == leg.knee or _is_below(skeleton, j, leg.knee):
            new_w[:, j] = r_hip @ r_knee @ w[:, j]
    foot = w[:, leg.ankle]
    turn = both > 0
    if leg.toe >= 0 and turn.any():  # both planted: the foot turns onto its toe's goal
        toe_now = leg.toe_position(Pose(w, p))[turn] - ankle[turn]
        aim = rotation_between(toe_now, toe_goal[turn] - target[turn])
        foot = foot.copy()
        foot[turn] = _scaled(aim, both[turn]) @ foot[turn]
    new_w[:, leg.ankle] = foot
    out = []
    for j in (leg.hip, leg.knee, leg.ankle):
        parent = skeleton.parents[j]
        pw = new_w[:, parent] if parent >= 0 else None
        out.append((j, local_rotation(skeleton, j, new_w[:, j], pw)))
    return out


def _is_below(skeleton: Skeleton, j: int, top: int) -> bool:
    while j >= 0:
        j = skeleton.parents[j]
        if j == top:
            return True
    return False


def _put(full: np.ndarray, k: np.ndarray, part: np.ndarray) -> np.ndarray:
    out = full.copy()
    out[k] = part
    return out


def _scaled(r: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """Rotations (N, 3, 3) scaled in angle by ``weight`` (N,) (0: identity)."""
    v = quat_log(matrix_to_quat(r)) * weight[:, None]
    return quat_to_matrix(quat_exp(v))


def _report(skeleton, leg, con, before, after, up, fps) -> LegReport:
    points = [
        (pose.position[:, leg.ankle], leg.toe_position(pose) if leg.toe >= 0 else None)
        for pose in (before, after)
    ]
    return report_points(skeleton.names[leg.ankle], con, points, up, fps)


def report_points(name: str, con: Contacts, points, up: np.ndarray, fps: float) -> LegReport:
    """A leg's :class:`LegReport` from its ankle's and toe point's world positions (N, 3) m
    before and after the lock: ``points`` ``[(ankle, toe), (ankle, toe)]`` (toe None: the
    foot has none)."""
    slide = []
    for ankle, toe in points:
        s = [sliding_cm_s(ankle, con.ankle, up, fps)]
        if toe is not None:
            s.append(sliding_cm_s(toe, con.toe, up, fps))
        s = [x for x in s if np.isfinite(x)]
        slide.append(float(np.mean(s)) if s else float("nan"))
    move = float(np.linalg.norm(points[1][0] - points[0][0], axis=1).max() * 1e3)
    spans = con.spans()
    return LegReport(name, spans["ankle"], spans["toe"], slide[0], slide[1], move)
