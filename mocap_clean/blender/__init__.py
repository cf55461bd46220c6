"""Blender side of mocap_clean: the only package that imports ``bpy``."""

from __future__ import annotations

import bpy

from . import operators, panels, preferences, properties

_CLASSES = (*preferences.CLASSES, *operators.CLASSES, *panels.CLASSES)


def register() -> None:
    properties.register()
    for cls in _CLASSES:
        bpy.utils.register_class(cls)


def unregister() -> None:
    for cls in reversed(_CLASSES):
        bpy.utils.unregister_class(cls)
    properties.unregister()
