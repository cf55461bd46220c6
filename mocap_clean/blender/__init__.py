"""Blender side of mocap_clean: the only package that imports ``bpy``."""

from __future__ import annotations

import atexit

import bpy

from .. import cli
from . import (
    batch,  # noqa: F401  (registers the batch command's FBX/.blend cleaner)
    operators,
    panels,
    properties,
    repairs,
    view,
)

_CLASSES = (*operators.CLASSES, *repairs.CLASSES, *panels.CLASSES)
_cli_handle = None


def _blender_command(argv: list[str]) -> int:
    """The batch command inside this Blender binary (the batch never imports bpy: it is told
    which binary it runs in)."""
    return cli.blender_command(argv, bpy.app.binary_path)


def register() -> None:
    global _cli_handle
    properties.register()
    for cls in _CLASSES:
        bpy.utils.register_class(cls)
    view.register()  # ghosts follow the curves on show
    # blender --background --command mocap_clean ...
    _cli_handle = bpy.utils.register_cli_command("mocap_clean", _blender_command)
    if not bpy.app.binary_path:
        # the bpy *module* 4.2 crashes at interpreter exit while Python classes or CLI
        # commands are still registered (Blender itself unregisters add-ons on quit)
        atexit.register(unregister)


def unregister() -> None:
    global _cli_handle
    atexit.unregister(unregister)
    if _cli_handle is not None:
        bpy.utils.unregister_cli_command(_cli_handle)
        _cli_handle = None
    view.unregister()
    for cls in reversed(_CLASSES):
        bpy.utils.unregister_class(cls)
    properties.unregister()
