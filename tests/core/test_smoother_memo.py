"""The smoother's memo of the last solve (issue 17 §1's speed work): a clean's final solve
that repeats its last round's is not solved again, to the same bits as solving it anew; the
repeat is counted, so the saving cannot silently vanish, and a changed input is solved."""

from __future__ import annotations

import numpy as np

from mocap_clean.core.smoother import LastSolve, smooth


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


def test_a_repeated_solve_gives_the_same_bits_and_is_not_solved_again(rng):
    y, w, lam = track(rng)
    pinned = w.copy()
    pinned[0, 50] = 1e4
    calls = [  # a round's one-step solve, the precise one, its repeat, then each input changed
        (y, w, lam, False),
        (y, w, lam, True),
        (y, w, lam, True),
        (y, pinned, lam, True),
        (y + 0.01, pinned, lam, True),
        (y + 0.01, pinned, lam * 2, True),
        (y + 0.01, pinned, lam * 2, False),
    ]
    memo = LastSolve()
    for yy, ww, ll, precise in calls:
        fresh = smooth(yy, ww, ll, precise=precise)
        assert np.array_equal(smooth(yy, ww, ll, precise=precise, memo=memo), fresh)
    assert (memo.hits, memo.misses) == (1, 6)


def test_a_repeated_call_returns_its_own_copy(rng):
    y, w, lam = track(rng)
    memo = LastSolve()
    first = smooth(y, w, lam, memo=memo)
    keep = first.copy()
    first[:] = 0.0  # a caller writing to its states must not change the next call's
    again = smooth(y, w, lam, memo=memo)
    assert memo.hits == 1
    assert np.array_equal(again, keep)
