"""Clean Bones in the window (issue 17 §1): the modal job cleans bone by bone into the cache and
writes nothing; Esc leaves the take exactly as it was; the operator's execute after the job
(and a redo) takes every bone from the cache and gives the synchronous result bit for bit.

Background mode runs no modal operator: the job and the operator's modal function are driven
here by hand, with stand-ins for the operator and its events."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from mocap_clean.blender import bones, bones_job, compat, fcurve_io
from mocap_clean.take import body

from .conftest import bpy, import_bvh


def take_state(obj) -> dict:
    """Everything a clean could change: every action of the file with each curve's keys (bit
    for bit), the assigned action and Mocap Clean's state on the object."""
    actions = {}
    for action in bpy.data.actions:
        cont = compat.fcurve_container(obj, action)
        curves = {}
        for fc in cont.fcurves if cont is not None else []:
            snap = fcurve_io.snapshot(fc)
            curves[(fc.data_path, fc.array_index)] = {
                k: v.tobytes() for k, v in snap.arrays.items()
            }
        actions[action.name] = curves
    st = obj.mocap_clean
    return {
        "actions": actions,
        "assigned": compat.assigned_action(obj).name,
        "raw": st.raw_action.name if st.raw_action else None,
        "reports": len(st.rotation_reports),
        "note": st.rotation_note,
    }


def noisy_take(rng):
    """The 131_01 sample with 1 degree of noise and a 40-degree pop on its left knee."""
    obj = import_bvh()
    cont = compat.fcurve_container(obj)
    for i in range(3):
        fc = cont.fcurves.find('pose.bones["LeftKnee"].rotation_euler', index=i)
        co = np.empty(2 * len(fc.keyframe_points), np.float32)
        fc.keyframe_points.foreach_get("co", co)
        co[1::2] += rng.normal(0, np.radians(1.0), len(co) // 2).astype(np.float32)
        co[2 * 400 + 1 : 2 * 402 + 1 : 2] += np.radians(40.0)
        fc.keyframe_points.foreach_set("co", co)
        fc.update()
    return obj


class FakeOperator(SimpleNamespace):
    """What bones_job needs of the operator: its job and timer, report(), execute() (here it
    only says it was called: the test runs the real one through bpy.ops)."""

    def report(self, kind, text):
        self.reports.append((kind, text))

    def execute(self, context):
        self.executed = True
        return {"FINISHED"}


@pytest.fixture
def counted(monkeypatch):
    """The number of bones actually cleaned (not taken from the cache)."""
    calls = []
    real = body.clean_rotation_track

    def counting(*a, **kw):
        calls.append(a[1])
        return real(*a, **kw)

    real_many = body.clean_rotations_many

    def counting_many(tracks, *a, **kw):  # short tracks are cleaned together (issue 18)
        calls.extend(order for _, _, order in tracks)
        return real_many(tracks, *a, **kw)

    monkeypatch.setattr(body, "clean_rotation_track", counting)
    monkeypatch.setattr(body, "clean_rotations_many", counting_many)
    monkeypatch.setattr(bones_job, "clean_rotation_track", counting)
    bones.ROTATION_CACHE.clear()
    yield calls
    bones.ROTATION_CACHE.clear()


def test_esc_leaves_the_take_exactly_as_it_was(blank, rng, counted):
    obj = noisy_take(rng)
    before = take_state(obj)
    names = bones.bones_in_scope(obj, "ALL")
    job = bones_job.WholeBodyJob(obj, blank, names, 0.0, None)
    op = FakeOperator(_job=job, _timer=None, reports=[])
    job.step(budget_s=0.0)  # one bone
    job.step(budget_s=0.0)
    assert job.done == 2 and not job.finished and len(counted) == 2
    esc = SimpleNamespace(type="ESC", value="PRESS")
    assert bones_job.modal(op, bpy.context, esc) == {"CANCELLED"}
    assert job.cancelled and op.reports and "cancelled" in op.reports[0][1]
    job.step()  # a tick after Esc cleans nothing more
    assert job.done == 2
    assert take_state(obj) == before


def test_job_then_execute_is_the_synchronous_clean_and_cleans_nothing_twice(blank, rng, counted):
    # the synchronous clean, from nothing: a script's (or a background run's) result
    obj = noisy_take(np.random.default_rng(5))
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=False) == {"FINISHED"}
    synchronous = take_state(obj)
    cleaned = len(counted)
    assert cleaned > 20
    # the same take again, the cache emptied: the job cleans every bone, execute none
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bones.ROTATION_CACHE.clear()
    counted.clear()
    obj = noisy_take(np.random.default_rng(5))
    scene = bpy.context.scene
    job = bones_job.WholeBodyJob(obj, scene, bones.bones_in_scope(obj, "ALL"), 0.0, None)
    op = FakeOperator(_job=job, _timer=None, reports=[], executed=False)
    tick = SimpleNamespace(type="TIMER", value="NOTHING")
    mouse = SimpleNamespace(type="MOUSEMOVE", value="NOTHING")
    click = SimpleNamespace(type="LEFTMOUSE", value="PRESS")
    assert bones_job.modal(op, bpy.context, mouse) == {"PASS_THROUGH"}  # views move
    assert bones_job.modal(op, bpy.context, click) == {"RUNNING_MODAL"}  # edits wait
    assert job.done == 0
    results = []
    while not job.finished:
        results.append(bones_job.modal(op, bpy.context, tick))
        assert len(results) <= job.total
    assert all(r == {"RUNNING_MODAL"} for r in results) and not op.executed
    # the next tick (the last status line drawn) runs execute
    assert bones_job.modal(op, bpy.context, tick) == {"FINISHED"} and op.executed
    assert len(counted) == cleaned  # every bone once, nothing written yet
    assert take_state(obj)["raw"] is None
    counted.clear()
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=False) == {"FINISHED"}
    assert counted == []  # all from the cache
    assert take_state(obj) == synchronous
    # a redo with the same rotation settings (the redo panel's Lock Feet) cleans nothing
    # again; a new Min Pop cleans every bone again
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=False) == {"FINISHED"}
    assert counted == []
    assert bpy.ops.mocap_clean.clean_bones(
        scope="ALL", lock_feet=False, rotation_pop_min_deg=12.0
    ) == {"FINISHED"}
    assert len(counted) == cleaned


def test_the_strength_is_part_of_the_cache_and_the_job(blank, rng, counted):
    # issue 17 §9: a redo with a new Smoothing cleans every bone again (a cached strength-1
    # result is not another strength's); a job run at that strength fills the cache for it
    obj = noisy_take(rng)
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=False) == {"FINISHED"}
    cleaned = len(counted)
    counted.clear()
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=False, smoothing=2.0) == {
        "FINISHED"
    }
    assert len(counted) == cleaned
    at_two = take_state(obj)
    bones.ROTATION_CACHE.clear()
    counted.clear()
    job = bones_job.WholeBodyJob(obj, blank, bones.bones_in_scope(obj, "ALL"), 0.0, None, 2.0)
    while not job.finished:
        job.step()
    assert len(counted) == cleaned
    counted.clear()
    assert bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=False, smoothing=2.0) == {
        "FINISHED"
    }
    assert counted == []  # all from the job's cache
    assert take_state(obj)["actions"] == at_two["actions"]
