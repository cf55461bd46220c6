"""The panel as a person sees it: a real Blender 4.3.2 window under Xvfb (1600x900), the zip
installed, a noisy take imported, Clean / Ghost Raw / Toggle / Clean Bones (Whole Body)
pressed in the Graph Editor's sidebar, and the X screen grabbed after each step.

Set MOCAP_CLEAN_SCREENSHOTS=DIR (``make screenshots``) to keep the screenshots there.
"""

from __future__ import annotations

import json
import os
import re
import shutil

import numpy as np
import pytest

from mocap_clean.take.bvh import read_bvh, write_bvh
from tests.ui_layout import slot_px

from .conftest import ROOT

WIDTH, HEIGHT = 1600, 900
CMU_M = 0.0254 / 0.45  # metres per unit of the CMU BVH conversion
#: The screenshots docs/panel.md and the README show.
KEEP = (
    "01_panel",
    "02_cleaned",
    "05_ghost_zoom",
    "07_arm_ghost",
    "08_contacts",
    "09_raw_edited",
    "11_panel_units",
    "12_repairs",
    "17_range",
    "13_wound_ghost_zoom",
    "16_whole_take_curves_only",
)
ARM = "LeftElbow"  # its rotation gets noise and a pop: Clean Bones, the arm curve on screen


def noisy_take(path) -> None:
    """131_01 with 5 mm noise and three 40-60 mm pops on the hip, 1 degree noise and a 35-degree
    pop on the left elbow: what cleaning is for."""
    bvh = read_bvh(str(ROOT / "sample_bvh" / "131_01.bvh"))
    rng = np.random.default_rng(2016)
    cols = bvh.position_columns(0)
    hip = bvh.data[:, cols].copy()
    hip += rng.normal(0.0, 0.005 / CMU_M, hip.shape)
    for frame, mm in ((250, 60.0), (520, 45.0), (760, 50.0)):
        hip[frame] += (mm / 1000 / CMU_M) * np.array([0.6, 0.64, -0.48])
    arm = next(j for j in bvh.joints if j.name == ARM)
    rot = [arm.first_column + k for k, c in enumerate(arm.channels) if c.endswith("rotation")]
    elbow = bvh.data[:, rot] + rng.normal(0.0, 1.0, (len(bvh.data), 3))  # degrees
    elbow[400:402] += 35.0 * np.array([0.6, -0.6, 0.5])  # a two-frame solver glitch
    columns = {c: hip[:, i] for i, c in enumerate(cols)}
    columns.update({c: elbow[:, i] for i, c in enumerate(rot)})
    write_bvh(bvh, columns, path)


def _png_stats(path) -> tuple[int, float]:
    """(distinct colours, mean brightness 0-255) of a PNG, by ImageMagick in the chroot's
    absence: decoded here with matplotlib (a test dependency)."""
    import matplotlib.image as mpimg

    img = mpimg.imread(str(path))[..., :3]
    flat = (img.reshape(-1, 3) * 255).astype(np.uint8)
    colours = len(np.unique(flat.view([("r", "u1"), ("g", "u1"), ("b", "u1")])))
    return colours, float(flat.mean())


def _region_pixels(path, box) -> np.ndarray:
    import matplotlib.image as mpimg

    img = mpimg.imread(str(path))[..., :3]
    x0, y0, x1, y1 = box
    return img[y0:y1, x0:x1]


@pytest.fixture(scope="module")
def session(debian, installed):
    work = f"{debian.work}/ui"
    debian.host(work).mkdir(parents=True, exist_ok=True)
    noisy_take(debian.host(work + "/noisy_131_01.bvh"))
    script = debian.put(ROOT / "tests" / "real_blender" / "ui_session.py", work + "/ui_session.py")
    # the splash screen covers the middle of the window: off in this home's preferences
    pref = debian.run(
        "blender", "-b", "--python-expr",
        "import bpy; bpy.context.preferences.view.show_splash = False; "
        "bpy.ops.wm.save_userpref()",
    )  # fmt: skip
    assert pref.returncode == 0, pref.stdout + pref.stderr
    res = debian.run(
        "xvfb-run", "-a", "-s", f"-screen 0 {WIDTH}x{HEIGHT}x24",
        # event simulation: steps press keys as a person would (Esc, F3 search, Enter)
        "blender", "-noaudio", "--enable-event-simulate", "--python", script, "--",
        work + "/noisy_131_01.bvh", work,
        timeout=600,
    )  # fmt: skip
    found_path = debian.host(work + "/found.json")
    assert found_path.is_file(), res.stdout[-4000:] + res.stderr[-4000:]
    found = json.loads(found_path.read_text())
    keep = os.environ.get("MOCAP_CLEAN_SCREENSHOTS")
    if keep:
        dest = ROOT / keep
        dest.mkdir(parents=True, exist_ok=True)
        for name in KEEP:
            shutil.copy2(debian.host(f"{work}/{name}.png"), dest / f"{name}.png")
    return found, lambda name: debian.host(f"{work}/{name}.png"), res


def test_ui_runs_without_errors(session):
    found, _, res = session
    assert found["errors"] == [], found["errors"]
    assert found["steps"] == [
        "01_panel",
        "02_cleaned",
        "03_ghost",
        "05_ghost_zoom",
        "06_zoom_no_ghost",
        "04_showing_raw",
        "10_whole_body_progress",
        "07_arm_ghost",
        "08_contacts",
        "09_raw_edited",
        "11_panel_units",
        "12_repairs",
        "17_range",
        "13_wound_ghost_zoom",
        "14_wound_no_ghost",
        "15_whole_take_keys",
        "16_whole_take_curves_only",
    ]
    assert found["clean"] == ["FINISHED"] and found["ghost"] == ["FINISHED"]
    assert found["toggle"] == ["FINISHED"] and found["showing_raw"] is True
    assert found["raw_action"] == "noisy_131_01.raw" and found["report_bones"] == ["Hips"]


def test_ui_sidebar_shows_the_tab_and_labels_fit(session):
    found, _, _ = session
    assert found["tab"] == "Mocap Clean"
    assert len(found["label_widths"]) > 30, "the panel drew few labels"
    # at the default sidebar width, a text wider than its slot is cut off with an ellipsis
    width, scale = found["sidebar_width"], found["ui_scale"]
    too_wide = [
        (text, slot, round(px))
        for text, slot, px in found["label_widths"]
        if px > slot_px(slot, width, scale)
    ]
    assert not too_wide, f"texts too wide for a {width} px sidebar: {too_wide}"


def test_ui_cleaned_hip_curves_are_shown(session):
    found, _, _ = session
    hips = [f'pose.bones["Hips"].location[{i}]' for i in range(3)]
    # an imported armature in Object mode: Only Show Selected hides bone curves; after Clean
    # the hip curves are shown (and selected) so the result is on screen
    assert set(hips) <= set(found["visible_after_clean"]), found["visible_after_clean"]
    assert set(found["selected_after_clean"]) == set(hips), found["selected_after_clean"]


def test_ui_screenshots_are_not_blank_and_the_ghost_is_drawn(session):
    found, png, _ = session
    for name in found["steps"]:
        colours, brightness = _png_stats(png(name))
        assert colours > 200 and 10 < brightness < 245, (name, colours, brightness)
    assert found["has_ghost_curves"] is True and found["ghost_clear"] == ["FINISHED"]
    assert found["has_ghost_after_clear"] is False
    # the same zoomed view with and without the ghost: the ghost's pixels are neutral grey,
    # unlike the cleaned X curve (red), so the two can be told apart
    x, y, w, h = found["graph_region"]  # Blender's origin is the window's bottom left
    box = (x, HEIGHT - (y + h), x + w, HEIGHT - y)
    with_ghost = _region_pixels(png("05_ghost_zoom"), box)
    without = _region_pixels(png("06_zoom_no_ghost"), box)
    changed = np.any(np.abs(with_ghost - without) > 0.1, axis=-1)
    assert changed.mean() > 0.003, changed.mean()
    ghost = with_ghost[changed]
    grey = (ghost.max(axis=-1) - ghost.min(axis=-1) < 0.12) & (ghost.mean(axis=-1) > 0.35)
    assert grey.mean() > 0.5, grey.mean()


def test_ui_clean_bones_shows_the_arm_with_its_raw_ghost(session):
    found, png, _ = session
    # in the window Whole Body runs as a modal job, finished from a timer
    assert found["clean_bones"] == ["RUNNING_MODAL"] and found["bones_done"] is True
    assert found["arm_ghost"] == ["FINISHED"]
    arm = [f'pose.bones["{ARM}"].rotation_euler[{i}]' for i in range(3)]
    assert set(found["visible_arm"]) == set(arm), found["visible_arm"]
    assert found["arm_report"]["frames_repaired"] >= 2
    assert found["arm_report"]["largest_correction_deg"] > 20
    assert found["has_arm_ghost"] is True
    colours, brightness = _png_stats(png("07_arm_ghost"))
    assert colours > 200 and 10 < brightness < 245


def test_ui_whole_body_esc_leaves_the_take_as_it_was(session):
    found, png, _ = session
    # started from the sidebar, cancelled by Esc in the window's event queue: not one key of
    # any action changed, no report written
    assert found["clean_bones_esc"] == ["RUNNING_MODAL"]
    assert found["digest_after_esc"] == found["digest_before_esc"]
    assert found["reports_after_esc"] == 0
    colours, brightness = _png_stats(png("10_whole_body_progress"))
    assert colours > 200 and 10 < brightness < 245


def test_ui_whole_body_locks_the_feet_and_shows_the_contacts(session):
    found, png, _ = session
    # Whole Body (Lock Feet on by default) locked both feet and said so in the panel's note
    lines = found["feet_note"].split("\n")
    assert lines[0].startswith("LeftAnkle:") and lines[1].startswith("RightAnkle:"), lines
    assert all("sliding" in ln for ln in lines[:2])
    assert found["detect_contacts"] == ["FINISHED"]
    assert '["mocap_contact LeftAnkle"][0]' in found["visible_feet"], found["visible_feet"]
    colours, brightness = _png_stats(png("08_contacts"))
    assert colours > 200 and 10 < brightness < 245


def test_ui_an_edit_while_the_raw_take_is_shown_never_reaches_the_raw_copy(session):
    found, png, _ = session
    assert found["show_raw_for_edit"] == ["FINISHED"] and found["edit"] == ["FINISHED"]
    # the key really moved on screen (5 cm up in the Graph Editor's value axis)
    before, after = found["edited_key_before"], found["edited_key_after"]
    assert before[0] == after[0] and abs(after[1] - before[1] - 5.0) < 1e-4, (before, after)
    assert found["shown_action"] != "noisy_131_01.raw"
    assert found["raw_after_edit"] == found["raw_before_edit"]  # bit for bit
    assert found["show_clean_after_edit"] == ["FINISHED"]
    assert found["kept_edit"] == ["noisy_131_01.raw edited"], found["kept_edit"]
    colours, brightness = _png_stats(png("09_raw_edited"))
    assert colours > 200 and 10 < brightness < 245


def test_ui_revert_after_whole_body_gives_back_the_raw_take_exactly(session):
    found, _, _ = session
    assert found["revert"] == ["FINISHED"]
    assert found["reverted_curves"] > 90 and found["reverted_equal_raw"] is True


def test_ui_panel_has_one_preset_control_mm_and_a_lean_redo_panel(session):
    found, png, _ = session
    # one preset control: the menu, named after the preset; no Preset dropdown
    assert found["menu_text"] == "Default"
    assert "Preset" not in found["drawn_final"] and "Default" in found["drawn_final"]
    # lengths in mm, typed in mm, stored in metres (the edit turns the preset Custom)
    assert {"Min Pop mm", "Min Swap mm"} <= set(found["drawn_final"])
    assert "Min Pop" not in found["drawn_final"]
    assert abs(found["swap_m_after_mm_edit"] - 0.012) < 1e-8  # float32
    assert found["preset_after_mm_edit"] == "CUSTOM"
    # Clean Hip (F3, Enter) with other bones selected (as after Whole Body): only the hip
    # curves on show
    hips = [f'pose.bones["Hips"].location[{i}]' for i in range(3)]
    assert len(found["visible_before_hip_again"]) > 3, found["visible_before_hip_again"]
    assert found["visible_hip_again"] == hips, found["visible_hip_again"]
    # its redo panel: edited in mm, the operator's SI value follows; two rows high
    assert found["last_op"] == "MOCAP_CLEAN_OT_clean"
    assert abs(found["redo_pop_mm"] - 8.0) < 1e-5 and found["redo_preset"] == "CUSTOM"
    # the redo panel open (taller than its header) holds two rows: 14 rows were ~330 px
    assert found["hud"] is not None and found["hud_closed"] is not None
    assert found["hud"][3] > 60, (found["hud_closed"], found["hud"])
    assert found["hud"][3] < 120, found["hud"]
    colours, brightness = _png_stats(png("11_panel_units"))
    assert colours > 200 and 10 < brightness < 245
    # 60 typed into the redo panel's Min Pop mm: the clean is redone (its summary replaces
    # the marker) with 0.06 m
    assert found["redone_op"] == "MOCAP_CLEAN_OT_clean"
    assert abs(found["redone_pop_m"] - 0.06) < 1e-8, found["redone_pop_m"]  # float32
    assert found["redone_summary"] not in ("", "before the redo"), found["redone_summary"]


def test_ui_repairs_are_findable(session):
    # issue 17 §2: the frames the report names are Blender's (the importer starts the take
    # on frame 1: the file's row 250 is frame 251), the hip's 60 mm pop is warned about with
    # its bone and frame, the elbow's 35-degree glitch (rows 400-401) is named with its frame,
    # and Next Repair moves the current frame to the elbow's repair
    found, png, _ = session
    # Whole Body again after the Revert above (a modal job in the window), to its end
    assert found["repairs_clean"] == ["RUNNING_MODAL"] and found["repairs_clean_done"] is True
    texts = " ".join(found["report_texts"])
    assert f"{ARM}: noise" in texts, found["report_texts"]
    assert re.search(r"largest correction \d+\.\d mm at frame 251 \(over 50 mm\)", texts), texts
    assert re.search(rf"{ARM}: noise [^:]* max \d+\.\d deg at frame 40[12]\b", texts), texts
    assert found["repairs_line"].startswith("Repairs: ")
    elbow = sorted(f for bone, kind, f, _ in found["repairs"] if bone == ARM)
    assert 401 in elbow, found["repairs"]
    assert found["next_repair"] == ["FINISHED"]
    assert found["frame_after_next"] == min(f for f in elbow if f > 380) == 401
    earlier = [f for f in elbow if f < 401]
    assert found["frame_after_previous"] == (earlier[-1] if earlier else 401)
    colours, brightness = _png_stats(png("12_repairs"))
    assert colours > 200 and 10 < brightness < 245


def test_ui_range_clean_leaves_the_frames_outside_bit_identical(session):
    # issue 17 §8: Clean Hip pressed with the scene's preview range on (frames 301-500), at
    # the end of the session: the hip's keys outside the range keep every attribute, those
    # inside change
    found, path, _ = session
    assert found["range_clean"] == ["FINISHED"]
    assert found["range_outside_identical"] == [True, True, True]
    assert all(n > 150 for n in found["range_inside_changed"]), found["range_inside_changed"]
    assert "cleaned only the part 301-500 of the take" in found["range_note"]
    colours, mean = _png_stats(path("17_range"))
    assert colours > 200 and 10 < mean < 245


def _graph_box(found) -> tuple[int, int, int, int]:
    x, y, w, h = found["graph_region"]  # Blender's origin is the window's bottom left
    return (x, HEIGHT - (y + h), x + w, HEIGHT - y)


def _dilate(mask: np.ndarray, r: int) -> np.ndarray:
    """``mask`` grown by ``r`` pixels in x and y (a square neighbourhood)."""
    out = mask.copy()
    for d in range(1, r + 1):
        out[d:] |= mask[:-d]
        out[:-d] |= mask[d:]
    grown = out.copy()
    for d in range(1, r + 1):
        grown[:, d:] |= out[:, :-d]
        grown[:, :-d] |= out[:, d:]
    return grown


def test_ui_ghost_overlays_a_curve_wound_otherwise(session):
    # issue 17 §3: the cleaned elbow X curve one turn (360 degrees) away from the raw take
    # from frame 300 on; zoomed on frames 450-600 the ghost must lie on the curve, not a
    # turn away (out of view)
    found, png, _ = session
    assert found["reclean"] == ["FINISHED"]
    assert found["wound_visible"] == ['pose.bones["LeftElbow"].rotation_euler[0]']
    assert abs(found["wound_clean_x"] - found["wound_raw_x"] - 2 * np.pi) < 0.2
    assert found["wound_ghost"] == ["FINISHED"]
    assert found["wound_ghost_curves"] == found["wound_visible"]  # the curve on show only
    box = _graph_box(found)
    with_ghost = _region_pixels(png("13_wound_ghost_zoom"), box)
    without = _region_pixels(png("14_wound_no_ghost"), box)
    ghost = np.any(np.abs(with_ghost - without) > 0.1, axis=-1)
    assert ghost.mean() > 0.005, ghost.mean()  # measured 0.017: the ghost is in view
    # the curve: its red line and its black key points
    curve = (without.max(axis=-1) - without.min(axis=-1) > 0.2) | (without.max(axis=-1) < 0.08)
    near = _dilate(curve, 10)[ghost].mean()
    assert near > 0.6, near  # measured 0.78 (the raw take's 1-degree noise is ~12 px here)


def test_ui_ghosts_follow_the_curves_on_show(session):
    # the elbow ghosted, then the wrist shown instead: the draw handler made the wrist's
    found, _, _ = session
    assert found["ghost_before_follow"] == ['pose.bones["LeftElbow"].rotation_euler[0]']
    wrist = [f'pose.bones["LeftWrist"].rotation_euler[{i}]' for i in range(3)]
    assert found["visible_follow"] == wrist
    assert found["ghost_followed"] == wrist and found["has_follow_ghost"] is True


def test_ui_curve_colours_show_at_whole_take_zoom(session):
    # issue 17 §3: at whole-take zoom a baked take's per-frame keys drew as black bands over
    # the curve colours; Curves Only draws the curves without their keys
    found, png, _ = session
    assert found["curves_only"] == ["FINISHED"] and found["keys_hidden"] is True
    assert found["keys_hidden_after"] is False  # pressed again: the preference as it was
    assert found["visible_curves_only"] == [
        f'pose.bones["LeftAnkle"].rotation_euler[{i}]' for i in range(3)
    ]
    box = _graph_box(found)
    shares = {}
    for name in ("15_whole_take_keys", "16_whole_take_curves_only"):
        img = _region_pixels(png(name), box)
        coloured = (img.max(axis=-1) - img.min(axis=-1) > 0.06).mean()
        black = (img.max(axis=-1) < 0.08).mean()
        shares[name] = (coloured, black)
    (c0, b0), (c1, b1) = shares.values()
    # measured: coloured 1.3% -> 2.3% of the editor, black 4.9% -> 0.1%
    assert b0 > 0.02 and b1 < 0.2 * b0, shares
    assert c1 > 1.3 * c0 and c1 / (c1 + b1) > 0.8, shares


def test_ui_home_frames_the_ghosts_too(session):
    # issue 17 §3: framing fitted the cleaned keys and cut the ghosts' spikes off; Home (a
    # key press in the window) frames keys and ghosts while ghosts are on, and is Blender's
    # own View All without them
    found, _, _ = session
    assert found["home_ghost"] == ["FINISHED"]
    _, _, g0, g1 = found["home_ghost_bounds"]  # frames and values (degrees) of the ghosts
    x0, x1, y0, y1 = found["home_rect"]
    k0, k1 = found["home_key_frames"]
    assert found["zoomed_rect"][1] - found["zoomed_rect"][0] < 0.3 * (k1 - k0)  # zoomed in
    # the add-on's framing (view.frame_rect: 2% of the frames each side; measured -18.8 and
    # 1015.1 for frames 1-994), not Blender's View All (its own margin: -50.3, 1046.6)
    margin = 0.02 * (k1 - k0)
    assert abs(x0 - (k0 - margin)) < 3 and abs(x1 - (k1 + margin)) < 3, found["home_rect"]
    assert y0 <= g0 and y1 >= g1, (found["home_rect"], found["home_ghost_bounds"])
    px0, px1, _, _ = found["home_plain_rect"]
    assert px0 <= k0 and px1 >= k1 and px1 - px0 < 1.2 * (k1 - k0), found["home_plain_rect"]
    assert px0 < x0 - 10, (found["home_plain_rect"], found["home_rect"])  # Blender's own
