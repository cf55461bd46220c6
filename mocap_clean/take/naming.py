"""Which bones are hips: bone-name rules shared by the Blender side and the BVH batch path."""

from __future__ import annotations

import re

_HIP_WORDS = {"hips", "hip", "pelvis"}
_SIDE_WORDS = {"l", "r", "left", "right", "lt", "rt"}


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
