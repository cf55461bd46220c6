"""A synthetic walker with known foot contacts, built independently of mocap_clean.core.feet:
its legs are posed by a planar law-of-cosines solve written out here, its feet flat on the
floor (height 0 for the sole) during each stance, so every contact frame is known exactly.

Skeleton (BVH style: rest rotations identity, Z up, X forward, metres):
    pelvis -> {l,r}_hip (+-0.1 lateral) -> knee (thigh 0.45) -> ankle (shin 0.43)
           -> toe (0.14 forward, 0.07 down; its End Site 0.05 further)
    pelvis -> spine (0.2) -> head (0.4, End Site), spine -> {l,r}_arm (+-0.18, 0.3)
           -> elbow (0.28 down) -> hand (0.25 down, End Site)
"""

from __future__ import annotations

import numpy as np

from mocap_clean.core.skeleton import Skeleton

THIGH, SHIN = 0.45, 0.43
ANKLE_H = 0.07  # ankle above the floor when the foot is flat
NAMES = (
    "pelvis", "l_hip", "l_knee", "l_ankle", "l_toe", "r_hip", "r_knee", "r_ankle", "r_toe",
    "spine", "head", "l_arm", "l_elbow", "l_hand", "r_arm", "r_elbow", "r_hand",
)  # fmt: skip
PARENTS = (-1, 0, 1, 2, 3, 0, 5, 6, 7, 0, 9, 9, 11, 12, 9, 14, 15)


def skeleton(up: str = "z") -> Skeleton:
    off = np.array(
        [
            [0, 0, 0],
            [0, 0.1, -0.05], [0, 0, -THIGH], [0, 0, -SHIN], [0.14, 0, -ANKLE_H + 0.0],
            [0, -0.1, -0.05], [0, 0, -THIGH], [0, 0, -SHIN], [0.14, 0, -ANKLE_H + 0.0],
            [0, 0, 0.2], [0, 0, 0.4], [0, 0.18, 0.3], [0, 0, -0.28], [0, 0, -0.25],
            [0, -0.18, 0.3], [0, 0, -0.28], [0, 0, -0.25],
        ],
        dtype=float,
    )  # fmt: skip
    tips = np.full((len(NAMES), 3), np.nan)
    tips[[4, 8]] = [0.05, 0, 0]
    tips[10] = [0, 0, 0.1]
    tips[[13, 16]] = [0, 0, -0.08]
    r = to_up(up)
    return Skeleton(NAMES, PARENTS, off @ r.T, np.broadcast_to(np.eye(3), (17, 3, 3)).copy(),
                    tips @ r.T)  # fmt: skip


def to_up(up: str) -> np.ndarray:
    """The rotation from this module's Z-up world to a Y-up one (BVH), or the identity."""
    if up == "z":
        return np.eye(3)
    return np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # z -> y, y -> -z


def _rot_y(angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    z, o = np.zeros_like(angle), np.ones_like(angle)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1),
                     np.stack([-s, z, c], -1)], -2)  # fmt: skip


def walk(fps: float, seconds: float = 6.0, up: str = "z", speed: float = 1.2):
    """(rotation (N, J, 3, 3), location (N, J, 3) m, contact (N, 2) bool per leg).

    Each foot: stance 0.6 s (flat and still), swing 0.4 s (lifted fast to 10 cm, carried
    forward smoothly); the legs half a cycle apart; the pelvis moves forward at ``speed``.
    """
    n = int(round(seconds * fps))
    t = np.arange(n) / fps
    cycle, stance = 1.0, 0.6
    step = speed * cycle  # each foot moves one stride per cycle
    pelvis_h = 0.05 + THIGH + SHIN + ANKLE_H - 0.12  # the knees bend a little in stance
    rot = np.broadcast_to(np.eye(3), (n, len(NAMES), 3, 3)).copy()
    loc = np.zeros((n, len(NAMES), 3))
    loc[:, 0] = np.stack([speed * t, np.zeros(n), np.full(n, pelvis_h)], 1)
    contact = np.zeros((n, 2), bool)
    for side, (hip, knee, ankle, phase0) in enumerate(((1, 2, 3, 0.0), (5, 6, 7, 0.5))):
        ph = (t / cycle + phase0) % 1.0
        k = np.floor(t / cycle + phase0)
        planted = ph < stance
        s = np.clip((ph - stance) / (1 - stance), 0, 1)  # swing progress
        # the foot's x: still in stance, moving one stride in swing (smooth start and stop)
        fx = step * (k + np.where(planted, 0.0, s - np.sin(2 * np.pi * s) / (2 * np.pi)))
        fx = fx - step * phase0 + 0.3 * step
        fz = np.where(planted, 0.0, 0.10 * np.sin(np.pi * s) ** (1 / 3))
        contact[:, side] = planted
        # planar solve in the sagittal (x, z) plane: hip joint to ankle
        hip_x = loc[:, 0, 0]
        hip_z = pelvis_h - 0.05
        dx, dz = fx - hip_x, (fz + ANKLE_H) - hip_z
        d = np.minimum(np.hypot(dx, dz), THIGH + SHIN - 1e-9)
        knee_in = np.arccos((THIGH**2 + SHIN**2 - d * d) / (2 * THIGH * SHIN))
        bend = np.pi - knee_in  # the knee bends forward: the shin turns back
        alpha = np.arctan2(dx, -dz)  # the hip-ankle line from straight down, forward +
        off = np.arccos(np.clip((THIGH**2 + d * d - SHIN**2) / (2 * THIGH * d), -1, 1))
        thigh_ang = alpha + off  # the knee ahead of the line
        # about +Y a rotation turns -Z towards -X: the thigh swung forward is a negative angle
        rot[:, hip] = _rot_y(-thigh_ang)
        rot[:, knee] = _rot_y(bend)
        rot[:, ankle] = _rot_y(thigh_ang - bend)  # the foot flat in the world
    r = to_up(up)
    rot = r @ rot @ r.T
    loc = loc @ r.T
    return rot, loc, contact
