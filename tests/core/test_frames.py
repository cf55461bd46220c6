"""Repairs and frame numbers in reports (issue 17 §2): the core's runs of repaired rows and
where its largest correction is, and their scene frames (take.frames)."""

from __future__ import annotations

import numpy as np

from mocap_clean.core import clean_positions
from mocap_clean.core.api import repair_runs
from mocap_clean.core.rotations import clean_rotations
from mocap_clean.take.frames import BVH_FIRST_FRAME, SceneFrames


def _runs_slow(mask, size):
    """Runs of True by a plain loop, with the largest finite size in each."""
    out, start = [], None
    for i, m in enumerate([*mask, False]):
        if m and start is None:
            start = i
        elif not m and start is not None:
            s = [v for v in size[start:i] if np.isfinite(v)]
            out.append((start, i, max(s) if s else 0.0))
            start = None
    return tuple(out)


def test_repair_runs_match_a_plain_loop():
    rng = np.random.default_rng(17)
    for _ in range(50):
        n = int(rng.integers(1, 40))
        mask = rng.random(n) < 0.3
        size = rng.random(n) * 100
        size[rng.random(n) < 0.2] = np.nan
        assert repair_runs(mask, size) == _runs_slow(mask, size)


def test_the_report_says_where_its_largest_correction_and_repairs_are():
    rng = np.random.default_rng(3)
    n, fps = 600, 120.0
    t = np.arange(n) / fps
    truth = np.stack([0.3 * np.sin(t), 0.1 * t, 0.9 + 0.02 * np.cos(3 * t)], axis=1)
    y = truth + rng.normal(0, 0.002, truth.shape)
    y[250] += [0.06, 0.0, 0.0]  # a 60 mm one-frame pop
    res = clean_positions(y, fps)
    rep = res.report
    dist = np.linalg.norm(res.position - y, axis=1) * 1e3
    assert rep.largest_correction_frame == int(np.argmax(dist)) == 250
    runs = _runs_slow(res.repaired, dist)
    assert rep.repairs == runs and any(a <= 250 < b for a, b, _ in runs)
    assert "at frame 250 " in " ".join(rep.warnings)


def test_a_rotation_report_says_where_too():
    rng = np.random.default_rng(5)
    n, fps = 500, 120.0
    euler = np.stack([0.4 * np.sin(np.arange(n) / 40), 0.2 + 0 * np.arange(n), 0.1 * np.cos(
        np.arange(n) / 30)], axis=1) + rng.normal(0, np.radians(0.5), (n, 3))  # fmt: skip
    euler[300:302] += np.radians(40) * np.array([1.0, -0.5, 0.3])
    res = clean_rotations(euler, fps, representation="euler", order="XYZ")
    rep = res.report
    assert rep.largest_correction_frame in (300, 301)
    assert any(a <= 300 and b >= 302 for a, b, _ in rep.repairs), rep.repairs
    assert all(res.repaired[a:b].all() for a, b, _ in rep.repairs)
    assert sum(b - a for a, b, _ in rep.repairs) == int(res.repaired.sum())


def test_scene_frames_rename_rows_in_messages_and_reports():
    f = SceneFrames(101)
    assert f(0) == 101 and f(299) == 400
    assert f.text("largest correction 80.0 mm at frame 300 (over 50 mm): check") == (
        "largest correction 80.0 mm at frame 401 (over 50 mm): check"
    )
    assert f.text("frames 0-3 kept as captured; frame 0 too") == (
        "frames 101-104 kept as captured; frame 101 too"
    )
    counts = "a gap of 12 frames (0.10 s); held for 2 frames (a 60 fps take); 3 frames beside"
    assert f.text(counts) == counts  # counts of frames are no frame numbers
    assert SceneFrames(1, 0.5)(3) == 2.5  # a BVH imported with its frame rate scaled
    assert SceneFrames()(0) == BVH_FIRST_FRAME == 1
    rng = np.random.default_rng(3)
    y = np.cumsum(rng.normal(0, 0.001, (300, 3)), axis=0)
    y[100] += 0.08
    rep = f.location_report(clean_positions(y, 120.0).report)
    assert rep.largest_correction_frame == 201
    assert any(a <= 201 < b for a, b, _ in rep.repairs)
    assert "at frame 201 " in " ".join(rep.warnings)
