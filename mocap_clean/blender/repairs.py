"""Previous / Next Repair: move the scene's current frame to the repairs of the bones on show.

Each clean keeps its repairs on the take's state (``obj.mocap_clean.repairs``: bone, kind,
first and stop scene frame, largest correction; :func:`.cleaning.store_repairs`). The bones on
show are those whose curves the Graph Editor shows: the selected bones with a visible (not
hidden) curve, as "Only Show Selected" shows them; without one, every bone with repairs. The
buttons step through the first frames of their repairs, like Blender's own Jump to Keyframe
(no wrap-around: at the last one they say so).

The operators' ``bl_idname`` s are public API: ``mocap_clean.next_repair``,
``mocap_clean.previous_repair``.
"""

from __future__ import annotations

import math

import bpy

from . import compat, rig

_EPS = 1e-4  # frames: a repair on the current frame is not the next one


def bones_on_show(obj) -> list[str]:
    """The bones whose repairs the buttons step through (the module docstring)."""
    container = compat.fcurve_container(obj)
    repaired = {r.bone for r in obj.mocap_clean.repairs}
    shown = set()
    if container is not None:
        for fc in container.fcurves:
            bone = rig.bone_of_path(fc.data_path)  # None: not a bone's (a contact curve)
            if bone is None or fc.hide or bone not in obj.pose.bones:
                continue
            if compat.bone_selected(obj, bone):
                shown.add(bone)
    on_show = sorted(shown & repaired)
    return on_show if on_show else sorted(repaired)


def repair_stops(obj, bones) -> list[tuple[float, list[str], float, str]]:
    """(scene frame, bones, largest correction, unit) of each frame a repair of ``bones``
    starts on, in frame order (the bones repaired there together; the largest correction of
    them, in mm or degrees - the unit of the largest)."""
    at: dict[float, list] = {}
    for r in obj.mocap_clean.repairs:
        if r.bone in bones:
            at.setdefault(round(r.frame, 3), []).append(r)
    out = []
    for frame in sorted(at):
        items = at[frame]
        worst = max(items, key=lambda r: r.size)
        names = list(dict.fromkeys(f"{r.bone} {r.kind}" for r in items))
        out.append((frame, names, worst.size, worst.unit))
    return out


def _go(scene, frame: float) -> None:
    whole = math.floor(frame)
    scene.frame_set(int(whole), subframe=float(frame - whole))


def _describe(frame: float, names: list[str], size: float, unit: str, k: int, n: int) -> str:
    who = ", ".join(names[:4]) + (f" and {len(names) - 4} more" if len(names) > 4 else "")
    return f"repair {k} of {n}: frame {frame:g}, {who} ({size:.1f} {unit})"


class _Step:
    bl_options = {"REGISTER"}
    direction = 1

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        if obj is not None and obj.type == "ARMATURE" and len(obj.mocap_clean.repairs):
            return True
        cls.poll_message_set("no repair to go to: clean a take first (its repairs are kept)")
        return False

    def execute(self, context):
        obj = context.active_object
        scene = context.scene
        bones = bones_on_show(obj)
        stops = repair_stops(obj, bones)
        now = scene.frame_current + scene.frame_subframe
        if self.direction > 0:
            ahead = [i for i, s in enumerate(stops) if s[0] > now + _EPS]
            index = ahead[0] if ahead else None
        else:
            behind = [i for i, s in enumerate(stops) if s[0] < now - _EPS]
            index = behind[-1] if behind else None
        who = ", ".join(bones[:4]) + (f" and {len(bones) - 4} more" if len(bones) > 4 else "")
        if index is None:
            where = "after" if self.direction > 0 else "before"
            self.report({"INFO"}, f"no repair of {who} {where} frame {now:g}")
            return {"CANCELLED"}
        frame, names, size, unit = stops[index]
        _go(scene, frame)
        self.report({"INFO"}, _describe(frame, names, size, unit, index + 1, len(stops)))
        return {"FINISHED"}


class MOCAP_CLEAN_OT_next_repair(_Step, bpy.types.Operator):
    """Go to the next frame the last clean repaired on the bones on show (the selected
    bones whose curves the Graph Editor shows; none: every repaired bone)"""

    bl_idname = "mocap_clean.next_repair"
    bl_label = "Next Repair"
    direction = 1


class MOCAP_CLEAN_OT_previous_repair(_Step, bpy.types.Operator):
    """Go to the previous frame the last clean repaired on the bones on show (the selected
    bones whose curves the Graph Editor shows; none: every repaired bone)"""

    bl_idname = "mocap_clean.previous_repair"
    bl_label = "Previous Repair"
    direction = -1


CLASSES = (MOCAP_CLEAN_OT_next_repair, MOCAP_CLEAN_OT_previous_repair)
