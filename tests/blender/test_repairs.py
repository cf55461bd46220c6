"""Every repair findable (issue 17 §2): warnings name the bone and the Blender frame (the take's
row + the action's first frame), the repairs are kept after each clean, and Previous / Next
Repair move the scene's current frame to the repairs of the bones on show. The first-frame
rule (§4) is one for Clean Hip and Clean bones."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mocap_clean.blender import compat, panels
from tests.blender.conftest import CMU, bpy, hip_curves, import_bvh, key_co, set_keys
from tests.blender.test_bones import rot_curves

POP_ROW = 300  # the hip's 80 mm pop, a take row (0 = the take's first frame)
GLITCH_ROW = 400  # the knee's 46-degree two-frame glitch


def _glitched(first: int):
    """131_01 imported with its first frame on scene frame ``first``, its hip popped 80 mm
    on one frame and its left knee glitched on two."""
    obj = import_bvh(frame_start=first)
    x = hip_curves(obj)[0]
    co = key_co(x).copy()
    assert co[0, 0] == first  # the importer put row 0 there
    co[POP_ROW, 1] += 0.080 / CMU
    set_keys(x, co)
    for fc, w in zip(rot_curves(obj, "LeftKnee"), (1.0, -0.5, 0.3), strict=True):
        co = key_co(fc).copy()
        co[GLITCH_ROW : GLITCH_ROW + 2, 1] += math.radians(40.0) * w
        set_keys(fc, co)
    return obj


def _select_only(obj, names) -> None:
    for pb in obj.pose.bones:
        compat.select_bone(obj, pb.name, pb.name in names)


@pytest.mark.parametrize("first", [1, 101])
def test_warnings_and_repairs_name_blender_frames(blank, capfd, first):
    obj = _glitched(first)
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=False) == {"FINISHED"}
    out = capfd.readouterr().out
    pop, glitch = first + POP_ROW, first + GLITCH_ROW
    # the status bar (the operator's reports): every warning, with the bone and the frame
    hip_line = next(ln for ln in out.splitlines() if "Hips: largest correction" in ln)
    assert f"at frame {pop} " in hip_line and hip_line.startswith("Warning")
    knee_line = next(ln for ln in out.splitlines() if "LeftKnee rotation: largest" in ln)
    assert knee_line.startswith("Warning")
    assert f"at frame {glitch} " in knee_line or f"at frame {glitch + 1} " in knee_line
    # the panel's report: the same warnings, and each bone's largest correction's frame
    texts = " ".join(t for t, _ in panels.report_lines(bpy.context, obj))
    assert "Largest correction: " in texts and f"mm at frame {pop}" in texts
    assert "LeftKnee rotation" not in texts  # (the panel's lines are per bone already)
    knee = next(r for r in obj.mocap_clean.rotation_reports if r.bone == "LeftKnee")
    assert knee.largest_frame in (glitch, glitch + 1)
    assert f"at frame {knee.largest_frame:g} (over 30 degrees)" in texts
    # worst first: the knee's glitch is the largest rotation correction of the take
    assert obj.mocap_clean.rotation_reports[0].bone == "LeftKnee"
    # the repairs kept for the buttons, in scene frames
    reps = [(r.bone, r.kind, r.frame, r.stop) for r in obj.mocap_clean.repairs]
    assert ("Hips", "location", pop, pop + 1) in reps
    knee_runs = [(a, b) for bone, kind, a, b in reps if bone == "LeftKnee" and kind == "rotation"]
    assert any(a <= glitch and b >= glitch + 2 for a, b in knee_runs), knee_runs


def test_clean_hip_names_the_frame_too(blank, capfd):
    obj = _glitched(101)
    assert bpy.ops.mocap_clean.clean(bones="Hips") == {"FINISHED"}
    out = capfd.readouterr().out
    assert "Hips: largest correction" in out and "at frame 401 " in out
    assert [(r.bone, r.frame) for r in obj.mocap_clean.repairs] == [("Hips", 401.0)]


def test_next_and_previous_repair_move_the_current_frame(blank):
    scene = bpy.context.scene
    assert not bpy.ops.mocap_clean.next_repair.poll()  # nothing cleaned: nothing to go to
    obj = _glitched(101)
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=False) == {"FINISHED"}
    knee_starts = sorted(r.frame for r in obj.mocap_clean.repairs if r.bone == "LeftKnee")
    hip_starts = sorted(r.frame for r in obj.mocap_clean.repairs if r.bone == "Hips")
    glitch = int(next(f for f in knee_starts if 495 <= f <= 501))  # the run holding row 400

    # the knee on show (selected, its curves visible): its repairs, not the hip's
    _select_only(obj, ["LeftKnee"])
    scene.frame_set(glitch - 1)
    assert bpy.ops.mocap_clean.next_repair() == {"FINISHED"}
    assert scene.frame_current == glitch
    assert bpy.ops.mocap_clean.previous_repair() in ({"FINISHED"}, {"CANCELLED"})
    before = [f for f in knee_starts if f < glitch]
    assert scene.frame_current == (before[-1] if before else glitch)

    # the hip on show: its 80 mm pop on frame 401, from before it and back
    _select_only(obj, ["Hips"])
    scene.frame_set(350)
    assert bpy.ops.mocap_clean.next_repair() == {"FINISHED"}
    assert scene.frame_current == 401
    assert 401 in hip_starts

    # past the last repair: no wrap-around, the frame stays
    scene.frame_set(int(max(hip_starts)) + 5)
    assert bpy.ops.mocap_clean.next_repair() == {"CANCELLED"}
    assert scene.frame_current == int(max(hip_starts)) + 5

    # curves of no bone (Lock Feet's contacts, custom properties) are no bone on show
    obj["mocap_contact LeftAnkle"] = 0.0
    obj.keyframe_insert('["mocap_contact LeftAnkle"]', frame=101)
    _select_only(obj, ["Hips"])
    scene.frame_set(350)
    assert bpy.ops.mocap_clean.next_repair() == {"FINISHED"} and scene.frame_current == 401

    # both selected but the knee's curves hidden: only the hip is on show
    _select_only(obj, ["Hips", "LeftKnee"])
    for fc in rot_curves(obj, "LeftKnee"):
        fc.hide = True
    scene.frame_set(glitch - 1)
    result = bpy.ops.mocap_clean.next_repair()
    later = [f for f in hip_starts if f > glitch - 1]
    assert scene.frame_current == (later[0] if later else glitch - 1)
    assert result == ({"FINISHED"} if later else {"CANCELLED"})

    # Revert forgets the repairs with the clean
    assert bpy.ops.mocap_clean.revert() == {"FINISHED"}
    assert len(obj.mocap_clean.repairs) == 0
    assert not bpy.ops.mocap_clean.next_repair.poll()


def _hip_first(obj) -> np.ndarray:
    return np.array([key_co(fc)[0, 1] for fc in hip_curves(obj)])


def test_one_first_frame_rule_repairs_a_bad_first_frame(blank):
    # 131_01 starts in motion (no reference pose): the hip 68 mm off on its first frame is a
    # bad frame, repaired by Clean Hip and by Whole Body alike (issue 17 §4)
    obj = import_bvh()
    x = hip_curves(obj)[0]
    co = key_co(x).copy()
    captured = co[0, 1]
    co[0, 1] += 0.068 / CMU
    set_keys(x, co)
    assert bpy.ops.mocap_clean.clean(bones="Hips") == {"FINISHED"}
    hip = _hip_first(obj)
    assert abs(hip[0] - captured) * CMU * 1e3 < 6.0  # back onto the motion
    hip_keys = [key_co(fc) for fc in hip_curves(obj)]
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=False) == {"FINISHED"}
    body = _hip_first(obj)
    assert abs(body[0] - captured) * CMU * 1e3 < 6.0
    # one rule: Whole Body's hip is the hip Clean Hip made
    for fc, keys in zip(hip_curves(obj), hip_keys, strict=True):
        assert np.array_equal(key_co(fc), keys)
