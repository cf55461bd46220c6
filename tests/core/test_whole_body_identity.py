"""Whole Body's result stays the same while its code is made faster (issue 17 §1): every bone
of two real takes (120 fps and 30 fps), corrupted the rotation benchmark's way, cleaned bone by
bone and all together, against digests of the output of the implementation before the speed
work (recorded with numpy 1.26, the core tests' interpreter: other numpy versions may round
differently, and only there is the digest skipped)."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

from mocap_clean.core import clean_many
from mocap_clean.take.body import bvh_rotation_mode, clean_rotation_track
from mocap_clean.take.bvh import read_bvh

SAMPLES = Path(__file__).resolve().parents[2] / "sample_bvh"
#: sha256 of every bone's cleaned rotations, angular velocity, repairs and report and of the
#: hip location's clean, as the code before issue 17's speed work gave them (numpy 1.26).
DIGESTS = {
    "05_20-mb": "6935c817686c1ff05a385dda685946179acf80643f992b09534df978888e70f1",
    "eyesjapan_sample": "95e5abbc0d0c91d7421236364fd028c7300184da817e469146dbad81f90d024a",
}


def corrupted_take(name: str, seed: int = 3):
    """(tracks [(Euler (N, 3) rad, Blender order)], hip (N, 3) m, fps) of a sample take with
    1 degree of noise on every channel, a 30-degree two-frame pop in every third bone and a
    360-degree wrap of one channel of one bone."""
    b = read_bvh(SAMPLES / f"{name}.bvh")
    fps = 1.0 / b.frame_time
    rng = np.random.default_rng(seed)
    tracks = []
    for j in b.joints:
        mode = bvh_rotation_mode(j.channels)
        if mode is None:
            continue
        rot = [c for c in j.channels if c.lower().endswith("rotation")]
        e = np.zeros((len(b.data), 3))
        for c in rot:
            e[:, "xyz".index(c[0].lower())] = np.radians(
                b.data[:, j.first_column + j.channels.index(c)]
            )
        e = e + rng.normal(0, np.radians(1.0), e.shape)
        if len(tracks) % 3 == 0:
            at = int(rng.integers(20, len(e) - 20))
            e[at : at + 2, int(rng.integers(3))] += np.radians(30.0)
        if len(tracks) == 5:
            e[100:180, 2] += 2 * np.pi
        tracks.append((e, mode))
    hip = b.data[:, b.root_position_columns()] * 0.01 + rng.normal(0, 0.002, (len(b.data), 3))
    return tracks, hip, fps


def digest(results, hip_out) -> str:
    h = hashlib.sha256()
    for res in results:
        for a in (res.rotations, res.angular_velocity, res.repaired):
            h.update(np.ascontiguousarray(a).tobytes())
        h.update(repr(res.report).encode())
    for key in ("position", "velocity", "acceleration", "repaired"):
        h.update(np.ascontiguousarray(getattr(hip_out, key)).tobytes())
    h.update(repr(hip_out.report).encode())
    return h.hexdigest()


def whole_body(name: str) -> str:
    tracks, hip, fps = corrupted_take(name)
    results = [clean_rotation_track(v, m, fps) for v, m in tracks]
    return digest(results, clean_many(hip[None], fps))


@pytest.mark.parametrize("name", sorted(DIGESTS))
def test_whole_body_is_bit_identical_to_before(name):
    if not np.__version__.startswith("1.26"):
        pytest.skip(f"digests recorded with numpy 1.26, this is {np.__version__}")
    assert whole_body(name) == DIGESTS[name]
