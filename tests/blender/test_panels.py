"""The sidebar panels and the redo panel draw without error (icons, properties, operators and
menus they name exist), before and after a clean; presets behave like Blender's own; every
label fits the sidebar at its default width."""

from __future__ import annotations

import blf
import pytest

from mocap_clean.blender import cleaning, compat, panels, properties, rig
from mocap_clean.core import Params
from mocap_clean.core.params import param_infos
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
            if name != panels.NOISE:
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
    # the presets menu's every name, beside its add / remove buttons
    labels += [(text, "half_button") for text in panels.PRESET_LABELS.values()]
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


def _redo_rows(idname: str, method: str = "robust") -> list[str]:
    """The labels the redo panel of operator ``idname`` draws."""
    mod, name = idname.split(".")
    rna = getattr(getattr(bpy.ops, mod), name).get_rna_type()
    log = []
    fake = type("O", (), {"layout": Recorder(log), "method": method, "bl_rna": rna})()
    getattr(bpy.types, rna.identifier).draw(fake, Ctx())
    return [x[1] for x in log]


def test_redo_panels_show_only_what_is_tweaked_after_a_clean(blank):
    # issue 17: the Clean Hip redo panel had 14 rows and covered a third of the Graph Editor
    # (and issue 17 §9's strength, Smoothing, in both)
    assert _redo_rows("mocap_clean.clean") == ["Min Pop mm", "Min Swap mm", "Smoothing"]
    assert _redo_rows("mocap_clean.clean", "wavelet_kalman") == ["Speed Limit", "Beta"]
    assert _redo_rows("mocap_clean.clean_bones") == ["Min Pop deg", "Smoothing", "Lock Feet"]
    # what the redo panel leaves out stays in the sidebar
    import_bvh()
    bpy.ops.mocap_clean.clean()
    side = {x[1] for x in draw_all("GRAPH_EDITOR") if x[0] == "prop"}
    assert {"Unit", "Frame Rate", "Bones", "Method", "Min Pop mm", "Min Pop deg"} <= side


def test_one_preset_control_named_after_the_preset(blank):
    # issue 17: a Presets menu and a Preset dropdown were stacked; the menu (with add /
    # remove) is the one, and it says which preset is in use
    s = bpy.context.scene.mocap_clean
    log = draw_all("GRAPH_EDITOR")
    assert [x for x in log if x[0] == "menu"] == [("menu", "MOCAP_CLEAN_MT_presets", "Default")]
    assert "Preset" not in {x[1] for x in log if x[0] == "prop"}
    path = f"{panels.__file__.rsplit('/', 1)[0]}/presets/Paper 2016.py"
    bpy.ops.script.execute_preset(filepath=path, menu_idname="MOCAP_CLEAN_MT_presets")
    assert properties.params_from(s) == Params.paper2016()
    menus = [x for x in draw_all("GRAPH_EDITOR") if x[0] == "menu"]
    assert menus == [("menu", "MOCAP_CLEAN_MT_presets", "Paper 2016")]
    # the menu offers the bundled presets (the paper's and the default), each file applying it
    listed = []
    fake = type(
        "M",
        (),
        {
            "layout": Recorder(listed),
            "bl_idname": "MOCAP_CLEAN_MT_presets",
            "preset_operator": bpy.types.MOCAP_CLEAN_MT_presets.preset_operator,
            "path_menu": bpy.types.Menu.path_menu,
        },
    )()
    bpy.types.MOCAP_CLEAN_MT_presets.draw(fake, Ctx())
    texts = [x[2] for x in listed if x[0] == "operator"]
    assert {"Default", "Paper 2016", "Classic Kalman"} <= set(texts), texts
    s.preset = "CUSTOM"
    assert panels.preset_menu_text(s) == "Custom"


def test_lengths_are_shown_in_mm_and_stored_in_metres(blank):
    s = bpy.context.scene.mocap_clean
    shown = {}
    for method in ("robust", "wavelet_kalman"):
        s.method, s.estimate_noise = method, False
        shown |= {
            name: True for name in panels._param_names(s, False) + panels._param_names(s, True)
        }
    rna = s.bl_rna.properties
    # every length of the parameter table is drawn through its mm property, none in metres
    lengths = [f.name for f, info in param_infos() if info.unit == "m"]
    assert lengths == ["noise_m", "pop_min_offset_m", "swap_min_offset_m", "kalman_noise_m"]
    for name in lengths:
        mm = name.removesuffix("_m") + "_mm"
        assert mm in shown and name not in shown
        assert rna[mm].name.endswith(" mm") and "(mm;" in rna[mm].description
    assert not [n for n in shown if rna[n].type == "FLOAT" and rna[n].unit == "LENGTH"]
    # the defaults as the table has them, x 1000
    assert rna["pop_min_offset_mm"].default == pytest.approx(5.0)
    assert rna["kalman_noise_mm"].default == pytest.approx(5.2)


@pytest.mark.skipif(
    not compat.UPDATE_CALLBACKS, reason="bpy 4.2 module: no property callbacks (they crash it)"
)
def test_mm_display_round_trips_to_the_si_value(blank):
    s = bpy.context.scene.mocap_clean
    s.pop_min_offset_mm = 5.0
    assert s.pop_min_offset_m == pytest.approx(0.005, rel=1e-7)
    s.pop_min_offset_mm = 7.5  # an edit: the preset turns Custom, the core gets 7.5 mm in m
    assert s.preset == "CUSTOM"
    assert properties.params_from(s) == Params(pop_min_offset_m=0.0075)
    s.swap_min_offset_m = 0.012  # the reverse: the SI value shown in mm
    assert s.swap_min_offset_mm == pytest.approx(12.0, rel=1e-6)
    s.estimate_noise, s.noise_mm = False, 1.25
    assert properties.params_from(s).noise_m == 0.00125
    s.kalman_noise_mm = 3.0
    assert s.kalman_noise_m == pytest.approx(0.003, rel=1e-7)
    # a preset writes the SI values, the mm follow
    s.preset = "DEFAULT"
    assert s.pop_min_offset_mm == pytest.approx(5.0, rel=1e-6)
    assert s.swap_min_offset_mm == pytest.approx(10.0, rel=1e-6)


@pytest.mark.parametrize(
    ("given", "expected_m"),
    [
        ({}, 0.005),  # the preset's
        ({"pop_min_offset_mm": 80.0}, 0.08),  # a script's keyword in mm (was ignored: 5 mm)
        ({"pop_min_offset_m": 0.07}, 0.07),  # in SI as before
        ({"swap_min_offset_mm": 25.0}, 0.005),  # another length in mm leaves this one
    ],
)
def test_operator_takes_lengths_given_in_mm(blank, monkeypatch, given, expected_m):
    seen = []

    def fake_clean(obj, scene, params, *args, **kw):
        seen.append(params)
        raise rig.RigError("stop here")  # only the settings the clean would run with matter

    import_bvh()
    monkeypatch.setattr(cleaning, "clean_armature", fake_clean)
    with pytest.raises(RuntimeError, match="stop here"):
        bpy.ops.mocap_clean.clean(**given)
    (params,) = seen
    assert params.pop_min_offset_m == pytest.approx(expected_m, rel=1e-6)
    if "swap_min_offset_mm" in given:
        assert params.swap_min_offset_m == pytest.approx(0.025, rel=1e-6)
    assert (params == Params()) == (not given)
