"""The smoother's shared factorisations (issue 17 §1's speed work): a clean's solves reuse the
factors of a system solved before, and a repeated call its states, to the same bits as solving
every system anew; and they do reuse them (counted), so the saving cannot silently vanish."""

from __future__ import annotations

import numpy as np

from mocap_clean.core.smoother import Factorisations, smooth


def track(rng, n: int = 600):
    """(y (1, N, 3) m, weights (1, N), lam (1, N-1)) of a noisy smooth track a few metres from
    the origin with a gap, at a stiff smoothing (the two-step solve)."""
    t = np.arange(n) / 120.0
    y = 3.0 + np.stack([np.sin(t), np.cos(2 * t), 0.1 * t], 1) + rng.normal(0, 1e-3, (n, 3))
    w = np.ones((1, n))
    w[0, 200:206] = 0.0
    lam = np.full((1, n - 1), 1e6)
    lam[0, 300:400] = 3e4
    return y[None], w, lam


def test_reused_factors_and_states_give_the_same_bits(rng):
    y, w, lam = track(rng)
    pinned = w.copy()
    pinned[0, 50] = 1e4
    calls = [  # a detection round's one-step solve, the final precise one, a repeat, a pin
        (y, w, lam, False),
        (y, w, lam, True),
        (y, w, lam, True),
        (y, pinned, lam, True),
        (y + 0.01, w, lam, True),
    ]
    factors = Factorisations()
    for yy, ww, ll, precise in calls:
        fresh = smooth(yy, ww, ll, precise=precise)
        shared = smooth(yy, ww, ll, precise=precise, factors=factors)
        assert np.array_equal(shared, fresh)
    # factored: lam (the one-step round), lam1 = min(lam, 10) (the precise solve's first
    # step), the pinned system's two, and the shifted track's two again (the pinned ones
    # pushed them out of the 3 kept); reused: lam in the precise solve's second step; the
    # repeat solved nothing at all
    assert (factors.misses, factors.hits) == (6, 1)


def test_a_repeated_call_returns_its_own_copy(rng):
    y, w, lam = track(rng)
    factors = Factorisations()
    first = smooth(y, w, lam, factors=factors)
    keep = first.copy()
    first[:] = 0.0  # a caller writing to its states must not change the next call's
    assert np.array_equal(smooth(y, w, lam, factors=factors), keep)


def test_the_cache_stays_bounded(rng):
    y, w, lam = track(rng, 200)
    factors = Factorisations(size=2)
    for k in range(5):
        smooth(y, w, lam * (k + 1), precise=False, factors=factors)
    assert len(factors._levels) == 2
