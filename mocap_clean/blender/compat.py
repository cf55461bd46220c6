"""Every difference between the supported Blender versions, in one place.

Blender 4.2/4.3 keep F-curves on the Action (``action.fcurves``). From 4.4 actions are
slotted: the F-curves of an object live in the channelbag of its slot, in a strip of a layer,
and ``Action.fcurves`` is gone in 5.0. Everything else in the add-on asks this module for "the
F-curve container of this object in this action" and never touches either API directly.
"""

from __future__ import annotations

import bpy

#: True on Blender 4.4+ (slotted actions). RNA properties are not class attributes, so test
#: the RNA definition rather than ``hasattr``.
HAS_SLOTS = "slots" in bpy.types.Action.bl_rna.properties

#: RNA enum values used with foreach_set (values, not item indices).
LINEAR = bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items["LINEAR"].value
BEZIER = bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items["BEZIER"].value
HANDLE_ALIGNED = (
    bpy.types.Keyframe.bl_rna.properties["handle_left_type"].enum_items["ALIGNED"].value
)


def assigned_action(id_data: bpy.types.ID) -> bpy.types.Action | None:
    adt = id_data.animation_data
    return adt.action if adt is not None else None


def fcurve_container(id_data: bpy.types.ID, action: bpy.types.Action | None = None):
    """The object's F-curve container in ``action`` (default: its assigned action).

    Returns the Action itself on 4.2/4.3 and the slot's channelbag on 4.4+ (both have
    ``.fcurves`` and ``.groups``), or None if there is none.
    """
    adt = id_data.animation_data
    if adt is None:
        return None
    action = action if action is not None else adt.action
    if action is None:
        return None
    if not HAS_SLOTS:
        return action
    slot = _slot_for(id_data, action)
    if slot is None:
        return None
    for layer in action.layers:
        for strip in layer.strips:
            bag = strip.channelbag(slot)
            if bag is not None:
                return bag
    return None


def _slot_for(id_data: bpy.types.ID, action: bpy.types.Action):
    """The slot of ``action`` that animates ``id_data``: the assigned one, or in a copy of
    the assigned action the slot with the same identifier, or the first suitable one."""
    adt = id_data.animation_data
    current = adt.action_slot if adt is not None else None
    if current is not None and adt.action == action:
        return current
    wanted = current.identifier if current is not None else adt.last_slot_identifier
    for slot in action.slots:
        if slot.identifier == wanted:
            return slot
    for slot in action.slots:
        if slot.target_id_type in (id_data.id_type, "UNSPECIFIED"):
            return slot
    return None


def assign_action(id_data: bpy.types.ID, action: bpy.types.Action) -> None:
    """Assign ``action`` to ``id_data``, keeping the equivalent slot on slotted versions."""
    adt = id_data.animation_data or id_data.animation_data_create()
    slot = _slot_for(id_data, action) if HAS_SLOTS else None
    adt.action = action
    if HAS_SLOTS and slot is not None and adt.action_slot != slot:
        adt.action_slot = slot


def other_users(id_data: bpy.types.ID, action: bpy.types.Action) -> list[str]:
    """Names of the other objects that ``action`` animates through the same curves as
    ``id_data`` (on 4.4+ the same slot; before, any object it is assigned to)."""
    adt = id_data.animation_data
    slot = adt.action_slot if HAS_SLOTS and adt is not None else None
    out = []
    for other in bpy.data.objects:
        oadt = other.animation_data
        if other == id_data or oadt is None or oadt.action != action:
            continue
        if HAS_SLOTS and oadt.action_slot != slot:
            continue
        out.append(other.name)
    return out


def new_fcurve(container, data_path: str, index: int, group: str):
    """Create an F-curve in ``container`` grouped under ``group`` (bone name)."""
    if not HAS_SLOTS:
        grp = container.groups.get(group) or container.groups.new(group)
        return container.fcurves.new(data_path, index=index, action_group=grp.name)
    try:  # 5.0+
        return container.fcurves.new(data_path, index=index, group_name=group)
    except TypeError:  # 4.4/4.5: no group argument
        fc = container.fcurves.new(data_path, index=index)
        fc.group = container.groups.get(group) or container.groups.new(group)
        return fc


def action_is_editable(action: bpy.types.Action) -> bool:
    """False for linked (library) actions and non-editable overrides."""
    if action.library is not None:
        return False
    return bool(getattr(action, "is_editable", True))


#: Blender 5.0 moved the selection state of bones from ``Bone`` to ``PoseBone``.
_POSE_BONE_SELECT = "select" in bpy.types.PoseBone.bl_rna.properties


def select_bone(obj: bpy.types.Object, name: str, select: bool = True) -> None:
    """Select (or deselect) a bone of an armature object, as clicking it would."""
    if _POSE_BONE_SELECT:
        obj.pose.bones[name].select = select
    else:
        obj.data.bones[name].select = select


def bone_selected(obj: bpy.types.Object, name: str) -> bool:
    if _POSE_BONE_SELECT:
        return bool(obj.pose.bones[name].select)
    return bool(obj.data.bones[name].select)


#: The bpy *module* 4.2 (PyPI) crashes at interpreter exit once any property has had a Python
#: update callback, even after unregistering (exit code 139; the Blender 4.2 application does
#: not). There properties get no update callbacks: a window-less process edits nothing.
UPDATE_CALLBACKS = bpy.app.version >= (4, 3, 0) or bool(bpy.app.binary_path)


def update_callback(fn):
    """``fn`` as a property's ``update=``, or None where update callbacks crash (see above)."""
    return fn if UPDATE_CALLBACKS else None


def getset(get, set_) -> dict:
    """``get=`` / ``set=`` of a property, or none where they crash the process like update
    callbacks (the bpy 4.2 module, measured: exit code 139 once a getter has run)."""
    return {"get": get, "set": set_} if UPDATE_CALLBACKS else {}
