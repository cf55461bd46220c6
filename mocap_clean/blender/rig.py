"""What the add-on needs to know about an armature: its hip bones, their world-space mapping
and the physical unit of the take.

A pose bone's ``location`` is in the bone's rest frame, relative to its rest position. With its
parents at rest, the bone's head in world space is the affine map

    p_world = M_world (head_local + R_rest loc) = A loc + b,

with ``M_world`` the armature object's world matrix (scale, rotation and parents included) and
``R_rest`` the rotation of ``bone.matrix_local``. Multiplied by metres per Blender unit it gives
real metres, the only space the core sees. (For a hip under an animated parent, e.g. a separate
root track, the hip is cleaned relative to that parent.)
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import bpy
import numpy as np

from ..take.pipeline import TakeError, resolve_unit
from ..take.pipeline import choose_bones as choose_bones_of

_LOCATION = re.compile(r'^pose\.bones\["(.*)"\]\.location$')
_BONE = re.compile(r'^pose\.bones\["((?:[^"\\]|\\.)*)"\]')


def bone_of_path(data_path: str) -> str | None:
    """The pose bone an F-curve's data path animates (unescaped), None for other paths."""
    m = _BONE.match(data_path)
    return bpy.utils.unescape_identifier(m.group(1)) if m else None


class RigError(TakeError):
    """The armature cannot be cleaned; the message says why."""


def location_curves(container) -> dict[str, list]:
    """{bone name: [fcurve or None] * 3} for every bone with location curves."""
    out: dict[str, list] = {}
    for fc in container.fcurves:
        m = _LOCATION.match(fc.data_path)
        if m is None or not 0 <= fc.array_index <= 2:
            continue
        bone = bpy.utils.unescape_identifier(m.group(1))
        out.setdefault(bone, [None, None, None])[fc.array_index] = fc
    return out


_ROTATION = re.compile(
    r'^pose\.bones\["(.*)"\]\.(rotation_quaternion|rotation_euler|rotation_axis_angle)$'
)
#: The rotation curves of each rotation mode: (property, number of channels).
ROTATION_PROPERTY = {
    "QUATERNION": ("rotation_quaternion", 4),
    "AXIS_ANGLE": ("rotation_axis_angle", 4),
}


def is_rotation_path(data_path: str) -> bool:
    return _ROTATION.match(data_path) is not None


def rotation_path(bone: str, mode: str) -> str:
    """Data path of a pose bone's rotation curves in rotation ``mode``."""
    prop = ROTATION_PROPERTY.get(mode, ("rotation_euler", 3))[0]
    return f'pose.bones["{bpy.utils.escape_identifier(bone)}"].{prop}'


def rotation_curves(container, bone: str, mode: str) -> list:
    """[fcurve or None per channel] of a pose bone's rotation in ``mode``."""
    count = ROTATION_PROPERTY.get(mode, ("rotation_euler", 3))[1]
    path = rotation_path(bone, mode)
    return [container.fcurves.find(path, index=i) for i in range(count)]


def location_path(bone: str) -> str:
    return f'pose.bones["{bpy.utils.escape_identifier(bone)}"].location'


def scale_path(bone: str) -> str:
    return f'pose.bones["{bpy.utils.escape_identifier(bone)}"].scale'


def choose_bones(obj, curves: dict[str, list], requested: list[str]) -> list[str]:
    """The bones to clean: ``requested``, or the root bones and hip-named bones with curves
    (the rule: :func:`mocap_clean.take.pipeline.choose_bones`)."""
    bones = obj.data.bones
    try:
        return choose_bones_of(
            [b.name for b in bones],
            [b.parent is None for b in bones],
            [b.name in curves for b in bones],
            requested,
            obj.name,
        )
    except TakeError as exc:
        raise RigError(str(exc)) from None


@dataclass(frozen=True)
class BoneSpace:
    """Affine map between a bone's location channels and world metres."""

    a: np.ndarray  # (3, 3) location -> world Blender units
    b: np.ndarray  # (3,) world Blender units
    metres_per_unit: float

    def to_world(self, loc: np.ndarray) -> np.ndarray:
        """(N, 3) location values -> (N, 3) world positions, m."""
        return self.metres_per_unit * (loc @ self.a.T + self.b)

    def to_local(self, world_m: np.ndarray) -> np.ndarray:
        """(N, 3) world positions, m -> (N, 3) location values."""
        return np.linalg.solve(self.a, (world_m / self.metres_per_unit - self.b).T).T


def bone_space(obj, bone_name: str, metres_per_unit: float) -> BoneSpace:
    m = np.array(obj.matrix_world, dtype=np.float64)
    rest = np.array(obj.data.bones[bone_name].matrix_local, dtype=np.float64)
    a = m[:3, :3] @ rest[:3, :3]
    b = m[:3, :3] @ rest[:3, 3] + m[:3, 3]
    scale = float(np.max(np.abs(a))) or 1.0
    if abs(np.linalg.det(a / scale)) < 1e-9:
        raise RigError(
            f"{obj.name}: the armature's transform is not invertible (zero scale), so its "
            "bones have no world-space motion to clean"
        )
    return BoneSpace(a, b, metres_per_unit)


def skeleton_size(obj) -> float:
    """Largest extent of the rest skeleton in world space, Blender units."""
    m = np.array(obj.matrix_world, dtype=np.float64)
    pts = []
    for bone in obj.data.bones:
        pts.append(bone.head_local)
        pts.append(bone.tail_local)
    p = np.array(pts, dtype=np.float64) @ m[:3, :3].T + m[:3, 3]
    return float(np.max(p.max(axis=0) - p.min(axis=0))) if len(p) else 0.0


def metres_per_unit(obj, scene, unit: str) -> tuple[float, str]:
    """Metres per Blender unit of this take, and a note saying how it was decided.

    ``unit``: 'AUTO', 'SCENE' or a key of :data:`UNIT_METRES`. Auto keeps the scene's unit
    scale when the skeleton is human-sized in it, and otherwise picks the take unit (times a
    power of ten, for imports scaled by 0.01 and the like) that makes it about 1.7 m.
    """
    scene_scale = float(scene.unit_settings.scale_length)
    if unit == "SCENE":
        return scene_scale, "scene units"
    try:
        return resolve_unit(unit, skeleton_size(obj), scene_scale, "scene units")
    except TakeError as exc:
        raise RigError(str(exc)) from None
