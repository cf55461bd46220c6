"""The per-bone constants of a clean are computed once per take, not once per bone (issue 18:
``--bones all`` on a 1,000-joint chain of 60 frames took 29 s, 31 ms of fixed cost per
joint; the chi-square threshold alone was 800 evaluations of its survival function per
joint). Counted, not timed."""

from __future__ import annotations

import numpy as np

from mocap_clean.core import noise, outliers
from mocap_clean.take.body import clean_rotation_tracks


def test_constants_are_not_recomputed_per_bone():
    rng = np.random.default_rng(18)
    t = np.arange(60) / 120.0
    tracks = [
        (
            np.radians(
                10 * np.sin(2 * t[:, None] + rng.uniform(0, 6, 3)) + rng.normal(0, 0.2, (60, 3))
            ),
            "XYZ",
        )
        for _ in range(40)
    ]
    clean_rotation_tracks(tracks[:2], 120.0)  # the constants of this take's length, once
    before = (outliers.chi2_3dof_quantile.cache_info().misses,
              noise._Grid.of.cache_info().misses)  # fmt: skip
    clean_rotation_tracks(tracks, 120.0)
    after = (outliers.chi2_3dof_quantile.cache_info().misses,
             noise._Grid.of.cache_info().misses)  # fmt: skip
    assert after == before
