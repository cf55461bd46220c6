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


def test_a_clean_with_nothing_to_search_or_fill_solves_once(rng, monkeypatch):
    """Without a search (Max Segment 0, the rotation cleaner's second pass) and without a frame
    to fill, the detection round's fit is used nowhere: the clean makes only its final solve
    (two before). That the result keeps its bits is test_whole_body_identity's digest (the
    second pass of its bones without a first-pass repair skips the solve)."""
    from dataclasses import replace

    from mocap_clean.core import robust
    from mocap_clean.core.params import Params

    y, _, _ = track(rng, 900)
    valid = np.ones(y.shape[:2], bool)
    calls = []

    def counted(*args, **kwargs):
        calls.append(1)
        return smooth(*args, **kwargs)

    monkeypatch.setattr(robust, "smooth", counted)
    robust.robust_clean(y, valid, 120.0, replace(Params(), outlier_max_segment_s=0.0))
    assert len(calls) == 1
    valid[0, 300] = False  # a frame to fill: the round's fit is needed there
    calls.clear()
    robust.robust_clean(y, valid, 120.0, replace(Params(), outlier_max_segment_s=0.0))
    assert len(calls) == 2
