"""Rotation cleaning (a first step of issue 11): conversions against scipy, continuity (sign
flips, 360-degree wraps, near gimbal lock), pops, noise, clean input, gaps, determinism."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mocap_clean.core.rotations import (
    ORDERS,
    axis_angle_to_quat,
    clean_rotations,
    continuous,
    euler_to_quat,
    quat_exp,
    quat_mul,
    quat_to_axis_angle,
    quat_to_euler,
    rotation_params,
)


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between rotations given as (w, x, y, z) quaternions, degrees (scipy)."""
    ra, rb = (Rotation.from_quat(q[:, [1, 2, 3, 0]]) for q in (a, b))
    return np.degrees((ra.inv() * rb).magnitude())


def motion(fps: float, seconds: float = 10.0) -> np.ndarray:
    """A smooth Euler track (x, y, z components, radians): swings and a steady turn."""
    t = np.arange(int(seconds * fps)) / fps
    return np.stack(
        [0.6 * np.sin(2 * np.pi * 0.5 * t), 0.3 * np.sin(2 * np.pi * 0.8 * t + 1), 1.0 * t], 1
    )


@pytest.mark.parametrize("order", ORDERS)
def test_euler_conversions_match_scipy(order, rng):
    e = rng.uniform(-1.5, 1.5, (200, 3))
    e[:10, "XYZ".index(order[1])] = np.radians(89.9)  # the middle angle near gimbal lock
    q = euler_to_quat(e, order)
    ref = Rotation.from_euler(order.lower(), e[:, ["XYZ".index(c) for c in order]])
    ref_q = ref.as_quat()[:, [3, 0, 1, 2]]  # scipy: (x, y, z, w)
    assert angle_deg(q, ref_q).max() < 1e-6
    back = quat_to_euler(q, order, near=e)
    assert np.abs(back - e).max() < 1e-6
    # the other solution is the same rotation
    other = quat_to_euler(q, order, near=e + np.array([np.pi, 0, np.pi]))
    assert angle_deg(euler_to_quat(other, order), q).max() < 1e-6


def test_quaternion_sign_flips_are_removed(rng):
    q = euler_to_quat(motion(120.0), "XYZ")
    flipped = q * rng.choice([-1.0, 1.0], (len(q), 1))
    c = continuous(flipped)
    assert np.all(np.sum(c[1:] * c[:-1], axis=1) > 0)
    assert np.array_equal(c[0], flipped[0])  # the first frame's sign is kept
    r = clean_rotations(flipped, 120.0, representation="quaternion")
    assert np.all(np.sum(r.rotations[1:] * r.rotations[:-1], axis=1) > 0)
    assert np.sign(r.rotations[0] @ flipped[0]) > 0


@pytest.mark.parametrize("order", ["XYZ", "ZXY"])
def test_noise_pops_and_wraps(order, rng):
    fps = 120.0
    true = motion(fps)
    y = true + rng.normal(0, np.radians(1.0), true.shape)
    y[500:502] += np.radians(40) * np.array([1.0, -0.5, 0.3])  # a two-frame solver glitch
    y[800:, 0] += 2 * np.pi  # one channel wrapped by 360 degrees for the rest of the take
    r = clean_rotations(y, fps, representation="euler", order=order)
    qt, qc, qy = (euler_to_quat(a, order) for a in (true, r.rotations, y))
    err, raw = angle_deg(qc, qt), angle_deg(qy, qt)
    assert np.sqrt(np.mean(err**2)) < 0.3 * np.sqrt(np.mean(raw**2))
    assert err[500:502].max() < 3.0 and raw[500:502].min() > 30.0
    assert r.repaired[500:502].all() and r.report.largest_correction_deg > 30.0
    # no 360-degree step that the motion does not make; the input's first winding kept
    assert np.degrees(np.abs(np.diff(r.rotations, axis=0))).max() < 5.0
    assert np.abs(r.rotations[0] - y[0]).max() < np.radians(5.0)
    assert r.report.noise_deg == pytest.approx(1.0, rel=0.35)


def test_clean_rotation_is_left_alone():
    true = motion(120.0)
    r = clean_rotations(true, 120.0, representation="euler", order="XYZ")
    assert angle_deg(euler_to_quat(r.rotations, "XYZ"), euler_to_quat(true, "XYZ")).max() < 0.01
    assert not r.repaired.any()


def test_angular_velocity_of_a_steady_turn():
    fps = 60.0
    t = np.arange(600) / fps
    e = np.stack([0 * t, 0 * t, 2.0 * t], 1)  # 2 rad/s about Z
    r = clean_rotations(e, fps, representation="euler", order="XYZ")
    assert np.abs(r.angular_velocity[5:-5] - [0, 0, 2.0]).max() < 1e-3


def test_gaps_deterministic_and_bad_input(rng):
    y = motion(120.0) + rng.normal(0, np.radians(0.5), (1200, 3))
    y[300:310] = np.nan
    a = clean_rotations(y, 120.0, representation="euler", order="YXZ")
    b = clean_rotations(y.copy(), 120.0, representation="euler", order="YXZ")
    assert np.isfinite(a.rotations).all() and a.repaired[300:310].all()
    assert np.array_equal(a.rotations, b.rotations)
    with pytest.raises(ValueError, match="order must be one of"):
        clean_rotations(y, 120.0, representation="euler", order="XXY")
    with pytest.raises(ValueError, match=r"shape \(N, 4\)"):
        clean_rotations(y, 120.0, representation="quaternion")
    with pytest.raises(ValueError, match="zero length"):
        clean_rotations(np.zeros((100, 4)), 120.0, representation="quaternion")


def test_gap_longer_than_the_reference_at_30_fps(rng):
    # at 30 fps the moving reference spans 3 frames: a 6-frame gap has frames with no valid
    # neighbour in reach, which hold the nearest reference (they came out NaN before)
    fps = 30.0
    true = motion(fps, 20.0)
    y = true + rng.normal(0, np.radians(0.5), true.shape)
    y[200:206] = np.nan
    r = clean_rotations(y, fps, representation="euler", order="XYZ")
    assert np.isfinite(r.rotations).all() and r.repaired[200:206].all()
    err = angle_deg(euler_to_quat(r.rotations, "XYZ"), euler_to_quat(true, "XYZ"))
    assert err[200:206].max() < 5.0


def displaced(rng, offset_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """(true, observed) quaternions at 120 fps: 0.3 s displaced by ``offset_deg`` in the
    bone's frame (a swapped marker feeding the solver), noise 0.3 degrees."""
    true = euler_to_quat(motion(120.0), "XYZ")
    noise = rng.normal(0, np.radians(0.3), (len(true), 3))
    noise[600:636] += np.radians(offset_deg) * np.array([0.0, 0.6, 0.8])
    return true, quat_mul(true, quat_exp(noise))


def test_a_long_displaced_stretch_is_not_repaired_by_default(rng):
    # rotation glitches last a few frames; a 0.3 s displaced stretch may be real motion
    true, y = displaced(rng, 25.0)
    r = clean_rotations(y, 120.0, representation="quaternion")
    # kept: at most its edges (a one-frame 25 degree step each) are rounded or bridged
    assert not r.repaired[:598].any() and not r.repaired[604:632].any()
    assert not r.repaired[640:].any()
    assert angle_deg(r.rotations[604:629], y[604:629]).max() < 2.0


def test_a_long_displaced_segment_keeps_its_motion_when_asked(rng):
    # with longer repairs allowed it is repaired as an offset, the motion inside it kept
    true, y = displaced(rng, 25.0)
    params = replace(rotation_params(120.0), outlier_max_segment_s=1.0)
    r = clean_rotations(y, 120.0, params, representation="quaternion")
    err = angle_deg(r.rotations, true)
    assert r.repaired[600:636].all() and (600, 636) in r.report.segments
    assert err[600:636].max() < 1.0 and np.sqrt(np.mean(err**2)) < 0.3


def test_a_fast_flick_is_motion_not_a_glitch(rng):
    # a hand flicked by 30 degrees in 0.025 s and back 0.5 s later (1200 deg/s, abrupt
    # starts and stops), noise 1 degree: neither the turn nor the half second between is a
    # glitch. (Searched for as a displaced segment, the half second was "repaired" - 120 to
    # 185 frames of real motion removed, errors of 26-32 degrees - in 4 of 6 seeds.)
    fps = 120.0
    t = np.arange(1200) / fps
    angle = np.zeros_like(t)
    for start in (3.0, 5.0, 7.5):
        angle += np.radians(30.0) * (
            np.clip((t - start) / 0.025, 0, 1) - np.clip((t - start - 0.5) / 0.025, 0, 1)
        )
    axis = np.array([0.3, 0.9, 0.3]) / np.linalg.norm([0.3, 0.9, 0.3])
    true = quat_exp(angle[:, None] * axis)
    y = quat_mul(true, quat_exp(rng.normal(0, np.radians(1.0), (len(t), 3))))
    r = clean_rotations(y, fps, representation="quaternion")
    err, raw = angle_deg(r.rotations, true), angle_deg(y, true)
    assert r.repaired.sum() <= 6
    assert np.sqrt(np.mean(err**2)) < 0.6 * np.sqrt(np.mean(raw**2))


def test_axis_angle_round_trip_and_cleaning(rng):
    fps = 120.0
    true_q = euler_to_quat(motion(fps), "XYZ")
    r = Rotation.from_quat(true_q[:, [1, 2, 3, 0]]).as_rotvec()  # scipy's axis * angle
    angle = np.linalg.norm(r, axis=1)
    aa = np.concatenate([angle[:, None], r / angle[:, None]], axis=1)
    aa[300:] *= -1.0  # the same rotations as (-angle, -axis): the output keeps that side
    aa[600:, 0] += 2 * np.pi  # and a turn's winding
    back = quat_to_axis_angle(axis_angle_to_quat(aa), near=aa)
    assert np.abs(back - aa).max() < 1e-9
    noisy = quat_mul(true_q, quat_exp(rng.normal(0, np.radians(1.0), (len(aa), 3))))
    noisy_aa = quat_to_axis_angle(noisy, near=aa)
    out = clean_rotations(noisy_aa, fps, representation="axis_angle")
    err = angle_deg(axis_angle_to_quat(out.rotations), true_q)
    raw = angle_deg(noisy, true_q)
    assert np.sqrt(np.mean(err**2)) < 0.4 * np.sqrt(np.mean(raw**2))
    assert np.abs(out.rotations[:, 0] - aa[:, 0]).max() < np.radians(10.0)  # same winding
    assert np.all(np.sum(out.rotations[:, 1:] * aa[:, 1:], axis=1) > 0.9)  # same side


@pytest.mark.parametrize("start", [101, 150, 222])
def test_a_three_frame_pop_at_30_fps(rng, start):
    # at 30 fps a 3-frame 60-degree glitch fills half of the search's 7-frame reference: a
    # plain local fit follows it, and the frames beside it were "repaired" instead
    fps = 30.0
    true = euler_to_quat(motion(fps, 12.0), "ZXY")
    y = quat_mul(true, quat_exp(rng.normal(0, np.radians(1.0), (len(true), 3))))
    y[start : start + 3] = quat_mul(
        y[start : start + 3], quat_exp(np.radians(60.0) * np.array([0.6, 0.0, 0.8]))
    )
    r = clean_rotations(y, fps, representation="quaternion")
    err = angle_deg(r.rotations, true)
    assert r.repaired[start : start + 3].all()
    assert err[start - 2 : start + 5].max() < 6.0


def test_many_bones_are_each_cleaned_as_alone(rng):
    from mocap_clean.take.body import clean_rotation_track, clean_rotation_tracks

    fps = 120.0
    e = motion(fps, 5.0) + rng.normal(0, np.radians(0.7), (600, 3))
    q = euler_to_quat(motion(fps, 5.0)[::-1], "XYZ")
    q[200] = quat_mul(q[200], quat_exp(np.radians(40.0) * np.array([1.0, 0.0, 0.0])))
    aa = np.concatenate([np.full((600, 1), 0.5), np.tile([0.0, 0.0, 1.0], (600, 1))], 1)
    aa[:, 0] += rng.normal(0, np.radians(0.5), 600)
    tracks = [(e, "ZYX"), (q, "QUATERNION"), (aa, "AXIS_ANGLE"), (np.full((600, 3), np.nan), "XYZ")]
    with pytest.raises(ValueError, match="all NaN"):
        clean_rotation_tracks(tracks, fps)
    seen = []
    many = clean_rotation_tracks(tracks[:3], fps, progress=lambda d, t: seen.append((d, t)))
    assert seen == [(1, 3), (2, 3), (3, 3)]
    for (values, mode), res in zip(tracks[:3], many, strict=True):
        alone = clean_rotation_track(values, mode, fps)
        assert np.array_equal(res.rotations, alone.rotations)
    assert many[1].repaired[200] and not many[0].repaired.any()


def slow_nearest_previous(q: np.ndarray, order: str, start: np.ndarray) -> np.ndarray:
    """The rule written frame by frame: of the two Euler solutions at any winding, the one
    nearest the previous frame (the first: nearest ``start``); solutions from scipy."""
    rot = Rotation.from_quat(q[:, [1, 2, 3, 0]])
    idx = ["XYZ".index(c) for c in order]
    out, prev = [], start
    for r in rot:
        a = np.empty(3)
        a[idx] = r.as_euler(order.lower())  # scipy's principal solution, the order's axes
        b = a.copy()
        b[idx[0]] += np.pi
        b[idx[1]] = np.pi - a[idx[1]]
        b[idx[2]] += np.pi
        cands = [c + 2 * np.pi * np.round((prev - c) / (2 * np.pi)) for c in (a, b)]
        prev = min(cands, key=lambda c: float(np.sum((c - prev) ** 2)))
        out.append(prev)
    return np.array(out)


@pytest.mark.parametrize("order", ["XYZ", "ZXY", "YZX"])
def test_euler_output_does_not_flip_through_gimbal_lock(order, rng):
    # the middle angle swings past 90 degrees: the principal solution (what many converters
    # write) flips the other two angles by 180 degrees there; the rotation does not
    fps = 120.0
    t = np.arange(1200) / fps
    mid = "XYZ".index(order[1])
    e = np.stack([0.8 * np.sin(0.9 * t), 0.6 * np.cos(0.7 * t), 0.5 * t], 1)
    e[:, mid] = np.radians(75.0) + np.radians(30.0) * np.sin(0.5 * t)  # 45..105 degrees
    q = euler_to_quat(e, order)
    y = quat_to_euler(q, order)  # flips where the middle angle crosses 90
    assert np.degrees(np.abs(np.diff(y, axis=0))).max() > 150.0
    noisy = euler_to_quat(y, order)
    noisy = quat_mul(noisy, quat_exp(rng.normal(0, np.radians(0.3), (len(t), 3))))
    y_noisy = quat_to_euler(noisy, order)
    r = clean_rotations(y_noisy, fps, representation="euler", order=order)
    # no flip (near the lock itself X and Z are ill-conditioned: tens of degrees a frame)
    assert np.degrees(np.abs(np.diff(r.rotations, axis=0))).max() < 90.0
    assert angle_deg(euler_to_quat(r.rotations, order), q).max() < 2.0
    ref = slow_nearest_previous(euler_to_quat(r.rotations, order), order, y_noisy[0])
    assert np.abs(ref - r.rotations).max() < 1e-6


def test_min_pop_setting_decides_which_glitches_are_repaired(rng):
    from mocap_clean.core.rotations import RotationSettings

    fps = 120.0
    true = euler_to_quat(motion(fps, 6.0), "XYZ")
    y = quat_mul(true, quat_exp(rng.normal(0, np.radians(0.5), (len(true), 3))))
    y[300] = quat_mul(y[300], quat_exp(np.radians(20.0) * np.array([0.0, 0.6, 0.8])))
    default = clean_rotations(y, fps, representation="quaternion")
    assert default.repaired[300] and angle_deg(default.rotations[300:301], true[300:301])[0] < 3
    high = rotation_params(fps, RotationSettings(pop_min_deg=30.0))
    # the multi-frame threshold follows: 1.6x, as the default's 5 / 8 degrees
    assert np.isclose(high.swap_min_offset_m, np.radians(48.0))
    assert rotation_params(fps) == rotation_params(fps, RotationSettings())
    kept = clean_rotations(y, fps, high, representation="quaternion")
    assert not kept.repaired[300]
    # not repaired: smoothed as any frame, within the safety net's 8 sigma of the capture
    moved = angle_deg(kept.rotations[300:301], y[300:301])[0]
    assert moved <= 8 * kept.report.noise_deg
    assert angle_deg(kept.rotations[300:301], true[300:301])[0] > 10
    for bad in (0.5, 91.0, "5"):
        with pytest.raises(ValueError, match="pop_min_deg"):
            RotationSettings(pop_min_deg=bad)


@pytest.mark.parametrize(("representation", "fps"), [("euler", 120.0), ("quaternion", 30.0)])
def test_a_reference_pose_on_frame_0_is_kept_as_captured(rng, representation, fps):
    # MotionBuilder-ready takes (CMU's cgspeed conversions, their FBX) start with a T-pose
    # that retargeting reads: it is no glitch to repair, and must not pull the motion
    true = euler_to_quat(motion(fps, 8.0), "ZXY")
    y = quat_mul(true, quat_exp(rng.normal(0, np.radians(0.5), (len(true), 3))))
    y[0] = [1.0, 0.0, 0.0, 0.0]  # the rest pose, 60-110 degrees from the first frames
    values = quat_to_euler(y, "ZXY", near=motion(fps, 8.0)) if representation == "euler" else y
    r = clean_rotations(values, fps, representation=representation, order="ZXY")
    assert np.array_equal(r.rotations[0], values[0]) and not r.repaired[0]
    out_q = euler_to_quat(r.rotations, "ZXY") if representation == "euler" else r.rotations
    # the frames after it as well cleaned as without it
    alone = clean_rotations(values[1:], fps, representation=representation, order="ZXY")
    alone_q = (
        euler_to_quat(alone.rotations, "ZXY") if representation == "euler" else alone.rotations
    )
    assert angle_deg(out_q[1:], alone_q).max() < 1.0  # (the noise estimate sees one more frame)
    assert angle_deg(out_q[1:6], true[1:6]).max() < 1.5
    assert any("frame 0 kept as captured" in n for n in r.report.notes)
    assert r.report.largest_correction_deg < 5.0  # no 100-degree "repair" reported


def test_quiet_noise_is_the_noise_of_the_quietest_stretches(rng):
    from mocap_clean.core import noise

    sigma = 0.01
    y = rng.normal(0, sigma, (1, 3000, 3))
    z = noise.differences(y)[0]
    usable = np.ones(len(z), bool)
    quiet = noise.quiet_noise(z, usable, 120)
    assert 0.7 * sigma < quiet < 1.05 * sigma  # white noise: the quiet windows show it all
    held = y.copy()
    held[0, :1500] = 0.0  # an exact hold: no noise there, and no evidence of none
    zh = noise.differences(held)[0]
    assert noise.quiet_noise(zh, usable, 120) < 0.1 * sigma  # counted, the hold says "silent"
    fresh = np.arange(len(zh)) >= 1500
    assert 0.7 * sigma < noise.quiet_noise(zh, fresh, 120) < 1.05 * sigma
    assert noise.quiet_noise(zh, np.arange(len(zh)) >= 2800, 120) is None  # too few windows


def test_fast_motion_at_30_fps_is_not_smoothed_as_noise(monkeypatch):
    # 05_20's dance at 30 fps: the left foot's fast steps reach the top of the spectrum, where
    # a fit over the whole take reads them as 1.8 degrees of noise (0.4 at 120 fps); its
    # quiet stretches show the real noise, and the clean take is left nearly as it is
    import mocap_clean.core.rotations as rot
    from mocap_clean.take.body import bvh_rotation_mode
    from mocap_clean.take.bvh import read_bvh

    from .test_field import SAMPLES

    bvh = read_bvh(SAMPLES / "05_20-mb.bvh")
    foot = next(j for j in bvh.joints if j.name == "LeftFoot")
    cols = {c[0].lower(): foot.first_column + k for k, c in enumerate(foot.channels)}
    order = bvh_rotation_mode(foot.channels)
    e = np.radians(bvh.data[::4][:, [cols["x"], cols["y"], cols["z"]]])
    true = euler_to_quat(e, order)
    capped = clean_rotations(e, 30.0, representation="euler", order=order)
    assert any("quietest stretches" in n for n in capped.report.notes)
    monkeypatch.setattr(rot, "QUIET_NOISE_FACTOR", 1e6)  # the cap off
    plain = clean_rotations(e, 30.0, representation="euler", order=order)
    moved_c = angle_deg(euler_to_quat(capped.rotations, order), true)[1:].mean()
    moved_p = angle_deg(euler_to_quat(plain.rotations, order), true)[1:].mean()
    assert moved_c < 0.4 * moved_p and moved_c < 1.0
    assert capped.report.noise_deg < 0.5 * plain.report.noise_deg


def test_white_noise_is_not_capped_and_high_rates_never_are(rng):
    # the cap is for motion that passes for noise: white noise on slow motion at 30 fps shows
    # the same level in its quiet stretches
    fps = 30.0
    true = euler_to_quat(motion(fps, 20.0), "XYZ")
    y = quat_mul(true, quat_exp(rng.normal(0, np.radians(1.0), (len(true), 3))))
    r = clean_rotations(y, fps, representation="quaternion")
    assert not any("quietest stretches" in n for n in r.report.notes)
    assert 0.8 < r.report.noise_deg < 1.3
    # from 53 fps the top of the spectrum is free of motion: the global estimate stands
    from mocap_clean.take.body import bvh_rotation_mode
    from mocap_clean.take.bvh import read_bvh

    from .test_field import SAMPLES

    bvh = read_bvh(SAMPLES / "05_20-mb.bvh")
    foot = next(j for j in bvh.joints if j.name == "LeftFoot")
    cols = {c[0].lower(): foot.first_column + k for k, c in enumerate(foot.channels)}
    e = np.radians(bvh.data[:, [cols["x"], cols["y"], cols["z"]]])
    r = clean_rotations(e, 120.0, representation="euler", order=bvh_rotation_mode(foot.channels))
    assert not any("quietest stretches" in n for n in r.report.notes)


def test_locations_keep_the_frames_their_rotations_kept(rng):
    from mocap_clean.core import Params, clean_many
    from mocap_clean.take.body import clean_locations, location_keep_first, reference_pose_frames

    kept = [replace(_report(), first_frames_kept=k) for k in (1, 0, 0, 0)]
    assert reference_pose_frames(kept) == 0  # one bone is not a reference pose of the take
    assert reference_pose_frames(kept[:1]) == 1  # ... unless it is the only one cleaned
    assert reference_pose_frames([replace(_report(), first_frames_kept=1)] * 3) == 1
    rotations = {"Hips": kept[0], "Spine": kept[1]}
    assert location_keep_first(["Hips", "Spine", "Foot"], rotations, 0) == [1, 0, 0]
    assert location_keep_first(["Hips", "Spine"], rotations, 2) == [2, 2]
    fps = 120.0
    t = np.arange(600) / fps
    walk = np.stack([1.2 * t, 0.9 + 0.02 * np.sin(2 * np.pi * 2 * t), 0 * t], 1)
    world = np.stack([walk, walk + 0.3]) + rng.normal(0, 0.003, (2, 600, 3))
    world[0, 0] += [0.0, -0.06, 0.0]  # a reference pose's lower hip
    out = clean_locations(world, fps, Params(), [1, 0])
    assert np.array_equal(out.position[0, 0], world[0, 0]) and not out.repaired[0, 0]
    assert np.abs(out.position[0, 1:5] - walk[1:5]).max() < 0.006  # the motion not pulled
    alone = clean_many(world[1:], fps, Params())
    assert np.array_equal(out.position[1], alone.position[0])
    assert out.report[1] == alone.report[0]
    rep = out.report[0]
    assert rep.frames_missing == 0 and not any("missing" in w for w in rep.warnings)
    assert any("frame 0 kept as captured" in n for n in rep.notes)


def _report():
    return clean_rotations(motion(120.0, 1.0), 120.0, representation="euler").report


def knee_take(fps: float, rng, noise_deg: float = 0.5) -> tuple[np.ndarray, slice]:
    """A support knee (Euler XYZ, radians): bends of up to 60 degrees about X, and a 0.4 s
    stretch where the solver clamps the straight leg at exactly 0 on all three channels."""
    t = np.arange(int(6 * fps)) / fps
    bend = np.radians(60.0) * np.clip(np.sin(2 * np.pi * 0.6 * t), 0, None) ** 2
    e = np.stack([bend, 0.05 * np.sin(t), 0.03 * np.cos(t)], 1)
    e = e + rng.normal(0, np.radians(noise_deg), e.shape)
    e[:, 0] = np.maximum(e[:, 0], 0.0)  # the solver's limit: never bent backwards
    hold = slice(int(2.0 * fps), int(2.4 * fps))
    e[hold] = 0.0
    return e, hold


@pytest.mark.parametrize("fps", [30.0, 120.0])
def test_a_held_straight_knee_stays_held_and_within_its_range(rng, fps):
    # issue 15: Whole Body turned a knee held at exactly 0 degrees for 0.4 s into a smooth
    # bump to +30 (bent backwards): a hold was filled as a marker dropout
    e, hold = knee_take(fps, rng)
    r = clean_rotations(e, fps, representation="euler", order="XYZ")
    assert np.array_equal(r.rotations[hold], e[hold])
    assert not r.repaired[hold].any()
    lo = e[:, 0].min() - np.radians(0.5) - 1e-12
    assert r.rotations[:, 0].min() >= lo  # never across the limit the capture keeps
    # and the noise is still smoothed off the hold
    out = np.ones(len(e), bool)
    out[hold] = False
    assert np.abs(r.rotations[out] - e[out]).max() > np.radians(0.1)


def test_fast_real_motion_without_noise_is_not_repaired():
    # issue 15: a clean 30 fps dance, no measurable noise: a hand flick of 22-35 degrees a
    # frame was "repaired" (cut to ~15 a frame). It builds up and slows down over its
    # neighbours: motion, not a glitch. The flick's steps below are eyesjapan_sample's
    # LeftElbow around frame 450 (6, 12, 24, 33, 5, 15, 2, 6 degrees a frame).
    fps = 30.0
    steps = np.radians([0.5] * 40 + [6.4, 11.5, 24.0, 33.0, 5.0, 15.4, 2.1, 6.0] + [0.5] * 40)
    angle = np.concatenate([[0.0], np.cumsum(steps)])
    axis = np.array([0.2, 0.9, 0.4]) / np.linalg.norm([0.2, 0.9, 0.4])
    q = quat_exp(np.round(angle, 4)[:, None] * axis)  # written to 4 decimals
    r = clean_rotations(q, fps, representation="quaternion")
    assert r.report.frames_repaired == 0
    assert angle_deg(r.rotations, q).max() < 0.1  # the rounding smoothed, nothing cut


def test_a_pop_on_a_moving_bone_still_needs_to_stand_out(rng):
    # a 40-degree pop while the bone turns 3 degrees a frame is a glitch (repaired); the same
    # pop while it turns 30 a frame is no clearer than the motion: kept, and the notes say so
    fps = 30.0
    axis = np.array([0.0, 0.0, 1.0])
    for speed, expect in ((3.0, True), (30.0, False)):
        angle = np.radians(speed) * np.arange(120)
        true = quat_exp(angle[:, None] * axis)
        y = quat_mul(true, quat_exp(rng.normal(0, np.radians(0.3), (120, 3))))
        y[60] = quat_mul(y[60], quat_exp(np.radians(40.0) * np.array([1.0, 0.0, 0.0])))
        r = clean_rotations(y, fps, representation="quaternion")
        assert bool(r.repaired[60]) is expect
        if not expect:
            assert any("kept as captured" in n for n in r.report.notes)


def test_a_jump_the_data_never_comes_back_from_is_not_smoothed_across(rng):
    # 131_01's right thumb flips by 172 degrees in one frame and stays flipped: no glitch to
    # repair (it does not come back), and smoothing across it rounded it off by 63 degrees
    fps = 120.0
    n = 600
    angle = np.radians(0.5) * np.arange(n)
    true = quat_exp(angle[:, None] * np.array([0.0, 0.0, 1.0]))
    true[300:] = quat_mul(true[300:], quat_exp(np.radians(172.0) * np.array([1.0, 0.0, 0.0])))
    y = quat_mul(true, quat_exp(rng.normal(0, np.radians(1.0), (n, 3))))
    r = clean_rotations(y, fps, representation="quaternion")
    err = angle_deg(r.rotations, y)
    assert err[290:310].max() < 5.0, err[290:310].round(1)
    assert r.report.largest_correction_deg < 10.0
    far = np.r_[0:250, 350:600]
    assert angle_deg(r.rotations[far], true[far]).mean() < 0.6 * angle_deg(y[far], true[far]).mean()


@pytest.mark.parametrize(("representation", "fps"), [("euler", 120.0), ("quaternion", 2000.0)])
def test_a_turn_at_the_takes_end_is_kept_as_captured(rng, representation, fps):
    """A jump no frame after shows the motion coming back from (the take ends) cannot be told
    from a real movement: a thumb turning 176 degrees in the last 8 frames of a 2 kHz take
    was 'repaired' (torture run 18b)."""
    true = euler_to_quat(motion(fps, 8.0), "ZXY")
    y = quat_mul(true, quat_exp(rng.normal(0, np.radians(0.5), (len(true), 3))))
    n, tail = len(y), 8
    turn = quat_exp(np.tile([0.0, 0.0, np.radians(170.0) / 2], (tail, 1)))  # 170 deg about z
    y[n - tail :] = quat_mul(y[n - tail :], turn)
    values = quat_to_euler(y, "ZXY", near=motion(fps, 8.0)) if representation == "euler" else y
    r = clean_rotations(values, fps, representation=representation, order="ZXY")
    out_q = euler_to_quat(r.rotations, "ZXY") if representation == "euler" else r.rotations
    assert angle_deg(out_q[n - tail :], y[n - tail :]).max() < 8.0  # the turn stays
    assert not r.repaired[n - tail :].any()
    assert not [s for s in r.report.segments if s[1] > n - tail]
    assert r.report.largest_correction_deg < 10.0  # no 170-degree "repair" reported
    m = n - 3 * tail  # the take before the turn is still cleaned
    assert angle_deg(out_q[:m], true[:m]).mean() < 0.8 * angle_deg(y[:m], true[:m]).mean()
    if fps < 1000:
        return
    # at 2 kHz the same turn inside the take, 4 ms there and back, is a glitch: still repaired
    inner = quat_mul(true, quat_exp(rng.normal(0, np.radians(0.5), (n, 3))))
    inner[n // 2 : n // 2 + tail] = quat_mul(inner[n // 2 : n // 2 + tail], turn)
    values = (
        quat_to_euler(inner, "ZXY", near=motion(fps, 8.0)) if representation == "euler" else inner
    )
    r = clean_rotations(values, fps, representation=representation, order="ZXY")
    out_q = euler_to_quat(r.rotations, "ZXY") if representation == "euler" else r.rotations
    assert angle_deg(out_q[n // 2 : n // 2 + tail], true[n // 2 : n // 2 + tail]).max() < 5.0
