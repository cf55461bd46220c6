"""The sidebar panels and the redo panel draw without error (icons, properties, operators and
menus they name exist), before and after a clean; presets behave like Blender's own; every
label fits the sidebar at its default width."""

from __future__ import annotations

import blf
import pytest

from mocap_clean.blender import compat, panels, properties
from mocap_clean.core import Params
from tests.blender.conftest import bpy, import_bvh
from tests.ui_layout import slot_px

ICONS = set(bpy.types.UILayout.bl_rna.functions["prop"].parameters["icon"].enum_items.keys())
#: The Graph Editor sidebar's default width at UI scale 1, px (Blender 4.3 in a 1600x900
#: window, as the real-binary UI test sees it).
DEFAULT_SIDEBAR_PX = 246


class Recorder:
    """A stand-in for UILayout that checks every call against the RNA."""

    def __init__(self, log):
        self.log = log
        self.use_property_split = False
        self.use_property_decorate = True
        self.enabled = True
        self.scale_y = 1.0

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
        self.log.append(("prop", data.bl_rna.properties[name].name))

    def operator(self, idname, text=None, icon="NONE", **kw):
        mod, op = idname.split(".")
        getattr(getattr(bpy.ops, mod), op).get_rna_type()
        self._icon(icon)
        self.log.append(("operator", idname, text))
        return type("Props", (), {})()

    def menu(self, idname, text="", icon="NONE", **kw):
        assert hasattr(bpy.types, idname), idname
        self.log.append(("menu", idname, text))


class Ctx:
    def __init__(self):
        self.scene = bpy.context.scene
        self.active_object = bpy.context.active_object
        self.preferences = bpy.context.preferences
        self.region = None


def draw_all(space: str) -> list:
    """Draw every panel of the tab (those whose poll passes), return the log."""
    log = []
    for cls in panels.CLASSES:
        if cls.bl_space_type != space:
            continue
        if hasattr(cls, "poll") and not cls.poll(Ctx()):
            continue
        fake = (
            type("P", (), {"layout": Recorder(log), "advanced": cls.advanced})
            if hasattr(cls, "advanced")
            else type("P", (), {"layout": Recorder(log)})
        )
        cls.draw(fake(), Ctx())
    return log


@pytest.mark.parametrize("space", ["GRAPH_EDITOR", "VIEW_3D"])
def test_panels_draw(blank, space):
    log = draw_all(space)
    assert ("label", "Select an armature") in log
    import_bvh()
    bpy.ops.mocap_clean.clean()
    log = draw_all(space)
    ops = {x[1] for x in log if x[0] == "operator"}
    assert {
        "mocap_clean.clean",
        "mocap_clean.revert",
        "mocap_clean.toggle_raw",
        "mocap_clean.ghost_raw",
        "mocap_clean.preset_add",
        "mocap_clean.previous_repair",
        "mocap_clean.next_repair",
    } <= ops
    assert any(x[0] == "label" and x[1].startswith("Noise:") for x in log)
    assert ("operator", "mocap_clean.toggle_raw", "Show Raw") in log
    bpy.ops.mocap_clean.toggle_raw()
    assert ("operator", "mocap_clean.toggle_raw", "Show Clean") in draw_all(space)
    for method in ("robust", "wavelet_kalman"):
        bpy.context.scene.mocap_clean.method = method
        names = {x[1] for x in draw_all(space) if x[0] == "prop"}
        for name in (*panels.PARAMETERS[method][0], *panels.PARAMETERS[method][1]):
            if name != "noise_m":
                assert properties.MOCAP_CLEAN_PG_settings.bl_rna.properties[name].name in names


def test_drawn_labels_lists_what_the_panels_draw(blank):
    import_bvh()
    bpy.ops.mocap_clean.clean()
    ctx = Ctx()
    listed = {text for text, _ in panels.drawn_labels(ctx)}
    for method in ("robust", "wavelet_kalman"):
        bpy.context.scene.mocap_clean.method = method
        listed |= {text for text, _ in panels.drawn_labels(ctx)}
        for entry in draw_all("GRAPH_EDITOR"):
            text = entry[2] if entry[0] in ("operator", "menu") else entry[1]
            if text:  # icon-only buttons have no text
                assert text in listed, entry


def too_wide(labels, width: float) -> dict:
    blf.size(0, 11)
    return {
        (text, slot): blf.dimensions(0, text)[0]
        for text, slot in labels
        if blf.dimensions(0, text)[0] > slot_px(slot, width)
    }


def test_labels_fit_the_default_sidebar(blank):
    obj = import_bvh()
    bpy.ops.mocap_clean.clean()
    obj.mocap_clean.unit_note = "auto: CMU units (5.644 cm) (skeleton 30.58 units, 1.73 m)"
    labels = []
    for method in ("robust", "wavelet_kalman"):
        bpy.context.scene.mocap_clean.method = method
        bpy.context.scene.mocap_clean.estimate_noise = False
        labels += panels.drawn_labels(Ctx())
    assert not too_wide(labels, DEFAULT_SIDEBAR_PX)
    # the check can fail: the labels of the previous release did not fit
    old = [("Adapt Window", "split_label"), ("Toggle Raw / Clean", "half_button")]
    assert set(too_wide(old, DEFAULT_SIDEBAR_PX)) == set(old)


@pytest.mark.skipif(
    not compat.UPDATE_CALLBACKS, reason="bpy 4.2 module: no update callbacks (they crash it)"
)
def test_presets_switch_to_custom_when_a_value_is_edited(blank):
    s = bpy.context.scene.mocap_clean
    assert s.preset == "DEFAULT" and properties.params_from(s) == Params()
    s.pop_min_offset_m = 0.008
    assert s.preset == "CUSTOM"
    assert properties.params_from(s) == Params(pop_min_offset_m=0.008)
    s.preset = "PAPER2016"  # choosing a preset shows its values
    assert s.method == "wavelet_kalman" and s.preset == "PAPER2016"
    assert properties.params_from(s) == Params.paper2016()
    s.preset = "CUSTOM"
    assert properties.params_from(s) == Params.paper2016()
    s.preset = "DEFAULT"
    assert s.method == "robust" and s.pop_min_offset_m == pytest.approx(0.005)
    s.outlier_false_alarm = "1e-09"
    assert s.preset == "CUSTOM" and properties.params_from(s).outlier_false_alarm == 1e-9


def test_false_alarm_is_shown_in_decades():
    assert properties.false_alarm_item(1e-7) == "1e-07"
    assert properties.false_alarm_item(3e-7) == "1e-07"
    assert properties.false_alarm_item(4e-7) == "1e-06"
    assert [float(i[0]) for i in properties.FALSE_ALARM_ITEMS][:2] == [1e-2, 1e-3]
    names = {i[1] for i in properties.FALSE_ALARM_ITEMS}
    assert "1e-7" in names and not [n for n in names if "0.0000" in n]


def test_bundled_preset_files_apply_without_turning_custom(blank):
    for name, want, params in (
        ("Paper 2016", "PAPER2016", Params.paper2016()),
        ("Default", "DEFAULT", Params()),
    ):
        path = f"{panels.__file__.rsplit('/', 1)[0]}/presets/{name}.py"
        bpy.ops.script.execute_preset(filepath=path, menu_idname="MOCAP_CLEAN_MT_presets")
        s = bpy.context.scene.mocap_clean
        assert s.preset == want and properties.params_from(s) == params


def test_redo_panel_draws(blank):
    import_bvh()
    bpy.ops.mocap_clean.clean()
    op_cls = bpy.types.MOCAP_CLEAN_OT_clean
    props = bpy.context.scene.mocap_clean  # same properties as the operator's
    for method in ("robust", "wavelet_kalman"):
        log = []
        fake = type("O", (), {"layout": Recorder(log)})()
        for name in props.bl_rna.properties.keys():
            if name != "rna_type":
                setattr(fake, name, getattr(props, name))
        fake.method = method
        fake.bl_rna = bpy.ops.mocap_clean.clean.get_rna_type()
        op_cls.draw(fake, Ctx())
        drawn = {x[1] for x in log if x[0] == "prop"}
        assert "Preset" in drawn and "Method" in drawn
        assert ("Beta" in drawn) == (method == "wavelet_kalman")
        assert ("label", panels.CUSTOM_HINT) in log
