"""``--bones all`` and named bones: every joint's rotation and position channels cleaned in a
BVH round trip that changes only those channels' numbers."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from mocap_clean.core.rotations import euler_to_quat, quat_conj, quat_log, quat_mul
from mocap_clean.take.body import bvh_rotation_mode
from mocap_clean.take.bvh import read_bvh

from .test_cli import SAMPLES, run_cli

NUMBER = re.compile(r"\S+")


def noisy_take(tmp_path, rng, joint: str = "LeftShoulder"):
    """131_03 with 1 degree of noise and a 40-degree two-frame pop on ``joint``'s rotation."""
    src = SAMPLES / "131_03.bvh"
    bvh = read_bvh(src)
    j = next(x for x in bvh.joints if x.name == joint)
    cols = [j.first_column + k for k, c in enumerate(j.channels) if c.endswith("rotation")]
    text = src.read_text()
    head, motion = text.split("MOTION", 1)
    lines = motion.strip("\n").split("\n")
    rows = [ln.split() for ln in lines[2:]]
    truth = np.array([[float(r[c]) for c in cols] for r in rows])
    noisy = truth + rng.normal(0, 1.0, truth.shape)
    noisy[400:402] += 40.0 * np.array([0.6, -0.6, 0.5])
    for r, v in zip(rows, noisy, strict=True):
        for c, x in zip(cols, v, strict=True):
            r[c] = f"{x:.4f}"
    out = tmp_path / "noisy.bvh"
    out.write_text(head + "MOTION\n" + "\n".join(lines[:2] + [" ".join(r) for r in rows]) + "\n")
    return out, cols, truth, bvh_rotation_mode(j.channels)


def angle_deg(a_deg, b_deg, order):
    qa, qb = (euler_to_quat(np.radians(x), order) for x in (a_deg, b_deg))
    return np.degrees(np.linalg.norm(quat_log(quat_mul(quat_conj(qa), qb)), axis=1))


def test_named_bone_changes_only_its_rotation_channels(tmp_path, rng):
    src, cols, truth, order = noisy_take(tmp_path, rng)
    r = run_cli(
        src, "--out", tmp_path / "out", "--bones", "LeftShoulder", "--report", tmp_path / "r.json"
    )
    assert r.returncode == 0, r.stderr
    before = [ln.split() for ln in src.read_text().split("MOTION")[1].strip().split("\n")[2:]]
    after_text = (tmp_path / "out" / "noisy.bvh").read_text()
    after = [ln.split() for ln in after_text.split("MOTION")[1].strip().split("\n")[2:]]
    assert src.read_text().split("MOTION")[0] == after_text.split("MOTION")[0]
    changed = {c for b, a in zip(before, after, strict=True) for c in range(len(b)) if b[c] != a[c]}
    assert changed and changed <= set(cols)  # LeftShoulder has no position channels
    cleaned = np.array([[float(r[c]) for c in cols] for r in after])
    noisy = np.array([[float(r[c]) for c in cols] for r in before])
    err, raw = angle_deg(cleaned, truth, order), angle_deg(noisy, truth, order)
    assert err[400:402].max() < 5.0 and raw[400:402].min() > 30.0
    assert np.sqrt(np.mean(err**2)) < 0.6 * np.sqrt(np.mean(raw**2))
    rep = json.loads((tmp_path / "r.json").read_text())["takes"][0]
    assert rep["bones"] == [] and list(rep["rotations"]) == ["LeftShoulder"]
    assert rep["rotations"]["LeftShoulder"]["mode"] == order
    assert rep["rotations"]["LeftShoulder"]["frames_repaired"] >= 2
    assert "1 rotations" in r.stderr and "LeftShoulder" in r.stderr


def test_all_bones_cleans_every_rotation_and_the_positions(tmp_path, rng):
    src, cols, truth, order = noisy_take(tmp_path, rng, "RightHip")
    r = run_cli(src, "--out", tmp_path / "out", "--bones", "all", "--report", tmp_path / "r.json")
    assert r.returncode == 0, r.stderr
    rep = json.loads((tmp_path / "r.json").read_text())["takes"][0]
    bvh = read_bvh(src)
    rotating = [j.name for j in bvh.joints if bvh_rotation_mode(j.channels)]
    assert sorted(rep["rotations"]) == sorted(rotating) and rep["bones"] == ["Hips"]
    worst = [v["largest_correction_deg"] for v in rep["rotations"].values()]
    assert worst == sorted(worst, reverse=True)  # worst first
    out = read_bvh(tmp_path / "out" / "noisy.bvh")
    err = angle_deg(out.data[:, cols], truth, order)
    assert err[400:402].max() < 5.0


def test_bones_without_channels_are_refused(tmp_path):
    r = run_cli(SAMPLES / "131_03.bvh", "--out", tmp_path / "out", "--bones", "Nobody")
    assert r.returncode == 1 and "no joint named 'Nobody'" in r.stderr
    assert not (tmp_path / "out" / "131_03.bvh").exists()


def test_rotation_min_pop_flag_reaches_the_cleaner(tmp_path, rng):
    src, cols, truth, order = noisy_take(tmp_path, rng)
    r = run_cli(
        src, "--out", tmp_path / "out", "--bones", "LeftShoulder", "--rotation-pop-min-deg", "60"
    )
    assert r.returncode == 0, r.stderr
    out = read_bvh(tmp_path / "out" / "noisy.bvh")
    # the 40-degree glitch is below 60 degrees: kept as captured
    assert angle_deg(out.data[400:402][:, cols], truth[400:402], order).min() > 30.0
    r = run_cli(src, "--out", tmp_path / "o2", "--bones", "all", "--rotation-pop-min-deg", "0.5")
    assert r.returncode == 2 and "--rotation-pop-min-deg must be in [1, 90]" in r.stderr
    assert not (tmp_path / "o2").exists()


def test_the_t_pose_on_frame_0_survives_the_whole_body(tmp_path):
    # 05_20-mb (a MotionBuilder-ready conversion) starts in a T-pose, up to 140 degrees from
    # the dance's first frame: retargeting reads it, the cleaner keeps it
    src = SAMPLES / "05_20-mb.bvh"
    r = run_cli(src, "--out", tmp_path / "out", "--bones", "all", "--report", tmp_path / "r.json")
    assert r.returncode == 0, r.stderr
    before, after = read_bvh(src), read_bvh(tmp_path / "out" / "05_20-mb.bvh")
    far, near = [], []
    for j in before.joints:
        mode = bvh_rotation_mode(j.channels)
        if mode is None:
            continue
        cols = [j.first_column + k for k, c in enumerate(j.channels) if c.endswith("rotation")]
        order = [j.channels[c - j.first_column][0].lower() for c in cols]
        xyz = [cols[order.index(a)] for a in "xyz"]
        step = angle_deg(before.data[:1, xyz], before.data[1:2, xyz], mode)[0]
        moved = angle_deg(after.data[:1, xyz], before.data[:1, xyz], mode)[0]
        (far if step > 30.0 else near).append((j.name, moved))
    assert len(far) >= 5  # the take does start in another pose
    assert max(m for _, m in far) < 1e-3  # kept as captured
    assert max(m for _, m in near) < 3.0  # elsewhere smoothed as any frame, within the bound
    take = json.loads((tmp_path / "r.json").read_text())["takes"][0]
    rep = take["rotations"]
    # the report names scene frames: the BVH's first frame is Blender's frame 1
    kept = {b for b, v in rep.items() if any("frame 1 kept as captured" in n for n in v["notes"])}
    assert {name for name, _ in far} <= kept


def test_the_reference_pose_keeps_its_hip_position(tmp_path):
    # the T-pose frame of 05_20-mb with its hip put 60 mm off the dance's start (as the Daz
    # conversion has it): the rotations say it is a reference pose, so the one first-frame
    # rule keeps it whole, for the hip alone and the whole body alike (issue 17 §4)
    src = SAMPLES / "05_20-mb.bvh"
    text = src.read_text()
    head, motion = text.split("MOTION", 1)
    lines = motion.strip("\n").split("\n")
    first = lines[2].split()
    first[1] = f"{float(first[1]) - 60.0 / 56.44:.4f}"  # 60 mm lower, in CMU units
    take = tmp_path / "tpose.bvh"
    take.write_text(head + "MOTION\n" + "\n".join(lines[:2] + [" ".join(first)] + lines[3:]) + "\n")
    before = read_bvh(take)
    cols = before.root_position_columns()
    r = run_cli(take, "--out", tmp_path / "hip", "--report", tmp_path / "hip.json")
    assert r.returncode == 0, r.stderr
    hip_only = read_bvh(tmp_path / "hip" / "tpose.bvh")
    assert np.abs(hip_only.data[0, cols] - before.data[0, cols]).max() < 1e-4  # kept
    r = run_cli(take, "--out", tmp_path / "all", "--bones", "all", "--report", tmp_path / "r.json")
    assert r.returncode == 0, r.stderr
    body = read_bvh(tmp_path / "all" / "tpose.bvh")
    assert np.abs(body.data[0, cols] - before.data[0, cols]).max() < 1e-4  # kept
    # one rule: the hip alone and the whole body's hip are the same numbers
    assert np.array_equal(body.data[:, cols], hip_only.data[:, cols])
    for report in ("hip.json", "r.json"):
        rep = json.loads((tmp_path / report).read_text())["takes"][0]
        assert rep["first_frame"] == 1
        # scene frames: Blender's importer puts the BVH's first frame on frame 1
        assert any("frame 1 kept as captured" in n for n in rep["notes"]["Hips"])
        assert not any("largest correction" in w and "Hips:" in w for w in rep["warnings"])


def test_a_bad_first_frame_is_repaired_alone_and_with_the_whole_body(tmp_path):
    # 131_03 starts in motion (no reference pose): its hip 68 mm off on the first frame is a
    # bad frame, repaired by the hip alone and the whole body alike (issue 17 §4)
    src = SAMPLES / "131_03.bvh"
    text = src.read_text()
    head, motion = text.split("MOTION", 1)
    lines = motion.strip("\n").split("\n")
    first = lines[2].split()
    first[0] = f"{float(first[0]) + 68.0 / 56.44:.4f}"  # 68 mm along X, in CMU units
    take = tmp_path / "bad.bvh"
    take.write_text(head + "MOTION\n" + "\n".join(lines[:2] + [" ".join(first)] + lines[3:]) + "\n")
    raw, before = read_bvh(src), read_bvh(take)
    cols = before.root_position_columns()
    for flags in ((), ("--bones", "all")):
        out = tmp_path / ("all" if flags else "hip")
        r = run_cli(take, "--out", out, "--report", out / "r.json", *flags)
        assert r.returncode == 0, r.stderr
        cleaned = read_bvh(out / "bad.bvh")
        # back onto the capture's own first frame, within a few mm (the noise and smoothing)
        err_mm = np.abs(cleaned.data[0, cols] - raw.data[0, cols]).max() * 56.44
        assert err_mm < 6.0, (flags, err_mm)
        rep = json.loads((out / "r.json").read_text())["takes"][0]
        assert rep["largest_correction_frame"]["Hips"] == 1  # the scene frame of row 0
        assert any("largest correction" in w and "at frame 1 " in w for w in rep["warnings"])


def _smooth_take(tmp_path, frames: int, frame_time: float):
    """A hip and a 3-joint chain turning smoothly (sines of 20 degrees, 0.5 Hz or 20 frames a
    period, whichever is slower), with 0.2 degrees of noise: nothing to repair."""
    rng = np.random.default_rng(18)
    names = ["Hips", "Spine", "Neck", "Head"]
    head = "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n"
    head += "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
    for k, n in enumerate(names[1:]):
        head += "  " * (k + 1) + f"JOINT {n}\n" + "  " * (k + 1) + "{\n"
        head += "  " * (k + 2) + "OFFSET 0 20 0\n"
        head += "  " * (k + 2) + "CHANNELS 3 Zrotation Xrotation Yrotation\n"
    head += "  " * 4 + "End Site\n" + "  " * 4 + "{\n" + "  " * 5 + "OFFSET 0 10 0\n"
    head += "  " * 4 + "}\n" + "".join("  " * k + "}\n" for k in range(3, -1, -1))
    t = np.arange(frames) * frame_time
    phase = 2 * np.pi * min(0.5, 1 / (20 * frame_time)) * t
    cols = [100 * np.sin(phase), 90 + 0 * t, 30 * t]
    for k in range(len(names)):
        cols += [20 * np.sin(phase + k + a) + rng.normal(0, 0.2, frames) for a in range(3)]
    data = np.stack(cols, 1)
    rows = "\n".join(" ".join(f"{v:.4f}" for v in r) for r in data)
    path = tmp_path / f"take_{frames}.bvh"
    path.write_text(head + f"MOTION\nFrames: {frames}\nFrame Time: {frame_time}\n" + rows + "\n")
    return path


@pytest.mark.parametrize(
    ("frames", "frame_time"),
    [(16, 1 / 120), (24, 1 / 120), (200, 0.0005), (40, 5.0)],
)
def test_all_bones_on_short_takes_and_odd_frame_rates(tmp_path, frames, frame_time):
    # 16-24 frames at 120 fps or 2 kHz: the rotation references were wider than the take
    # (broadcast error); a frame every 5 s: the longest repair was out of its own range
    src = _smooth_take(tmp_path, frames, frame_time)
    r = run_cli(src, "--out", tmp_path / "out", "--bones", "all", "--jobs", "1")
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr and "must be in" not in r.stderr
    raw, out = read_bvh(src), read_bvh(tmp_path / "out" / src.name)
    assert out.data.shape == raw.data.shape
    for j in raw.joints:
        order = bvh_rotation_mode(j.channels)
        if order is None:
            continue
        cols = [j.first_column + k for k, c in enumerate(j.channels) if c.endswith("rotation")]
        cols = sorted(cols, key=lambda c: j.channels[c - j.first_column][0].lower())
        # a capture without glitches: smoothed by about its noise at most
        moved = angle_deg(out.data[:, cols], raw.data[:, cols], order)
        assert moved.max() < 2.0, (j.name, moved.max())


def test_two_joints_with_one_name_are_refused_with_their_lines(tmp_path):
    text = (SAMPLES / "131_01.bvh").read_text()
    assert text.count("JOINT LeftHip\n") == 1 and "JOINT RightHip\n" in text
    src = tmp_path / "twins.bvh"
    src.write_text(text.replace("JOINT RightHip\n", "JOINT LeftHip\n"))
    lines = [
        str(k + 1) for k, ln in enumerate(src.read_text().splitlines()) if "JOINT LeftHip" in ln
    ]
    for bones in ("all", "LeftHip"):
        r = run_cli(src, "--out", tmp_path / "out", "--bones", bones, "--jobs", "1")
        assert r.returncode == 1, r.stderr
        assert f"2 joints are named LeftHip (lines {', '.join(lines)})" in r.stderr, r.stderr
        assert not (tmp_path / "out" / "twins.bvh").exists()
    # the hip alone (the default) is not ambiguous: cleaned as before
    assert run_cli(src, "--out", tmp_path / "out", "--jobs", "1").returncode == 0


def test_a_misspelt_or_missing_rotation_channel_is_said(tmp_path):
    text = (SAMPLES / "131_01.bvh").read_text()
    line = "CHANNELS 3 Zrotation Yrotation Xrotation"
    at = text.index(line, text.index("JOINT LeftHip\n"))
    src = tmp_path / "odd.bvh"
    src.write_text(text[:at] + "CHANNELS 3 Zrotation Yrotation Xrotatoin" + text[at + len(line) :])
    number = src.read_text()[:at].count("\n") + 1
    r = run_cli(src, "--out", tmp_path / "out", "--bones", "all", "--jobs", "1")
    assert r.returncode == 0, r.stderr
    assert f"line {number}: joint LeftHip: 'Xrotatoin' is not a BVH channel" in r.stderr, r.stderr
    assert "joint LeftHip (line " in r.stderr
    assert "its rotation channels (Zrotation Yrotation) are not one each of X, Y and Z" in r.stderr
    raw, out = read_bvh(src), read_bvh(tmp_path / "out" / "odd.bvh")
    j = next(x for x in raw.joints if x.name == "LeftHip")
    cols = slice(j.first_column, j.first_column + 3)
    assert np.array_equal(raw.data[:, cols], out.data[:, cols])  # left as captured
