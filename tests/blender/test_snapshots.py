"""The key snapshots behind every hand-edit and raw-copy check (issue 18): read into one
buffer, the same digest as each attribute hashed alone, and the snapshot a bake predicts
(handles read back, the rest known) equal to a full read on every kind of curve."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from mocap_clean.blender import cleaning, compat, fcurve_io
from mocap_clean.core import Params
from tests.blender.conftest import bpy, import_bvh

ELASTIC = 12  # index of ELASTIC in Blender's keyframe interpolation enum


def old_digest(fc) -> str:
    """The digest as it was (each attribute read into its own array, hashed in name order):
    digests kept in saved files stay valid."""
    kp = fc.keyframe_points
    n = len(kp)
    h = hashlib.blake2b(str(n).encode(), digest_size=16)
    for name in sorted(fcurve_io._PAIRS + fcurve_io._ENUMS + fcurve_io._SCALARS):
        width = 2 if name in fcurve_io._PAIRS else 1
        a = np.empty(width * n, np.int32 if name in fcurve_io._ENUMS else np.float32)
        kp.foreach_get(name, a)
        h.update(a.tobytes())
    return h.hexdigest()


def same(a, b) -> bool:
    return a.count == b.count and all(
        np.array_equal(a.arrays[k].view(np.uint8), b.arrays[k].view(np.uint8)) for k in a.arrays
    )


def odd_curve(fc) -> None:
    """Keys with every attribute off its default: handle types, easing, key types, elastic
    interpolation with its amplitude and period, a back value."""
    n = len(fc.keyframe_points)
    rng = np.random.default_rng(1)
    kp = fc.keyframe_points
    kp.foreach_set("handle_left_type", rng.integers(0, 5, n).astype(np.int32))
    kp.foreach_set("handle_right_type", rng.integers(0, 5, n).astype(np.int32))
    kp.foreach_set("easing", rng.integers(0, 4, n).astype(np.int32))
    kp.foreach_set("type", rng.integers(0, 5, n).astype(np.int32))
    interp = rng.integers(0, 13, n).astype(np.int32)
    interp[::7] = ELASTIC
    kp.foreach_set("interpolation", interp)
    kp.foreach_set("back", rng.random(n).astype(np.float32) * 3)
    kp.foreach_set("amplitude", rng.random(n).astype(np.float32))
    kp.foreach_set("period", rng.random(n).astype(np.float32) * 5)
    fc.update()


@pytest.mark.parametrize("kind", ["imported", "odd", "bezier_auto"])
def test_the_snapshot_a_bake_predicts_is_the_full_read(blank, kind):
    obj = import_bvh()
    curves = list(compat.fcurve_container(obj).fcurves)[:12]
    for fc in curves:
        if kind == "odd":
            odd_curve(fc)
        elif kind == "bezier_auto":
            n = len(fc.keyframe_points)
            fc.keyframe_points.foreach_set("interpolation", np.zeros(n, np.int32) + 2)
            fc.update()
        assert fcurve_io.snapshot_digest(fcurve_io.snapshot(fc)) == old_digest(fc)
        before = fcurve_io.snapshot(fc)
        frames, values = fcurve_io.key_frames_values(fc)
        values = values + np.sin(frames)  # a bake of other values on the same frames
        after = fcurve_io.write_baked(fc, frames, values, before=before)
        assert after is not None
        full = fcurve_io.snapshot(fc)
        assert same(after, full), fc.data_path
        assert fcurve_io.snapshot_digest(after) == fcurve_io.snapshot_digest(full)
        assert fcurve_io.snapshot_digest(full) == old_digest(fc)
        # another key count: nothing predicted (the new keys are read)
        assert fcurve_io.write_baked(fc, frames[:-3], values[:-3], before=full) is None


def test_a_hand_edit_of_any_attribute_after_a_clean_is_told(blank):
    """Every attribute the digest covers, edited on one key of a cleaned hip curve: the next
    clean says it replaces hand edits (the predicted snapshot is exact, so nothing else
    warns)."""
    obj = import_bvh()
    assert bpy.ops.mocap_clean.clean() == {"FINISHED"}
    edits = {
        "co": lambda k: setattr(k, "co", (k.co[0], k.co[1] + 0.01)),
        "handle_left": lambda k: setattr(k, "handle_left", (k.handle_left[0], 5.0)),
        "handle_right": lambda k: setattr(k, "handle_right", (k.handle_right[0], 5.0)),
        "interpolation": lambda k: setattr(k, "interpolation", "BEZIER"),
        "handle_left_type": lambda k: setattr(k, "handle_left_type", "FREE"),
        "handle_right_type": lambda k: setattr(k, "handle_right_type", "FREE"),
        "easing": lambda k: setattr(k, "easing", "EASE_IN"),
        "type": lambda k: setattr(k, "type", "BREAKDOWN"),
        "back": lambda k: setattr(k, "back", 2.5),
        "amplitude": lambda k: setattr(k, "amplitude", 0.5),
        "period": lambda k: setattr(k, "period", 3.0),
    }
    assert sorted(edits) == sorted(fcurve_io._ORDER)
    scene = bpy.context.scene
    for name, edit in edits.items():
        # the clean before wrote over an edit: its snapshot is exact, so no edit is seen now
        res = cleaning.clean_armature(obj, scene, Params())
        assert not [w for w in res.warnings if "hand edits" in w], name
        fc = compat.fcurve_container(obj).fcurves.find('pose.bones["Hips"].location', index=1)
        edit(fc.keyframe_points[40])
        res = cleaning.clean_armature(obj, scene, Params())
        warned = [w for w in res.warnings if "replaced hand edits" in w]
        assert warned and "Hips location Y" in warned[0], name
