"""The sidebar panels and the redo panel draw without error (icons, properties, operators and
menus they name exist), before and after a clean."""

from __future__ import annotations

import pytest

from tests.blender.conftest import bpy, import_bvh

ICONS = set(bpy.types.UILayout.bl_rna.functions["prop"].parameters["icon"].enum_items.keys())


class Recorder:
    """A stand-in for UILayout that checks every call against the RNA."""

    def __init__(self, log):
        self.log = log
        self.use_property_split = False
        self.enabled = True

    def _icon(self, icon):
        assert icon in ICONS, icon

    def row(self, **kw):
        return Recorder(self.log)

    column = box = row

    def label(self, text="", icon="NONE"):
        self._icon(icon)
        self.log.append(("label", text))

    def prop(self, data, name, **kw):
        assert name in data.bl_rna.properties, name
        self._icon(kw.get("icon", "NONE"))
        self.log.append(("prop", name))

    def operator(self, idname, text=None, icon="NONE", **kw):
        mod, op = idname.split(".")
        getattr(getattr(bpy.ops, mod), op).get_rna_type()
        self._icon(icon)
        self.log.append(("operator", idname))
        return type("Props", (), {})()

    def menu(self, idname, text="", icon="NONE", **kw):
        assert hasattr(bpy.types, idname), idname
        self.log.append(("menu", idname))


class Ctx:
    def __init__(self):
        self.scene = bpy.context.scene
        self.active_object = bpy.context.active_object


@pytest.mark.parametrize("panel", ["MOCAP_CLEAN_PT_graph", "MOCAP_CLEAN_PT_view3d"])
def test_panel_draws(blank, panel):
    cls = getattr(bpy.types, panel)
    log = []
    fake = type("P", (), {"layout": Recorder(log)})()
    cls.draw(fake, Ctx())
    assert ("label", "Select an armature") in log
    import_bvh()
    bpy.ops.mocap_clean.clean()
    log.clear()
    cls.draw(fake, Ctx())
    ops = {x[1] for x in log if x[0] == "operator"}
    assert {
        "mocap_clean.clean",
        "mocap_clean.revert",
        "mocap_clean.toggle_raw",
        "mocap_clean.ghost_raw",
        "mocap_clean.preset_add",
    } <= ops
    assert any(x[0] == "label" and x[1].startswith("Noise:") for x in log)
    for method in ("robust", "wavelet_kalman"):
        bpy.context.scene.mocap_clean.preset = "CUSTOM"
        bpy.context.scene.mocap_clean.method = method
        cls.draw(fake, Ctx())


def test_redo_panel_draws(blank):
    import_bvh()
    bpy.ops.mocap_clean.clean()
    op_cls = bpy.types.MOCAP_CLEAN_OT_clean
    log = []
    props = bpy.context.scene.mocap_clean  # same properties as the operator's
    fake = type("O", (), {"layout": Recorder(log), "preset": "CUSTOM"})()
    for name in props.bl_rna.properties.keys():
        if name != "rna_type":
            setattr(fake, name, getattr(props, name))
    # draw() reads properties from self: check them against the operator's properties
    fake.bl_rna = bpy.ops.mocap_clean.clean.get_rna_type()
    op_cls.draw(fake, Ctx())
    assert ("prop", "preset") in log and ("prop", "weak_tracking") in log
