"""Which bones are hips: bone-name rules shared by the Blender side and the BVH batch path."""

from __future__ import annotations

import difflib
import re
from collections.abc import Sequence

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


def missing_names(owner: str, kind: str, missing: Sequence[str], names: Sequence[str]) -> str:
    """The message for ``missing`` names (asked for, not among ``names``): each quoted, the
    closest real names beside them, and the names there are ("no joint named 'Left Hip' (the
    closest: 'LeftHip') or 'Nope'; its 31 joints: 'Hips', ...")."""
    parts = []
    for name in missing:
        near = difflib.get_close_matches(name, list(names), n=2, cutoff=0.6)
        hint = f" (the closest: {', '.join(_quoted(n) for n in near)})" if near else ""
        parts.append(f"{_quoted(name)}{hint}")
    shown = ", ".join(_quoted(n) for n in list(names)[:8]) + (", ..." if len(names) > 8 else "")
    return (
        f"{owner}: no {kind} named {' or '.join(parts)}; its {len(names)} {kind}s: {shown} "
        "(names are matched exactly, case included)"
    )


def _quoted(name: str) -> str:
    # quotes, not repr: a name is printed as the rest of the message prints text
    return f"'{name}'"
