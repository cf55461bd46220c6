"""``--frames A-B``, ``--blend`` and ``--smoothing`` (issue 17 §8, §9) on BVH takes: rows outside
the range written byte for byte as read, the cleaned part ramped in at each edge, the
strength recorded in the report and smoother output for a larger one, and clear usage errors
for bad ranges."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mocap_clean.batch.bvh_takes import clean_bvh_take
from mocap_clean.core import Params
from mocap_clean.take.bvh import read_bvh
from mocap_clean.take.pipeline import TakeError

from .test_cli import SAMPLES, run_cli

NOISE_UNITS = 0.005 / (0.0254 / 0.45)  # 5 mm in CMU units


def noisy_hip_take(tmp_path, rng):
    """131_03 (1102 frames, 120 fps) with 5 mm of noise on the hip's position."""
    src = SAMPLES / "131_03.bvh"
    bvh = read_bvh(src)
    hip = next(i for i, j in enumerate(bvh.joints) if j.name == "Hips")
    cols = bvh.position_columns(hip)
    head, motion = src.read_text().split("MOTION", 1)
    lines = motion.strip("\n").split("\n")
    rows = [ln.split() for ln in lines[2:]]
    for r in rows:
        for c in cols:
            r[c] = f"{float(r[c]) + rng.normal(0, NOISE_UNITS):.4f}"
    out = tmp_path / "noisy.bvh"
    out.write_text(head + "MOTION\n" + "\n".join(lines[:2] + [" ".join(r) for r in rows]) + "\n")
    return out, cols


def motion_rows(path) -> list[str]:
    return path.read_text().split("MOTION")[1].strip("\n").split("\n")[2:]


def hip(path, cols) -> np.ndarray:
    return np.array([[float(r.split()[c]) for c in cols] for r in motion_rows(path)])


def test_frames_clean_only_the_range_and_ramp_in(tmp_path, rng):
    src, cols = noisy_hip_take(tmp_path, rng)
    report = tmp_path / "r.json"
    r = run_cli(src, "--out", tmp_path / "out", "--frames", "301-700", "--blend", "0.1",
                "--report", report)  # fmt: skip
    assert r.returncode == 0, r.stderr
    before, after = motion_rows(src), motion_rows(tmp_path / "out" / "noisy.bvh")
    assert len(before) == len(after) == 1102
    # BVH frames count from 1: rows 301-700 are indices 300-699
    outside = [k for k in range(1102) if not 300 <= k <= 699]
    assert all(before[k] == after[k] for k in outside)  # byte for byte
    assert all(before[k] != after[k] for k in range(300, 700))
    raw, out = hip(src, cols), hip(tmp_path / "out" / "noisy.bvh", cols)
    dev = np.linalg.norm(out - raw, axis=1)
    blend = 12  # 0.1 s at 120 fps
    full = dev[300 + blend : 700 - blend]
    assert full.mean() > 0.5 * NOISE_UNITS  # the noise is taken out in the middle
    # the ramp: the d-th frame from an edge moves at most sin^2(pi d / 26) of what the
    # cleaned part moves (the blend is w * clean + (1 - w) * raw)
    d = np.arange(1, blend + 1)
    w = np.sin(math.pi * d / (2 * (blend + 1))) ** 2
    bound = 4.0 * NOISE_UNITS * w + 1e-4  # the clean moves a frame by < 4 sigma
    assert np.all(dev[300 : 300 + blend] <= bound)
    assert np.all(dev[700 - blend : 700][::-1] <= bound)
    assert dev[300] < 0.1 * full.mean()  # no step where the cleaned part begins
    entry = json.loads(report.read_text())["takes"][0]
    assert entry["part"]["frames"] == "frames 301-700"
    assert entry["part"]["blend_frames"] == blend
    assert entry["part"]["frames_cleaned"] == 400
    assert any("cleaned only the part 301-700 of the take" in n for n in entry["notes"]["Hips"])


def test_a_parts_report_warns_of_the_part_only(tmp_path, rng):
    # a 60 mm pop outside the range (in the context cleaned around it) is not written, and
    # the report names no correction there
    src, cols = noisy_hip_take(tmp_path, rng)
    head, motion = src.read_text().split("MOTION", 1)
    lines = motion.strip("\n").split("\n")
    row = lines[2 + 250].split()
    row[cols[0]] = f"{float(row[cols[0]]) + 0.06 / (0.0254 / 0.45):.4f}"
    lines[2 + 250] = " ".join(row)
    src.write_text(head + "MOTION\n" + "\n".join(lines) + "\n")
    report = tmp_path / "r.json"
    r = run_cli(src, "--out", tmp_path / "out", "--frames", "301-700", "--report", report)
    assert r.returncode == 0, r.stderr
    entry = json.loads(report.read_text())["takes"][0]
    assert not any("largest correction" in w for w in entry["warnings"]), entry["warnings"]
    assert entry["largest_correction_mm"]["Hips"] < 30


def test_frames_with_every_bone_leave_the_rest_as_read(tmp_path):
    src = SAMPLES / "131_03.bvh"
    r = run_cli(src, "--out", tmp_path / "out", "--bones", "all", "--frames", "1-200")
    assert r.returncode == 0, r.stderr
    before, after = motion_rows(src), motion_rows(tmp_path / "out" / "131_03.bvh")
    assert before[200:] == after[200:]
    assert before[:200] != after[:200]


def rms_jerk(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(np.diff(x, n=3, axis=0) ** 2, axis=1))))


def test_smoothing_is_recorded_and_smooths_more(tmp_path, rng):
    src, cols = noisy_hip_take(tmp_path, rng)
    jerks = []
    for s in ("0.25", "1", "4"):
        out = tmp_path / f"out{s}"
        r = run_cli(src, "--out", out, "--smoothing", s, "--report", out / "r.json")
        assert r.returncode == 0, r.stderr
        assert json.loads((out / "r.json").read_text())["params"]["smoothing"] == float(s)
        jerks.append(rms_jerk(hip(out / "noisy.bvh", cols)))
    assert jerks[0] > jerks[1] > jerks[2]


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--frames", "400-101"], "--frames 400-101: the first frame 400 is after the last 101"),
        (["--frames", "1-10"], "--frames 1-10 holds 10 frames; cleaning needs at least 16"),
        (["--frames", "ten-twenty"], "give a frame range as A-B, e.g. 101-220"),
        (["--blend", "-1"], "--blend must be in [0, 10] s, got -1.0"),
        (["--smoothing", "5"], "--smoothing must be in [0.25, 4], got 5.0"),
        (["--frames", "1-100", "--bones", "all", "--lock-feet"], "use one of them"),
        # the keys outside the range were reduced too (a probe after torture run 20)
        (["--frames", "1-100", "--format", "blend", "--reduce-keys"], "--reduce-keys reduces"),
    ],
)
def test_bad_ranges_and_strengths_are_usage_errors(tmp_path, flags, message):
    r = run_cli(SAMPLES / "131_03.bvh", "--out", tmp_path / "out", *flags)
    assert r.returncode == 2, r.stderr
    assert message in r.stderr
    assert not (tmp_path / "out").exists()  # nothing done


def test_a_range_outside_a_bvh_take_is_a_usage_error(tmp_path):
    r = run_cli(SAMPLES / "131_03.bvh", "--out", tmp_path / "out", "--frames", "1000-1200")
    assert r.returncode == 2
    assert "--frames 1000-1200 reaches outside" in r.stderr
    assert "which has frames 1-1102 (BVH frames count from 1)" in r.stderr
    assert not (tmp_path / "out").exists()
    r = run_cli(SAMPLES / "131_03.bvh", "--out", tmp_path / "out", "--frames=0-100")
    assert r.returncode == 2 and "reaches outside" in r.stderr


def test_the_take_checks_its_range_itself(tmp_path):
    # what the up-front count cannot see (a take read by the worker) is that take's failure
    with pytest.raises(TakeError, match="frames 1000-1200 reach outside the take, which has"):
        clean_bvh_take(
            str(SAMPLES / "131_03.bvh"), str(tmp_path / "x.bvh"), Params(), "auto", [],
            {"warnings": []}, frames=(1000, 1200),
        )  # fmt: skip
