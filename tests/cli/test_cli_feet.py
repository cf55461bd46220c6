"""``--lock-feet`` in a BVH round trip (issue 15): only the legs' rotation channels and the
root's position change against the same clean without the lock; planted feet slide less
than in the capture itself; the report carries the contacts; a clear usage error otherwise."""

from __future__ import annotations

import json

import numpy as np

from mocap_clean.core.feet import PLANTED_ANKLE_M, planted_frames, sliding_cm_s
from mocap_clean.core.skeleton import forward
from mocap_clean.take.body import bvh_rotation_mode
from mocap_clean.take.bvh import read_bvh
from mocap_clean.take.feet import bvh_skeleton, matrices_in_mode
from mocap_clean.take.units import UNIT_METRES

from .test_cli import SAMPLES, run_cli


def rows(path) -> np.ndarray:
    return read_bvh(path).data


def ankles(path, names=("LeftAnkle", "RightAnkle")) -> np.ndarray:
    """World ankle positions (2, N, 3) m by a straightforward BVH forward kinematics."""
    bvh = read_bvh(path)
    m = UNIT_METRES["CMU"]
    sk = bvh_skeleton(bvh, m)
    n, jn = len(bvh.data), len(bvh.joints)
    rot = np.broadcast_to(np.eye(3), (n, jn, 3, 3)).copy()
    loc = np.zeros((n, jn, 3))
    for j, joint in enumerate(bvh.joints):
        cols = {c[0].lower(): joint.first_column + k for k, c in enumerate(joint.channels)}
        if bvh_rotation_mode(joint.channels):
            e = np.radians(bvh.data[:, [cols["x"], cols["y"], cols["z"]]])
            rot[:, j] = matrices_in_mode(e, bvh_rotation_mode(joint.channels))
        p = bvh.position_columns(j)
        if p:
            loc[:, j] = bvh.data[:, p] * m
    pos = forward(sk, rot, loc).position
    return np.stack([pos[:, sk.names.index(x)] for x in names])


def test_lock_feet_changes_only_the_legs_and_plants_them(tmp_path):
    src = SAMPLES / "131_03.bvh"
    plain = run_cli(src, "--out", tmp_path / "plain", "--bones", "all")
    assert plain.returncode == 0, plain.stderr
    r = run_cli(
        src, "--out", tmp_path / "lock", "--bones", "all", "--lock-feet",
        "--report", tmp_path / "r.json",
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    a, b = rows(tmp_path / "plain" / "131_03.bvh"), rows(tmp_path / "lock" / "131_03.bvh")
    bvh = read_bvh(src)
    allowed = set(bvh.position_columns(0))
    for name in ("LeftHip", "LeftKnee", "LeftAnkle", "RightHip", "RightKnee", "RightAnkle"):
        j = next(x for x in bvh.joints if x.name == name)
        allowed |= {j.first_column + k for k, c in enumerate(j.channels) if "rotation" in c}
    changed = set(np.flatnonzero(np.any(a != b, axis=0)).tolist())
    assert changed and changed <= allowed
    # planted feet (measured on the capture) slide less than in the capture and the plain clean
    up = np.array([0.0, 1.0, 0.0])
    raw, clean, locked = (ankles(p) for p in (src, tmp_path / "plain" / "131_03.bvh",
                                              tmp_path / "lock" / "131_03.bvh"))  # fmt: skip
    for k in range(2):
        planted = planted_frames(raw[k], up, bvh.fps, PLANTED_ANKLE_M)
        s_raw, s_clean, s_lock = (sliding_cm_s(x[k], planted, up, bvh.fps) for x in
                                  (raw, clean, locked))  # fmt: skip
        assert s_lock < 0.5 * s_raw and s_lock < 0.5 * s_clean, (s_raw, s_clean, s_lock)
    report = json.loads((tmp_path / "r.json").read_text())["takes"][0]["feet"]
    assert [leg["foot"] for leg in report["legs"]] == ["LeftAnkle", "RightAnkle"]
    for leg in report["legs"]:
        assert leg["ankle_contacts"] and leg["sliding_after_cm_s"] < leg["sliding_before_cm_s"]
    assert "heel and" in r.stderr and "sliding" in r.stderr


def test_lock_feet_needs_the_legs(tmp_path):
    src = SAMPLES / "131_03.bvh"
    r = run_cli(src, "--out", tmp_path / "o", "--lock-feet")
    assert r.returncode == 2 and "--lock-feet works on the cleaned legs" in r.stderr
    r = run_cli(src, "--out", tmp_path / "o", "--lock-feet", "--bones", "LeftShoulder")
    assert r.returncode == 1
    assert "LeftAnkle" in r.stderr and "are not among --bones" in r.stderr
    assert not (tmp_path / "o" / "131_03.bvh").exists()
