"""The batch command's Blender path: import a take, clean its armatures, export it.

Used for FBX and .blend takes (and BVH takes written as FBX or .blend). Each take starts from
an empty scene.
"""

from __future__ import annotations

import os

import bpy

from ..batch import jobs
from ..core import Params
from . import cleaning
from .rig import RigError


def _ensure_registered() -> None:
    if not hasattr(bpy.types.Object, "mocap_clean"):
        from . import register

        register()


def _reset() -> None:
    bpy.ops.wm.read_homefile(use_empty=True)
    _ensure_registered()


def _import(path: str) -> None:
    ext = os.path.splitext(path)[1].lower()
    if ext == ".blend":
        bpy.ops.wm.open_mainfile(filepath=path)
        _ensure_registered()
    elif ext == ".fbx":
        bpy.ops.import_scene.fbx(filepath=path)
    elif ext == ".bvh":
        bpy.ops.import_anim.bvh(filepath=path, update_scene_fps=True, update_scene_duration=True)
    else:
        raise RigError(f"cannot import {ext} files")


def _export(path: str, fmt: str, armatures) -> None:
    if fmt == "blend":
        bpy.ops.wm.save_as_mainfile(filepath=path, copy=True, check_existing=False)
        return
    bpy.ops.object.select_all(action="DESELECT")
    for obj in armatures:
        obj.select_set(True)
    bpy.context.view_layer.objects.active = armatures[0]
    if fmt == "fbx":
        bpy.ops.export_scene.fbx(
            filepath=path,
            use_selection=True,
            object_types={"ARMATURE"},
            bake_anim_simplify_factor=0.0,
            add_leaf_bones=False,
        )
    elif fmt == "bvh":
        scene = bpy.context.scene
        bpy.ops.export_anim.bvh(
            filepath=path, frame_start=scene.frame_start, frame_end=scene.frame_end
        )
    else:
        raise RigError(f"cannot write {fmt} files")


def clean_file(src: str, dst: str, fmt: str, params: Params, unit: str, bones) -> list:
    """Clean every animated armature of ``src`` and write the take to ``dst`` as ``fmt``.

    Returns the per-armature :class:`cleaning.ObjectResult` list.
    """
    _reset()
    _import(src)
    scene = bpy.context.scene
    armatures = [
        o
        for o in scene.objects
        if o.type == "ARMATURE" and o.animation_data is not None and o.animation_data.action
    ]
    if not armatures:
        raise RigError("no armature with animation in the file")
    results = [cleaning.clean_armature(o, scene, params, unit, bones) for o in armatures]
    if fmt == "bvh" and len(armatures) > 1:
        raise RigError("BVH holds one skeleton: this file has several armatures")
    # frame range of the take for exporters that use it
    _export(dst, fmt, armatures)
    return results


def clean_take(src: str, tmp: str, fmt: str, params: Params, unit: str, bones):
    """The batch command's Blender cleaner (registered below): clean ``src`` into ``tmp``.

    Returns (bone names, reports, plot tracks, unit note, timing note); bones are named
    ``armature:bone`` when the file holds several armatures.
    """
    results = clean_file(src, tmp, fmt, params, {"auto": "AUTO"}.get(unit, unit.upper()), bones)
    names, reports, tracks = [], [], []
    for res in results:
        for b in res.bones:
            names.append(f"{res.name}:{b.bone}" if len(results) > 1 else b.bone)
            reports.append(b.report)
            tracks.append((b.bone, b.raw_world, b.clean_world, b.clean_acc, b.report.fps))
    unit_note = "; ".join(dict.fromkeys(r.unit_note for r in results))
    timing_note = "; ".join(dict.fromkeys(r.timing_note for r in results))
    return names, reports, tracks, unit_note, timing_note


jobs.register_blender_cleaner(clean_take)
