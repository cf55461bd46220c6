"""Add-on preferences."""

from __future__ import annotations

import bpy
from bpy.props import EnumProperty

from .properties import UNIT_ITEMS

# the extension's top package ("bl_ext.<repo>.mocap_clean" when installed)
ADDON_ID = __package__.rsplit(".", 1)[0]


class MOCAP_CLEAN_AP_preferences(bpy.types.AddonPreferences):
    bl_idname = ADDON_ID

    default_unit: EnumProperty(
        name="Batch Take Unit",
        items=[i for i in UNIT_ITEMS if i[0] != "SCENE"],
        default="AUTO",
        description="Take unit for batch runs (blender --command mocap_clean) without --unit",
    )

    def draw(self, context):
        self.layout.prop(self, "default_unit")


def preferences():
    """The preferences, or None when the package was registered without the add-on system."""
    addon = bpy.context.preferences.addons.get(ADDON_ID)
    return addon.preferences if addon is not None else None


CLASSES = (MOCAP_CLEAN_AP_preferences,)
