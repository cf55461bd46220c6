"""Whole Body's result stays the same while its code is made faster (issue 17 §1): every bone
of two real takes (120 fps and 30 fps), corrupted the rotation benchmark's way, cleaned bone by
bone and all together, against digests of its output (recorded with numpy 1.26, the core
tests' interpreter: other numpy versions may round differently, and only there is the digest
skipped). The digests were of the implementation before the speed work until the stiff solve's
first guess changed (round two): test_smoother_first_guess holds the new result within 1e-3
degrees and 1e-3 mm of the former solver's, these digests pin it bit for bit from there.
eyesjapan_sample's was re-recorded for issue 19 §1's flight check (2-3-frame candidates
dropped in search rounds of five bones, never accepted in the end: the same repairs; four
bones' rotations move by up to 0.2 degrees, their RMS error to the uncorrupted take by under
4e-4 degrees)."""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path

import numpy as np
import pytest

from mocap_clean.core import clean_many
from mocap_clean.take.body import bvh_rotation_mode, clean_rotation_track
from mocap_clean.take.bvh import read_bvh

SAMPLES = Path(__file__).resolve().parents[2] / "sample_bvh"
#: sha256 of every bone's cleaned rotations, angular velocity, repairs and report and of the
#: hip location's clean (numpy 1.26), since the stiff solve's first guess from the data.
DIGESTS = {
    "05_20-mb": "45d57ece3b44272d409b1116d3a229b97e27209ba9ee0b713b368a34190d9a8e",
    "eyesjapan_sample": "f58d95cb6a2ee881db8393940ae7268c559028d71af4f1d7c39660b7cd093f0e",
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


#: Report fields added after the digests were recorded (issue 17 §2: the frame of the largest
#: correction and each run of repairs): new information, left out of the comparison.
NEW_REPORT_FIELDS = ("largest_correction_frame", "repairs")


def report_text(report) -> str:
    """``repr(report)`` as it read when the digests were recorded (without NEW_REPORT_FIELDS)."""
    if isinstance(report, (list, tuple)):
        return "[" + ", ".join(report_text(r) for r in report) + "]"
    fields = [f.name for f in dataclasses.fields(report) if f.name not in NEW_REPORT_FIELDS]
    inner = ", ".join(f"{n}={getattr(report, n)!r}" for n in fields)
    return f"{type(report).__name__}({inner})"


def digest(results, hip_out) -> str:
    h = hashlib.sha256()
    for res in results:
        for a in (res.rotations, res.angular_velocity, res.repaired):
            h.update(np.ascontiguousarray(a).tobytes())
        h.update(report_text(res.report).encode())
    for key in ("position", "velocity", "acceleration", "repaired"):
        h.update(np.ascontiguousarray(getattr(hip_out, key)).tobytes())
    h.update(report_text(hip_out.report).encode())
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
