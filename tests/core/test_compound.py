"""Compound glitches (issue 19 §1): overlapping swaps and pops, repaired as their parts.

Each kind is built every 2 s into a 30 fps walk with 5.2 mm noise (the bench's standard);
the frames of every event must come back within a few noise deviations of the truth, and the
same take without the events must come back unrepaired.
"""

from __future__ import annotations

import numpy as np
import pytest

from mocap_clean.core import clean_positions
from mocap_clean.core.outliers import (
    _compound,
    _compounds,
    chi2_3dof_quantile,
    drop_holes,
    residual_steps,
    score_segments,
    step_responses,
)
from mocap_clean.core.smoother import smooth
from tests.conftest import walk

SIGMA = 0.0052  # m per axis
FPS = 30
_DIRS = np.array([[0.6, 0.64, -0.48], [-0.36, 0.48, 0.8], [0.8, -0.6, 0.0], [0.0, 0.6, 0.8]])

#: (start offset, length, size m, direction index) per displaced segment of one event
KINDS = {
    "nested": [(0, 14, 0.25, 0), (5, 4, 0.15, 1)],
    "nested sharing the start": [(0, 12, 0.20, 0), (0, 5, 0.20, 2)],
    "chained sharing an edge": [(0, 10, 0.20, 0), (10, 10, 0.30, 1)],
    "chained overlapping by 3 frames": [(0, 12, 0.25, 0), (9, 12, 0.20, 3)],
    "chained three": [(0, 6, 0.15, 0), (6, 8, 0.30, 1), (14, 5, 0.20, 2)],
    "pop inside a swap": [(0, 12, 0.25, 0), (6, 1, 0.06, 1)],
    "two chained swaps and a pop on the shared edge": [
        (0, 12, 0.30, 0),
        (9, 16, 0.15, 1),
        (25, 1, 0.05, 3),
    ],
    # a long swap with two shorter ones inside, the first from one frame before its start
    "two swaps inside a longer one": [(0, 5, 0.27, 1), (1, 19, 0.27, 3), (10, 4, 0.35, 0)],
}


def _take(seed: int, pattern) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(truth, noisy take, the take with the events, the events' frames) - (N, 3) m."""
    truth, _ = walk(FPS, 30)
    noisy = truth + np.random.default_rng(seed).normal(0.0, SIGMA, truth.shape)
    y = noisy.copy()
    hit = np.zeros(len(truth), bool)
    for anchor in range(2 * FPS, len(truth) - 2 * FPS, 2 * FPS):
        for off, length, size, d in pattern:
            y[anchor + off : anchor + off + length] += size * _DIRS[d]
            hit[anchor + off : anchor + off + length] = True
    return truth, noisy, y, hit


@pytest.mark.parametrize("kind", list(KINDS))
@pytest.mark.parametrize("seed", [0, 1])
def test_compound_event_is_repaired(kind, seed):
    truth, _, y, hit = _take(seed, KINDS[kind])
    r = clean_positions(y, FPS)
    err = np.linalg.norm(r.position - truth, axis=1)
    # every frame repaired, but for a 50 mm pop on a swap's edge now and then: at 30 fps
    # with 5.2 mm noise its chi-square is near the threshold (and its error within bounds)
    assert r.repaired[hit].mean() >= 0.99
    # raw frames are 150-500 mm off; repaired, within a few noise deviations (3-D: sqrt 3 sigma)
    assert err[hit].max() < 5.0 * np.sqrt(3.0) * SIGMA
    assert np.sqrt(np.mean(err**2)) < 1.2 * np.sqrt(3.0) * SIGMA


@pytest.mark.parametrize("seed", [0, 1])
def test_same_take_without_the_events_is_not_repaired(seed):
    _, noisy, _, _ = _take(seed, [])
    r = clean_positions(noisy, FPS)
    assert r.report.frames_repaired == 0
    assert r.report.segments == ()


def _dense_residual(y: np.ndarray, lam: float) -> np.ndarray:
    """(I - S) y with the hat matrix S built column by column from the smoother itself."""
    n = len(y)
    w = np.ones(n)
    cols = smooth(np.eye(n)[:, :, None], np.tile(w, (n, 1)), np.full((n, n - 1), lam))
    hat = cols[:, :, 0, 0].T  # S[i, j]: fit at i from data at j
    return y - hat @ y


def test_compound_offsets_are_the_joint_least_squares_ones():
    """Three chained parts of known offsets on a still take: the parts and their offsets come
    back exactly (the joint GLS of pure offsets is exact), from the dense hat matrix's
    residual."""
    n, lam = 90, 20.0
    parts = [
        (30, 36, [0.09, 0.096, -0.072]),
        (36, 44, [-0.108, 0.144, 0.24]),
        (44, 49, [0.16, -0.12, 0.0]),
    ]
    y = np.zeros((n, 3))
    for a, b, d in parts:
        y[a:b] = d
    resid = _dense_residual(y, lam)
    w = np.ones(n)
    ks = np.array([36, 44])
    resp = step_responses(np.array([30, 36, 44, 49]), w, np.full(n - 1, lam), n, n)
    cw = np.concatenate([np.zeros((1, 3)), np.cumsum(resid, axis=0)])
    out = _compound(30, 49, ks, cw, resp, 1e-6, residual_steps(resid, w > 0), None)
    assert out is not None
    a, b, got = out
    assert (a, b) == (30, 49)
    assert [(s, t) for s, t, _, _ in got] == [(a, b) for a, b, _ in parts]
    for (_, _, d, _), (_, _, want) in zip(got, parts, strict=True):
        np.testing.assert_allclose(d, want, atol=1e-9)


def test_a_split_that_changes_nothing_is_not_a_compound():
    """One offset over the span split at a noise step: the split is pruned, and with it the
    compound (the span is a plain segment, tested as one)."""
    n, lam = 90, 20.0
    y = np.zeros((n, 3))
    y[30:49] = [0.09, 0.096, -0.072]
    resid = _dense_residual(y, lam)
    w = np.ones(n)
    resp = step_responses(np.array([30, 40, 49]), w, np.full(n - 1, lam), n, n)
    cw = np.concatenate([np.zeros((1, 3)), np.cumsum(resid, axis=0)])
    steps = residual_steps(resid, w > 0)
    assert _compound(30, 49, np.array([40]), cw, resp, 1e-6, steps, None) is None


def test_compounds_tried_together_are_each_tried_alone():
    """The stacked search (every candidate of a round at once, pruned in lockstep) gives each
    candidate exactly what it gives alone: on a noisy walk with a chain of three swaps and a
    pop, every span between large residual steps with steps inside it, some compounds, some
    not, with the data checks on."""
    rng = np.random.default_rng(5)
    truth, _ = walk(FPS, 12)
    y = truth + rng.normal(0.0, SIGMA, truth.shape)
    for off, length, size, d in KINDS["two chained swaps and a pop on the shared edge"]:
        y[150 + off : 150 + off + length] += size * _DIRS[d]
    y[60:66] += 0.12 * _DIRS[2]
    n, lam = len(y), 2.0e4
    w = np.ones(n)
    fit = smooth(y[None], w[None], np.full((1, n - 1), lam))[0, :, 0, :]
    resid = y - fit
    steps = residual_steps(resid, w > 0)
    hits = np.flatnonzero(np.linalg.norm(steps, axis=1) > 0.03)
    spans = [(a, b) for a in hits for b in hits if b - a >= 3 and b - a <= 40]
    splits = [hits[(hits > a) & (hits < b)] for a, b in spans]
    keep = [i for i, k in enumerate(splits) if 0 < len(k) <= 8]
    assert len(keep) >= 10
    a = np.array([spans[i][0] for i in keep])
    b = np.array([spans[i][1] for i in keep])
    ks = [splits[i] for i in keep]
    resp = step_responses(np.concatenate([a, b]), w, np.full(n - 1, lam), 60, 60)
    cw = np.concatenate([np.zeros((1, 3)), np.cumsum(resid, axis=0)])
    data = (y, w > 0, SIGMA)
    r = SIGMA**2
    together = _compounds(a, b, ks, cw, resp, r, steps, data)
    alone = [
        _compound(int(s), int(t), k, cw, resp, r, steps, data)
        for s, t, k in zip(a, b, ks, strict=True)
    ]
    assert any(x is not None for x in alone) and any(x is None for x in alone)
    for x, z in zip(together, alone, strict=True):
        assert (x is None) == (z is None)
        if x is not None:
            assert x[:2] == z[:2] and len(x[2]) == len(z[2])
            for p, q in zip(x[2], z[2], strict=True):
                assert p[:2] == q[:2]
                np.testing.assert_allclose(p[2], q[2], rtol=1e-12, atol=1e-15)
                np.testing.assert_allclose(p[3], q[3], rtol=1e-10)


def test_step_responses_of_windows_alike_are_each_edges_own():
    """Windows alike (the same weights, smoothing and place of the edge) are solved once: each
    edge's response is still the one it gets alone (to the last bits: a batch of one window
    takes other paths through the solver than a stack of several), with a constant smoothing
    (nearly all alike), a varying one and a missing frame."""
    n = 400
    w = np.ones(n)
    w[200] = 0.0
    edges = np.array([40, 41, 90, 150, 199, 200, 201, 260, 330])
    for lam in (np.full(n - 1, 50.0), 50.0 * np.exp(np.sin(np.arange(n - 1) / 30.0))):
        resp = step_responses(edges, w, lam, 20, 20)
        for i, j in enumerate(edges):
            one = step_responses(np.array([j]), w, lam, 20, 20)
            assert one.start[0] == resp.start[i]
            # rounding is relative to the response's scale (its entries near zero differ in
            # their last bits of the largest entry, not of their own)
            scale = float(np.abs(one.h[0]).max())
            np.testing.assert_allclose(one.h[0], resp.h[i], rtol=1e-13, atol=1e-13 * scale)


@pytest.mark.parametrize("lam", [2.0, 20.0, 200.0])
def test_the_frames_between_two_swaps_the_same_way_are_not_a_swap(lam):
    """Two 300 mm swaps the same way (frames 30-44, 62-70) on a still take, 17 clean frames
    between: against the fit both drag, the clean frames look displaced by as much the
    other way, as significant as either swap (with a stiff fit more so). Fitted with the
    two, they are not displaced at all: dropped, the swaps kept. Three swaps with the middle
    one displaced against the others (a real one) keep all three."""
    n, d = 120, 0.3 * _DIRS[0]
    cands = np.array([(30, 45), (45, 62), (62, 71)])
    w = np.ones(n)
    resp = step_responses(np.array([30, 45, 62, 71]), w, np.full(n - 1, lam), n, n)
    chi2_min = chi2_3dof_quantile(1e-7)
    for signs, want in (
        ((1, 0, 1), [(30, 45), (62, 71)]),
        ((-1, 1, -1), [(30, 45), (45, 62), (62, 71)]),
    ):
        y = np.zeros((n, 3))
        for (a, b), sign in zip(cands, signs, strict=True):
            y[a:b] = sign * d
        resid = _dense_residual(y, lam)
        tested = score_segments(cands, resid, resp, 1e-6, residual_steps(resid, w > 0))
        # all three look displaced, the clean middle as much as the swaps, the other way
        assert [(a, b) for a, b, _, _ in tested] == [tuple(c) for c in cands]
        assert all(c > 1000 * chi2_min for _, _, _, c in tested)
        mid = tested[1][2]
        assert float(mid @ tested[0][2]) < 0 and float(mid @ tested[2][2]) < 0
        if signs[1] == 0:  # the clean frames: as far the other way as the swaps
            np.testing.assert_allclose(np.linalg.norm(mid), 0.3, rtol=0.05)
        kept = drop_holes(tested, resp, resid, 1e-6, chi2_min)
        assert [(a, b) for a, b, _, _ in kept] == want


@pytest.mark.parametrize("seed", [0, 1])
def test_a_small_swaps_tail_past_a_large_one_at_its_start_is_repaired(seed):
    """A 50 mm swap of 17 frames with a 270 mm one nested in its first 12 (every 2 s): the
    large one's repair takes part of the small one's jump at its stop, and the small one's
    last 5 frames start there with a step that looks small. Found (the repair's edges bound
    candidates), most of them are repaired; before, 70 % of the event's frames were (a
    quarter of the tails left, 17 mm RMSE). The tail at 30 fps with 5.2 mm noise is near
    the threshold: a few frames stay ~50 mm off."""
    pattern = [(0, 17, 0.05, 3), (0, 12, 0.27, 2)]
    truth, _, y, hit = _take(seed, pattern)
    r = clean_positions(y, FPS)
    err = np.linalg.norm(r.position - truth, axis=1)
    assert r.repaired[hit].mean() >= 0.9
    assert np.sqrt(np.mean(err**2)) < 2.5 * SIGMA
    assert err.max() < 0.06
