"""Digests of Whole Body cleans, for comparing two checkouts bit for bit (issue 17 §1: the
speed work must not change a result where the algorithm is unchanged).

    PYTHONPATH=/path/to/checkout .venv/bin/python tools/whole_body_digest.py > a.txt
    diff a.txt b.txt

For each real take (its first 3,000 frames): sha256 (16 hex digits) of every joint's cleaned
rotations, angular velocity, repairs and report - of the take as captured, with 1 degree of
noise and six pops (seeded), a redo with Min Pop 12 through a RotationCache filled at 10, the
noisy take at strength 2 - and of the hip location's clean.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from mocap_clean.core import clean_many
from mocap_clean.core.rotations import RotationSettings
from mocap_clean.take.body import RotationCache, bvh_rotation_mode, clean_rotation_tracks
from mocap_clean.take.bvh import read_bvh

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path("/work/shared/mocap/bvh")
TAKES = [SHARED / f"{n}.bvh" for n in ("01_01", "05_20-mb", "94_01", "eyesjapan_sample", "131_03")]
TAKES = [p for p in TAKES if p.exists()] + [ROOT / "sample_bvh" / "131_01.bvh"]


def tracks_of(path: Path, frames: int):
    """([(Euler (N, 3) rad, Blender order)] of every joint, hip (N, 3) in BVH units / 100, fps)."""
    b = read_bvh(path)
    out = []
    for j in b.joints:
        mode = bvh_rotation_mode(j.channels)
        if mode is None:
            continue
        col = {c[0].upper(): j.first_column + k for k, c in enumerate(j.channels)}
        out.append((np.radians(b.data[:frames, [col["X"], col["Y"], col["Z"]]]), mode))
    return out, b.data[:frames, b.root_position_columns()] * 0.01, b.fps


def digest(results) -> str:
    h = hashlib.sha256()
    for r in results:
        for a in (r.rotations, r.angular_velocity, r.repaired):
            h.update(np.ascontiguousarray(a).tobytes())
        h.update(repr(r.report).encode())
    return h.hexdigest()[:16]


def main() -> None:
    rng = np.random.default_rng(3)
    for path in TAKES:
        tracks, hip, fps = tracks_of(path, 3000)
        noisy = [(v + np.radians(rng.normal(0, 1.0, v.shape)), m) for v, m in tracks]
        for k in rng.choice(len(noisy), min(6, len(noisy)), replace=False):  # pops
            f = int(rng.integers(10, len(noisy[k][0]) - 10))
            size = rng.choice([-1, 1]) * rng.uniform(15, 40)
            noisy[k][0][f : f + int(rng.integers(1, 3))] += np.radians(size)
        line = [path.stem]
        for name, tr in (("raw", tracks), ("noisy", noisy)):
            line.append(f"{name}={digest(clean_rotation_tracks(tr, fps))}")
        cache = RotationCache()
        clean_rotation_tracks(noisy, fps, cache=cache)
        redo = clean_rotation_tracks(noisy, fps, RotationSettings(12.0), cache=cache)
        line.append(f"redo12={digest(redo)}")
        line.append(f"s2={digest(clean_rotation_tracks(noisy, fps, smoothing=2.0))}")
        hc = clean_many(hip[None], fps)
        line.append("hip=" + hashlib.sha256(hc.position.tobytes()).hexdigest()[:16])
        print(" ".join(line), flush=True)


if __name__ == "__main__":
    main()
