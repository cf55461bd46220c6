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

import math
import re
from dataclasses import dataclass

import bpy
import numpy as np

#: Metres per file unit of the explicit take units.
UNIT_METRES = {
    "M": 1.0,
    "CM": 0.01,
    "MM": 0.001,
    "INCH": 0.0254,
    "CMU": 0.0254 / 0.45,  # CMU BVH conversions: 1 unit = 1/0.45 inch = 5.644 cm
}
UNIT_LABELS = {"M": "m", "CM": "cm", "MM": "mm", "INCH": "inch", "CMU": "CMU units (5.644 cm)"}
_HUMAN_M = 1.7
_PLAUSIBLE_M = (0.5, 2.6)

_HIP_WORDS = {"hips", "hip", "pelvis"}
_SIDE_WORDS = {"l", "r", "left", "right", "lt", "rt"}
_LOCATION = re.compile(r'^pose\.bones\["(.*)"\]\.location$')


class RigError(ValueError):
    """The armature cannot be cleaned; the message says why."""


def name_words(name: str) -> list[str]:
    """Lower-case words of a bone name: namespaces, separators and camelCase split."""
    name = name.replace("|", ":").split(":")[-1]
    name = re.sub(r"([a-z0-9])([A-Z])", r"\1 \2", name)
    name = re.sub(r"([A-Z]+)([A-Z][a-z])", r"\1 \2", name)
    return [w for w in re.split(r"[^A-Za-z0-9]+", name.lower()) if w]


def is_hip_name(name: str) -> bool:
    """``Hips``, ``hip``, ``pelvis``, ``mixamorig:Hips``, ``Bip01 Pelvis``, ``CC_Base_Hip``...

    Not ``LHipJoint``, ``LeftHip`` or ``pelvis_ctrl``: the name must end in a hip word and
    carry no side.
    """
    words = name_words(name)
    return bool(words) and words[-1] in _HIP_WORDS and not (_SIDE_WORDS & set(words))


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


def location_path(bone: str) -> str:
    return f'pose.bones["{bpy.utils.escape_identifier(bone)}"].location'


def choose_bones(obj, curves: dict[str, list], requested: list[str]) -> list[str]:
    """The bones to clean: ``requested``, or the root bones and hip-named bones with curves."""
    bones = obj.data.bones
    if requested:
        missing = [b for b in requested if b not in bones]
        if missing:
            raise RigError(f"{obj.name}: no bone named {', '.join(missing)}")
        bare = [b for b in requested if b not in curves]
        if bare:
            raise RigError(f"{obj.name}: bone {', '.join(bare)} has no location F-curves")
        return list(dict.fromkeys(requested))
    chosen = [
        b.name for b in bones if b.name in curves and (b.parent is None or is_hip_name(b.name))
    ]
    if not chosen:
        raise RigError(
            f"{obj.name}: no hip location curves (no root or hip/pelvis bone with animated "
            "location); name the bones to clean"
        )
    return chosen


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
    if unit in UNIT_METRES:
        return UNIT_METRES[unit], UNIT_LABELS[unit]
    if unit != "AUTO":
        raise RigError(f"unknown unit {unit!r}")
    size = skeleton_size(obj)
    if size <= 0 or not math.isfinite(size):
        return scene_scale, "scene units (no skeleton to measure)"
    if _PLAUSIBLE_M[0] <= size * scene_scale <= _PLAUSIBLE_M[1]:
        return scene_scale, f"scene units (skeleton {size * scene_scale:.2f} m)"
    best = None
    for power in (0, -1, 1, -2, 2, -3, 3):  # plain units first on ties (m x 1e-2 is cm)
        for key, factor in UNIT_METRES.items():
            f = factor * 10.0**power
            err = abs(math.log(size * f / _HUMAN_M))
            if best is None or err < best[0] - 1e-9:
                best = (err, f, key, power)
    _, f, key, power = best
    label = UNIT_LABELS[key] + (f" x 1e{power}" if power else "")
    return f, f"auto: {label} (skeleton {size:.4g} units, {size * f:.2f} m)"
