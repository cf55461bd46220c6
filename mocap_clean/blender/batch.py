"""The batch command's Blender path: import a take, clean its armatures, export it.

Used for FBX and .blend takes (and BVH takes written as FBX or .blend). Each take starts from
an empty scene.
"""

from __future__ import annotations

import os

import bpy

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
