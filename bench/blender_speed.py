"""Speed of the Blender layer: hip-only clean of a 40,845-frame take at 100 fps, and the
Blender side of Whole Body on a 4,500-frame take of 31 bones, headless.

    .venv/bin/python bench/blender_speed.py
    MOCAP_CLEAN_BENCH_QUICK=1 .venv/bin/python bench/blender_speed.py   # smoke: 2,000 frames

Compares, in the same run: the bare bulk round trip of the three hip curves (foreach_get +
foreach_set + update), mocap_clean.clean (total, and its Blender-side cost = total - core),
Blender's own graph.butterworth_smooth on the same curves, and the per-frame keyframe_insert
path (timed on 2,000 frames and extrapolated; it is super-linear, so this flatters it).

Whole Body (bench/body_speed.py's take: CMU 01_01 extended to 4,500 frames, corrupted, as a
BVH imported by Blender's importer): Clean Bones on every bone with Lock Feet, its rotations
answered from the rotation cache - what runs after the window's modal job has cleaned every
bone, with no progress and no Esc: writing 96 curves, the hip's location clean, Lock Feet,
the report. Against the bare bulk round trip of every curve of the take and against the same
call with each curve's keys read for every digest (``cleaning.one_clean`` off: the code
before it, in the same run). Writes bench/results/blender_speed.md.
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp())

import bpy  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from benchlib import QUICK, publish, quick, take_path, timed  # noqa: E402
from synth import corrupt, walk  # noqa: E402

import mocap_clean  # noqa: E402
from mocap_clean.blender import compat, rig  # noqa: E402
from mocap_clean.core import clean_many  # noqa: E402

N, FPS = quick(40845, 2000), 100


def build_take():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if not hasattr(bpy.types.Scene, "mocap_clean"):
        mocap_clean.register()
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = FPS, 1.0
    arm = bpy.data.armatures.new("Rig")
    obj = bpy.data.objects.new("Rig", arm)
    scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    for name, head, tail in (("Hips", (0, 0, 1), (0, 0, 1.1)), ("Head", (0, 0, 1.7), (0, 0, 1.8))):
        b = arm.edit_bones.new(name)
        b.head, b.tail = head, tail
    arm.edit_bones["Head"].parent = arm.edit_bones["Hips"]
    bpy.ops.object.mode_set(mode="OBJECT")
    rng = np.random.default_rng(0)
    truth, _, _ = walk(FPS, N / FPS, rng)
    y, _ = corrupt(truth, FPS, rng, 0.0052, 20, 20, 0)
    obj.animation_data_create()
    obj.animation_data.action = bpy.data.actions.new("Take")
    cont = compat.fcurve_container(obj, None) or _first_container(obj)
    frames = np.arange(1, N + 1, dtype=np.float32)
    for i in range(3):
        fc = compat.new_fcurve(cont, rig.location_path("Hips"), i, "Hips")
        fc.keyframe_points.add(N)
        co = np.empty(2 * N, np.float32)
        co[0::2], co[1::2] = frames, y[:, i] - y[0, i]
        fc.keyframe_points.foreach_set("co", co)
        fc.keyframe_points.foreach_set("interpolation", np.full(N, compat.LINEAR, np.int32))
        fc.update()
    return obj, y - y[0]


def _first_container(obj):
    # 4.4+: a new action has no slot until an F-curve is made through the object
    obj.keyframe_insert('pose.bones["Hips"].location', index=0, frame=1)
    cont = compat.fcurve_container(obj)
    cont.fcurves.remove(cont.fcurves[0])
    return cont


def round_trip(curves) -> None:
    """The bare bulk round trip of ``curves``: every key's co read and written, updated."""
    for fc in curves:
        kp = fc.keyframe_points
        co = np.empty(2 * len(kp), np.float32)
        kp.foreach_get("co", co)
        kp.foreach_set("co", co)
        fc.update()


def run(op) -> None:
    """Call an operator; a cancelled one would time nothing."""
    res = op()
    if res != {"FINISHED"}:
        raise SystemExit(f"{op} returned {res}")


def main():
    load_before = os.getloadavg()
    obj, y = build_take()
    curves = rig.location_curves(compat.fcurve_container(obj))["Hips"]

    t_rt = timed(lambda: round_trip(curves), 5)
    t_core = timed(lambda: clean_many(y[None], FPS), 3)
    t0 = time.perf_counter()
    run(bpy.ops.mocap_clean.clean)
    t_first = time.perf_counter() - t0
    t_again = timed(lambda: run(bpy.ops.mocap_clean.clean), 3)
    # the Blender side alone: the same clean with the core call answered from a cache (the
    # operator reaches the core through mocap_clean.take.body.clean_locations -> clean_many)
    from mocap_clean.take import body

    real = body.clean_many
    cache = {}

    def cached(world, fps, params):
        key = (world.shape, fps, params)
        if key not in cache:
            cache[key] = real(world, fps, params)
        return cache[key]

    body.clean_many = cached
    try:
        run(bpy.ops.mocap_clean.clean)
        t_layer = timed(lambda: run(bpy.ops.mocap_clean.clean), 5)
        run(bpy.ops.mocap_clean.revert)
        bpy.data.actions.remove(obj.mocap_clean.raw_action)
        t0 = time.perf_counter()
        run(bpy.ops.mocap_clean.clean)  # first clean again: includes the raw copy
        t_layer_first = time.perf_counter() - t0
        if not cache:
            raise SystemExit(
                "the core was not reached through take.body.clean_many: update the cache"
            )
    finally:
        body.clean_many = real

    win = bpy.context.window_manager.windows[0]
    area = max(win.screen.areas, key=lambda a: a.width * a.height)
    area.type = "GRAPH_EDITOR"
    region = next(r for r in area.regions if r.type == "WINDOW")
    with bpy.context.temp_override(window=win, screen=win.screen, area=area, region=region):
        bpy.context.space_data.dopesheet.show_only_selected = False
        bpy.ops.graph.select_all(action="SELECT")
        t_bw = timed(
            lambda: bpy.ops.graph.butterworth_smooth(cutoff_frequency=6.0, filter_order=4), 3
        )

    # per-frame keyframe_insert on 2,000 frames, extrapolated linearly
    pb = obj.pose.bones["Hips"]
    k = quick(2000, 200)
    t0 = time.perf_counter()
    for f in range(k):
        pb.location = y[f]
        pb.keyframe_insert("location", frame=N + 10 + f)
    t_insert = (time.perf_counter() - t0) * N / k

    body = whole_body_tail()
    layer_first, layer_again = t_layer_first, t_layer
    lines = [
        "# Blender layer speed",
        "",
        f"`bench/blender_speed.py`, bpy {bpy.app.version_string}, hip-only clean of "
        f"{N:,} frames at {FPS} fps (3 curves); medians{' (quick mode: one run each)' if QUICK else ''}.",
        "",
        f"Load average (1/5/15 min) {_load(load_before)} at the start, {_load(os.getloadavg())} at "
        f"the end, on {os.cpu_count()} CPUs: the times move with it, the ratios (each against "
        "the bare round trip of the same run) much less.",
        "",
        "| step | time | ratio to the bare bulk round trip |",
        "|---|---|---|",
        f"| bare bulk round trip (foreach_get + foreach_set + update, 3 curves) | {t_rt * 1e3:.1f} ms | 1.0x |",
        f"| mocap_clean.clean, first (makes the raw copy) | {t_first * 1e3:.0f} ms | {t_first / t_rt:.1f}x |",
        f"| mocap_clean.clean, again (from the raw copy) | {t_again * 1e3:.0f} ms | {t_again / t_rt:.1f}x |",
        f"| of which the core (clean_many on the same data) | {t_core * 1e3:.0f} ms | {t_core / t_rt:.1f}x |",
        f"| Blender-side cost, first clean (core answered from a cache) | {layer_first * 1e3:.1f} ms | **{layer_first / t_rt:.2f}x** |",
        f"| Blender-side cost, again | {layer_again * 1e3:.1f} ms | **{layer_again / t_rt:.2f}x** |",
        f"| Blender's graph.butterworth_smooth (6 Hz, order 4) | {t_bw * 1e3:.0f} ms | {t_bw / t_rt:.1f}x |",
        f"| per-frame keyframe_insert (extrapolated from {k:,} frames) | {t_insert:.1f} s | {t_insert / t_rt:.0f}x |",
    ]
    rt, tail, plain, frames, n_curves = body
    lines += [
        "",
        f"Whole Body's Blender side: Clean Bones (every bone, Lock Feet) on {frames:,} frames "
        f"of a take ({n_curves} curves) with the rotations from the rotation cache, as after "
        "the window's modal job; medians of 3 (each after a Revert).",
        "",
        "| step | time | ratio to the bare bulk round trip |",
        "|---|---|---|",
        f"| bare bulk round trip of every curve (foreach_get + foreach_set + update) | {rt * 1e3:.0f} ms | 1.0x |",
        f"| Clean Bones from the cache | {tail * 1e3:.0f} ms | **{tail / rt:.1f}x** |",
        f"| the same, each curve's keys read for every digest (before `one_clean`) | {plain * 1e3:.0f} ms | {plain / rt:.1f}x |",
    ]
    publish(lines, "blender_speed.md")


def _load(avg) -> str:
    return "/".join(f"{a:.1f}" for a in avg)


def whole_body_tail() -> tuple[float, float, float, int, int]:
    """(bulk round trip, Clean Bones from the cache, the same without one_clean) s, frames,
    curves: see the module docstring."""
    import contextlib

    from body_speed import noisy_file

    from mocap_clean.blender import cleaning

    frames = quick(4500, 600)
    path = Path(tempfile.mkdtemp()) / "whole_body.bvh"
    name = take_path("01_01", stand_in="05_20-mb").stem  # a stand-in without ../shared
    noisy_file(path, name, frames)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if not hasattr(bpy.types.Scene, "mocap_clean"):
        mocap_clean.register()
    bpy.ops.import_anim.bvh(filepath=str(path), update_scene_fps=True)
    path.unlink()
    curves = list(compat.fcurve_container(bpy.context.active_object).fcurves)

    def clean():
        run(lambda: bpy.ops.mocap_clean.clean_bones(scope="ALL", lock_feet=True))

    def after_revert():
        run(bpy.ops.mocap_clean.revert)
        t0 = time.perf_counter()
        clean()
        return time.perf_counter() - t0

    t_rt = timed(lambda: round_trip(curves), 5)
    clean()  # every bone's rotation into the cache
    t_tail = statistics.median(after_revert() for _ in range(quick(3, 1)))
    real = cleaning.one_clean
    cleaning.one_clean = contextlib.nullcontext
    try:
        t_plain = statistics.median(after_revert() for _ in range(quick(3, 1)))
    finally:
        cleaning.one_clean = real
    return t_rt, t_tail, t_plain, frames, len(curves)


if __name__ == "__main__":
    main()
