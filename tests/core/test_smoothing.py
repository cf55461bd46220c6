"""The Smoothing strength (issue 17 §9): 1 is bit-identical to the cleaner before it existed,
larger is smoother (jerk falls monotonically over 0.25, 1, 4) for the hip's location and for
rotations, the repairs do not depend on it, and it is validated like every parameter."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from mocap_clean.core import Params, clean_positions
from mocap_clean.core.rotations import clean_rotations, rotation_params

FPS = 120.0
#: sha256 of the outputs of the take below made by the code before the strength existed
#: (commit e7bbad9, bpy 5.0's numpy 2 and bpy 4.2's numpy 1 alike)
BEFORE_POSITION = "78ed6e1d4a6c2727470fed655a16072eb65663ece2713782b253ea30926f0162"
BEFORE_EULER = "2a29fdc568bf74f712f2b917a21f9d2466dd27d9d2503d0d9d5dbca8c6d13680"
#: the same since the stiff solve's first guess comes from the data (issue 17 §1, round two:
#: test_smoother_first_guess holds that change within 1e-3 degrees / mm of the former
#: solver, with which the digests above still hold: test below)
NOW_POSITION = "77e46f2194fbbb8c0d424c7d3b33498d443a948099e6524f5027e7ecd91399c2"
NOW_EULER = "f6ead34adb41849d55e6f87373e1f2708e10047533f42a77c6ebed10e012bb54"


def noisy_take(seed: int = 17):
    """A closed-form walk-like path (m) and Euler track (rad), 5 s at 120 fps, seeded noise
    (3 mm, 1 degree) and one pop each."""
    rng = np.random.default_rng(seed)
    t = np.arange(600) / FPS
    pos = np.stack([0.8 * np.sin(1.3 * t), 0.05 * np.sin(7.1 * t) + 1.0, 0.3 * np.cos(0.9 * t)], 1)
    pos = pos + rng.normal(0, 0.003, pos.shape)
    pos[200] += [0.05, 0, 0]
    ang = np.stack([0.6 * np.sin(2.1 * t), 0.3 * np.sin(1.1 * t + 0.4), 0.9 * np.cos(0.7 * t)], 1)
    ang = ang + rng.normal(0, np.radians(1.0), ang.shape)
    ang[300] += np.radians(35)
    return pos, ang


def digest(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()


def rms_jerk(x: np.ndarray) -> float:
    """RMS of the third difference times fps^3 (units of x per s^3), the ends left out."""
    d3 = np.diff(x, n=3, axis=0)[20:-20] * FPS**3
    return float(np.sqrt(np.mean(np.sum(d3 * d3, axis=-1))))


def _strength_one_digests() -> tuple[str, str, str]:
    pos, ang = noisy_take()
    rot = clean_rotations(
        ang, FPS, rotation_params(FPS, smoothing=1.0), representation="euler", order="YXZ"
    )
    return (
        digest(clean_positions(pos, FPS).position),
        digest(clean_positions(pos, FPS, Params(smoothing=1.0)).position),
        digest(rot.rotations),
    )


#: the digests were recorded with numpy 1.26 (the core tests' interpreter); numpy 2 rounds
#: some reductions otherwise, and there only these are skipped
NUMPY_OF_THE_DIGESTS = pytest.mark.skipif(
    not np.__version__.startswith("1.26"), reason=f"digests of numpy 1.26, this is {np.__version__}"
)


@NUMPY_OF_THE_DIGESTS
def test_strength_one_is_bit_identical_to_before():
    assert _strength_one_digests() == (NOW_POSITION, NOW_POSITION, NOW_EULER)


@NUMPY_OF_THE_DIGESTS
def test_strength_one_with_the_former_solver_is_the_cleaner_before_the_strength(monkeypatch):
    from mocap_clean.core import outliers, robust

    from .test_smoother_first_guess import former_smooth

    monkeypatch.setattr(robust, "smooth", former_smooth)
    monkeypatch.setattr(outliers, "smooth", former_smooth)
    assert _strength_one_digests() == (BEFORE_POSITION, BEFORE_POSITION, BEFORE_EULER)


def test_location_jerk_falls_monotonically_and_repairs_stay():
    rng = np.random.default_rng(5)
    t = np.arange(600) / FPS
    truth = np.stack([0.8 * np.sin(1.3 * t), 1 + 0.02 * np.sin(2 * t), 0.3 * np.cos(0.9 * t)], 1)
    pos = truth + rng.normal(0, 0.003, truth.shape)
    pos[200] += [0.05, 0, 0]
    runs = [clean_positions(pos, FPS, Params(smoothing=s)) for s in (0.25, 1.0, 4.0)]
    jerks = [rms_jerk(r.position) for r in runs]
    assert jerks[0] > jerks[1] > jerks[2] > 0
    # the jerk the noise leaves (the path's own, closed form, taken out) falls by far more
    left = [rms_jerk(r.position - truth) for r in runs]
    assert left[0] > 1.5 * left[1] > 0
    assert left[1] > 1.5 * left[2] > 0
    # the same repairs at every strength: the search runs at the estimated smoothing
    for r in runs:
        assert np.array_equal(r.repaired, runs[1].repaired)
        assert r.repaired[200]
    # the noise estimate (what "1" means) is the take's, whatever the strength
    assert runs[0].report.noise_mm == runs[2].report.noise_mm


def test_rotation_jerk_falls_monotonically_and_repairs_stay():
    _, ang = noisy_take()
    runs = [
        clean_rotations(
            ang, FPS, rotation_params(FPS, smoothing=s), representation="euler", order="YXZ"
        )
        for s in (0.25, 1.0, 4.0)
    ]
    jerks = [rms_jerk(r.rotations) for r in runs]
    assert jerks[0] > 1.5 * jerks[1] > 0
    assert jerks[1] > 1.5 * jerks[2] > 0
    for r in runs:
        assert np.array_equal(r.repaired, runs[1].repaired)
        assert r.repaired[300]


def test_a_stronger_smoothing_keeps_no_noisy_frame_beside_a_jump():
    # a real shoulder (CMU 131_01) with 3 degrees of noise: a strength of 4 moved frames
    # further than the "beside a jump" rule allowed, and it put their noisy capture back
    # (steps of 11 degrees in a smooth curve)
    from pathlib import Path

    from mocap_clean.take.body import bvh_rotation_mode, clean_rotation_track
    from mocap_clean.take.bvh import read_bvh

    bvh = read_bvh(Path(__file__).resolve().parents[2] / "sample_bvh" / "131_01.bvh")
    joint = next(j for j in bvh.joints if j.name == "LeftShoulder")
    cols = [joint.first_column + k for k, c in enumerate(joint.channels) if c.endswith("rotation")]
    rng = np.random.default_rng(11)
    euler = np.radians(bvh.data[:, cols]) + rng.normal(0, np.radians(3.0), (len(bvh.data), 3))
    mode = bvh_rotation_mode(joint.channels)
    steps, kept = [], []
    for s in (1.0, 2.0, 4.0):
        res = clean_rotation_track(euler, mode, bvh.fps, None, s)
        notes = [n for n in res.report.notes if "beside a jump" in n]
        kept.append(int(notes[0].split()[0]) if notes else 0)
        steps.append(np.degrees(np.abs(np.diff(res.rotations, axis=0)).max()))
    assert kept[2] <= kept[1] <= kept[0]
    assert steps[0] >= steps[1] >= steps[2]


def test_stronger_smoothing_stays_closer_to_a_smooth_truth_when_the_noise_is_underestimated():
    # the use of the control: noise given too small (0.5 mm for 3 mm) leaves jitter; a strength
    # of 4 brings the error to the truth down (a closed-form reference: the noise-free path)
    rng = np.random.default_rng(3)
    t = np.arange(600) / FPS
    truth = np.stack([0.8 * np.sin(1.3 * t), 1.0 + 0 * t, 0.3 * np.cos(0.9 * t)], 1)
    noisy = truth + rng.normal(0, 0.003, truth.shape)
    err = [
        np.sqrt(np.mean((clean_positions(noisy, FPS, Params(noise_m=5e-4, smoothing=s)).position
                         - truth) ** 2))
        for s in (1.0, 4.0)
    ]  # fmt: skip
    assert err[1] < 0.9 * err[0]  # measured: 2.88 mm -> 2.47 mm


@pytest.mark.parametrize("bad", [0.2, 4.5, 0.0, -1.0, float("nan")])
def test_out_of_range_strength_is_refused(bad):
    with pytest.raises(ValueError, match=r"smoothing must be in \[0.25, 4\]"):
        Params(smoothing=bad)
