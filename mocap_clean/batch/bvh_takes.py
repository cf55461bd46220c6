"""BVH in, BVH out, without Blender: only the hip position numbers change."""

from __future__ import annotations

import os

import numpy as np

from ..core import Params, clean_many
from ..take.bvh import read_bvh, write_bvh
from ..take.pipeline import choose_bones, resolve_unit
from .report import fill_entry


def _hip_joints(bvh, requested: list[str], owner: str) -> list[int]:
    """Indices of the joints to clean (the rule: :func:`take.pipeline.choose_bones`)."""
    names = [j.name for j in bvh.joints]
    chosen = choose_bones(
        names,
        [j.parent < 0 for j in bvh.joints],
        [bvh.position_columns(i) is not None for i in range(len(names))],
        requested,
        owner,
        kind="joint",
        what="X/Y/Z position channels",
    )
    return [names.index(b) for b in chosen]


def clean_bvh_take(src: str, tmp: str, params: Params, unit: str, bones: list[str], entry: dict):
    bvh = read_bvh(src)
    entry["warnings"] += bvh.warnings
    joints = _hip_joints(bvh, bones, os.path.basename(src))
    m_per_unit, note = resolve_unit(unit, bvh.skeleton_size(), 1.0, "m")
    entry["unit"] = note
    entry["timing"] = f"frame time {bvh.frame_time:g} s"
    cols = [bvh.position_columns(i) for i in joints]
    world = np.stack([bvh.data[:, c] * m_per_unit for c in cols])
    out = clean_many(world, bvh.fps, params)
    write_bvh(
        bvh,
        {
            c: out.position[k, :, a] / m_per_unit
            for k, cc in enumerate(cols)
            for a, c in enumerate(cc)
        },
        tmp,
    )
    fill_entry(entry, [bvh.joints[i].name for i in joints], out.report)
    return [
        (bvh.joints[i].name, world[k], out.position[k], out.acceleration[k], bvh.fps)
        for k, i in enumerate(joints)
    ]
