"""A take's skeleton and its forward kinematics, in metres: joint positions and world rotations
from local rotations and locations, for BVH files and Blender armatures alike.

Joint ``j`` with parent ``p`` has a rest transform relative to its parent - a rotation
``rest[j]`` and a translation ``offsets[j]`` (m, in the parent's frame) - and per frame a local
rotation ``R_j`` and location ``loc_j`` (m, in the rest frame), so

    W_j = W_p rest_j R_j,          x_j = x_p + W_p (offsets_j + rest_j loc_j).

A BVH joint has ``rest = I``, ``offsets = OFFSET`` and ``loc`` its position channels; a
Blender bone has ``rest``/``offsets`` from ``parent.matrix_local^-1 @ bone.matrix_local`` and
``loc`` its pose location. Bone lengths (the norms of the offsets) never change under rotations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .rotations import quat_to_matrix


@dataclass(frozen=True)
class Skeleton:
    """The rest skeleton.

    Attributes
    ----------
    names : tuple of str
    parents : tuple of int
        Parent index of each joint, -1 for a root; parents come before their children.
    offsets : ndarray, shape (J, 3)
        Rest translation of each joint in its parent's frame, m.
    rest : ndarray, shape (J, 3, 3)
        Rest rotation of each joint relative to its parent.
    tips : ndarray, shape (J, 3)
        The end of a joint without children (a BVH End Site, a bone's tail) in its own frame,
        m; NaN where there is none.
    """

    names: tuple[str, ...]
    parents: tuple[int, ...]
    offsets: np.ndarray
    rest: np.ndarray
    tips: np.ndarray

    def __post_init__(self) -> None:
        j = len(self.names)
        if len(self.parents) != j or self.offsets.shape != (j, 3) or self.rest.shape != (j, 3, 3):
            raise ValueError("names, parents, offsets (J, 3) and rest (J, 3, 3) must agree")
        if any(p >= i for i, p in enumerate(self.parents)):
            raise ValueError("every joint's parent must come before it")

    def children(self, j: int) -> list[int]:
        return [i for i, p in enumerate(self.parents) if p == j]


@dataclass(frozen=True)
class Pose:
    """World transforms of every joint over a take: ``rotation`` (N, J, 3, 3) and
    ``position`` (N, J, 3) m."""

    rotation: np.ndarray
    position: np.ndarray


def forward(skeleton: Skeleton, rotation: np.ndarray, location: np.ndarray) -> Pose:
    """Forward kinematics.

    Parameters
    ----------
    skeleton : Skeleton
    rotation : ndarray, shape (N, J, 3, 3) or (N, J, 4)
        Local rotations (matrices, or unit quaternions w, x, y, z).
    location : ndarray, shape (N, J, 3)
        Local locations, m (zeros for joints without location channels).
    """
    if rotation.shape[-1] == 4:
        rotation = quat_to_matrix(rotation)
    n, jn = rotation.shape[:2]
    w_rot = np.empty((n, jn, 3, 3))
    w_pos = np.empty((n, jn, 3))
    for j, p in enumerate(skeleton.parents):
        local_rot = skeleton.rest[j] @ rotation[:, j]
        local_pos = skeleton.offsets[j] + location[:, j] @ skeleton.rest[j].T
        if p < 0:
            w_rot[:, j], w_pos[:, j] = local_rot, local_pos
        else:
            w_rot[:, j] = w_rot[:, p] @ local_rot
            w_pos[:, j] = w_pos[:, p] + np.einsum("nab,nb->na", w_rot[:, p], local_pos)
    return Pose(w_rot, w_pos)


def local_rotation(
    skeleton: Skeleton, j: int, world: np.ndarray, parent_world: np.ndarray | None
) -> np.ndarray:
    """Local rotations (N, 3, 3) of joint ``j`` that give it the ``world`` rotations (N, 3, 3)
    under a parent with ``parent_world`` rotations (None: a root)."""
    base = skeleton.rest[j] if parent_world is None else parent_world @ skeleton.rest[j]
    return np.swapaxes(base, -1, -2) @ world


def tip_position(skeleton: Skeleton, pose: Pose, j: int) -> np.ndarray:
    """World position (N, 3) m of joint ``j``'s tip (:attr:`Skeleton.tips`)."""
    return pose.position[:, j] + pose.rotation[:, j] @ skeleton.tips[j]


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) (w, x, y, z, w >= 0) of rotation matrices (..., 3, 3)."""
    m = np.asarray(m, dtype=np.float64)
    tr = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    cand = np.stack(
        [
            np.stack(
                [
                    1 + tr,
                    m[..., 2, 1] - m[..., 1, 2],
                    m[..., 0, 2] - m[..., 2, 0],
                    m[..., 1, 0] - m[..., 0, 1],
                ],
                -1,
            ),
            np.stack(
                [
                    m[..., 2, 1] - m[..., 1, 2],
                    1 + 2 * m[..., 0, 0] - tr,
                    m[..., 0, 1] + m[..., 1, 0],
                    m[..., 0, 2] + m[..., 2, 0],
                ],
                -1,
            ),
            np.stack(
                [
                    m[..., 0, 2] - m[..., 2, 0],
                    m[..., 0, 1] + m[..., 1, 0],
                    1 + 2 * m[..., 1, 1] - tr,
                    m[..., 1, 2] + m[..., 2, 1],
                ],
                -1,
            ),
            np.stack(
                [
                    m[..., 1, 0] - m[..., 0, 1],
                    m[..., 0, 2] + m[..., 2, 0],
                    m[..., 1, 2] + m[..., 2, 1],
                    1 + 2 * m[..., 2, 2] - tr,
                ],
                -1,
            ),
        ],
        -2,
    )  # (..., 4, 4): row k is 4 q_k q (any row with a large q_k is well conditioned)
    diag = np.stack(
        [1 + tr, 1 + 2 * m[..., 0, 0] - tr, 1 + 2 * m[..., 1, 1] - tr, 1 + 2 * m[..., 2, 2] - tr],
        -1,
    )
    best = np.argmax(diag, axis=-1)
    q = np.take_along_axis(cand, best[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def rotation_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The smallest rotations (N, 3, 3) taking directions ``u`` to ``v`` (N, 3) (any length;
    opposite directions: a half turn about an axis perpendicular to ``u``)."""
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    axis = np.cross(u, v)
    s = np.linalg.norm(axis, axis=-1)
    c = np.sum(u * v, axis=-1)
    # opposite: any perpendicular axis
    alt = np.cross(u, np.where(np.abs(u[..., :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
    axis = np.where((s < 1e-12)[..., None], alt, axis)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = np.arctan2(s, c)
    return axis_angle_matrix(axis, angle)


def axis_angle_matrix(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) about unit ``axis`` (N, 3) by ``angle`` (N,) radians."""
    x, y, z = np.moveaxis(axis, -1, 0)
    c, s = np.cos(angle), np.sin(angle)
    t = 1 - c
    return np.stack(
        [
            np.stack([t * x * x + c, t * x * y - s * z, t * x * z + s * y], -1),
            np.stack([t * x * y + s * z, t * y * y + c, t * y * z - s * x], -1),
            np.stack([t * x * z - s * y, t * y * z + s * x, t * z * z + c], -1),
        ],
        -2,
    )
