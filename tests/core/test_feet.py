"""Planted feet (issue 15): legs from the hierarchy, contacts on synthetic walks with known
contacts at 24-240 fps in Y-up and Z-up, the two-bone IK against closed-form checks, and the
lock: planted feet still, bone lengths kept, nothing else changed."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mocap_clean.core import feet
from mocap_clean.core.skeleton import forward, matrix_to_quat

from . import gait


def contact_scores(found: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    tp = np.sum(found & truth)
    return tp / max(found.sum(), 1), tp / max(truth.sum(), 1)


@pytest.mark.parametrize("up", ["z", "y"])
@pytest.mark.parametrize("fps", [24.0, 30.0, 60.0, 120.0, 240.0])
def test_contacts_of_a_synthetic_walk(fps, up):
    sk = gait.skeleton(up)
    rot, loc, truth = gait.walk(fps, up=up)
    pose = forward(sk, rot, loc)
    legs, found_up = feet.find_legs(sk, pose)
    assert [(sk.names[g.hip], sk.names[g.knee], sk.names[g.ankle]) for g in legs] == [
        ("l_hip", "l_knee", "l_ankle"),
        ("r_hip", "r_knee", "r_ankle"),
    ]
    assert np.allclose(found_up, gait.to_up(up) @ [0, 0, 1.0])
    for g, side in zip(legs, (0, 1), strict=True):
        c = feet.detect_contacts(pose.position[:, g.ankle], g.toe_position(pose), found_up, fps)
        for mask in (c.ankle, c.toe):
            precision, recall = contact_scores(mask, truth[:, side])
            assert precision >= 0.95 and recall >= 0.95, (precision, recall)


def test_a_pivot_on_the_ball_of_the_foot_is_a_toe_contact_not_an_ankle_one():
    # a foot that spins on its ball (pirouette): the toe stays, the heel circles it 6 cm
    # away at 0.6 m/s - a toe contact, not an ankle one
    fps = 120.0
    t = np.arange(240) / fps
    toe = np.stack([np.zeros_like(t), np.zeros_like(t), np.zeros_like(t)], 1)
    ang = 2 * np.pi * 1.5 * t
    ankle = np.stack([-0.06 * np.cos(ang), -0.06 * np.sin(ang), np.full_like(t, 0.07)], 1)
    c = feet.detect_contacts(ankle, toe, np.array([0, 0, 1.0]), fps)
    assert c.toe.all() and not c.ankle.any()


def slow_bend_deg(hip, knee, ankle) -> np.ndarray:
    """Interior knee angle, degrees, frame by frame (straightforward loop)."""
    out = []
    for h, k, a in zip(hip, knee, ankle, strict=True):
        u, v = h - k, a - k
        out.append(np.degrees(np.arccos(np.dot(u, v) / np.linalg.norm(u) / np.linalg.norm(v))))
    return np.array(out)


def test_two_bone_ik_reaches_and_never_flips(rng):
    n = 2000
    a, b = 0.45, 0.42
    hip = rng.normal(0, 0.3, (n, 3))
    thigh_dir = Rotation.random(n, random_state=1).apply([0, 0, -1.0])
    knee = hip + a * thigh_dir
    bend = np.radians(rng.uniform(5, 120, n))
    axis = np.cross(thigh_dir, rng.normal(size=(n, 3)))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    shin_dir = Rotation.from_rotvec(axis * bend[:, None]).apply(thigh_dir)
    ankle = knee + b * shin_dir
    # reachable targets: anywhere between 0.1 and 0.99 of the full reach
    d = rng.uniform(0.1, 0.99, n) * (a + b)
    target = hip + d[:, None] * Rotation.random(n, random_state=2).apply([0, 0, -1.0])
    r_hip, r_knee = feet.two_bone_ik(hip, knee, ankle, target, axis)
    new_knee = hip + np.einsum("nab,nb->na", r_hip, knee - hip)
    new_ankle = new_knee + np.einsum("nab,nb->na", r_hip @ r_knee, ankle - knee)
    assert np.linalg.norm(new_ankle - target, axis=1).max() < 1e-4  # 0.1 mm
    assert np.allclose(np.linalg.norm(new_knee - hip, axis=1), a)
    assert np.allclose(np.linalg.norm(new_ankle - new_knee, axis=1), b)
    # the knee bends the same way about its hinge (which turns with the thigh): no flip
    hinge = np.einsum("nab,nb->na", r_hip, axis)
    side = np.sum(np.cross(new_knee - hip, new_ankle - new_knee) * hinge, axis=1)
    assert np.all(side > 0)
    expect = np.degrees(np.arccos((a * a + b * b - d * d) / (2 * a * b)))
    assert np.abs(slow_bend_deg(hip, new_knee, new_ankle) - expect).max() < 1e-6


def test_ik_through_full_extension_has_no_pop():
    # a target pulled out to the full reach and back: the knee straightens and bends again
    # the same way, smoothly, the hinge carried over the straight frames
    n = 200
    a, b = 0.45, 0.42
    hip = np.zeros((n, 3))
    knee = np.tile([0.0, 0, -a], (n, 1))
    ankle = knee + [0.0, 0, -b]  # captured straight
    reach = (a + b) * (0.8 + 0.2 * np.sin(np.linspace(0, np.pi, n)))
    target = np.stack([0.02 * np.ones(n), np.zeros(n), -reach], 1)
    axis = feet._hinge_axes(
        knee - hip,
        ankle - knee,
        np.broadcast_to(np.eye(3), (n, 3, 3)),
        np.tile([1.0, 0, 0], (n, 1)),
    )
    r_hip, r_knee = feet.two_bone_ik(hip, knee, ankle, target, axis)
    new_knee = np.einsum("nab,nb->na", r_hip, knee)
    assert np.all(new_knee[:, 0] >= -1e-9)  # bends forward, towards the toes, every frame
    assert np.max(np.abs(np.diff(new_knee, axis=0))) < 0.02  # no pop: < 2 cm a frame


def noisy_walk(fps, rng, up="z", slide_m_s=0.05):
    """The walk with its stance feet sliding forward (as a cleaned take's feet do)."""
    sk = gait.skeleton(up)
    rot, loc, truth = gait.walk(fps, up=up)
    # slide the pelvis a little back and forth: every planted foot slides with it
    t = np.arange(len(rot)) / fps
    wobble = slide_m_s / (2 * np.pi * 1.3) * np.sin(2 * np.pi * 1.3 * t)
    loc = loc.copy()
    loc[:, 0] += np.outer(wobble, gait.to_up(up) @ [1.0, 0, 0])
    return sk, rot, loc, truth


@pytest.mark.parametrize("up", ["z", "y"])
@pytest.mark.parametrize("fps", [30.0, 120.0])
def test_lock_plants_the_feet_and_changes_nothing_else(fps, up, rng):
    sk, rot, loc, truth = noisy_walk(fps, rng, up)
    before = forward(sk, rot, loc)
    lock = feet.lock_feet(sk, rot, loc, fps)
    after = forward(sk, lock.rotation, lock.location)
    upv = gait.to_up(up) @ [0, 0, 1.0]
    for g, side in zip(lock.legs, (0, 1), strict=True):
        planted = truth[:, side]
        s0 = feet.sliding_cm_s(before.position[:, g.ankle], planted, upv, fps)
        s1 = feet.sliding_cm_s(after.position[:, g.ankle], planted, upv, fps)
        assert s0 > 2.0 and s1 < 0.1 * s0, (s0, s1)
    # bone lengths never change
    for j, p in enumerate(sk.parents):
        if p >= 0:
            l0 = np.linalg.norm(before.position[:, j] - before.position[:, p], axis=1)
            l1 = np.linalg.norm(after.position[:, j] - after.position[:, p], axis=1)
            assert np.abs(l1 - l0).max() < 1e-9
    # only the legs' hip, knee and ankle rotations change, only near contacts
    leg_joints = {j for g in lock.legs for j in (g.hip, g.knee, g.ankle)}
    for j in range(len(sk.names)):
        same = np.all(lock.rotation[:, j] == rot[:, j], axis=(1, 2))
        if j not in leg_joints:
            assert same.all()
        else:
            assert np.array_equal(~same, lock.changed[:, j] & ~same)
    upper = [sk.names.index(n) for n in ("head", "l_hand", "r_hand")]
    moved = np.abs(after.position[:, upper] - before.position[:, upper]).max()
    assert moved <= lock.hip_drop_m + 1e-9  # the upper body moves only if the hip is lowered
    # the local rotations are still rotations
    q = matrix_to_quat(lock.rotation.reshape(-1, 3, 3))
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0)


def test_the_two_up_axes_give_the_same_lock(rng):
    results = []
    for up in ("z", "y"):
        sk, rot, loc, _ = noisy_walk(60.0, rng, up)
        lock = feet.lock_feet(sk, rot, loc, 60.0)
        pos = forward(sk, lock.rotation, lock.location).position
        results.append(pos @ gait.to_up(up))  # back to the Z-up frame
    assert np.abs(results[0] - results[1]).max() < 1e-9


def test_no_contact_no_change():
    # a take whose feet never rest (the walker glides sideways at 0.5 m/s, as on ice):
    # nothing is locked, nothing changes
    sk = gait.skeleton()
    rot, loc, _ = gait.walk(60.0)
    n = len(rot)
    loc = loc.copy()
    loc[:, 0, 1] += 0.5 * np.arange(n) / 60.0
    lock = feet.lock_feet(sk, rot, loc, 60.0)
    assert not lock.changed.any() and not lock.root_moved.any()
    assert np.array_equal(lock.rotation, rot) and np.array_equal(lock.location, loc)


def test_out_of_reach_lowers_the_hip_smoothly():
    # the capture's legs straight when the feet are planted 3 cm away: the hip comes down
    sk, rot, loc, truth = noisy_walk(120.0, np.random.default_rng(0), slide_m_s=0.3)
    lock = feet.lock_feet(sk, rot, loc, 120.0)
    drop = -(lock.location[:, 0] - loc[:, 0])[:, 2]
    assert lock.hip_drop_m > 0.01 and np.isclose(drop.max(), lock.hip_drop_m)
    assert np.all(drop >= -1e-12)
    assert np.abs(np.diff(drop, 2)).max() < 1e-3  # smooth: no pop in the hip


def test_the_hip_drop_covers_what_is_needed(rng):
    x = np.zeros(300)
    x[100:140] = rng.uniform(0, 0.03, 40)
    x[200] = 0.05
    cover = feet._smooth_cover(x, 8)
    assert np.all(cover >= x - 1e-15)
    assert np.abs(np.diff(cover, 2)).max() < 0.05 / 8**2


@pytest.mark.parametrize(
    "mode", ["QUATERNION", "AXIS_ANGLE", "XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"]
)
def test_rotations_back_in_each_bone_mode_near_the_values_they_replace(mode, rng):
    from mocap_clean.take.feet import matrices_in_mode, values_in_mode

    mats = Rotation.random(200, random_state=3).as_matrix()
    near_q = matrix_to_quat(mats) * -1.0  # the other hemisphere: kept
    if mode == "QUATERNION":
        near = near_q
    elif mode == "AXIS_ANGLE":
        rv = Rotation.from_matrix(mats).as_rotvec()
        ang = np.linalg.norm(rv, axis=1, keepdims=True)
        near = np.concatenate([ang + 2 * np.pi, rv / ang], axis=1)  # another winding: kept
    else:
        e = Rotation.from_matrix(mats).as_euler(mode.lower())  # extrinsic: X of "XYZ" first
        near = np.zeros_like(e)
        for k, c in enumerate(mode):
            near[:, "XYZ".index(c)] = e[:, k]
        near = near + 2 * np.pi  # another winding: kept
    out = values_in_mode(mats, mode, near)
    assert np.allclose(matrices_in_mode(out, mode), mats, atol=1e-9)
    assert np.abs(out - near).max() < 1e-6


def with_leaves(sk, rot, loc, leaves):
    """The skeleton and motion with extra leaf joints ``[(name, parent name, offset)]``."""
    from mocap_clean.core.skeleton import Skeleton

    names = list(sk.names) + [n for n, _, _ in leaves]
    parents = list(sk.parents) + [sk.names.index(p) for _, p, _ in leaves]
    offsets = np.vstack([sk.offsets, [o for _, _, o in leaves]])
    k = len(leaves)
    rest = np.concatenate([sk.rest, np.broadcast_to(np.eye(3), (k, 3, 3))])
    tips = np.vstack([sk.tips, np.full((k, 3), np.nan)])
    n = len(rot)
    rot = np.concatenate([rot, np.broadcast_to(np.eye(3), (n, k, 3, 3))], axis=1)
    loc = np.concatenate([loc, np.zeros((n, k, 3))], axis=1)
    return Skeleton(tuple(names), tuple(parents), offsets, rest, tips), rot, loc


def test_a_calf_twist_or_a_heel_bone_is_no_leg_and_no_toe():
    # review of issue 15: a twist bone hanging 0.25 m down the calf made two more "legs" (the
    # feet then slid 29 cm/s), and a heel bone listed before the toe became the toe
    sk, rot, loc, truth = noisy_walk(60.0, np.random.default_rng(0))
    leaves = [
        ("l_calf_twist", "l_knee", [0, 0, -0.25]),
        ("r_calf_twist", "r_knee", [0, 0, -0.25]),
        ("l_heel", "l_ankle", [-0.06, 0, -0.07]),
        ("r_heel", "r_ankle", [-0.06, 0, -0.07]),
    ]
    sk2, rot2, loc2 = with_leaves(sk, rot, loc, leaves)
    legs, _ = feet.find_legs(sk2, forward(sk2, rot2, loc2))
    assert [(sk2.names[g.ankle], sk2.names[g.toe]) for g in legs] == [
        ("l_ankle", "l_toe"),
        ("r_ankle", "r_toe"),
    ]
    lock = feet.lock_feet(sk2, rot2, loc2, 60.0)
    after = forward(sk2, lock.rotation, lock.location)
    upv = np.array([0, 0, 1.0])
    for g, side in zip(lock.legs, (0, 1), strict=True):
        assert feet.sliding_cm_s(after.position[:, g.ankle], truth[:, side], upv, 60.0) < 0.5


def test_a_take_with_straight_knees_keeps_its_knees():
    # review of issue 15: standing with the knees straight all take long, thigh and shin were
    # one "twist" link and the ankle and toe were bent as knee and ankle
    sk = gait.skeleton()
    n = 240
    rot = np.broadcast_to(np.eye(3), (n, len(sk.names), 3, 3)).copy()
    loc = np.zeros((n, len(sk.names), 3))
    loc[:, 0] = [0, 0, 0.05 + gait.THIGH + gait.SHIN + gait.ANKLE_H]
    loc[:, 0, 0] = 0.01 * np.sin(np.arange(n) / 30.0)  # a little sway
    legs, _ = feet.find_legs(sk, forward(sk, rot, loc))
    assert [(sk.names[g.hip], sk.names[g.knee], sk.names[g.ankle]) for g in legs] == [
        ("l_hip", "l_knee", "l_ankle"),
        ("r_hip", "r_knee", "r_ankle"),
    ]


def test_ik_on_a_nearly_straight_noisy_knee_bends_one_way():
    # review of issue 15: on a straight leg with 0.3 degree of bend noise and a target 5 cm
    # closer, the hinge's sign followed the noise: the knee went 14.5 cm fore and aft
    rng = np.random.default_rng(4)
    n = 100
    a, b = 0.45, 0.43
    hip = np.zeros((n, 3))
    noise = np.radians(rng.normal(0, 0.3, (n, 2)))
    thigh_dir = np.tile([0.0, 0, -1], (n, 1))
    shin_dir = np.stack([np.sin(noise[:, 0]), np.sin(noise[:, 1]), -np.ones(n)], 1)
    shin_dir /= np.linalg.norm(shin_dir, axis=1, keepdims=True)
    knee = hip + a * thigh_dir
    ankle = knee + b * shin_dir
    target = ankle + [0, 0, 0.05]
    eye = np.broadcast_to(np.eye(3), (n, 3, 3))
    axis = feet._hinge_axes(knee - hip, ankle - knee, eye, np.tile([1.0, 0, 0], (n, 1)))
    r_hip, r_knee = feet.two_bone_ik(hip, knee, ankle, target, axis)
    new_knee = np.einsum("nab,nb->na", r_hip, knee - hip)
    assert np.all(new_knee[:, 0] > 0.05)  # forwards, towards the toes, on every frame
    assert np.ptp(new_knee[:, 0]) < 0.01


def test_nan_joint_positions_are_refused_with_a_message():
    sk, rot, loc, _ = noisy_walk(60.0, np.random.default_rng(0))
    rot = rot.copy()
    rot[10, 2] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        feet.lock_feet(sk, rot, loc, 60.0)


def test_a_head_or_arms_alone_are_no_legs():
    # the torture run: Hips -> Spine -> Head was taken for a leg, the spine bent by 10.8
    # degrees; arms hanging from the shoulders would be too
    sk = gait.skeleton()
    rot, loc, _ = gait.walk(60.0)
    pose = forward(sk, rot, loc)
    keep = [sk.names.index(n) for n in ("pelvis", "spine", "head")]
    arms = keep + [
        sk.names.index(n) for n in ("l_arm", "l_elbow", "l_hand", "r_arm", "r_elbow", "r_hand")
    ]
    from mocap_clean.core.skeleton import Skeleton

    for joints in (keep, arms):
        index = {j: k for k, j in enumerate(joints)}
        sub = Skeleton(
            tuple(sk.names[j] for j in joints),
            tuple(index.get(sk.parents[j], -1) for j in joints),
            sk.offsets[joints],
            sk.rest[joints],
            sk.tips[joints],
        )
        sub_pose = forward(sub, rot[:, joints], loc[:, joints])
        assert feet.find_legs(sub, sub_pose)[0] == []
    assert len(feet.find_legs(sk, pose)[0]) == 2
